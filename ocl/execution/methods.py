"""The five methods of the paper's comparison (Sec. VII), one object each.

A :class:`Method` carries the planner its first plan comes from (:attr:`Method.planner`),
how it cuts that plan into segments (:meth:`Method.segments`), how it executes them
(:meth:`Method.execute`) and how much physics an episode of it needs at most
(:meth:`Method.work`, from the planner's own batch sizes, :func:`ocl.planning.planner.
plan_steps`), so that the executor never branches on a method's name and the work
estimate cannot drift from the code:

- ``ol``: STO on ``J``, executed open-loop;
- ``rol``: RobustSTO on ``J_R``, open-loop;
- ``cp``: RobustSTO with the nominal-model ("normal") metrics only, open-loop;
- ``cc``: MPC — before every action, STO on ``J`` from the observed state over a receding
  horizon of ``N`` steps, warm-started with the last plan shifted by one step, until the
  goal holds or ``cc_step_budget × N`` actions are spent;
- ``ocl``: RobustSTO, GetSegments, robust segments open-loop, each non-robust segment
  ``p→q`` with shrinking-horizon MPC warm-started with the plan and a terminal cost toward
  the planned state at ``q`` (for the last segment, ``q = N``, the task's own goal cost).
  Beyond the paper, two rules make OCL never worse than the MPC it falls back on:
  ``ocl_fallback`` (on by default): a first plan that is infeasible in the planning model is
  not followed — OCL runs CC's episode from the first action: RobustSTO's STO stage is the
  STO planner's first plan from the same stream, so OCL starts CC's MPC from CC's own plan
  with the stream CC continues with, and acts exactly as CC does with the same seed — and a
  segment whose re-plan cannot come within α of the plan's state at ``q`` drops the plan for
  CC's MPC within the same step budget, started, as CC's was, from a first plan made from
  the observed state (``ocl_fallback_plan``); ``ocl_recovery`` (on by default): when the plan is
  spent without the goal holding, OCL continues with CC's MPC within CC's step budget (and,
  without the fallback, an infeasible plan's last segment is run with MPC even if robust).

MPC re-plans run ``mpc_iterations`` STO iterations each (the first plan of every method runs
the full ``I_max``).

Beside the paper's five, ``policy`` (:class:`PolicyMethod`) plans nothing: a controller of
the user's, named by import path, acts from the observed state before every action, through
the loop the Gymnasium environment runs (:mod:`ocl.execution.policy`), within CC's step
budget.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ocl.config import PlannerConfig
from ocl.errors import ExecutionError
from ocl.execution.progress_events import ActionTaken, PlanIteration, Progress, SegmentStarted
from ocl.methods import ALL_METHODS, METHODS, POLICY, PlannerKind
from ocl.planning.graph import Segment
from ocl.planning.planner import PLANNERS, Planner, PlanResult, longer_horizons, plan_steps
from ocl.tasks.base import DesiredState, Task

if TYPE_CHECKING:
    from ocl.backend import Observation, PhysicsBackend
    from ocl.execution.world import ExecutionWorld
    from ocl.scene import Scene


@dataclass(eq=False)
class Run:
    """What a method executes with: the ``planning`` backend (the nominal model), the
    execution ``world``, the episode's planning stream ``rng``, its ``config`` and ``task``,
    the first plan (``None`` for a method that plans nothing) and the progress callback."""

    planning: PhysicsBackend
    world: ExecutionWorld
    rng: np.random.Generator
    config: PlannerConfig
    task: Task
    first: PlanResult | None
    progress: Progress
    replan_times: list[float] = dataclasses.field(default_factory=list)
    """Wall time of every MPC re-plan so far (s)."""
    replan_steps: list[int] = dataclasses.field(default_factory=list)
    """Physics steps of every MPC re-plan so far."""
    fell_back: bool = False
    """Whether OCL dropped its plan for CC's MPC (``ocl_fallback``)."""
    rewards: list[float] = dataclasses.field(default_factory=list)
    """A controller's reward of each action (``policy``: :mod:`ocl.execution.policy`)."""

    @property
    def plan(self) -> PlanResult:
        """The first plan (of a method that plans)."""
        if self.first is None:
            raise ExecutionError("this method made no first plan to execute")
        return self.first

    @property
    def horizon(self) -> int:
        """``N``: the first plan's steps, else the scene's horizon."""
        if self.first is None:
            return self.world.scene.task.horizon
        return int(self.first.controls.shape[0])

    @property
    def budget(self) -> int:
        """CC's step budget, ``cc_step_budget × N`` actions."""
        return max(1, math.ceil(self.config.execution.cc_step_budget * self.horizon))

    @property
    def deadline(self) -> float | None:
        """An MPC re-plan's wall-clock budget (s): ``mpc_deadline × Δt``, or None."""
        share = self.config.execution.mpc_deadline
        return share * self.world.scene.task.dt if share > 0 else None

    def mpc_plan(self, obs: Observation, initial: np.ndarray | None,
                 desired: DesiredState | None) -> PlanResult:
        """One MPC re-plan: STO from observation ``obs`` with ``mpc_iterations``, within
        the deadline when there is one (the clock starts with the observation)."""
        start = time.perf_counter()
        execution = self.config.execution
        deadline = self.deadline
        return self._sto_from(
            obs, initial=initial, desired=desired, iterations=execution.mpc_iterations,
            patience=execution.mpc_patience,
            deadline=None if deadline is None else deadline - (time.perf_counter() - start))

    def _sto_from(self, obs: Observation, **plan: Any) -> PlanResult:
        """An STO plan from observation ``obs`` in the planning model (its state restored
        after), on the episode's stream; ``plan``: :meth:`Planner.plan`'s keywords. Its
        physics steps are recorded (:attr:`replan_steps`)."""
        planning = self.planning
        state = planning.state_from_observation(obs)
        with planning.preserved_state():
            planning.set_state(state)
            result = Planner(planning, self.config, "sto").plan(
                planning.observe(), rng=self.rng,
                progress=lambda s: self.progress(PlanIteration("mpc", s)), **plan)
        self.replan_steps.append(result.physics_steps)
        return result

    def _timed(self, start: float) -> float:
        """Record and return the wall time of a re-plan that began at ``start``."""
        took = time.perf_counter() - start
        self.replan_times.append(took)
        return took

    def open_loop(self, seg: Segment) -> int:
        """Act the first plan's controls of ``seg``; returns the actions taken."""
        for k in range(seg.start, seg.end):
            self.world.act(self.plan.controls[k])
            self.progress(ActionTaken(k, True))
        return seg.end - seg.start

    def closed_loop(self, plan: np.ndarray | None, steps: int) -> float:
        """Receding-horizon MPC for at most ``steps`` actions: observe, stop if the goal
        holds, re-plan with STO over N steps from the observed state, act the first control.

        ``plan`` given (CC): its first control is executed at once, as planned before the
        first action. ``None`` (OCL's recovery): every action is re-planned, the first from
        the task's candidates. Returns the wall time spent re-planning.
        """
        spent = 0.0
        for k in range(steps):
            if k > 0 or plan is None:
                obs = self.world.observe()
                if bool(self.task.in_goal(obs)):
                    break
                t = time.perf_counter()
                # Shift by one step and pad with a stop: the warm start still reaches the
                # goal where the last plan did, and stays there.
                warm = (None if plan is None else
                        np.concatenate([plan[1:], np.zeros_like(plan[-1:])], axis=0))
                plan = self.mpc_plan(obs, warm, None).controls
                spent += self._timed(t)
            self.world.act(plan[0])
            self.progress(ActionTaken(self.world.actions - 1, False))
        return spent

    def fall_back(self) -> float:
        """CC's MPC for the rest of CC's step budget, after OCL dropped its plan during
        execution. With ``ocl_fallback_plan``, first a first plan from the observed state,
        as CC made before its first action (the full STO search: portfolio, longer
        horizons), and the MPC from it; else the MPC re-plans from the task's candidates.
        Returns the wall time spent re-planning."""
        steps = self.budget - self.world.actions
        if not self.config.execution.ocl_fallback_plan:
            return self.closed_loop(None, steps)
        obs = self.world.observe()
        if bool(self.task.in_goal(obs)):
            return 0.0
        t = time.perf_counter()
        plan = self._sto_from(obs)  # a first plan: the full search, from the candidates
        spent = self._timed(t)
        return spent + self.closed_loop(plan.controls, steps)

    def segment_mpc(self, seg: Segment) -> float:
        """OCL's non-robust segment p→q: shrinking-horizon MPC toward the plan's state at q
        (the task's own goal cost for the last segment). With ``ocl_fallback``, a re-plan
        whose best plan cannot come within α of that state drops the plan: nothing more of
        it is executed (:attr:`fell_back`; the caller continues with CC's MPC). Returns the
        wall time spent re-planning."""
        desired = (None if seg.end == self.horizon
                   else DesiredState.of(self.plan.nominal[seg.end]))
        plan = self.plan.controls[seg.start:seg.end]
        spent = 0.0
        fallback = self.config.execution.ocl_fallback
        for k in range(seg.start, seg.end):
            obs = self.world.observe()
            t = time.perf_counter()
            result = self.mpc_plan(obs, plan, desired)
            spent += self._timed(t)
            if fallback and desired is not None and result.terminal_cost > self.task.alpha:
                self.fell_back = True  # the plan's state is out of reach: aim at the goal
                return spent
            plan = result.controls
            self.world.act(plan[0])
            self.progress(ActionTaken(k, False))
            plan = plan[1:]
        return spent


