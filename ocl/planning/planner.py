"""STO and RobustSTO: sampling-based trajectory optimisation on batched rollouts (Alg. 2).

One planning call draws its worlds (the nominal model ``f`` and, for RobustSTO, ``N_w``
randomised worlds) and ``N_c`` perturbed initial states once, shared by every iteration
(common random numbers), then searches controls with one batch of rollouts per iteration.

Two searches share one loop (:class:`Search`):

- **STO** scores samples by ``J`` on one rollout each in the nominal model;
- **RobustSTO** scores them by ``J_R`` on the ``(N_w + 1)(1 + N_c)`` rollouts their
  divergence metrics need (``1 + N_c`` for the CP variant, which uses ``f`` alone).

The paper's algorithm (``preset: paper``) runs one of them from the robot's straight
candidate, greedily: ``S`` Gaussian samples around the current plan, the cheapest replaces it
if it lowers the cost, stop at the first feasible (and robust) plan or after ``I_max``
iterations. The default preset adds, each a config parameter (see ``docs/design.md``,
"Search"): detour candidates in the first batch, feasibility-first ranking with a goal
margin, the task's search penalty (objects in the gripper's way, for reaching), a larger STO
budget and, for RobustSTO, a cheap STO stage whose best plans seed the robust stage. An
elite (CEM) update is available as ``optimizer: cem``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from ocl.backend import (
    Observation,
    PhysicsBackend,
    RolloutBatch,
    RolloutResult,
    WorldParams,
    draw_world_params,
)
from ocl.config import MetricParams, PlannerConfig
from ocl.errors import PlanningError
from ocl.planning.costs import feasible, robust_objective
from ocl.planning.graph import Segment, get_segments
from ocl.planning.metrics import metric_states, segment_metrics
from ocl.planning.risk import get_combination
from ocl.planning.search import (
    Candidate,
    Evaluation,
    IterationStats,
    Progress,
    Search,
    detour_candidates,
    detour_count,
)
from ocl.planning.uncertainty import perturb, rest_in_world
from ocl.robots import robot_model
from ocl.tasks import task_of
from ocl.tasks.base import DesiredState

__all__ = ["KINDS", "METHODS", "Candidate", "Evaluation", "IterationStats", "Method",
           "PlanResult", "Planner", "PlannerKind", "Progress", "Search", "detour_candidates",
           "plan_rollouts", "rollouts_per_sample"]

Method = Literal["sto", "robust", "cp"]


@dataclass(frozen=True)
class PlannerKind:
    """What a planner method scores: ``robust`` — divergence metrics and ``J_R`` (else
    ``J`` alone); ``randomised`` — over ``N_w`` randomised worlds besides ``f`` (else ``f``
    only, the CP variant's "normal" metrics)."""

    name: str
    robust: bool
    randomised: bool


KINDS: dict[str, PlannerKind] = {
    "sto": PlannerKind("sto", robust=False, randomised=False),
    "robust": PlannerKind("robust", robust=True, randomised=True),
    "cp": PlannerKind("cp", robust=True, randomised=False),
}
METHODS: tuple[str, ...] = tuple(KINDS)


@dataclass(frozen=True, eq=False)
class PlanResult:
    """A plan: controls, nominal trajectory, metrics, costs and per-iteration statistics.

    controls: (N, m); nominal: Observation with arrays (N+1, ...);
    segment_metrics / segment_metrics_max: (N+1, N+1) ``E^r_e(p, q)`` / ``E^r_m(p, q)``
    (``None`` for STO, which computes no metrics); samples: Observation (W, N_c, N+1, ...),
    the final plan's perturbed rollouts in every world (for figures), or ``None``.
    """

    method: str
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
    samples: Observation | None = None
    config: PlannerConfig = field(default_factory=PlannerConfig)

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
            "method": self.method, "controls": self.controls.tolist(),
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
         if k != "kept_steps"}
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


