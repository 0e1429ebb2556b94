"""Scoring: what every optimiser's samples are judged by, in one place.

A :class:`Scorer` rolls a batch of controls (S, N, m) out in one planning call's worlds and
scores each sample:

- **nominal** (STO, and RobustSTO's STO stage): one rollout per sample in the nominal model
  from the observed state; its ``J`` (plus the task's search penalty, which only steers the
  ranking) and feasibility;
- **robust** (RobustSTO and CP): the ``(N_w + 1)(1 + N_c)`` rollouts the divergence metrics
  need (``1 + N_c`` for CP, which uses the nominal model alone), laid out once per planning
  call (:class:`Layout`), and ``J_R = v_e (E^r_e)² + v_m (E^r_m)² + v_j J + v_r r``, the
  worlds combined by the config's risk measure.

With ``racing`` and an incumbent key (the plan a batch competes with, which the optimiser
exposes when only a sample that beats it matters), robust samples are raced: rolled out in
stages, and dropped as soon as a lower bound of their ``J_R`` shows they cannot rank below
the incumbent (``docs/design.md``, "Racing"). A search's first batch may race among itself
(its most promising sample is rolled out in full first). Either way every rollout of a stage
goes to the engine in one batch.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ocl.backend import Observation, PhysicsBackend, RolloutBatch, RolloutResult, WorldParams
from ocl.config import PlannerConfig
from ocl.optimizers.base import Key, Scores
from ocl.planning.costs import feasible, robust_objective
from ocl.planning.metrics import metric_states, segment_metrics
from ocl.planning.uncertainty import perturb, scaled_in_world
from ocl.risk import get_combination
from ocl.robots.base import RobotModel
from ocl.tasks.base import DesiredState, Task

KeyOf = Callable[[bool, float, float], Key]
"""``key_of(feasible, terminal, cost)``: the ranking key (:class:`ocl.planning.search.Ranking`)."""


@dataclass(frozen=True, eq=False)
class Candidate:
    """One scored plan: controls (N, m) and the scalars a search compares.

    cost: the objective (``J`` plus the search penalty for STO, ``J_R`` for RobustSTO/CP);
    J: the task's cost; terminal: ``L_N``; nominal: its rollout in the nominal model
    (N+1, ...); matrices: ``(E^r_e, E^r_m)`` (N+1, N+1) or ``None``; perturbed: its
    perturbed rollouts in every world (W, N_c, N+1, ...) or ``None``."""

    controls: np.ndarray
    cost: float
    J: float
    terminal: float
    E_e: float
    E_m: float
    feasible: bool
    nominal: Observation
    matrices: tuple[np.ndarray, np.ndarray] | None
    perturbed: Observation | None


@dataclass(frozen=True, eq=False)
class Evaluation:
    """A scored batch of ``S`` controls (S, N, m).

    cost: (S,) the objective (``inf`` for a raced sample that could not win); J, terminal
    (``L_N``), E_e, E_m (NaN for STO), feasible: (S,); nominal: Observation (S, N+1, ...);
    matrices: per sample ``(E^r_e, E^r_m)`` or ``None``; perturbed: per sample the perturbed
    rollouts (W, N_c, N+1, ...) or ``None``; sample_steps: (S,) physics steps spent on each
    sample (racing spends less on losers).
    """

    controls: np.ndarray
    cost: np.ndarray
    J: np.ndarray
    terminal: np.ndarray
    E_e: np.ndarray
    E_m: np.ndarray
    feasible: np.ndarray
    nominal: Observation
    matrices: list[tuple[np.ndarray, np.ndarray] | None]
    perturbed: list[Observation | None]
    physics_steps: int
    rollouts: int
    sample_steps: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.cost.shape[0])

    def pick(self, k: int) -> Candidate:
        return Candidate(
            controls=self.controls[k], cost=float(self.cost[k]), J=float(self.J[k]),
            terminal=float(self.terminal[k]), E_e=float(self.E_e[k]),
            E_m=float(self.E_m[k]), feasible=bool(self.feasible[k]),
            nominal=self.nominal[k], matrices=self.matrices[k], perturbed=self.perturbed[k])

    def scores(self, key_of: KeyOf, tier_of: Callable[[Key], int]) -> Scores:
        """What an optimiser sees of this batch: its keys by the ranking, best first."""
        keys = tuple(key_of(bool(self.feasible[k]), float(self.terminal[k]),
                            float(self.cost[k])) for k in range(len(self)))
        order = np.array(sorted(range(len(self)), key=lambda k: keys[k]), dtype=int)
        return Scores(self.controls, self.cost, np.array([tier_of(k) for k in keys]), keys,
                      order)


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
class Layout:
    """The rollouts one sample needs: their initial states (per_sample, n_state), the world
    of each (per_sample,), the row of each world's nominal trajectory (W,) and of its
    ``N_c`` perturbed rollouts (W, N_c). Row 0 is always the nominal model's nominal."""

    states: np.ndarray
    world_of: np.ndarray
    nominal_rows: np.ndarray
    perturbed_rows: np.ndarray

    @property
    def per_sample(self) -> int:
        return int(self.states.shape[0])

    @classmethod
    def nominal(cls, backend: PhysicsBackend, obs0: Observation, world: WorldParams
                ) -> Layout:
        """One rollout from the observed state in the nominal model."""
        x0 = backend.states_from_observations([obs0], world)
        return cls(x0, np.zeros(1, dtype=int), np.zeros(1, dtype=int),
                   np.zeros((0, 0), dtype=int))

    @classmethod
    def robust(cls, backend: PhysicsBackend, config: PlannerConfig, obs0: Observation,
               worlds: tuple[WorldParams, ...], rng: np.random.Generator) -> Layout:
        """Initial states of every rollout a robust sample needs, and where each one sits:
        ``N_c`` perturbed starts drawn from ``rng`` (the same for every world), each
        world's nominal start (``per_world``) or the nominal model's alone (``shared``), each
        at the observed contact depth, moved only by a world's change of sizes
        (:func:`~ocl.planning.uncertainty.scaled_in_world`: row 0 is the observed state,
        the STO scorer's start)."""
        scene = backend.scene
        n_c = config.metrics.n_c
        perturbed = perturb(scene, obs0, rng, n_c)
        shared = config.metrics.world_nominal == "shared"
        states: list[np.ndarray] = []
        world_of: list[int] = []
        nominal_rows: list[int] = []
        perturbed_rows: list[np.ndarray] = []
        for j, w in enumerate(worlds):
            starts = [] if shared and j > 0 else [obs0]
            starts += perturbed
            block = backend.states_from_observations(
                [scaled_in_world(scene, o, w) for o in starts], w)
            first = len(world_of)
            nominal_rows.append(0 if shared else first)
            perturbed_rows.append(first + len(starts) - n_c + np.arange(n_c))
            states.append(block)
            world_of += [j] * len(starts)
        return cls(np.concatenate(states), np.array(world_of), np.array(nominal_rows),
                   np.stack(perturbed_rows))


