"""A controller acting in the execution world one action at a time: the loop that the
``policy`` method (:class:`ocl.execution.methods.PolicyMethod`) and the Gymnasium
environment (:mod:`ocl.gym`) share, so that the two are the same episode step for step.

- **Observation** (:class:`ObservationLayout`): the execution world's *observed* state, as
  the executor and every method see it (:meth:`ocl.execution.world.ExecutionWorld.observe`:
  object positions and yaws with observation noise, the robot's joints exact), flattened
  into one float64 vector: the robot's ``n_q`` joints, its ``n_q`` joint velocities, then
  for each object ``k`` in scene order its position ``(x, y, z)`` and orientation
  quaternion ``(w, x, y, z)``: ``2 n_q + 7 K`` numbers.
- **Action**: the robot's joint velocities ``(n_q,)``, held for one control duration Δt;
  clipped to the scene's velocity bounds. A wrong shape, a non-number or a non-finite value
  is a :class:`~ocl.errors.PolicyError`.
- **Reward** of a step: ``-L_t``, the task's running cost of that step
  (:meth:`ocl.tasks.base.Task.evaluate` on the *true* states before and after it, with the
  step's static contact and the action against the previous one, the robot's start velocity
  for the first); on the step that ends the episode (terminated or truncated) also minus the
  terminal part of the task's ``J`` at the true state it ends in (``v_f L_N`` for the
  clutter tasks). The episode's return is ``-J`` of what was executed.
- **Terminated**: the task's goal holds with no failure (success,
  :meth:`~ocl.tasks.base.Task.failures` empty), or a failure that no later action can undo
  happened (:meth:`~ocl.tasks.base.Task.failure_events`: a topple, a drop, static contact, a
  blow-up); judged on the true trajectory, as an episode's success is. **Truncated**: the
  step budget is spent without either (CC's, ``cc_step_budget × N`` actions, unless given).
- A world that blew up is judged, and shown, at its last sane state.

A controller of the user's is any callable from that observation to an action, named by
import path (``MODULE:CALLABLE``, :func:`load_policy`).
"""

from __future__ import annotations

import importlib
import math
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ocl.backend import BLOWUP_POSITION, BLOWUP_VELOCITY, Observation
from ocl.errors import PolicyError

if TYPE_CHECKING:
    from ocl.config import PlannerConfig
    from ocl.execution.world import ExecutionWorld
    from ocl.scene import Scene
    from ocl.tasks.base import Task

Policy = Callable[[np.ndarray], Any]
"""A controller: observation ``(2 n_q + 7 K,)`` -> joint velocities ``(n_q,)``."""

QUATERNION_LIMIT = 1.5
"""|component| past which a quaternion counts as blown up (as :meth:`Observation.is_finite`)."""


# ------------------------------------------------------------------------------ observation