class Method(ABC):
    """One execution method; see the module docstring."""

    name: str
    planner: PlannerKind | None
    """The planner kind of the first plan (:data:`ocl.planning.planner.PLANNERS`); ``None``
    for a method that plans nothing."""
    policy: str | None = None
    """The import path of the controller the method runs (``policy`` only)."""

    def check(self) -> None:  # noqa: B027  (a hook: the paper's methods need no check)
        """Raise a one-line error if the method cannot run as it is configured (before the
        episode's engines start)."""

    def segments(self, first: PlanResult, config: PlannerConfig) -> list[Segment]:
        """How the first plan is executed: the whole horizon open-loop by default."""
        return [Segment(0, first.horizon, True)]

    @abstractmethod
    def execute(self, run: Run, segments: list[Segment]) -> tuple[int, float]:
        """Execute the first plan cut into ``segments``: (open-loop actions, wall time spent
        re-planning)."""

    def work(self, scene: Scene, config: PlannerConfig) -> int:
        """The most physics steps an episode of this method simulates (planning and
        execution), counted from the planner's batch sizes without running anything."""
        assert self.planner is not None  # a method that plans nothing counts its own
        return self._plan_steps(scene, config, self.planner) + \
            self._longest(scene, config) * scene.task.substeps

    # -- counting -------------------------------------------------------------------------

    def _longest(self, scene: Scene, config: PlannerConfig) -> int:
        """The most steps the first plan can have: the scene's N, or the longest horizon
        an infeasible first plan's search may try (``extend_horizon``)."""
        n = scene.task.horizon
        if self.planner is None or (PLANNERS[self.planner].robust
                                    and not config.search.sto_stage):
            return n
        longer = longer_horizons(config.search, n, scene.task.substeps)
        return longer[-1] if longer else n

    def _plan_steps(self, scene: Scene, config: PlannerConfig, kind: PlannerKind, *,
                    warm: bool = False, iterations: int | None = None,
                    horizon: int | None = None) -> int:
        n = scene.task.horizon if horizon is None else horizon
        return plan_steps(config, kind, scene.robot.n_joints, n, scene.task.substeps,
                          config.task_of(scene).n_candidates, warm=warm,
                          iterations=iterations)

    def _mpc_steps(self, scene: Scene, config: PlannerConfig, warm: bool = True,
                   horizon: int | None = None) -> int:
        n = self._longest(scene, config) if horizon is None else horizon
        return self._plan_steps(scene, config, "sto", warm=warm, horizon=n,
                                iterations=config.execution.mpc_iterations)

    def _budget(self, scene: Scene, config: PlannerConfig) -> int:
        return max(1, math.ceil(config.execution.cc_step_budget
                                * self._longest(scene, config)))