class Scorer:
    """Rolls batches out in a planning call's worlds and scores them (module docstring).

    ``robust``: by ``J_R`` over ``layout`` (else by ``J`` from ``layout``'s one start);
    ``u_prev``: the joint velocities before the plan (the acceleration cost's first term);
    ``desired``: a desired terminal state (MPC segments), else the task's goal cost;
    ``key_of``: the ranking key, for racing."""

    def __init__(self, backend: PhysicsBackend, config: PlannerConfig, task: Task,
                 model: RobotModel, layout: Layout, worlds: tuple[WorldParams, ...],
                 u_prev: np.ndarray, desired: DesiredState | None, *, robust: bool,
                 key_of: KeyOf) -> None:
        self.backend, self.config, self.task, self.model = backend, config, task, model
        self.layout, self.worlds = layout, worlds
        self.u_prev, self.desired = u_prev, desired
        self.robust = robust
        self.key_of = key_of
        self.combine = get_combination(config.metrics.combine)
        robot = backend.scene.robot
        self.lower = np.array(robot.velocity_lower)
        self.upper = np.array(robot.velocity_upper)

    def _roll(self, controls: np.ndarray, rows: np.ndarray) -> RolloutResult:
        """One batch: every sample (S, N, m) from each of the layout's ``rows``, sample-major
        (row ``k * len(rows) + i`` is sample ``k`` from layout row ``rows[i]``)."""
        layout = self.layout
        s_count = controls.shape[0]
        states = np.tile(layout.states[rows], (s_count, 1))
        world_index = np.tile(layout.world_of[rows], s_count)
        repeated = np.repeat(controls, len(rows), axis=0)
        return self.backend.rollout(RolloutBatch(self.worlds, world_index, states, repeated))

    def evaluate(self, controls: np.ndarray, incumbent: Key | None = None, *,
                 among_itself: bool = False) -> Evaluation:
        """Roll out ``controls`` (S, N, m) and score every sample. A robust batch is raced
        (with ``racing``) against ``incumbent``, or, with ``among_itself``, against its own
        most promising sample; otherwise every rollout goes to the engine in one batch."""
        s_count, n, _ = controls.shape
        layout = self.layout
        per = layout.per_sample
        raced = self.robust and self.config.search.racing and (
            incumbent is not None or (among_itself and s_count > 1))
        rows = np.arange(1 if raced else per)
        result = self._roll(controls, rows)
        steps, count = result.physics_steps, int(s_count * len(rows))
        obs = result.observations
        first = np.arange(s_count) * len(rows)  # layout row 0: nominal model, observed state
        nominal = obs[first]
        task = self.task
        costs = task.evaluate(nominal, result.static_contact[first], result.blown_up[first],
                              controls, self.u_prev, self.desired)
        ranked = costs.J
        penalty = task.search_penalty(nominal[:, -1])
        if penalty is not None:
            ranked = ranked + penalty
        ok = feasible(costs, controls, self.lower, self.upper, task.alpha, task.weights.beta)
        nan = np.full(s_count, np.nan)
        if not self.robust:
            return Evaluation(controls, ranked, costs.J, costs.terminal, nan, nan, ok,
                              nominal, [None] * s_count, [None] * s_count, steps, count)
        per_rollout = n * self.backend.scene.task.substeps
        if raced:
            parts, extra_steps, extra_count, rolled = self._race(
                controls, result, ranked, ok, costs.terminal, incumbent)
            steps, count = steps + extra_steps, count + extra_count
        else:
            parts = {k: (obs[k * per:(k + 1) * per], result.blown_up[k * per:(k + 1) * per])
                     for k in range(s_count)}
        cost = np.full(s_count, np.inf)
        e_e, e_m = nan.copy(), nan.copy()
        matrices: list[tuple[np.ndarray, np.ndarray] | None] = [None] * s_count
        perturbed: list[Observation | None] = [None] * s_count
        for k, (sub, blown) in parts.items():
            cost[k], e_e[k], e_m[k], matrices[k] = self._score(sub, blown, float(ranked[k]))
            perturbed[k] = sub[layout.perturbed_rows]  # (W, N_c, N+1)
        sample_steps = (np.array([rolled[k] * per_rollout for k in range(s_count)]) if raced
                        else np.full(s_count, per * per_rollout))
        return Evaluation(controls, cost, costs.J, costs.terminal, e_e, e_m, ok, nominal,
                          matrices, perturbed, steps, count, sample_steps)

    def _score(self, sub: Observation, blown: np.ndarray, ranked: float
               ) -> tuple[float, float, float, tuple[np.ndarray, np.ndarray]]:
        """A robust sample's ``J_R``, ``E^r_e``, ``E^r_m`` and metric matrices from all its
        rollouts ``sub`` (per_sample, N+1, ...) in layout order; ``ranked`` its ranked ``J``."""
        v = self.config.robust
        pair = self._metrics(sub)
        # A blown-up metric rollout makes the sample's robustness unknowable: infeasible.
        e_e = np.inf if blown.any() else float(pair[0][0, -1])
        e_m = np.inf if blown.any() else float(pair[1][0, -1])
        cost = float(robust_objective(np.float64(ranked), np.float64(e_e), np.float64(e_m), v))
        if v.v_r > 0:
            # Topple risk: the share of the sample's rollouts, in every world and from every
            # perturbed start, in which the task counts it failed (an object tipped past the
            # planner's limit, or dropped).
            cost += v.v_r * float(np.mean(self.task.upset(sub)))
        return cost, e_e, e_m, pair

    def _race(self, controls: np.ndarray, nominal: RolloutResult, ranked: np.ndarray,
              ok: np.ndarray, terminal: np.ndarray, incumbent: Key | None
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
        layout = self.layout
        per, worlds_n = layout.per_sample, layout.perturbed_rows.shape[0]
        upsets = self.task.upset(nominal.observations).astype(float)  # (S,)

        def alive(lb: np.ndarray, keep: np.ndarray, against: Key) -> np.ndarray:
            return keep & np.array([self.key_of(bool(ok[k]), float(terminal[k]), float(lb[k]))
                                    < against for k in range(len(lb))])

        got: dict[int, list[tuple[np.ndarray, Observation, np.ndarray]]] = {
            k: [(np.array([0]), nominal.observations[k:k + 1], nominal.blown_up[k:k + 1])]
            for k in range(len(ranked))}
        steps = count = 0
        done: dict[int, tuple[Observation, np.ndarray]] = {}
        bound = v.v_j * ranked + v.v_r * upsets / per
        if incumbent is None:
            first = min(range(len(ranked)), key=lambda k: (self.key_of(
                bool(ok[k]), float(terminal[k]), float(bound[k])), k))
            others = np.setdiff1d(np.arange(per), [0])
            result = self._roll(controls[first:first + 1], others)
            steps, count = steps + result.physics_steps, count + len(others)
            got[first].append((others, result.observations, result.blown_up))
            done[first] = _in_layout_order(got[first])
            cost = self._score(*done[first], float(ranked[first]))[0]
            incumbent = self.key_of(bool(ok[first]), float(terminal[first]), cost)
            bound[first] = np.inf  # done: not raced again
        keep = alive(bound, np.ones(len(ranked), dtype=bool), incumbent)
        world0 = np.concatenate([[layout.nominal_rows[0]], layout.perturbed_rows[0]])
        stage_b = np.array([r for r in world0 if r != 0])
        rest = np.setdiff1d(np.arange(per), world0)
        for stage, rows in enumerate((stage_b, rest)):
            idx = np.flatnonzero(keep)
            if len(idx) == 0 or len(rows) == 0:
                continue
            result = self._roll(controls[idx], rows)
            steps, count = steps + result.physics_steps, count + len(idx) * len(rows)
            obs = result.observations
            for i, k in enumerate(idx):
                part = slice(i * len(rows), (i + 1) * len(rows))
                got[int(k)].append((rows, obs[part], result.blown_up[part]))
                upsets[k] += float(np.sum(self.task.upset(obs[part])))
            if stage == 0:  # the nominal model's world is complete: its metrics bound J_R
                lb = np.full(len(ranked), np.inf)
                for k in idx:
                    sub, blown = _in_layout_order(got[int(k)])
                    if blown.any():
                        continue
                    e, m = self._world_metrics(sub, 0)
                    lb[k] = (v.v_e * self.combine.lower_bound(np.array([e]), worlds_n) ** 2
                             + v.v_m * self.combine.lower_bound(np.array([m]), worlds_n) ** 2
                             + v.v_j * ranked[k] + v.v_r * upsets[k] / per)
                keep = alive(lb, keep, incumbent)
        done.update({int(k): _in_layout_order(got[int(k)]) for k in np.flatnonzero(keep)})
        rolled = {k: sum(len(r) for r, _, _ in parts) for k, parts in got.items()}
        return done, steps, count, rolled

    def _world_metrics(self, sub: Observation, j: int) -> tuple[float, float]:
        """World ``j``'s ``E_e(0, N)`` and ``E_m(0, N)`` from a sample's rollouts in layout
        order (only world ``j``'s rows need be real)."""
        e, m = self._per_world(sub, j)
        return float(e[0, -1]), float(m[0, -1])

    def _per_world(self, sub: Observation, j: int) -> tuple[np.ndarray, np.ndarray]:
        layout = self.layout
        state = self.config.metric_state
        part = sub[np.concatenate([[layout.nominal_rows[j]], layout.perturbed_rows[j]])]
        states, _ = metric_states(
            part.positions, state, object_quats=part.quaternions,
            joints=self.model.metric_entries(part) if state.include_joints else None,
            movable_mask=self.task.metric_mask())
        pair = [(states[0], states[1:])]
        return segment_metrics(pair, kind="expected"), segment_metrics(pair, kind="maximal")

    def _metrics(self, sub: Observation) -> tuple[np.ndarray, np.ndarray]:
        """``E^r_e`` and ``E^r_m`` matrices (N+1, N+1) of one sample's rollouts ``sub``
        (arrays (per_sample, N+1, ...)), per world, combined over worlds."""
        per_world = [self._per_world(sub, j) for j in range(self.layout.perturbed_rows.shape[0])]
        e = np.stack([a for a, _ in per_world])
        m = np.stack([b for _, b in per_world])
        return self.combine.combine(e, axis=0), self.combine.combine(m, axis=0)