def plan_rollouts(config: PlannerConfig, method: Method, n_joints: int, horizon: int,
                  candidates: int = 1, *, warm: bool = False,
                  iterations: int | None = None) -> int:
    """The rollouts of one :meth:`Planner.plan` call that runs every iteration: its first
    batch (a warm start alone, or the task's ``candidates`` and the first's detours), then
    ``S`` samples an iteration; for RobustSTO each sample's :func:`rollouts_per_sample`, and
    before it the STO stage, whose ``s`` best distinct plans (at most) start it.
    ``iterations``: the main search's count, as :meth:`Planner.plan` takes it."""
    search = config.search
    kind = KINDS[method]
    first = 1 if warm else candidates + (
        detour_count(horizon, n_joints, search.detours) if search.detours else 0)
    if not kind.robust:
        return first + search.sto_samples * (
            search.sto_iterations if iterations is None else iterations)
    stage = 0
    if search.sto_stage:
        stage = first + search.sto_samples * search.sto_iterations
        first = search.s
    per = rollouts_per_sample(config.metrics, kind.randomised)
    return stage + per * (first + search.s * (search.i_max if iterations is None else iterations))


def _in_layout_order(parts: list[tuple[np.ndarray, Observation, np.ndarray]]
                     ) -> tuple[Observation, np.ndarray]:
    """A sample's rollouts gathered in stages, ``(layout rows, observations, blown)`` each,
    back in layout-row order: (rows, N+1, ...) and (rows,)."""
    rows = np.concatenate([r for r, _, _ in parts])
    order = np.argsort(rows, kind="stable")
    fields = parts[0][1].fields()
    obs = Observation(**{f: np.concatenate([o.fields()[f] for _, o, _ in parts])[order]
                         for f in fields})
    return obs, np.concatenate([b for _, _, b in parts])[order]


@dataclass(frozen=True, eq=False)
class _Layout:
    """The rollouts one sample needs: their initial states (per_sample, n_state), the world
    of each (per_sample,), the row of each world's nominal trajectory (W,) and of its
    ``N_c`` perturbed rollouts (W, N_c). Row 0 is always the nominal model's nominal."""

    states: np.ndarray
    world_of: np.ndarray
    nominal_rows: np.ndarray
    sample_rows: np.ndarray

    @property
    def per_sample(self) -> int:
        return int(self.states.shape[0])