@dataclass(frozen=True)
class ObservationLayout:
    """Where each quantity sits in the flat observation of a scene (module docstring)."""

    joint_names: tuple[str, ...]
    object_names: tuple[str, ...]

    @classmethod
    def of(cls, scene: Scene) -> ObservationLayout:
        return cls(tuple(scene.robot.joint_names), tuple(o.name for o in scene.objects))

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def size(self) -> int:
        """``2 n_q + 7 K``."""
        return 2 * self.n_joints + 7 * len(self.object_names)

    def object_slice(self, k: int) -> slice:
        """Object ``k``'s pose: position (3) then quaternion (w, x, y, z)."""
        start = 2 * self.n_joints + 7 * k
        return slice(start, start + 7)

    def flatten(self, obs: Observation) -> np.ndarray:
        """(size,) float64 of one observation."""
        poses = np.concatenate([obs.positions, obs.quaternions], axis=-1).reshape(-1)
        return np.concatenate([obs.joints, obs.joint_velocities, poses]).astype(np.float64)

    def as_dict(self, obs: Observation) -> dict[str, np.ndarray]:
        """The same numbers as named arrays (fresh copies): ``joints`` (n_q,),
        ``joint_velocities`` (n_q,), ``positions`` (K, 3), ``quaternions`` (K, 4)."""
        return {"joints": np.array(obs.joints, dtype=np.float64),
                "joint_velocities": np.array(obs.joint_velocities, dtype=np.float64),
                "positions": np.array(obs.positions, dtype=np.float64),
                "quaternions": np.array(obs.quaternions, dtype=np.float64)}

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of every entry: the engine contract's blow-up limits
        (:data:`ocl.backend.BLOWUP_POSITION` for joints and positions,
        :data:`~ocl.backend.BLOWUP_VELOCITY` for joint velocities, :data:`QUATERNION_LIMIT`
        for quaternions), which every observation of a sane world lies within."""
        n, k = self.n_joints, len(self.object_names)
        pose = [BLOWUP_POSITION] * 3 + [QUATERNION_LIMIT] * 4
        high = np.array([BLOWUP_POSITION] * n + [BLOWUP_VELOCITY] * n + pose * k,
                        dtype=np.float64)
        return -high, high

    def describe(self) -> str:
        """The layout in one line, e.g. for a policy's author."""
        n = self.n_joints
        return (f"[0:{n}] joints {', '.join(self.joint_names)}; [{n}:{2 * n}] their "
                f"velocities; then 7 per object (x, y, z, qw, qx, qy, qz) for "
                f"{', '.join(self.object_names)}")


def step_budget(scene: Scene, config: PlannerConfig) -> int:
    """A controller's step budget: CC's, ``cc_step_budget × N`` actions."""
    return max(1, math.ceil(config.execution.cc_step_budget * scene.task.horizon))


# ----------------------------------------------------------------------------------- action


def check_action(value: Any, lower: np.ndarray, upper: np.ndarray, who: str) -> np.ndarray:
    """``value`` as joint velocities ``(n_q,)`` clipped to ``[lower, upper]``; a one-line
    :class:`PolicyError` naming ``who`` gave it if it is not ``n_q`` finite numbers."""
    n = len(lower)
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        shown = repr(value)
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        raise PolicyError(f"{who} returned {shown}, not an array of {n} numbers (the "
                          f"joint velocities)") from None
    if a.shape != (n,):
        raise PolicyError(f"{who} returned an action of shape {a.shape}; expected ({n},), "
                          f"the robot's joint velocities")
    if not np.all(np.isfinite(a)):
        raise PolicyError(f"{who} returned non-finite joint velocities {a.tolist()}")
    return np.clip(a, lower, upper)


def load_policy(source: str) -> Policy:
    """The callable ``source`` names, ``MODULE:CALLABLE`` (the attribute may be dotted),
    imported with the current folder first on the import path, as ``python -m`` puts it
    (an experiment's worker processes inherit the path). One-line :class:`PolicyError`
    otherwise."""
    module, sep, attr = str(source).partition(":")
    if not sep or not module.strip() or not attr.strip():
        raise PolicyError(f"--policy {source!r}: expected MODULE:CALLABLE, e.g. "
                          f"my_controllers:reach")
    here = os.getcwd()
    if here not in sys.path:
        sys.path.insert(0, here)
    try:
        obj: Any = importlib.import_module(module)
    except ModuleNotFoundError as e:
        if e.name is not None and module.startswith(e.name):
            raise PolicyError(f"policy {source}: no module named {e.name!r} (on the import "
                              f"path or in the current folder {here})") from None
        raise PolicyError(f"policy {source}: importing {module} failed: {_one_line(e)}"
                          ) from None
    except Exception as e:  # the module's own code failed: the user's error, one line
        raise PolicyError(f"policy {source}: importing {module} failed: {_one_line(e)}"
                          ) from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise PolicyError(f"policy {source}: {module} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise PolicyError(f"policy {source}: {attr} is a {type(obj).__name__}, not a "
                          f"callable from an observation to an action")
    return obj


