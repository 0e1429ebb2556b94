"""OCL's execution world as a Gymnasium environment, ``ocl/Clutter-v0`` (``pip install
'ocl[gym]'``; the only OCL module that imports :mod:`gymnasium`).

:class:`ClutterEnv` is the world an OCL episode executes in, for any scene and task: each
:meth:`~ClutterEnv.reset` with ``seed`` draws the true world (masses, frictions, sizes) and
the start perturbation from that seed's streams exactly as an episode of that seed does
(:func:`ocl.execution.executor.episode_streams`), and each :meth:`~ClutterEnv.step` is one
step of :class:`ocl.execution.policy.ControlLoop`, the loop the ``policy`` method runs: a
controller gets the same observations and rewards through either (the policy module's
docstring is the specification of observation, action, reward and termination).

- action space: the robot's joint velocities over one Δt, ``Box(velocity_lower,
  velocity_upper)`` (float64);
- observation space: the observed (noisy) state, flat, ``Box`` float64 within the engine
  contract's blow-up limits (:meth:`ocl.execution.policy.ObservationLayout.bounds`);
- reward ``-L_t`` (and the terminal cost on the last step); ``terminated`` on success or a
  failure no later action undoes; ``truncated`` at the step budget (``max_steps``, default
  CC's ``cc_step_budget × N``);
- ``render_mode="rgb_array"``: the execution engine's camera image of the live world
  (:meth:`ocl.backend.PhysicsBackend.render`, as ``ocl --video`` records it).

Registration: ``import ocl.gym`` registers ``ocl/Clutter-v0`` (so does
``gymnasium.make("ocl.gym:ocl/Clutter-v0")``, which imports this module first). The package
also declares :func:`register` under the ``gymnasium.envs`` entry-point group, which
Gymnasium releases before 1.0 loaded on import; Gymnasium 1.x reads no plug-in entry points.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, SupportsFloat

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ModuleNotFoundError as e:  # the extra is not installed
    raise ModuleNotFoundError(
        "ocl.gym needs Gymnasium, the ocl[gym] extra: pip install 'ocl[gym]'",
        name=e.name) from e

from ocl.backend import Observation
from ocl.config import PlannerConfig
from ocl.engines import backend_class, create_backend, default_exec_backend
from ocl.errors import ConfigError
from ocl.execution.executor import episode_streams, observed_start, true_world
from ocl.execution.policy import ControlLoop, ObservationLayout, step_budget
from ocl.execution.world import ExecutionWorld, check_robot_start
from ocl.scene import Scene

# Offscreen rendering on a machine without a display, as the ocl command sets it (it takes
# effect only if MuJoCo is not imported yet; a value already set is kept).
os.environ.setdefault("MUJOCO_GL", "egl")

ENV_ID = "ocl/Clutter-v0"
"""The environment's Gymnasium id."""

RENDER_SIZE = (320, 240)
"""Width and height of a rendered frame (pixels)."""


