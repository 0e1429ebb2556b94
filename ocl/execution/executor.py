"""Executing plans in a second physics world that plays the real one (paper Alg. 1, Sec. VII).

An episode plans in the *planning* backend (the nominal model ``f``) and acts in the
*execution world* (:mod:`ocl.execution.world`): another backend instance — by default the
other engine — whose true physical parameters are drawn from the scene's bounds and whose
true initial object poses are the observed ones plus a draw from the state uncertainty,
seen only through noisy observations. The method (:mod:`ocl.execution.methods`) decides
how the first plan is cut and executed; the task (:mod:`ocl.tasks`) whether the episode
succeeded.

Planning time is the wall time before the first action; execution time is the motion time
(actions × dt) plus the wall time spent re-planning during execution.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from ocl.backend import Observation, PhysicsBackend, WorldParams, draw_world_params
from ocl.config import PlannerConfig
from ocl.engines import create_backend, default_exec_backend
from ocl.errors import ExecutionError
from ocl.execution.episode import EpisodeReport
from ocl.execution.methods import Run
from ocl.execution.methods import method as method_of
from ocl.execution.progress_events import PlanIteration, Progress, SegmentsPlanned
from ocl.execution.world import SETTLE, ExecutionWorld, check_robot_start
from ocl.planning.graph import Segment
from ocl.planning.planner import Planner, PlanResult
from ocl.scene import Scene

VIDEO_FPS = 25.0
"""Frames per simulated second of ``--video`` (GIF or MP4, :mod:`ocl.video`)."""


class Episode:
    """One episode: plan in ``plan_backend``, execute in ``exec_backend`` with ``method``.
    Without a ``config``, the defaults with the scene's ``planner:`` section on top."""

    def __init__(self, scene: Scene, method: str = "ocl", *, plan_backend: str = "mujoco",
                 exec_backend: str | None = None, seed: int = 0,
                 config: PlannerConfig | None = None, progress: Progress | None = None,
                 workers: int | None = None, video: str | None = None,
                 policy: str | None = None) -> None:
        self.method = method_of(method, policy)
        self.scene = scene
        self.plan_backend_name = plan_backend
        self.exec_backend_name = exec_backend or default_exec_backend(plan_backend)
        self.seed = seed
        self.config = (config or PlannerConfig.for_scene(scene)).replace(seed=seed)
        self.task = self.config.task_of(scene)
        self.progress = progress or (lambda e: None)
        self.workers = workers
        self.video = video
        if video is not None:
            from ocl.video import missing_writer

            reason = missing_writer(Path(video).suffix)
            if reason is not None:
                raise ExecutionError(f"--video {video}: {reason}")
        check_robot_start(scene)
        self.method.check()

    # --------------------------------------------------------------------------------- run

    def plan(self) -> PlanResult:
        """The episode's first plan alone, exactly as :meth:`run` makes it (the same
        planning world, settled start and random stream), without executing it; progress
        reports its iterations as :meth:`run` does. An error for a method that plans
        nothing (``policy``)."""
        if self.method.planner is None:
            raise ExecutionError(f"method {self.method.name!r} makes no plan")
        plan_rng, _, _ = episode_streams(self.seed)
        with create_backend(self.plan_backend_name, self.scene, workers=self.workers) as planning:
            first = self._first_plan(planning, observed_start(planning), plan_rng)
        assert first is not None
        return first

    def _first_plan(self, planning: PhysicsBackend, observed: Observation,
                    rng: np.random.Generator) -> PlanResult | None:
        """The method's first plan (``None``: it plans nothing)."""
        kind = self.method.planner
        if kind is None:
            return None
        return Planner(planning, self.config, kind).plan(
            observed, rng=rng, progress=lambda s: self.progress(PlanIteration("plan", s)))

    def run(self) -> EpisodeReport:
        plan_rng, world_rng, noise_rng = episode_streams(self.seed)
        true_params = true_world(self.scene, world_rng)
        with create_backend(self.plan_backend_name, self.scene, workers=self.workers) as planning, \
                create_backend(self.exec_backend_name, self.scene, true_params,
                               workers=1) as eb:
            observed = observed_start(planning)
            world = ExecutionWorld(eb, observed, noise_rng, self.config)
            if self.video is not None:
                world.record(VIDEO_FPS)
            report = self._run(planning, world, observed, plan_rng, true_params)
            if self.video is not None and world.frames:
                from ocl.video import write_video

                write_video(world.frames, self.video, VIDEO_FPS)
            return report

    def _run(self, planning: PhysicsBackend, world: ExecutionWorld, observed: Observation,
             rng: np.random.Generator, true_params: WorldParams) -> EpisodeReport:
        t0 = time.perf_counter()
        first = self._first_plan(planning, observed, rng)
        planning_time = time.perf_counter() - t0
        segments = [] if first is None else self.method.segments(first, self.config)
        self.progress(SegmentsPlanned(segments, first))
        run = Run(planning, world, rng, self.config, self.task, first, self.progress)
        open_loop, replan_time = self.method.execute(run, segments)
        report = self._report(first, world, segments, planning_time, replan_time, open_loop,
                              true_params)
        return dataclasses.replace(report, replan_times=list(run.replan_times),
                                   replan_steps=list(run.replan_steps), fell_back=run.fell_back,
                                   rewards=list(run.rewards))

    # ------------------------------------------------------------------------------ report

    def _report(self, plan: PlanResult | None, world: ExecutionWorld, segments: list[Segment],
                planning_time: float, replan_time: float, open_loop: int,
                true_params: WorldParams) -> EpisodeReport:
        scene = self.scene
        task = self.task
        traj = Observation.stack(world.trajectory)
        terminal = float(task.goal_cost(world.trajectory[-1]))
        failures = task.failures(traj, world.static_contact, world.blown_up)
        actions = world.actions
        samples = (plan.perturbed.positions.tolist()
                   if plan is not None and plan.perturbed is not None else None)
        return EpisodeReport(
            scene=scene.name, method=self.method.name, plan_backend=self.plan_backend_name,
            exec_backend=self.exec_backend_name, seed=self.seed, success=not failures,
            failures=tuple(failures), planning_time=planning_time,
            execution_time=actions * scene.task.dt + replan_time,
            motion_time=actions * scene.task.dt, replanning_time=replan_time,
            actions=actions, open_loop_actions=open_loop,
            open_loop_fraction=open_loop / actions if actions else 0.0,
            segments=tuple((s.start, s.end, s.robust) for s in segments),
            E_e=math.nan if plan is None else plan.E_e,
            E_m=math.nan if plan is None else plan.E_m,
            plan_feasible=plan is not None and plan.feasible,
            plan_robust=plan is not None and plan.robust,
            terminal_cost=terminal, plan_controls=[] if plan is None else plan.controls.tolist(),
            plan_joints=[] if plan is None else plan.nominal.joints.tolist(),
            plan_positions=[] if plan is None else plan.nominal.positions.tolist(),
            metric_samples=samples, planned=plan is not None, policy=self.method.policy,
            executed_joints=traj.joints.tolist(), executed_positions=traj.positions.tolist(),
            executed_quaternions=traj.quaternions.tolist(),
            true_params=true_params.to_dict(), config=self.config.to_dict(),
            task={"type": scene.task.type, "goal": task.goal_description, "alpha": task.alpha})


def episode_streams(seed: int) -> tuple[np.random.Generator, np.random.Generator,
                                         np.random.Generator]:
    """An episode's three independent random streams from its ``seed``: the planner's, the
    true world's (:func:`true_world`) and the execution world's (the start perturbation,
    then observation noise, :class:`~ocl.execution.world.ExecutionWorld`)."""
    plan, world, noise = (np.random.default_rng(s)
                          for s in np.random.SeedSequence(seed).spawn(3))
    return plan, world, noise


def true_world(scene: Scene, rng: np.random.Generator) -> WorldParams:
    """The execution world's true physical parameters, drawn from the scene's bounds."""
    return draw_world_params(scene, rng, 1)[0]


def observed_start(planning: PhysicsBackend) -> Observation:
    """The observed start of every episode of a scene: the planning engine's nominal world,
    settled for :data:`~ocl.execution.world.SETTLE` s (the same for every seed)."""
    planning.settle(SETTLE)
    return planning.observe()


def run_episode(scene: Scene, method: str = "ocl", **kwargs: Any) -> EpisodeReport:
    """Run one episode; see :class:`Episode`."""
    return Episode(scene, method, **kwargs).run()
