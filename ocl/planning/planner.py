"""STO and RobustSTO: sampling-based trajectory optimisation on batched rollouts (Alg. 2).

One planning call draws its worlds (the nominal model ``f`` and, for RobustSTO, ``N_w``
randomised worlds) and ``N_c`` perturbed initial states once, shared by every iteration
(common random numbers; RobustSTO draws them after its STO stage, which needs none), and
runs its stages: searches (:func:`ocl.planning.search.search`)
in which the config's optimiser (:mod:`ocl.optimizers`) proposes controls and a scorer
(:class:`~ocl.planning.scoring.Scorer`) rolls them out and scores them, one batch of
rollouts per iteration.

Three planner kinds (:data:`PLANNERS`):

- **STO** (``sto``) scores samples by ``J`` on one rollout each in the nominal model;
- **RobustSTO** (``robust``) scores them by ``J_R`` on the ``(N_w + 1)(1 + N_c)`` rollouts
  their divergence metrics need; by default it first runs an STO stage whose best distinct
  plans seed the robust stage;
- **CP** (``cp``) is RobustSTO with the nominal model's ("normal") metrics only
  (``1 + N_c`` rollouts a sample).

The paper's algorithm (``preset: paper``) runs one search from the robot's straight
candidate with the paper's STO update (``optimizer: paper``), ranking by the objective
alone, stopping at the first feasible (and robust) plan or after ``I_max`` iterations. The
default preset adds, each a config parameter (``docs/design.md``, "Search"): detour
candidates in the first batch, feasibility-first ranking with a goal margin, the task's
search penalty, a larger STO budget and RobustSTO's STO stage.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ocl.backend import Observation, PhysicsBackend, WorldParams, draw_world_params
from ocl.config import PlannerConfig
from ocl.errors import PlanningError
from ocl.methods import PlannerKind
from ocl.optimizers import optimizer_type
from ocl.optimizers.base import Space
from ocl.params import MetricParams, SearchParams
from ocl.planning.candidates import detour_candidates, detour_count
from ocl.planning.graph import Segment, get_segments
from ocl.planning.scoring import Candidate, Layout, Scorer
from ocl.planning.search import IterationStats, Progress, Ranking, SearchResult, search
from ocl.robots import robot_model
from ocl.scene.bounds import MAX_PLAN_STEPS
from ocl.tasks.base import DesiredState

__all__ = ["PLANNERS", "PlanResult", "Planner", "PlannerSpec", "longer_horizons",
           "plan_rollouts", "plan_steps", "rollouts_per_sample"]


@dataclass(frozen=True)
class PlannerSpec:
    """What a planner kind scores: ``robust`` — divergence metrics and ``J_R`` (else ``J``
    alone); ``randomised`` — over ``N_w`` randomised worlds besides ``f`` (else ``f`` only,
    the CP variant's "normal" metrics)."""

    kind: str
    robust: bool
    randomised: bool


PLANNERS: dict[str, PlannerSpec] = {
    "sto": PlannerSpec("sto", robust=False, randomised=False),
    "robust": PlannerSpec("robust", robust=True, randomised=True),
    "cp": PlannerSpec("cp", robust=True, randomised=False),
}
"""Every planner kind (:data:`ocl.methods.PlannerKind`) and what it scores."""


@dataclass(frozen=True, eq=False)
class PlanResult:
    """A plan: controls, nominal trajectory, metrics, costs and per-iteration statistics.

    kind: the planner kind; controls: (N, m); nominal: Observation with arrays (N+1, ...);
    segment_metrics / segment_metrics_max: (N+1, N+1) ``E^r_e(p, q)`` / ``E^r_m(p, q)``
    (``None`` for STO, which computes no metrics); perturbed: Observation (W, N_c, N+1, ...),
    the final plan's perturbed rollouts in every world (for figures), or ``None``;
    nominal_feasible: RobustSTO's STO stage's best plan (N, m) when that one is feasible in
    the nominal model, else ``None``; sto_controls: that plan, feasible or not (``None``
    without an STO stage); sto_stream: a copy of the planning stream as the STO stage left
    it. A first plan's STO stage is the STO planner's first plan from the same stream, draw
    for draw, so these two are the plan CC starts from and the stream its MPC continues
    with: what OCL falls back on when its robust plan is not feasible.
    """

    kind: str
    controls: np.ndarray
    nominal: Observation
    segment_metrics: np.ndarray | None
    segment_metrics_max: np.ndarray | None
    E_e: float
    E_m: float
    J: float
    J_R: float
    terminal_cost: float
    feasible: bool
    robust: bool
    iterations: tuple[IterationStats, ...]
    planning_time: float
    physics_steps: int
    worlds: tuple[WorldParams, ...] = ()
    perturbed: Observation | None = None
    config: PlannerConfig = field(default_factory=PlannerConfig)
    nominal_feasible: np.ndarray | None = None
    sto_controls: np.ndarray | None = None
    sto_stream: np.random.Generator | None = None

    @property
    def horizon(self) -> int:
        return int(self.controls.shape[0])

    def segments(self) -> list[Segment]:
        """GetSegments on ``E^r_e`` with the config's threshold and edge costs."""
        if self.segment_metrics is None:
            raise PlanningError("an STO plan has no divergence metrics to segment")
        g = self.config.graph
        return get_segments(self.segment_metrics, threshold=g.threshold, c_ro=g.c_ro,
                            c_nr=g.c_nr)

    def to_dict(self) -> dict[str, Any]:
        def arr(a: np.ndarray | None) -> Any:
            if a is None:
                return None
            return [[float(v) if math.isfinite(v) else None for v in row] for row in a]

        return {
            "planner": self.kind, "controls": self.controls.tolist(),
            "E_e": _num(self.E_e), "E_m": _num(self.E_m), "J": _num(self.J),
            "J_R": _num(self.J_R), "terminal_cost": _num(self.terminal_cost),
            "feasible": self.feasible, "robust": self.robust,
            "segment_metrics": arr(self.segment_metrics),
            "segments": ([s._asdict() for s in self.segments()]
                         if self.segment_metrics is not None else None),
            "planning_time": self.planning_time, "physics_steps": self.physics_steps,
            "iterations": [_iteration_dict(s) for s in self.iterations],
        }


def _iteration_dict(s: IterationStats) -> dict[str, Any]:
    d = {k: _num(v) if isinstance(v, float) else v for k, v in s.__dict__.items()
         if k not in ("kept_steps", "horizon")}
    if s.stage == "main":  # reports of single-stage plans keep their historical shape
        del d["stage"]
    return d


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def rollouts_per_sample(metrics: MetricParams, randomised: bool) -> int:
    """Rollouts one RobustSTO sample needs: in each of its worlds (the nominal model, and
    the ``N_w`` randomised ones when ``randomised``) the nominal start and the ``N_c``
    perturbed ones, ``(N_w + 1)(1 + N_c)``; with ``world_nominal = shared`` the randomised
    worlds compare with the nominal model's rollout, ``1 + N_c (N_w + 1)``."""
    worlds = metrics.n_w + 1 if randomised else 1
    if metrics.world_nominal == "shared":
        return 1 + metrics.n_c * worlds
    return worlds * (1 + metrics.n_c)


HORIZON_GROWTH = 0.4
"""Each longer horizon a first plan tries adds this share of the scene's N
(``extend_horizon``): 5 steps become 7, then 9."""


def longer_horizons(params: SearchParams, horizon: int, substeps: int) -> tuple[int, ...]:
    """The horizons a first plan's STO search tries in turn, after ``horizon``, while its
    best plan is infeasible: ``⌈N (1 + 0.4 k)⌉`` for k = 1, 2, ... up to ``extend_horizon ×
    N``, none of more than :data:`~ocl.scene.bounds.MAX_PLAN_STEPS` physics steps."""
    top = min(math.floor(params.extend_horizon * horizon + 1e-9),
              MAX_PLAN_STEPS // max(substeps, 1))
    if top <= horizon:
        return ()
    out: list[int] = []
    k = 1
    while not out or out[-1] < top:
        n = min(math.ceil(horizon * (1.0 + HORIZON_GROWTH * k) - 1e-9), top)
        if not out or n > out[-1]:  # a short N grows by less than a step at a time
            out.append(n)
        k += 1
    return tuple(out)


def _capped(params: SearchParams, budget: int) -> int:
    """The most iterations a first plan's search of ``budget`` iterations runs: up to
    ``extend_infeasible`` times it while its plan is infeasible."""
    return max(budget, int(round(params.extend_infeasible * budget)))


def plan_steps(config: PlannerConfig, kind: PlannerKind, n_joints: int, horizon: int,
               substeps: int, candidates: int = 1, *, warm: bool = False,
               iterations: int | None = None) -> int:
    """The most physics steps one :meth:`Planner.plan` call simulates: its
    :func:`plan_rollouts` over ``horizon`` steps of ``substeps`` each, and for a first plan
    whose STO search may try :func:`longer_horizons`, each such search (its first batch
    and every iteration) and a robust search over the longest of them."""
    steps = plan_rollouts(config, kind, n_joints, horizon, candidates, warm=warm,
                          iterations=iterations) * horizon
    spec = PLANNERS[kind]
    params = config.search
    longer = (longer_horizons(params, horizon, substeps)
              if iterations is None and not warm and (params.sto_stage or not spec.robust)
              else ())
    for n in longer:  # the best plan so far, held still at its end, joins the candidates
        first = 1 + candidates + (detour_count(n, n_joints, params.detours) if params.detours
                                  else 0)
        steps += n * (first + params.sto_samples * _capped(params, params.sto_iterations))
    if longer and spec.robust:  # the robust search then runs over the longest horizon
        steps += _robust_rollouts(config, kind) * (longer[-1] - horizon)
    return steps * substeps


def _robust_rollouts(config: PlannerConfig, kind: PlannerKind) -> int:
    """The rollouts of a first plan's robust search after an STO stage (``s`` seeds, then
    ``s`` samples an iteration, up to the extension of its budget)."""
    params = config.search
    return rollouts_per_sample(config.metrics, PLANNERS[kind].randomised) * (
        params.s + params.s * _capped(params, params.i_max))


def plan_rollouts(config: PlannerConfig, kind: PlannerKind, n_joints: int, horizon: int,
                  candidates: int = 1, *, warm: bool = False,
                  iterations: int | None = None) -> int:
    """The rollouts of one :meth:`Planner.plan` call that runs every iteration: its first
    batch (a warm start alone, or the task's ``candidates`` and the first's detours), then
    ``S`` samples an iteration (a first plan's searches up to ``extend_infeasible`` times
    their budget, and its STO search once more per ``portfolio`` optimiser); for RobustSTO
    each sample's :func:`rollouts_per_sample`, and before it the STO stage, whose ``s`` best
    distinct plans (at most) start it. ``iterations``: the main search's count, as
    :meth:`Planner.plan` takes it."""
    search_params = config.search
    spec = PLANNERS[kind]
    first = 1 if warm else candidates + (
        detour_count(horizon, n_joints, search_params.detours) if search_params.detours else 0)

    def capped(budget: int) -> int:
        return iterations if iterations is not None else _capped(search_params, budget)

    # A first plan's STO search may be followed by one search per portfolio optimiser.
    searches = 1 + (len(search_params.portfolio_names) if iterations is None and not warm
                    else 0)
    if not spec.robust:
        return searches * (first + search_params.sto_samples
                           * capped(search_params.sto_iterations))
    stage = 0
    if search_params.sto_stage:
        stage = searches * (first + search_params.sto_samples * (
            _capped(search_params, search_params.sto_iterations)
            if iterations is None else search_params.sto_iterations))
        first = search_params.s
    per = rollouts_per_sample(config.metrics, spec.randomised)
    return stage + per * (first + search_params.s * capped(search_params.i_max))


class Planner:
    """STO (``kind="sto"``), RobustSTO (``"robust"``) or the CP variant (``"cp"``) on one
    backend. The backend's live world is not changed by planning. Without a ``config``, the
    defaults with the scene's ``planner:`` section on top."""

    def __init__(self, backend: PhysicsBackend, config: PlannerConfig | None = None,
                 kind: PlannerKind = "robust") -> None:
        if kind not in PLANNERS:
            raise PlanningError(f"unknown planner kind {kind!r}; valid: {', '.join(PLANNERS)}")
        self.backend = backend
        self.scene = backend.scene
        self.config = config or PlannerConfig.for_scene(self.scene)
        self.kind = kind
        self.spec = PLANNERS[kind]
        self.task = self.config.task_of(self.scene)
        robot = self.scene.robot
        self.lower = np.array(robot.velocity_lower)
        self.upper = np.array(robot.velocity_upper)
        params = self.config.search
        std = params.sampling_std
        if std is not None and len(std) != robot.n_joints:
            raise PlanningError(f"sampling_std has {len(std)} entries, the robot has "
                                f"{robot.n_joints} joints")
        self.nu = (np.array(std) if std is not None
                   else params.sampling_scale * np.maximum(self.upper, -self.lower))
        self.model = robot_model(self.scene)
        self.optimizer = optimizer_type(params.optimizer)

    # ----------------------------------------------------------------------------- parts

    def ranking(self, robust: bool) -> Ranking:
        """How this planner's searches rank plans (a robust one also asks for robustness)."""
        p = self.config.search
        return Ranking(p.acceptance, p.goal_margin, self.task.alpha, robust,
                       self.config.graph.threshold)

    def _worlds(self, rng: np.random.Generator) -> tuple[WorldParams, ...]:
        nominal = self.backend.params
        if self.spec.randomised:
            return (nominal, *draw_world_params(self.scene, rng, self.config.metrics.n_w))
        return (nominal,)

    def _run(self, scorer: Scorer, ranking: Ranking, starts: np.ndarray, noise: np.ndarray,
             batch: int, rng: np.random.Generator, iterations: int, stage: str,
             patience: int, progress: Progress | None, deadline: float | None,
             extend: float, optimizer: str | None = None) -> SearchResult:
        space = Space(self.lower, self.upper, noise, batch)
        if optimizer is None or optimizer == self.config.search.optimizer:
            opt = self.optimizer(self.config.optimizer_params, space)
        else:
            kind = optimizer_type(optimizer)
            opt = kind(kind.params_type(), space)
        return search(opt, scorer, ranking, starts, rng, iterations, stage=stage,
                      patience=patience, progress=progress, deadline=deadline, extend=extend)

    def _sto(self, scorer: Scorer, ranking: Ranking, starts: np.ndarray,
             rng: np.random.Generator, iterations: int, stage: str, patience: int,
             progress: Progress | None, deadline: float | None, extend: float,
             first_plan: bool) -> SearchResult:
        """An STO search with the config's optimiser; for a first plan whose best plan is
        infeasible, the ``portfolio``'s optimisers in turn, each from the same first batch,
        until one finds a feasible plan: the best plan of them all, every batch and every
        iteration (the later searches' stages named ``<stage>:<optimiser>``)."""
        params = self.config.search
        result = self._run(scorer, ranking, starts, self.nu, params.sto_samples, rng,
                           iterations, stage, patience, progress, deadline, extend)
        if not first_plan:
            return result
        for name in params.portfolio_names:
            if result.best.feasible or (deadline is not None and time.perf_counter() >= deadline):
                break
            more = self._run(scorer, ranking, starts, self.nu, params.sto_samples, rng,
                             iterations, f"{stage}:{name}", patience, progress, deadline,
                             extend, optimizer=name)
            best = more.best if ranking.key(more.best) < ranking.key(result.best) \
                else result.best
            result = SearchResult(best, result.evaluations + more.evaluations,
                                  result.stats + more.stats)
        return result

    def _longer(self, result: SearchResult, scorer: Scorer, ranking: Ranking,
                obs0: Observation, rng: np.random.Generator, stage: str,
                progress: Progress | None, deadline: float | None,
                extend: float) -> SearchResult:
        """A first plan's STO search over :func:`longer_horizons` in turn while ``result``'s
        best plan is infeasible, each from the task's candidates over that horizon and the
        best plan so far held still at its end (stages ``<stage>:N=<steps>``): the best plan
        of them all, with the batches of its own horizon (they seed a later stage)."""
        params = self.config.search
        stats = result.stats
        n0 = result.best.controls.shape[0]
        for n in longer_horizons(params, n0, self.scene.task.substeps):
            if result.best.feasible or (deadline is not None and time.perf_counter() >= deadline):
                break
            best = result.best.controls
            held = np.concatenate([best, np.zeros((n - best.shape[0], best.shape[1]))])
            starts = np.concatenate([held[None], self._starts(obs0, None, n)])
            more = self._run(scorer, ranking, starts, self.nu, params.sto_samples, rng,
                             params.sto_iterations, f"{stage}:N={n}", 0, progress, deadline,
                             extend)
            stats = stats + more.stats
            if ranking.key(more.best) < ranking.key(result.best):
                result = SearchResult(more.best, more.evaluations, stats)
            else:
                result = SearchResult(result.best, result.evaluations, stats)
        return result

    # ------------------------------------------------------------------------------- plan

    def plan(self, obs0: Observation, initial: np.ndarray | None = None, *,
             horizon: int | None = None, desired: DesiredState | None = None,
             rng: np.random.Generator | None = None, iterations: int | None = None,
             patience: int = 0, progress: Progress | None = None,
             deadline: float | None = None) -> PlanResult:
        """Optimise controls from observation ``obs0``.

        initial: (N, m) candidate, a warm start (default: the task's
        :meth:`~ocl.tasks.base.Task.candidates`, the first joined in the first batch by its
        :func:`~ocl.planning.candidates.detour_candidates` when ``detours > 0``); horizon: N
        (default: the scene's, or the candidate's length); desired: a desired terminal
        state (default: the task's goal cost); rng: the planning call's random stream
        (default: seeded by ``config.seed``); iterations: the iteration count of the
        kind's search (MPC uses fewer; default ``sto_i_max`` for STO, ``i_max`` for
        RobustSTO, whose STO stage then keeps ``sto_i_max``); patience: stop the search
        after this many iterations in a row without a better plan (0: never; MPC re-plans pass
        ``mpc_patience``); deadline: seconds of wall time after which the search rolls out no
        more batches and returns the best plan so far (MPC in real time; None: none). Where
        ``sleep`` says so for this call (``first``: a first plan, no ``iterations`` and no
        ``initial``; ``all``: every call), the backend lets bodies at rest sleep while it
        plans (its setting is restored after).
        """
        sleep = self.config.search.sleep
        was = self.backend.sleep
        self.backend.set_sleep(sleep == "all" or (
            sleep == "first" and iterations is None and initial is None))
        try:
            return self._plan(obs0, initial, horizon=horizon, desired=desired, rng=rng,
                              iterations=iterations, patience=patience, progress=progress,
                              deadline=deadline)
        finally:
            self.backend.set_sleep(was)

    def _plan(self, obs0: Observation, initial: np.ndarray | None, *, horizon: int | None,
              desired: DesiredState | None, rng: np.random.Generator | None,
              iterations: int | None, patience: int, progress: Progress | None,
              deadline: float | None) -> PlanResult:
        t_start = time.perf_counter()
        cfg = self.config
        params = cfg.search
        until = None if deadline is None else t_start + deadline
        # Only first plans extend an infeasible search; a re-plan's iterations are given.
        extend = params.extend_infeasible if iterations is None else 1.0
        rng = rng if rng is not None else np.random.default_rng(cfg.seed)
        if initial is not None:
            initial = np.asarray(initial, dtype=float)
            if horizon is None:
                horizon = initial.shape[0]
        if horizon is None:
            horizon = self.scene.task.horizon
        if horizon < 1:
            raise PlanningError(f"the planning horizon must be at least 1 step, got {horizon}")
        m = self.scene.robot.n_joints
        if initial is not None and initial.shape != (horizon, m):
            raise PlanningError(f"initial controls must have shape ({horizon}, {m}), "
                                f"got {initial.shape}")
        starts = self._starts(obs0, initial, horizon)
        u_prev = np.asarray(obs0.joint_velocities, dtype=float)

        f = self.backend.params
        sto_ranking = self.ranking(False)
        nominal = Scorer(self.backend, cfg, self.task, self.model,
                         Layout.nominal(self.backend, obs0, f), (f,), u_prev,
                         desired, robust=False, key_of=sto_ranking.key_of)
        stats: list[IterationStats] = []
        fallback: np.ndarray | None = None
        sto_plan: tuple[np.ndarray, np.random.Generator] | None = None
        first_plan = iterations is None and initial is None
        if not self.spec.robust:
            worlds = self._worlds(rng)
            result = self._sto(nominal, sto_ranking, starts, rng,
                               params.sto_iterations if iterations is None else iterations,
                               "main", patience, progress, until, extend, first_plan)
            if first_plan:
                result = self._longer(result, nominal, sto_ranking, obs0, rng, "main",
                                      progress, until, extend)
        else:
            if params.sto_stage:
                # Feasibility first, cheaply: STO on the nominal model, then its best
                # distinct plans start the robust search. It runs before anything robust
                # is drawn, so that it is the STO planner's search draw for draw (the first
                # plan OL and CC make from the same stream).
                sto = self._sto(nominal, sto_ranking, starts, rng, params.sto_iterations, "sto",
                                0, progress, until, extend, first_plan)
                if first_plan:  # the robust search runs over the horizon STO ends with
                    sto = self._longer(sto, nominal, sto_ranking, obs0, rng, "sto", progress,
                                       until, extend)
                stats += sto.stats
                starts = sto.seeds(sto_ranking, params.s)
                if sto.best.feasible:
                    fallback = sto.best.controls.copy()
                sto_plan = (sto.best.controls.copy(), copy.deepcopy(rng))
            worlds = self._worlds(rng)
            layout = Layout.robust(self.backend, cfg, obs0, worlds, rng)
            ranking = self.ranking(True)
            robust = Scorer(self.backend, cfg, self.task, self.model, layout, worlds, u_prev,
                            desired, robust=True, key_of=ranking.key_of)
            result = self._run(robust, ranking, starts, self.nu * params.robust_sampling_ratio,
                               params.s, rng, params.i_max if iterations is None else iterations,
                               "main", patience, progress, until, extend)
        stats += result.stats
        return self._result(result.best, tuple(stats), worlds, t_start, fallback, sto_plan)

    def _result(self, best: Candidate, stats: tuple[IterationStats, ...],
                worlds: tuple[WorldParams, ...], t_start: float,
                fallback: np.ndarray | None = None,
                sto_plan: tuple[np.ndarray, np.random.Generator] | None = None) -> PlanResult:
        mats = best.matrices
        return PlanResult(
            kind=self.kind, controls=best.controls.copy(), nominal=best.nominal,
            segment_metrics=None if mats is None else mats[0],
            segment_metrics_max=None if mats is None else mats[1],
            E_e=best.E_e, E_m=best.E_m, J=best.J,
            J_R=best.cost if self.spec.robust else best.J,
            terminal_cost=best.terminal, feasible=best.feasible,
            robust=self.spec.robust and bool(best.E_e <= self.config.graph.threshold),
            iterations=stats, planning_time=time.perf_counter() - t_start,
            physics_steps=sum(s.physics_steps for s in stats),
            worlds=worlds, perturbed=best.perturbed, config=self.config,
            nominal_feasible=fallback,
            sto_controls=None if sto_plan is None else sto_plan[0],
            sto_stream=None if sto_plan is None else sto_plan[1])

    def _starts(self, obs0: Observation, initial: np.ndarray | None,
                horizon: int) -> np.ndarray:
        """The first batch: a warm start alone, or the task's candidates with the first's
        detours after it. (K, N, m), clipped to the velocity bounds.

        Detours explore first plans only. A warm-started re-plan (MPC) that held them would
        execute a detour's swing-out and re-plan before its way back, step after step; and a
        fresh straight candidate beside the warm start would win every re-plan (it arrives at
        the horizon's end, the gentlest plan) and close only a fifth of the gap per step."""
        params = self.config.search
        if initial is not None:
            return np.clip(initial, self.lower, self.upper)[None]
        given = np.clip(self.task.candidates(self.backend, obs0, horizon), self.lower,
                        self.upper)
        if params.detours == 0:
            return given
        return np.concatenate([given[:1], detour_candidates(
            given[0], self.lower, self.upper, params.detours, params.detour_scale), given[1:]])