def call_policy(policy: Policy, observation: np.ndarray, who: str) -> Any:
    """``policy(observation)`` (a copy: the policy may change it); whatever it raises
    becomes one line naming ``who``."""
    try:
        return policy(observation.copy())
    except Exception as e:  # the user's controller failed: one line, naming it
        raise PolicyError(f"{who} raised {_one_line(e)}") from None


def _one_line(e: BaseException) -> str:
    return " ".join(f"{type(e).__name__}: {e}".split())


# ------------------------------------------------------------------------------------- loop


@dataclass(frozen=True)
class Step:
    """What one action did (module docstring): the observation after it (flat, and as
    named arrays), the reward, and whether the episode ended; ``failures`` are the task's
    labels so far (success: none), ``costs`` the running cost's terms of the step, its
    ``L_t`` and the terminal part of ``J`` at the state reached."""

    observation: np.ndarray
    named: dict[str, np.ndarray]
    reward: float
    terminated: bool
    truncated: bool
    failures: tuple[str, ...]
    costs: dict[str, float]

    @property
    def success(self) -> bool:
        return not self.failures


class ControlLoop:
    """A controller's episode in an execution world: :meth:`observe`, then :meth:`step`
    with each action until :attr:`done` (see the module docstring)."""

    def __init__(self, world: ExecutionWorld, task: Task, budget: int) -> None:
        self.world = world
        self.task = task
        self.budget = budget
        self.layout = ObservationLayout.of(world.scene)
        robot = world.scene.robot
        self.lower = np.array(robot.velocity_lower, dtype=np.float64)
        self.upper = np.array(robot.velocity_upper, dtype=np.float64)
        self.steps = 0
        self.done = False
        self._u_prev = np.array(world.trajectory[-1].joint_velocities, dtype=np.float64)
        self._last: Observation | None = None

    def observe(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The observed state now: flat, and as named arrays."""
        obs = self.world.observe()
        self._last = obs
        return self.layout.flatten(obs), self.layout.as_dict(obs)

    def step(self, action: Any, who: str = "the action") -> Step:
        """Act ``action`` for one Δt (checked and clipped, :func:`check_action`)."""
        if self.done:
            raise PolicyError("the episode is over (terminated or truncated): reset it "
                              "before the next step")
        u = check_action(action, self.lower, self.upper, who)
        world = self.world
        before = world.trajectory[-1]
        info = world.act(u)
        self.steps += 1
        after = before if world.blown_up else world.trajectory[-1]
        pair = Observation.stack([Observation.stack([before, after])])  # (1, 2, ...)
        costs = self.task.evaluate(pair, np.array([[info.static_contact]]), np.array([False]),
                                   u[None, None], self._u_prev)
        self._u_prev = u
        running = float(costs.running[0, 0])
        terminal = float(costs.J[0] - costs.running[0].sum())
        true = Observation.stack(world.trajectory)
        failures = self.task.failures(true, world.static_contact, world.blown_up)
        events = self.task.failure_events(true, world.static_contact, world.blown_up)
        terminated = not failures or bool(events)
        truncated = not terminated and self.steps >= self.budget
        self.done = terminated or truncated
        if world.blown_up and self._last is not None:
            last = self._last
            flat, named = self.layout.flatten(last), self.layout.as_dict(last)
        else:
            flat, named = self.observe()
        reward = -running - (terminal if self.done else 0.0)
        terms = {k: float(v[0, 0]) for k, v in costs.terms.items()}
        return Step(flat, named, reward, terminated, truncated, tuple(failures),
                    {"running": running, "terminal": terminal, **terms})


__all__ = ["ControlLoop", "ObservationLayout", "Policy", "Step", "call_policy",
           "check_action", "load_policy", "step_budget"]
