"""The execution world: a second physics world that plays the real one, seen only through
noisy observations (paper Sec. VII).

Its true physical parameters are drawn from the scene's bounds and its true initial object
poses are the observed ones plus a draw from the state uncertainty; the executor and the
methods (:mod:`ocl.execution.methods`) act in it and observe it with noise (uniform,
``obs_position_noise`` m and ``obs_yaw_noise`` rad per object; defaults 3 mm and 0.03 rad,
a good motion-capture system's error).
"""

from __future__ import annotations

import numpy as np

from ocl.backend import Observation, PhysicsBackend, StepInfo
from ocl.config import PlannerConfig
from ocl.errors import ExecutionError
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
        c = self.config.execution
        if c.obs_position_noise == 0 and c.obs_yaw_noise == 0:
            return true
        noisy = perturb(self.scene, true, self.rng, 1, position=c.obs_position_noise,
                        yaw=c.obs_yaw_noise)[0]
        # Observed velocities are kept (a tracker differentiates poses); the robot's own
        # joints are known exactly from its encoders.
        return noisy.replace(linear_velocities=true.linear_velocities,
                             angular_velocities=true.angular_velocities,
                             joint_velocities=true.joint_velocities)

    def act(self, u: np.ndarray) -> StepInfo:
        """Hold joint velocities ``u`` for one Δt; what the step did."""
        info = self.backend.step(u)
        self.static_contact |= info.static_contact
        self.blown_up |= info.blown_up
        self.actions += 1
        self.trajectory.append(self.backend.observe())
        return info
