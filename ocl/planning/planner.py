"""STO and RobustSTO: sampling-based trajectory optimisation on batched rollouts (Alg. 2).

One planning call:

1. draws the worlds once — the nominal model ``f`` and, for RobustSTO, ``N_w`` randomised
   worlds within the scene's bounds (the CP variant uses ``f`` alone) — and ``N_c``
   perturbed initial states within the state uncertainty, shared by every world and every
   iteration (common random numbers: two candidates are compared on the same draws);
2. iteration 0 rolls out the initial candidate ``U``; every later iteration draws ``S``
   Gaussian perturbations ``δU^s ~ N(0, ν²)``, clips ``U + δU^s`` to the velocity bounds,
   rolls every sample out and keeps the cheapest if it lowers the cost (greedy);
3. stops when the plan is feasible (and, for RobustSTO, ``E^r_e <= threshold``) or after
   ``I_max`` sampling iterations.

**One batch per iteration.** Every rollout a sample needs goes to the backend in the
iteration's single call. By default (``world_nominal = "per_world"``, docs/design.md) world ``j``'s
metric compares its ``N_c`` perturbed rollouts with its own nominal trajectory ``x̄^j`` (the
nominal controls rolled out from the observed state in world ``j``): ``(N_w + 1)(1 + N_c)``
rollouts per sample, ``S (N_w + 1)(1 + N_c)`` per iteration (100 at Table I values). This
is the definition the default threshold of 1.2 was calibrated on: within every world,
*contraction* of the state uncertainty is measured. ``world_nominal = "shared"`` compares
every world's samples with the nominal model's ``x̄`` instead — the paper's cost count
``S (1 + N_c (N_w + 1))`` (84) —, which also charges the offset between a world's outcome
and the plan's; measured on the default scene it puts nearly every push above 1.5, so it is
an option, not the default.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from ocl.backend import Observation, PhysicsBackend, RolloutBatch, WorldParams, draw_world_params
from ocl.config import PlannerConfig
from ocl.errors import PlanningError
from ocl.planning.costs import Costs, DesiredState, evaluate, feasible, robust_objective
from ocl.planning.graph import Segment, get_segments
from ocl.planning.metrics import metric_states, segment_metrics
from ocl.planning.risk import get_combination
from ocl.planning.uncertainty import perturb, rest_in_world
from ocl.robots import robot_model
from ocl.robots.planar import straight_candidate as _planar_straight_candidate

Method = Literal["sto", "robust", "cp"]
METHODS: tuple[str, ...] = ("sto", "robust", "cp")


@dataclass(frozen=True)
class IterationStats:
    """One iteration of the optimiser. Iteration 0 evaluates the initial candidate."""

    iteration: int
    cost: float
    """The accepted cost after this iteration (J_R for RobustSTO/CP, J for STO)."""
    best_sample_cost: float
    accepted: bool
    J: float
    E_e: float
    E_m: float
    feasible: bool
    wall_time: float
    physics_steps: int
    rollouts: int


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
        c = self.config
        return get_segments(self.segment_metrics, threshold=c.threshold, c_ro=c.c_ro,
                            c_nr=c.c_nr)

    def to_dict(self) -> dict[str, Any]:
        def arr(a: np.ndarray | None) -> Any:
            return None if a is None else np.where(np.isfinite(a), a, None).tolist()

        return {
            "method": self.method, "controls": self.controls.tolist(),
            "E_e": _num(self.E_e), "E_m": _num(self.E_m), "J": _num(self.J),
            "J_R": _num(self.J_R), "terminal_cost": _num(self.terminal_cost),
            "feasible": self.feasible, "robust": self.robust,
            "segment_metrics": arr(self.segment_metrics),
            "segments": ([s._asdict() for s in self.segments()]
                         if self.segment_metrics is not None else None),
            "planning_time": self.planning_time, "physics_steps": self.physics_steps,
            "iterations": [{k: _num(v) if isinstance(v, float) else v
                            for k, v in s.__dict__.items()} for s in self.iterations],
        }


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def straight_candidate(scene: Any, obs: Observation, horizon: int) -> np.ndarray:
    """The planar gripper's initial candidate: constant joint velocities that drive it
    straight to the pre-grasp pose — G on the target's centre, facing it from where the
    gripper stands — over ``horizon`` control steps, clipped to the velocity bounds. (N, 3).

    The planner asks the scene's robot model for its candidate
    (:meth:`ocl.robots.base.RobotModel.initial_candidate`); this is the planar gripper's."""
    return _planar_straight_candidate(scene, obs, horizon)