class OpenLoop(Method):
    """``ol``, ``rol``, ``cp``: the first plan, executed open-loop."""

    def __init__(self, name: str, planner: PlannerKind) -> None:
        self.name = name
        self.planner = planner

    def execute(self, run: Run, segments: list[Segment]) -> tuple[int, float]:
        done = 0
        for seg in segments:
            run.progress(SegmentStarted(seg))
            done += run.open_loop(seg)
        return done, 0.0


class ClosedLoop(Method):
    """``cc``: receding-horizon MPC before every action, within ``cc_step_budget × N``."""

    name = "cc"
    planner = "sto"

    def segments(self, first: PlanResult, config: PlannerConfig) -> list[Segment]:
        return [Segment(0, first.horizon, False)]

    def execute(self, run: Run, segments: list[Segment]) -> tuple[int, float]:
        return 0, run.closed_loop(run.plan.controls, run.budget)

    def work(self, scene: Scene, config: PlannerConfig) -> int:
        steps = self._budget(scene, config)
        per_action = self._mpc_steps(scene, config) + scene.task.substeps
        return self._plan_steps(scene, config, "sto") + steps * per_action


class Interleaved(Method):
    """``ocl``: robust segments open-loop, the others with MPC (and the recovery, and the
    fallback to CC's MPC)."""

    name = "ocl"
    planner = "robust"

    def segments(self, first: PlanResult, config: PlannerConfig) -> list[Segment]:
        execution = config.execution
        if not first.feasible and execution.ocl_fallback:
            # A plan that fails in the planning model is not worth following: CC's MPC
            # from the first action (see execute).
            return [Segment(0, first.horizon, False)]
        segments = first.segments()
        if not first.feasible and execution.ocl_recovery:
            segments = _distrust_the_end(segments)
        return segments

    def execute(self, run: Run, segments: list[Segment]) -> tuple[int, float]:
        first = run.plan
        if not first.feasible and run.config.execution.ocl_fallback:
            # CC's episode from the first action: the STO stage's plan is the plan CC starts
            # from, and its stream the one CC's MPC continues with (without an STO stage,
            # CC's MPC from the robust plan).
            run.fell_back = True
            if first.sto_controls is None or first.sto_stream is None:
                return 0, run.closed_loop(first.controls, run.budget)
            run.rng = copy.deepcopy(first.sto_stream)
            return 0, run.closed_loop(first.sto_controls, run.budget)
        open_loop, replan = 0, 0.0
        for seg in segments:
            run.progress(SegmentStarted(seg))
            if seg.robust:
                open_loop += run.open_loop(seg)
            else:
                replan += run.segment_mpc(seg)
            if run.fell_back:
                break
        if run.fell_back and run.world.actions < run.budget:
            replan += run.fall_back()
        elif run.config.execution.ocl_recovery and run.world.actions < run.budget:
            # Beyond the paper: if the plan's end missed the goal, keep going with the
            # receding-horizon MPC that CC uses, within the same step budget.
            replan += run.closed_loop(None, run.budget - run.world.actions)
        return open_loop, replan

    def work(self, scene: Scene, config: PlannerConfig) -> int:
        n = self._longest(scene, config)
        steps = self._plan_steps(scene, config, "robust")
        if config.execution.ocl_fallback:
            # Whatever it executes, OCL acts at most CC's budget of actions and re-plans at
            # most once before each, never more than a fresh re-plan costs; dropping its
            # plan during execution may cost one more first plan (``ocl_fallback_plan``).
            per_action = self._mpc_steps(scene, config, warm=False) + scene.task.substeps
            if config.execution.ocl_fallback_plan:
                steps += self._plan_steps(scene, config, "sto")
            return steps + self._budget(scene, config) * per_action
        # At most every step of the plan is a shrinking-horizon MPC step.
        steps += sum(self._mpc_steps(scene, config, horizon=n - k) + scene.task.substeps
                     for k in range(n))
        if config.execution.ocl_recovery:
            extra = max(0, self._budget(scene, config) - n)
            if extra:
                steps += self._mpc_steps(scene, config, warm=False) + \
                    (extra - 1) * self._mpc_steps(scene, config) + extra * scene.task.substeps
        return steps