def register() -> None:
    """Register :data:`ENV_ID` with Gymnasium (once; the ``gymnasium.envs`` entry point)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="ocl.gym:ClutterEnv")


def resolve_scene(scene: str | Path | Scene | None, task: str | None) -> Scene:
    """``scene`` (a shipped scene's name, a scene file or a :class:`Scene`; default: the
    shipped base scene of ``task``, else ``default``) of task type ``task`` (default: the
    scene's own); a scene of another task type is one line."""
    from ocl import catalog, tasks

    if task is not None:
        tasks.task_type(task)  # an unknown type: one line naming the registered ones
    if scene is None:
        base = tasks.task_type(task).base if task is not None else None
        scene = base or "default"
    sc = scene if isinstance(scene, Scene) else catalog.load(scene)
    if task is not None and sc.task.type != task:
        raise ConfigError(f"scene {sc.name!r} is a {sc.task.type!r} task, not {task!r}; "
                          f"give a {task} scene (or leave scene out for the shipped one)")
    return sc


class ClutterEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """An OCL scene's execution world as a Gymnasium environment (module docstring).

    ``scene``, ``task``: see :func:`resolve_scene`. ``engine``: the engine that plays the
    real world (``"pybullet"``, ``"mujoco"``, or a registered one); ``plan_engine``: the one
    whose settled nominal world is the observed start, as an episode's planning engine
    (default: ``engine``'s partner, so that ``engine="pybullet"`` is an episode planned in
    MuJoCo and executed in PyBullet). ``config``: the planner config whose execution
    settings (observation noise, step budget) and task weights apply (default: the scene's).
    ``max_steps``: the step budget (default CC's)."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(self, scene: str | Path | Scene | None = None, task: str | None = None, *,
                 engine: str = "pybullet", plan_engine: str | None = None,
                 config: PlannerConfig | None = None, max_steps: int | None = None,
                 render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode {render_mode!r}: ocl/Clutter-v0 renders "
                              f"'rgb_array' (or give None)")
        self.scene = resolve_scene(scene, task)
        backend_class(engine)
        self.engine = engine
        self.plan_engine = plan_engine or default_exec_backend(engine)
        backend_class(self.plan_engine)
        check_robot_start(self.scene)
        self.config = config or PlannerConfig.for_scene(self.scene)
        self.task = self.config.task_of(self.scene)
        budget = step_budget(self.scene, self.config) if max_steps is None else max_steps
        if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
            raise ConfigError(f"max_steps must be an integer >= 1, got {max_steps!r}")
        self.max_steps = budget
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.scene.task.dt}
        self.layout = ObservationLayout.of(self.scene)
        robot = self.scene.robot
        self.action_space = spaces.Box(np.array(robot.velocity_lower, dtype=np.float64),
                                       np.array(robot.velocity_upper, dtype=np.float64),
                                       dtype=np.float64)
        low, high = self.layout.bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float64)
        self.episode_seed: int | None = None
        """The seed of the current episode (as ``ocl --seed``)."""
        self.world: ExecutionWorld | None = None
        self.loop: ControlLoop | None = None
        self._start: Observation | None = None
        """The observed start: the same for every seed, made at the first reset."""

    # ------------------------------------------------------------------------------ gym

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """A new episode: ``seed`` is the episode's seed (as ``ocl --seed`` and an
        experiment's seeds); without one, the next is drawn from the environment's own
        generator (seeded by the last given seed)."""
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(2**31 - 1))
        self.episode_seed = int(seed)
        config = self.config.replace(seed=self.episode_seed)
        _, world_rng, noise_rng = episode_streams(self.episode_seed)
        params = true_world(self.scene, world_rng)
        if self._start is None:
            with create_backend(self.plan_engine, self.scene, workers=1) as planning:
                self._start = observed_start(planning)
        self._close_world()
        backend = create_backend(self.engine, self.scene, params, workers=1)
        try:
            self.world = ExecutionWorld(backend, self._start, noise_rng, config)
        except BaseException:
            backend.close()
            raise
        self.loop = ControlLoop(self.world, config.task_of(self.scene), self.max_steps)
        obs, named = self.loop.observe()
        return obs, {"seed": self.episode_seed, "observed": named,
                     "true_params": params.to_dict()}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, SupportsFloat, bool, bool,
                                                 dict[str, Any]]:
        """One action held for Δt (:meth:`ocl.execution.policy.ControlLoop.step`)."""
        if self.loop is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        s = self.loop.step(action)
        info = {"observed": s.named, "failures": list(s.failures), "success": s.success,
                "costs": s.costs, "actions": self.loop.steps}
        return s.observation, s.reward, s.terminated, s.truncated, info

    def render(self) -> np.ndarray | None:
        """The execution engine's camera image (H, W, 3) uint8 (``rgb_array``), else
        ``None``."""
        if self.render_mode is None:
            return None
        if self.world is None:
            raise gymnasium.error.ResetNeeded("call reset() before render()")
        return self.world.backend.render(*RENDER_SIZE)

    def close(self) -> None:
        self._close_world()
        super().close()

    def _close_world(self) -> None:
        if self.world is not None:
            self.world.backend.close()
        self.world = self.loop = None


register()

__all__ = ["ENV_ID", "RENDER_SIZE", "ClutterEnv", "register", "resolve_scene"]