class Planner:
    """STO (``method="sto"``), RobustSTO (``"robust"``) or the CP variant (``"cp"``) on one
    backend. The backend's live world is not changed by planning. Without a ``config``, the
    defaults with the scene's ``planner:`` section on top."""

    def __init__(self, backend: PhysicsBackend, config: PlannerConfig | None = None,
                 method: Method = "robust") -> None:
        if method not in KINDS:
            raise PlanningError(f"unknown planner method {method!r}; valid: {', '.join(KINDS)}")
        self.backend = backend
        self.scene = backend.scene
        self.config = config or PlannerConfig.for_scene(self.scene)
        self.method = method
        self.kind = KINDS[method]
        self.combine = get_combination(self.config.metrics.combine)
        self.task = task_of(self.scene, self.config)
        robot = self.scene.robot
        self.lower = np.array(robot.velocity_lower)
        self.upper = np.array(robot.velocity_upper)
        search = self.config.search
        std = search.sampling_std
        if std is not None and len(std) != robot.n_joints:
            raise PlanningError(f"sampling_std has {len(std)} entries, the robot has "
                                f"{robot.n_joints} joints")
        self.nu = (np.array(std) if std is not None
                   else search.sampling_scale * np.maximum(self.upper, -self.lower))
        self.model = robot_model(self.scene)

    # ----------------------------------------------------------------------------- setup

    def _worlds(self, rng: np.random.Generator) -> tuple[WorldParams, ...]:
        nominal = self.backend.params
        if self.kind.randomised:
            return (nominal, *draw_world_params(self.scene, rng, self.config.metrics.n_w))
        return (nominal,)

    def _nominal_layout(self, obs0: Observation, world: WorldParams) -> _Layout:
        x0 = self.backend.states_from_observations([obs0], world)
        return _Layout(x0, np.zeros(1, dtype=int), np.zeros(1, dtype=int),
                       np.zeros((0, 0), dtype=int))

    def _initial_states(self, obs0: Observation, worlds: tuple[WorldParams, ...],
                        rng: np.random.Generator) -> _Layout:
        """Initial states of every rollout a robust sample needs, and where each one sits."""
        n_c = self.config.metrics.n_c
        perturbed = perturb(self.scene, obs0, rng, n_c)
        shared = self.config.metrics.world_nominal == "shared"
        states: list[np.ndarray] = []
        world_of: list[int] = []
        nominal_rows: list[int] = []
        sample_rows: list[np.ndarray] = []
        for j, w in enumerate(worlds):
            starts = [] if shared and j > 0 else [obs0]
            starts += perturbed
            block = self.backend.states_from_observations(
                [rest_in_world(self.scene, o, w) for o in starts], w)
            first = len(world_of)
            nominal_rows.append(0 if shared else first)
            sample_rows.append(first + len(starts) - n_c + np.arange(n_c))
            states.append(block)
            world_of += [j] * len(starts)
        return _Layout(np.concatenate(states), np.array(world_of), np.array(nominal_rows),
                       np.stack(sample_rows))

    # ---------------------------------------------------------------------------- scoring

    def _roll(self, samples: np.ndarray, layout: _Layout, rows: np.ndarray,
              worlds: tuple[WorldParams, ...]) -> RolloutResult:
        """One batch: every sample (S, N, m) from each of the layout's ``rows``, sample-major
        (row ``k * len(rows) + i`` is sample ``k`` from layout row ``rows[i]``)."""
        s_count = samples.shape[0]
        states = np.tile(layout.states[rows], (s_count, 1))
        world_index = np.tile(layout.world_of[rows], s_count)
        controls = np.repeat(samples, len(rows), axis=0)
        return self.backend.rollout(RolloutBatch(worlds, world_index, states, controls))

    def _evaluate(self, samples: np.ndarray, layout: _Layout, worlds: tuple[WorldParams, ...],
                  u_prev: np.ndarray, desired: DesiredState | None, robust: bool,
                  search: Search | None = None,
                  incumbent: tuple[float, ...] | None = None) -> Evaluation:
        """Roll out ``samples`` (S, N, m) with the rollouts they need and score every sample
        (by ``J``, or by ``J_R`` when ``robust``). With ``racing`` and an ``incumbent``
        key, robust samples are raced against it (:meth:`_race`); otherwise every rollout
        goes to the engine in one batch."""
        s_count, n, _ = samples.shape
        per = layout.per_sample
        raced = robust and search is not None and self.config.search.racing and (
            incumbent is not None or s_count > 1)
        rows = np.arange(1 if raced else per)
        result = self._roll(samples, layout, rows, worlds)
        steps, count = result.physics_steps, int(samples.shape[0] * len(rows))
        obs = result.observations
        first = np.arange(s_count) * len(rows)  # layout row 0: nominal model, observed state
        nominal = obs[first]
        task = self.task
        costs = task.evaluate(nominal, result.static_contact[first], result.blown_up[first],
                              samples, u_prev, desired)
        total = costs.total
        penalty = task.search_penalty(nominal[:, -1])
        if penalty is not None:
            total = total + penalty
        ok = feasible(costs, samples, self.lower, self.upper, task.alpha, task.weights.beta)
        nan = np.full(s_count, np.nan)
        if not robust:
            return Evaluation(samples, total, costs.total, costs.terminal, nan, nan, ok,
                              nominal, [None] * s_count, [None] * s_count, steps, count)
        per_rollout = n * self.scene.task.substeps
        if raced:
            assert search is not None
            parts, extra_steps, extra_count, rolled = self._race(
                samples, layout, worlds, result, total, ok, costs.terminal, search, incumbent)
            steps, count = steps + extra_steps, count + extra_count
        else:
            parts = {k: (obs[k * per:(k + 1) * per], result.blown_up[k * per:(k + 1) * per])
                     for k in range(s_count)}
        cost = np.full(s_count, np.inf)
        e_e, e_m = nan.copy(), nan.copy()
        matrices: list[tuple[np.ndarray, np.ndarray] | None] = [None] * s_count
        sample_obs: list[Observation | None] = [None] * s_count
        for k, (sub, blown) in parts.items():
            cost[k], e_e[k], e_m[k], matrices[k] = self._score(sub, blown, float(total[k]),
                                                              layout)
            sample_obs[k] = sub[layout.sample_rows]  # (W, N_c, N+1)
        sample_steps = (np.array([rolled[k] * per_rollout for k in range(s_count)]) if raced
                        else np.full(s_count, per * per_rollout))
        return Evaluation(samples, cost, costs.total, costs.terminal, e_e, e_m, ok, nominal,
                          matrices, sample_obs, steps, count, sample_steps)

    def _score(self, sub: Observation, blown: np.ndarray, total: float, layout: _Layout
               ) -> tuple[float, float, float, tuple[np.ndarray, np.ndarray]]:
        """A robust sample's ``J_R``, ``E^r_e``, ``E^r_m`` and metric matrices from all its
        rollouts ``sub`` (per_sample, N+1, ...) in layout order; ``total`` its ranked ``J``."""
        v = self.config.robust
        pair = self._metrics(sub, layout)
        # A blown-up metric rollout makes the sample's robustness unknowable: infeasible.
        e_e = np.inf if blown.any() else float(pair[0][0, -1])
        e_m = np.inf if blown.any() else float(pair[1][0, -1])
        cost = float(robust_objective(np.float64(total), np.float64(e_e), np.float64(e_m), v))
        if v.v_r > 0:
            # Topple risk: the share of the sample's rollouts, in every world and from every
            # perturbed start, in which the task counts it failed (an object tipped past the
            # planner's limit, or dropped).
            cost += v.v_r * float(np.mean(self.task.upset(sub)))
        return cost, e_e, e_m, pair

    def _race(self, samples: np.ndarray, layout: _Layout, worlds: tuple[WorldParams, ...],
              nominal: RolloutResult, total: np.ndarray, ok: np.ndarray, terminal: np.ndarray,
              search: Search, incumbent: tuple[float, ...] | None
              ) -> tuple[dict[int, tuple[Observation, np.ndarray]], int, int, dict[int, int]]:
        """Race robust samples against the ``incumbent`` key (none, for a search's first
        batch: its most promising sample by the bound below is rolled out in full first and
        the others race against it): after their nominal rollouts
        (``nominal``: layout row 0 of each sample), roll out the nominal model's perturbed
        starts of those whose ``J_R`` may still beat it, then every other rollout of those
        that still may. The bound: ``J_R >= v_e lb(E_e)² + v_m lb(E_m)² + v_j J + v_r u``,
        with ``lb`` the world combination's lower bound from the worlds seen (0 before any)
        and ``u`` the upset rollouts seen over all the sample needs; a sample whose bound
        cannot rank below the incumbent could not be accepted, so the search takes the same
        plans. Returns the fully rolled-out samples' rollouts (per_sample, N+1, ...) in
        layout order with their blow-up flags, the extra physics steps and rollouts, and how
        many rollouts each sample got."""
        v = self.config.robust
        per, worlds_n = layout.per_sample, layout.sample_rows.shape[0]
        upsets = self.task.upset(nominal.observations).astype(float)  # (S,)

        def alive(lb: np.ndarray, keep: np.ndarray, against: tuple[float, ...]) -> np.ndarray:
            return keep & np.array([search.key_of(bool(ok[k]), float(terminal[k]), float(lb[k]))
                                    < against for k in range(len(lb))])

        got: dict[int, list[tuple[np.ndarray, Observation, np.ndarray]]] = {
            k: [(np.array([0]), nominal.observations[k:k + 1], nominal.blown_up[k:k + 1])]
            for k in range(len(total))}
        steps = count = 0
        done: dict[int, tuple[Observation, np.ndarray]] = {}
        bound = v.v_j * total + v.v_r * upsets / per
        if incumbent is None:
            first = min(range(len(total)), key=lambda k: (search.key_of(
                bool(ok[k]), float(terminal[k]), float(bound[k])), k))
            others = np.setdiff1d(np.arange(per), [0])
            result = self._roll(samples[first:first + 1], layout, others, worlds)
            steps, count = steps + result.physics_steps, count + len(others)
            got[first].append((others, result.observations, result.blown_up))
            done[first] = _in_layout_order(got[first])
            cost = self._score(*done[first], float(total[first]), layout)[0]
            incumbent = search.key_of(bool(ok[first]), float(terminal[first]), cost)
            bound[first] = np.inf  # done: not raced again
        keep = alive(bound, np.ones(len(total), dtype=bool), incumbent)
        world0 = np.concatenate([[layout.nominal_rows[0]], layout.sample_rows[0]])
        stage_b = np.array([r for r in world0 if r != 0])
        rest = np.setdiff1d(np.arange(per), world0)
        for stage, rows in enumerate((stage_b, rest)):
            idx = np.flatnonzero(keep)
            if len(idx) == 0 or len(rows) == 0:
                continue
            result = self._roll(samples[idx], layout, rows, worlds)
            steps, count = steps + result.physics_steps, count + len(idx) * len(rows)
            obs = result.observations
            for i, k in enumerate(idx):
                part = slice(i * len(rows), (i + 1) * len(rows))
                got[int(k)].append((rows, obs[part], result.blown_up[part]))
                upsets[k] += float(np.sum(self.task.upset(obs[part])))
            if stage == 0:  # the nominal model's world is complete: its metrics bound J_R
                lb = np.full(len(total), np.inf)
                for k in idx:
                    sub, blown = _in_layout_order(got[int(k)])
                    if blown.any():
                        continue
                    e, m = self._world_metrics(sub, layout, 0)
                    lb[k] = (v.v_e * self.combine.lower_bound(np.array([e]), worlds_n) ** 2
                             + v.v_m * self.combine.lower_bound(np.array([m]), worlds_n) ** 2
                             + v.v_j * total[k] + v.v_r * upsets[k] / per)
                keep = alive(lb, keep, incumbent)
        done.update({int(k): _in_layout_order(got[int(k)]) for k in np.flatnonzero(keep)})
        rolled = {k: sum(len(r) for r, _, _ in parts) for k, parts in got.items()}
        return done, steps, count, rolled

    def _world_metrics(self, sub: Observation, layout: _Layout, j: int) -> tuple[float, float]:
        """World ``j``'s ``E_e(0, N)`` and ``E_m(0, N)`` from a sample's rollouts in layout
        order (only world ``j``'s rows need be real)."""
        e, m = self._per_world(sub, layout, j)
        return float(e[0, -1]), float(m[0, -1])

    def _per_world(self, sub: Observation, layout: _Layout, j: int
                   ) -> tuple[np.ndarray, np.ndarray]:
        state = self.config.metric_state
        part = sub[np.concatenate([[layout.nominal_rows[j]], layout.sample_rows[j]])]
        states, _ = metric_states(
            part.positions, state, object_quats=part.quaternions,
            joints=self.model.metric_entries(part) if state.include_joints else None,
            movable_mask=self.task.metric_mask())
        pair = [(states[0], states[1:])]
        return segment_metrics(pair, kind="expected"), segment_metrics(pair, kind="maximal")

    def _metrics(self, sub: Observation, layout: _Layout) -> tuple[np.ndarray, np.ndarray]:
        """``E^r_e`` and ``E^r_m`` matrices (N+1, N+1) of one sample's rollouts ``sub``
        (arrays (per_sample, N+1, ...)), per world, combined over worlds."""
        per_world = [self._per_world(sub, layout, j) for j in range(layout.sample_rows.shape[0])]
        e = np.stack([a for a, _ in per_world])
        m = np.stack([b for _, b in per_world])
        return self.combine.combine(e, axis=0), self.combine.combine(m, axis=0)

    # ------------------------------------------------------------------------------- plan

    def plan(self, obs0: Observation, initial: np.ndarray | None = None, *,
             horizon: int | None = None, desired: DesiredState | None = None,
             rng: np.random.Generator | None = None, iterations: int | None = None,
             patience: int = 0, progress: Progress | None = None) -> PlanResult:
        """Optimise controls from observation ``obs0``.

        initial: (N, m) candidate, a warm start (default: the task's
        :meth:`~ocl.tasks.base.Task.candidates`, the first joined in the first batch by its
        :func:`detour_candidates` when ``detours > 0``); horizon: N
        (default: the scene's, or the candidate's length); desired: a desired terminal
        state (default: the task's goal cost); rng: the planning call's random stream
        (default: seeded by ``config.seed``); iterations: the iteration count of the
        method's search (MPC uses fewer; default ``sto_i_max`` for STO, ``i_max`` for
        RobustSTO, whose STO stage then keeps ``sto_i_max``); patience: stop the search
        after this many iterations in a row without a better plan (0: never; MPC re-plans pass
        ``mpc_patience``).
        """
        t_start = time.perf_counter()
        cfg = self.config
        search = cfg.search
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

        worlds = self._worlds(rng)
        stats: list[IterationStats] = []
        alpha = self.task.alpha
        sto = Search(search, alpha, False, self.lower, self.upper, self.nu, search.sto_samples,
                     cfg.graph.threshold)
        nominal_layout = self._nominal_layout(obs0, worlds[0])

        def sto_batch(u: np.ndarray, search: Search, incumbent: Any) -> Evaluation:
            return self._evaluate(u, nominal_layout, worlds[:1], u_prev, desired, False)

        if not self.kind.robust:
            best, evals = sto.run(sto_batch, starts, rng,
                                  search.sto_iterations if iterations is None else iterations,
                                  "main", stats, progress, patience)
        else:
            layout = self._initial_states(obs0, worlds, rng)
            if search.sto_stage:
                # Feasibility first, cheaply: STO on the nominal model, then its best
                # distinct plans start the robust search.
                _, evals = sto.run(sto_batch, starts, rng, search.sto_iterations, "sto", stats,
                                   progress)
                starts = self._seeds(sto, evals, search.s)
            robust = Search(search, alpha, True, self.lower, self.upper,
                            self.nu * search.robust_sampling_ratio, search.s,
                            cfg.graph.threshold)

            def robust_batch(u: np.ndarray, search: Search, incumbent: Any) -> Evaluation:
                return self._evaluate(u, layout, worlds, u_prev, desired, True, search,
                                      incumbent)

            best, evals = robust.run(robust_batch, starts, rng,
                                     search.i_max if iterations is None else iterations,
                                     "main", stats, progress, patience)

        mats = best.matrices
        return PlanResult(
            method=self.method, controls=best.controls.copy(), nominal=best.nominal,
            segment_metrics=None if mats is None else mats[0],
            segment_metrics_max=None if mats is None else mats[1],
            E_e=best.E_e, E_m=best.E_m, J=best.J,
            J_R=best.cost if self.kind.robust else best.J,
            terminal_cost=best.terminal, feasible=best.feasible,
            robust=self.kind.robust and bool(best.E_e <= cfg.graph.threshold),
            iterations=tuple(stats), planning_time=time.perf_counter() - t_start,
            physics_steps=sum(s.physics_steps for s in stats),
            worlds=worlds, samples=best.samples, config=cfg)

    def _starts(self, obs0: Observation, initial: np.ndarray | None,
                horizon: int) -> np.ndarray:
        """The first batch: a warm start alone, or the task's candidates with the first's
        detours after it. (K, N, m), clipped to the velocity bounds.

        Detours explore first plans only. A warm-started re-plan (MPC) that held them would
        execute a detour's swing-out and re-plan before its way back, step after step; and a
        fresh straight candidate beside the warm start would win every re-plan (it arrives at
        the horizon's end, the gentlest plan) and close only a fifth of the gap per step."""
        search = self.config.search
        if initial is not None:
            return np.clip(initial, self.lower, self.upper)[None]
        given = np.clip(self.task.candidates(self.backend, obs0, horizon), self.lower,
                        self.upper)
        if search.detours == 0:
            return given
        return np.concatenate([given[:1], detour_candidates(
            given[0], self.lower, self.upper, search.detours, search.detour_scale), given[1:]])

    @staticmethod
    def _seeds(search: Search, evals: list[Evaluation], count: int) -> np.ndarray:
        """The ``count`` best distinct plans of a search, best first (K <= count, N, m)."""
        pool = [(search.key(ev.pick(k)), i, k) for i, ev in enumerate(evals)
                for k in range(len(ev))]
        pool.sort(key=lambda p: (p[0], p[1], p[2]))
        out: list[np.ndarray] = []
        for _, i, k in pool:
            u = evals[i].controls[k]
            if not any(np.array_equal(u, v) for v in out):
                out.append(u)
            if len(out) == count:
                break
        return np.stack(out)