def _distrust_the_end(segments: list[Segment]) -> list[Segment]:
    """An infeasible plan does not reach the goal, so its last segment is not to be run
    open-loop however robust it is: make it non-robust (merged with a non-robust segment
    before it, as GetSegments merges)."""
    last = segments[-1]
    if not last.robust:
        return segments
    if len(segments) > 1 and not segments[-2].robust:
        return [*segments[:-2], Segment(segments[-2].start, last.end, False)]
    return [*segments[:-1], Segment(last.start, last.end, False)]


class PolicyMethod(Method):
    """``policy``: a controller of the user's, imported by path (``MODULE:CALLABLE``), acts
    from the observed state before every action, through the loop the Gymnasium environment
    runs (:class:`ocl.execution.policy.ControlLoop`: the same observation, clipping,
    termination), within CC's step budget. It plans nothing; the wall time of its calls is
    the episode's computation during execution (``replanning_time``)."""

    name = POLICY
    planner = None

    def __init__(self, policy: str | None = None) -> None:
        self.policy = policy
        self._callable: Callable[[np.ndarray], Any] | None = None

    def check(self) -> None:
        """The policy is given and imports as a callable (in this process)."""
        from ocl.execution.policy import load_policy

        if self.policy is None:
            raise ExecutionError("method 'policy' runs a controller of yours: name it with "
                                 "--policy MODULE:CALLABLE")
        self._callable = load_policy(self.policy)

    def segments(self, first: PlanResult, config: PlannerConfig) -> list[Segment]:
        return []

    def execute(self, run: Run, segments: list[Segment]) -> tuple[int, float]:
        from ocl.execution.policy import ControlLoop, call_policy

        if self._callable is None:
            self.check()
        policy, source = self._callable, self.policy
        assert policy is not None
        loop = ControlLoop(run.world, run.task, run.budget)
        obs, _ = loop.observe()
        spent = 0.0
        who = f"policy {source}"
        while not loop.done:
            t = time.perf_counter()
            action = call_policy(policy, obs, who)
            spent += time.perf_counter() - t
            step = loop.step(action, who)
            run.rewards.append(step.reward)
            run.progress(ActionTaken(run.world.actions - 1, False, by="policy"))
            obs = step.observation
        return 0, spent

    def work(self, scene: Scene, config: PlannerConfig) -> int:
        """Its actions' physics steps: at most CC's budget of actions."""
        return self._budget(scene, config) * scene.task.substeps


METHOD_OBJECTS: dict[str, Method] = {
    "ol": OpenLoop("ol", "sto"), "rol": OpenLoop("rol", "robust"),
    "cp": OpenLoop("cp", "cp"), "cc": ClosedLoop(), "ocl": Interleaved(),
}
"""The paper's five methods by name, in its order (:data:`ocl.methods.METHODS`); the
``policy`` method is made per controller (:func:`method`)."""
assert tuple(METHOD_OBJECTS) == METHODS


def method(name: str, policy: str | None = None) -> Method:
    """The method called ``name`` (:data:`ocl.methods.ALL_METHODS`); ``policy``: the
    import path of the controller the ``policy`` method runs (the others run none)."""
    if name == POLICY:
        return PolicyMethod(policy)
    if name not in METHOD_OBJECTS:
        raise ExecutionError(f"unknown method {name!r}; valid: {', '.join(ALL_METHODS)}")
    return METHOD_OBJECTS[name]


def planner_kind(name: str) -> PlannerKind:
    """The planner kind of method ``name``'s first plan; an error for one that plans
    nothing."""
    kind = method(name).planner
    if kind is None:
        raise ExecutionError(f"method {name!r} makes no plan")
    return kind
