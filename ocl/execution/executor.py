"""Executing plans in a second physics world that plays the real one (paper Alg. 1, Sec. VII).

An episode plans in the *planning* backend (the nominal model ``f``) and acts in the
*execution world*: another backend instance — by default the other engine — whose true
physical parameters are drawn from the scene's bounds and whose true initial object poses
are the observed ones plus a draw from the state uncertainty. The executor sees the
execution world only through observations with noise (uniform, ``obs_position_noise`` m and
``obs_yaw_noise`` rad per object; defaults 3 mm and 0.03 rad, a good motion-capture
system's error).

Methods, all sharing one :class:`~ocl.planning.planner.Planner`:

- ``ol``: STO on ``J``, executed open-loop;
- ``rol``: RobustSTO on ``J_R``, open-loop;
- ``cp``: RobustSTO with the nominal-model ("normal") metrics only, open-loop;
- ``cc``: MPC — before every action, STO on ``J`` from the observed state over a receding
  horizon of ``N`` steps, warm-started with the last plan shifted by one step, until the
  goal holds or ``cc_step_budget × N`` actions are spent;
- ``ocl``: RobustSTO, GetSegments, robust segments open-loop, each non-robust segment
  ``p→q`` with shrinking-horizon MPC warm-started with the plan and a terminal cost toward
  the planned state at ``q`` (for the last segment, ``q = N``, the task's own goal cost).

MPC re-plans run ``mpc_iterations`` STO iterations each (the first plan of every method
runs the full ``I_max``).

Beyond the paper (``ocl_recovery``, on by default): when RobustSTO returns an *infeasible*
plan, its last segment is run with MPC even if robust (an open-loop end that misses the goal
is robust in vain), and when OCL's plan is spent without the goal holding, OCL continues
with CC's receding-horizon MPC within the same step budget as CC (``cc_step_budget × N``).
Without it OCL is held to N actions while CC gets 2N, and an infeasible plan dooms it.

Planning time is the wall time before the first action; execution
time is the motion time (actions × dt) plus the wall time spent re-planning during
execution.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ocl.backend import (
    Observation,
    PhysicsBackend,
    WorldParams,
    create_backend,
    default_exec_backend,
    draw_world_params,
)
from ocl.config import PlannerConfig
from ocl.errors import ExecutionError
from ocl.execution.episode import EpisodeReport
from ocl.execution.progress_events import (
    ActionTaken,
    PlanIteration,
    Progress,
    SegmentsPlanned,
    SegmentStarted,
)
from ocl.methods import METHODS, PLANNER_METHOD
from ocl.planning.costs import DesiredState, goal_cost
from ocl.planning.events import dropped, toppled
from ocl.planning.graph import Segment
from ocl.planning.planner import Planner, PlanResult
from ocl.planning.uncertainty import perturb, rest_in_world
from ocl.robots import robot_model
from ocl.scene import Scene

SETTLE = 1.0
"""Seconds both worlds rest with zero control before the episode starts."""


def check_robot_start(scene: Scene) -> None:
    """Refuse a scene whose robot starts overlapping an object or a wall (the robot
    model's footprint at the initial joints, :meth:`ocl.robots.base.RobotModel.start_overlaps`)."""
    overlaps = robot_model(scene).start_overlaps()
    if overlaps:
        raise ExecutionError(f"scene {scene.name!r}: the robot cannot start at "
                             f"{list(scene.robot.initial)}: {overlaps[0]}")


class ExecutionWorld:
    """The "real world" of an episode, seen only through noisy observations."""

    def __init__(self, backend: PhysicsBackend, observed: Observation,
                 rng: np.random.Generator, config: PlannerConfig) -> None:
        self.backend = backend
        self.scene = backend.scene
        self.config = config
        self.rng = rng
        backend.settle(SETTLE)
        true = perturb(self.scene, observed, rng, 1)[0]
        backend.set_from_observation(rest_in_world(self.scene, true, backend.params))
        backend.settle(0.2)
        self.static_contact = False
        self.blown_up = False
        self.actions = 0
        self.trajectory: list[Observation] = [backend.observe()]
        self.frames: list[np.ndarray] | None = None

    def record(self, fps: float = 25.0, size: tuple[int, int] = (320, 240)) -> None:
        """Render a video frame every ``1 / fps`` seconds of simulated time from now on."""
        every = max(1, round(1.0 / (fps * self.scene.task.timestep)))
        self.frames = [self.backend.render(*size)]

        def on_substep(i: int) -> None:
            if (i + 1) % every == 0 and self.frames is not None:
                self.frames.append(self.backend.render(*size))

        self.backend.substep_callback = on_substep

    def observe(self) -> Observation:
        """The true state plus observation noise on every object's position and yaw."""
        true = self.backend.observe()
        c = self.config
        if c.obs_position_noise == 0 and c.obs_yaw_noise == 0:
            return true
        noisy = perturb(self.scene, true, self.rng, 1, position=c.obs_position_noise,
                        yaw=c.obs_yaw_noise)[0]
        # Observed velocities are kept (a tracker differentiates poses); the robot's own
        # joints are known exactly from its encoders.
        return noisy.replace(linear_velocities=true.linear_velocities,
                             angular_velocities=true.angular_velocities,
                             joint_velocities=true.joint_velocities)

    def act(self, u: np.ndarray) -> None:
        info = self.backend.step(u)
        self.static_contact |= info.static_contact
        self.blown_up |= info.blown_up
        self.actions += 1
        self.trajectory.append(self.backend.observe())


class Episode:
    """One episode: plan in ``plan_backend``, execute in ``exec_backend`` with ``method``.
    Without a ``config``, the defaults with the scene's ``planner:`` section on top."""

    def __init__(self, scene: Scene, method: str = "ocl", *, plan_backend: str = "mujoco",
                 exec_backend: str | None = None, seed: int = 0,
                 config: PlannerConfig | None = None, progress: Progress | None = None,
                 workers: int | None = None, video: str | None = None) -> None:
        if method not in METHODS:
            raise ExecutionError(f"unknown method {method!r}; valid: {', '.join(METHODS)}")
        self.scene = scene
        self.method = method
        self.plan_backend_name = plan_backend
        self.exec_backend_name = exec_backend or default_exec_backend(plan_backend)
        self.seed = seed
        self.config = (config or PlannerConfig.for_scene(scene)).replace(seed=seed)
        self.progress = progress or (lambda e: None)
        self.workers = workers
        self.video = video
        if video is not None and not str(video).lower().endswith(".gif"):
            raise ExecutionError(f"--video {video}: only GIF videos are written (name the "
                                 f"file *.gif)")
        check_robot_start(scene)

    # --------------------------------------------------------------------------------- run

    def run(self) -> EpisodeReport:
        seeds = np.random.SeedSequence(self.seed).spawn(3)
        plan_rng, world_rng, noise_rng = (np.random.default_rng(s) for s in seeds)
        true_params = draw_world_params(self.scene, world_rng, 1)[0]
        with create_backend(self.plan_backend_name, self.scene, workers=self.workers) as pb, \
                create_backend(self.exec_backend_name, self.scene, true_params,
                               workers=1) as eb:
            pb.settle(SETTLE)
            observed = pb.observe()
            world = ExecutionWorld(eb, observed, noise_rng, self.config)
            if self.video is not None:
                world.record()
            report = self._run(pb, world, observed, plan_rng, true_params)
            if self.video is not None and world.frames:
                save_gif(world.frames, self.video, 1.0 / 25.0)
            return report

    def _planner(self, backend: PhysicsBackend, kind: str) -> Planner:
        return Planner(backend, self.config, kind)  # type: ignore[arg-type]

    def _on_iteration(self, stage: str) -> Callable[[Any], None]:
        return lambda s: self.progress(PlanIteration(stage, s))  # type: ignore[arg-type]

    def _run(self, pb: PhysicsBackend, world: ExecutionWorld, observed: Observation,
             rng: np.random.Generator, true_params: WorldParams) -> EpisodeReport:
        n = self.scene.task.horizon
        t0 = time.perf_counter()
        first = self._planner(pb, PLANNER_METHOD[self.method]).plan(
            observed, rng=rng, progress=self._on_iteration("plan"))
        planning_time = time.perf_counter() - t0
        # OCL cuts its plan; the open-loop methods run it whole; CC is all closed-loop.
        segments = (first.segments() if self.method == "ocl"
                    else [Segment(0, n, self.method != "cc")])
        if self.method == "ocl" and not first.feasible and self.config.ocl_recovery:
            segments = _distrust_the_end(segments)
        self.progress(SegmentsPlanned(segments, first))

        budget = max(1, math.ceil(self.config.cc_step_budget * n))
        replan_time = 0.0
        open_loop = 0
        if self.method == "cc":
            replan_time = self._closed_loop(pb, world, first.controls, rng, budget)
        else:
            for seg in segments:
                self.progress(SegmentStarted(seg))
                if seg.robust or self.method != "ocl":
                    for k in range(seg.start, seg.end):
                        world.act(first.controls[k])
                        open_loop += 1
                        self.progress(ActionTaken(k, True))
                else:
                    replan_time += self._segment_mpc(pb, world, first, seg, rng)
            if self.method == "ocl" and self.config.ocl_recovery and world.actions < budget:
                # Beyond the paper: if the plan's end missed the goal, keep going with the
                # receding-horizon MPC that CC uses, within the same step budget.
                replan_time += self._closed_loop(pb, world, None, rng,
                                                 budget - world.actions)
        return self._report(first, world, segments, planning_time, replan_time, open_loop,
                            true_params)

    def _mpc_plan(self, pb: PhysicsBackend, obs: Observation, initial: np.ndarray | None,
                  desired: DesiredState | None, rng: np.random.Generator) -> PlanResult:
        state = pb.state_from_observation(obs)
        with pb.preserved_state():
            pb.set_state(state)
            return self._planner(pb, "sto").plan(
                pb.observe(), initial, desired=desired, rng=rng,
                iterations=self.config.mpc_iterations, patience=self.config.mpc_patience,
                progress=self._on_iteration("mpc"))

    def _closed_loop(self, pb: PhysicsBackend, world: ExecutionWorld,
                     plan: np.ndarray | None, rng: np.random.Generator, steps: int) -> float:
        """Receding-horizon MPC for at most ``steps`` actions: observe, stop if the goal
        holds, re-plan with STO over N steps from the observed state, act the first control.

        ``plan`` given (CC): its first control is executed at once, as planned before the
        first action. ``None`` (OCL's recovery): every action is re-planned, starting from
        the robot model's default candidate. Returns the wall time spent re-planning.
        """
        spent = 0.0
        for k in range(steps):
            if k > 0 or plan is None:
                obs = world.observe()
                if goal_cost(self.scene, obs, self.config) <= self.config.alpha:
                    break
                t = time.perf_counter()
                # Shift by one step and pad with a stop: the warm start still reaches the
                # goal where the last plan did, and stays there.
                warm = (None if plan is None else
                        np.concatenate([plan[1:], np.zeros_like(plan[-1:])], axis=0))
                plan = self._mpc_plan(pb, obs, warm, None, rng).controls
                spent += time.perf_counter() - t
            world.act(plan[0])
            self.progress(ActionTaken(world.actions - 1, False))
        return spent

    def _segment_mpc(self, pb: PhysicsBackend, world: ExecutionWorld, first: PlanResult,
                     seg: Segment, rng: np.random.Generator) -> float:
        """OCL's non-robust segment p→q: shrinking-horizon MPC toward the plan's state at q.
        Returns the wall time spent re-planning."""
        n = self.scene.task.horizon
        desired = None if seg.end == n else DesiredState.of(first.nominal[seg.end])
        plan = first.controls[seg.start:seg.end]
        spent = 0.0
        for k in range(seg.start, seg.end):
            obs = world.observe()
            t = time.perf_counter()
            plan = self._mpc_plan(pb, obs, plan, desired, rng).controls
            spent += time.perf_counter() - t
            world.act(plan[0])
            self.progress(ActionTaken(k, False))
            plan = plan[1:]
        return spent

    # ------------------------------------------------------------------------------ report

    def _report(self, plan: PlanResult, world: ExecutionWorld, segments: list[Segment],
                planning_time: float, replan_time: float, open_loop: int,
                true_params: WorldParams) -> EpisodeReport:
        scene = self.scene
        final = world.trajectory[-1]
        traj = Observation.stack(world.trajectory)
        terminal = float(goal_cost(scene, final, self.config))
        failures = []
        if not terminal <= self.config.alpha:
            failures.append("target not in the pre-grasp region")
        if toppled(scene, traj.quaternions).any():
            failures.append("object toppled")
        if dropped(scene, traj.positions).any():
            failures.append("object dropped")
        if world.static_contact:
            failures.append("robot hit a static obstacle")
        if world.blown_up:
            failures.append("simulation blew up")
        actions = world.actions
        samples = plan.samples.positions.tolist() if plan.samples is not None else None
        return EpisodeReport(
            scene=scene.name, method=self.method, plan_backend=self.plan_backend_name,
            exec_backend=self.exec_backend_name, seed=self.seed, success=not failures,
            failures=tuple(failures), planning_time=planning_time,
            execution_time=actions * scene.task.dt + replan_time,
            motion_time=actions * scene.task.dt, replanning_time=replan_time,
            actions=actions, open_loop_actions=open_loop,
            open_loop_fraction=open_loop / actions if actions else 0.0,
            segments=tuple((s.start, s.end, s.robust) for s in segments),
            E_e=plan.E_e, E_m=plan.E_m, plan_feasible=plan.feasible, plan_robust=plan.robust,
            terminal_cost=terminal, plan_controls=plan.controls.tolist(),
            plan_joints=plan.nominal.joints.tolist(),
            plan_positions=plan.nominal.positions.tolist(),
            metric_samples=samples,
            executed_joints=traj.joints.tolist(), executed_positions=traj.positions.tolist(),
            executed_quaternions=traj.quaternions.tolist(),
            true_params=true_params.to_dict(), config=self.config.to_dict())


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


def save_gif(frames: list[np.ndarray], path: str, frame_time: float) -> None:
    """Write RGB frames as an animated GIF (atomically: a temporary name, then rename)."""
    from pathlib import Path

    from PIL import Image

    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.stem}.tmp.gif")
    images = [Image.fromarray(f) for f in frames]
    images[0].save(tmp, save_all=True, append_images=images[1:],
                   duration=round(1000 * frame_time), loop=0)
    tmp.replace(target)


def run_episode(scene: Scene, method: str = "ocl", **kwargs: Any) -> EpisodeReport:
    """Run one episode; see :class:`Episode`."""
    return Episode(scene, method, **kwargs).run()