Progress = Callable[[IterationStats], None]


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
    backend. The backend's live world is not changed by planning."""

    def __init__(self, backend: PhysicsBackend, config: PlannerConfig | None = None,
                 method: Method = "robust") -> None:
        if method not in METHODS:
            raise PlanningError(f"unknown planner method {method!r}; valid: {', '.join(METHODS)}")
        self.backend = backend
        self.scene = backend.scene
        self.config = config or PlannerConfig()
        self.method = method
        self.combine = get_combination(self.config.combine)
        robot = self.scene.robot
        self.lower = np.array(robot.velocity_lower)
        self.upper = np.array(robot.velocity_upper)
        std = self.config.sampling_std
        if std is not None and len(std) != robot.n_joints:
            raise PlanningError(f"sampling_std has {len(std)} entries, the robot has "
                                f"{robot.n_joints} joints")
        self.nu = (np.array(std) if std is not None
                   else self.config.sampling_scale * np.maximum(self.upper, -self.lower))

    # ----------------------------------------------------------------------------- setup

    def _worlds(self, rng: np.random.Generator) -> tuple[WorldParams, ...]:
        nominal = self.backend.params
        if self.method == "robust":
            return (nominal, *draw_world_params(self.scene, rng, self.config.n_w))
        return (nominal,)

    def _initial_states(self, obs0: Observation, worlds: tuple[WorldParams, ...],
                        rng: np.random.Generator) -> _Layout:
        """Initial states of every rollout a sample needs, and where each one sits."""
        if self.method == "sto":
            x0 = self.backend.states_from_observations([obs0], worlds[0])
            return _Layout(x0, np.zeros(1, dtype=int), np.zeros(1, dtype=int),
                           np.zeros((0, 0), dtype=int))
        n_c = self.config.n_c
        perturbed = perturb(self.scene, obs0, rng, n_c)
        shared = self.config.world_nominal == "shared"
        states, world_of, nominal_rows, sample_rows = [], [], [], []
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

    def _evaluate(self, samples: np.ndarray, layout: _Layout, worlds: tuple[WorldParams, ...],
                  u_prev: np.ndarray, desired: DesiredState | None) -> dict[str, Any]:
        """Roll out ``samples`` (S, N, m) with every rollout they need in one batch and
        score every sample."""
        s_count, n, _ = samples.shape
        per = layout.per_sample
        states = np.tile(layout.states, (s_count, 1))
        world_index = np.tile(layout.world_of, s_count)
        controls = np.repeat(samples, per, axis=0)
        batch = RolloutBatch(worlds, world_index, states, controls)
        result = self.backend.rollout(batch)
        obs = result.observations
        rows = np.arange(s_count) * per  # row 0 of each block: nominal model, observed state
        nominal = obs[rows]
        costs = evaluate(self.scene, nominal, result.static_contact[rows],
                         result.blown_up[rows], samples, u_prev, self.config, desired)
        ok = feasible(costs, samples, self.lower, self.upper, self.config)
        out: dict[str, Any] = {"costs": costs, "feasible": ok, "nominal": nominal,
                               "physics_steps": result.physics_steps, "rollouts": batch.size}
        if self.method == "sto":
            out.update(cost=costs.total, E_e=np.full(s_count, np.nan),
                       E_m=np.full(s_count, np.nan), matrices=[None] * s_count,
                       samples=[None] * s_count)
            return out
        blown = result.blown_up.reshape(s_count, per)
        e_mats, m_mats, sample_obs = [], [], []
        for s in range(s_count):
            sub = obs[rows[s]:rows[s] + per]
            e, m = self._metrics(sub, layout)
            e_mats.append(e)
            m_mats.append(m)
            sample_obs.append(sub[layout.sample_rows])  # (W, N_c, N+1)
        e_e = np.array([m[0, n] for m in e_mats])
        e_m = np.array([m[0, n] for m in m_mats])
        # A blown-up metric rollout makes the sample's robustness unknowable: infeasible.
        any_blown = blown.any(axis=1)
        e_e = np.where(any_blown, np.inf, e_e)
        e_m = np.where(any_blown, np.inf, e_m)
        cost = robust_objective(costs.total, e_e, e_m, self.config)
        out.update(cost=cost, E_e=e_e, E_m=e_m, matrices=list(zip(e_mats, m_mats, strict=True)),
                   samples=sample_obs)
        return out

    def _metrics(self, sub: Observation, layout: _Layout) -> tuple[np.ndarray, np.ndarray]:
        """``E^r_e`` and ``E^r_m`` matrices (N+1, N+1) of one sample's rollouts ``sub``
        (arrays (per_sample, N+1, ...)), per world, combined over worlds."""
        c = self.config
        movable = np.array(self.scene.movable_mask)
        model = robot_model(self.scene)
        per_world_e, per_world_m = [], []
        for j in range(layout.sample_rows.shape[0]):
            part = sub[np.concatenate([[layout.nominal_rows[j]], layout.sample_rows[j]])]
            states, _ = metric_states(
                part.positions, object_quats=part.quaternions,
                joints=model.metric_entries(part) if c.metric_joints else None,
                movable_mask=movable, mode=c.metric_mode, active_threshold=c.active_threshold,
                include_joints=c.metric_joints, orientation_scale=c.metric_orientation_scale)
            pair = [(states[0], states[1:])]
            per_world_e.append(segment_metrics(pair, kind="expected"))
            per_world_m.append(segment_metrics(pair, kind="maximal"))
        e = np.stack(per_world_e)
        m = np.stack(per_world_m)
        return self.combine.combine(e, axis=0), self.combine.combine(m, axis=0)

    # ------------------------------------------------------------------------------- plan

    def plan(self, obs0: Observation, initial: np.ndarray | None = None, *,
             horizon: int | None = None, desired: DesiredState | None = None,
             rng: np.random.Generator | None = None, iterations: int | None = None,
             progress: Progress | None = None) -> PlanResult:
        """Optimise controls from observation ``obs0``.

        initial: (N, m) candidate (default: the robot model's
        :meth:`~ocl.robots.base.RobotModel.initial_candidate`, for the planar gripper
        :func:`straight_candidate`); horizon: N
        (default: the scene's, or the candidate's length); desired: a desired terminal
        state (default: the task's goal cost); rng: the planning call's random stream
        (default: seeded by ``config.seed``); iterations: ``I_max`` override (MPC uses
        fewer).
        """
        t_start = time.perf_counter()
        rng = rng if rng is not None else np.random.default_rng(self.config.seed)
        if initial is not None:
            initial = np.asarray(initial, dtype=float)
            if horizon is None:
                horizon = initial.shape[0]
        if horizon is None:
            horizon = self.scene.task.horizon
        if horizon < 1:
            raise PlanningError(f"the planning horizon must be at least 1 step, got {horizon}")
        if initial is None:
            initial = robot_model(self.scene).initial_candidate(self.backend, obs0, horizon)
        if initial.shape != (horizon, self.scene.robot.n_joints):
            raise PlanningError(f"initial controls must have shape ({horizon}, "
                                f"{self.scene.robot.n_joints}), got {initial.shape}")
        i_max = self.config.i_max if iterations is None else iterations
        u = np.clip(initial, self.lower, self.upper)
        u_prev = np.asarray(obs0.joint_velocities, dtype=float)

        worlds = self._worlds(rng)
        layout = self._initial_states(obs0, worlds, rng)
        stats: list[IterationStats] = []
        steps = 0

        t = time.perf_counter()
        best = self._evaluate(u[None], layout, worlds, u_prev, desired)
        steps += best["physics_steps"]
        cur = _pick(best, 0)
        stats.append(self._stats(0, cur, cur["cost"], True, t, best))
        if progress:
            progress(stats[-1])
        for it in range(1, i_max + 1):
            if self._done(cur):
                break
            t = time.perf_counter()
            noise = rng.normal(0.0, 1.0, size=(self.config.s, *u.shape)) * self.nu
            samples = np.clip(u[None] + noise, self.lower, self.upper)
            ev = self._evaluate(samples, layout, worlds, u_prev, desired)
            steps += ev["physics_steps"]
            k = int(np.argmin(ev["cost"]))
            cand = _pick(ev, k)
            accepted = bool(cand["cost"] < cur["cost"])
            if accepted:
                u, cur = samples[k], cand
            stats.append(self._stats(it, cur, cand["cost"], accepted, t, ev))
            if progress:
                progress(stats[-1])

        mats = cur["matrices"]
        return PlanResult(
            method=self.method, controls=u.copy(), nominal=cur["nominal"],
            segment_metrics=None if mats is None else mats[0],
            segment_metrics_max=None if mats is None else mats[1],
            E_e=float(cur["E_e"]), E_m=float(cur["E_m"]), J=float(cur["J"]),
            J_R=float(cur["cost"]) if self.method != "sto" else float(cur["J"]),
            terminal_cost=float(cur["L_N"]), feasible=bool(cur["feasible"]),
            robust=self._robust(cur), iterations=tuple(stats),
            planning_time=time.perf_counter() - t_start, physics_steps=steps,
            worlds=worlds, samples=cur["samples"], config=self.config)

    def _robust(self, cur: dict[str, Any]) -> bool:
        return self.method != "sto" and bool(cur["E_e"] <= self.config.threshold)

    def _done(self, cur: dict[str, Any]) -> bool:
        if not cur["feasible"]:
            return False
        return self.method == "sto" or self._robust(cur)

    def _stats(self, it: int, cur: dict[str, Any], sample_cost: float, accepted: bool,
               t0: float, ev: dict[str, Any]) -> IterationStats:
        return IterationStats(it, float(cur["cost"]), float(sample_cost), accepted,
                              float(cur["J"]), float(cur["E_e"]), float(cur["E_m"]),
                              bool(cur["feasible"]), time.perf_counter() - t0,
                              int(ev["physics_steps"]), int(ev["rollouts"]))


def _pick(ev: dict[str, Any], k: int) -> dict[str, Any]:
    """Sample ``k`` of an evaluation, as the scalars the loop keeps."""
    costs: Costs = ev["costs"]
    return {"cost": float(ev["cost"][k]), "J": float(costs.total[k]),
            "L_N": float(costs.terminal[k]), "E_e": float(ev["E_e"][k]),
            "E_m": float(ev["E_m"][k]), "feasible": bool(ev["feasible"][k]),
            "nominal": ev["nominal"][k], "matrices": ev["matrices"][k],
            "samples": ev["samples"][k]}
