"""The task interface: everything the method asks of a manipulation task, in one place.

OCL's method — robust sampling-based planning scored by divergence metrics, the robustness
graph, open-loop and closed-loop execution — is the same for every task; what a task is
comes through :class:`Task`:

- its section of the scene file (``task: {type: NAME, ...}``), read by its
  :class:`TaskType`'s ``parse_params`` into a frozen value (the scene's ``task.params``);
- its cost: :meth:`Task.evaluate` (the running costs ``L_t`` and the terminal cost ``L_N`` of a
  batch of rollouts, vectorised over samples and time) and :meth:`Task.goal_cost`, with the
  goal set ``L_N <= alpha`` (:attr:`Task.alpha`, the scene's ``task.goal_alpha``), and its
  cost weights (a :class:`~ocl.params.TaskWeights`, part of the planner config);
- its failure events, for planning (:meth:`Task.upset`, the topple risk of ``J_R``) and for
  execution (:meth:`Task.failures`: an episode succeeds when there are none);
- the first candidates a search starts from (:meth:`Task.candidates`, through the robot's
  kinematics), which objects enter the metric state (:meth:`Task.metric_mask`), an extra
  term the search may rank by (:meth:`Task.search_penalty`);
- what figures and the 3-D view draw of it (:meth:`Task.markers`, :meth:`Task.key_objects`)
  and how it reads in a summary (:meth:`Task.describe`);
- how a random scene of it is generated (:attr:`TaskType.generate`).

The planner, search, executor, work estimate, report, figures and the 3-D view reach a task
only through this interface. :class:`ocl.tasks.clutter.ClutterTask` implements the parts
that manipulation among movable objects on a support surface shares (the paper's running
costs, topple and drop events, success); :mod:`ocl.tasks.reach` and :mod:`ocl.tasks.push`
are the two tasks OCL ships. "Adding a task" in the README shows a complete one.
"""

from __future__ import annotations

import builtins
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ocl.params import TaskWeights
from ocl.robots import robot_model

if TYPE_CHECKING:
    from ocl.backend import Observation, PhysicsBackend
    from ocl.fields import Field
    from ocl.robots.base import RobotModel
    from ocl.scene.model import Scene


@dataclass(frozen=True, eq=False)
class Costs:
    """Cost terms of a batch of ``B`` nominal rollouts.

    running: (B, N) ``L_t``; terms: dict of (B, N) unweighted running-cost terms (the
    task's own names, e.g. ``c_a, c_c, c_d, c_y``); terminal: (B,) ``L_N``; J: (B,) the
    cost ``J = v_f L_N + Σ_t L_t``. A blown-up rollout's ``L_N`` and ``J`` are ``inf``.
    """

    running: np.ndarray
    terms: dict[str, np.ndarray]
    terminal: np.ndarray
    J: np.ndarray


@dataclass(frozen=True, eq=False)
class DesiredState:
    """A desired terminal state ``x^d`` (OCL's MPC segments aim at the plan's state at the
    segment's end): robot joints (n_q,) and object positions (K, 3)."""

    joints: np.ndarray
    positions: np.ndarray

    @classmethod
    def of(cls, obs: Observation) -> DesiredState:
        return cls(np.array(obs.joints, dtype=float), np.array(obs.positions, dtype=float))


@dataclass(frozen=True)
class Marker:
    """Something a figure or the 3-D view draws of the task, in the world frame: a
    ``disc`` (a goal region: filled, faint) or a ``ring`` (an outline around an object) at
    ``center`` (x, y, z) of ``radius`` m, with an RGBA ``color`` and a ``label``."""

    kind: str
    center: tuple[float, float, float]
    radius: float
    color: tuple[float, float, float, float]
    label: str = ""


class Task(ABC):
    """One task in one scene, with its cost weights; see the module docstring.

    Build it with :func:`ocl.tasks.task_of` (the scene's task type, the config's weights).
    Shapes: observations ``obs`` carry leading batch axes ``(...)``; a batch of rollouts has
    ``(B, N+1)``.
    """

    type: ClassVar[str] = "abstract"
    Weights: ClassVar[builtins.type[TaskWeights]] = TaskWeights
    """The task's cost weights (a :class:`~ocl.params.TaskWeights` subclass)."""
    n_candidates: ClassVar[int] = 1
    """How many candidates :meth:`candidates` returns (the planner's batch sizes, and so
    the physics work of a plan, count them)."""

    def __init__(self, scene: Scene, weights: TaskWeights | None = None) -> None:
        self.scene = scene
        self.params = scene.task.params
        self.weights = weights if weights is not None else self.Weights()
        self.robot: RobotModel = robot_model(scene)

    # -- goal ------------------------------------------------------------------------------

    @property
    def alpha(self) -> float:
        """The level of the goal set ``L_N <= alpha`` (the scene's ``task.goal_alpha``)."""
        return float(self.params.goal_alpha)

    @abstractmethod
    def goal_cost(self, obs: Observation) -> np.ndarray:
        """``L_N`` (...,) of observations (...,): the task's terminal cost."""

    def in_goal(self, obs: Observation) -> np.ndarray:
        """(...,) bool: the goal holds (``L_N <= alpha``)."""
        return np.asarray(self.goal_cost(obs) <= self.alpha)

    @property
    def goal_description(self) -> str:
        """What the goal set means, in a few words (reports and summaries)."""
        return "goal"

    # -- planning --------------------------------------------------------------------------

    @abstractmethod
    def evaluate(self, obs: Observation, static_contact: np.ndarray, blown_up: np.ndarray,
                 controls: np.ndarray, u_prev: np.ndarray,
                 desired: DesiredState | None = None) -> Costs:
        """Every cost term of ``B`` nominal rollouts: obs (B, N+1, ...), static_contact
        (B, N), blown_up (B,), controls (B, N, m), u_prev (m,) the joint velocities before
        the first control; with ``desired``, ``L_N`` is :meth:`state_cost` toward it."""

    @abstractmethod
    def state_cost(self, obs: Observation, desired: DesiredState) -> np.ndarray:
        """``||x^d - x||²`` (...,) toward a desired state, in the goal cost's units."""

    @abstractmethod
    def upset(self, obs: Observation) -> np.ndarray:
        """(...,) bool per rollout (obs (..., N+1, ...)): the task counts it failed at some
        step, with the planner's safety margin (the topple risk of ``J_R``)."""

    def search_penalty(self, final: Observation) -> np.ndarray | None:
        """(B,) a term the search adds to its ranking objective for final observations
        (B,), or ``None`` for none (the default); ``J`` and feasibility stay as they are."""
        return None

    @abstractmethod
    def candidates(self, backend: PhysicsBackend, obs: Observation,
                   horizon: int) -> np.ndarray:
        """(K, N, m): the first controls a search starts from in observation ``obs``, the
        best guess first (the planner adds its detours around the first), within the
        robot's velocity bounds."""

    def metric_mask(self) -> np.ndarray:
        """(K,) bool: the objects whose states may enter the metric state (default: the
        movable ones)."""
        return np.array(self.scene.movable_mask)

    # -- execution -------------------------------------------------------------------------

    goal_failure: ClassVar[str] = "goal not reached"
    """The label :meth:`failures` gives an episode that ends outside the goal set."""

    @abstractmethod
    def failures(self, trajectory: Observation, static_contact: bool,
                 blown_up: bool) -> tuple[str, ...]:
        """Why an executed episode failed, as short labels (empty: success): trajectory
        (T+1, ...) the execution world's true observations, ``static_contact`` whether the
        robot touched a static obstacle, ``blown_up`` whether the simulation diverged; an
        episode that ends outside the goal set is labelled :attr:`goal_failure`."""

    def failure_events(self, trajectory: Observation, static_contact: bool,
                       blown_up: bool) -> tuple[str, ...]:
        """The failures of :meth:`failures` so far that no later action can undo (every one
        but :attr:`goal_failure`: a topple, a drop, static contact, a blow-up, for the
        clutter tasks); a controller's episode ends on the first (:mod:`ocl.gym`)."""
        return tuple(f for f in self.failures(trajectory, static_contact, blown_up)
                     if f != self.goal_failure)

    # -- presentation ----------------------------------------------------------------------

    def key_objects(self) -> tuple[str, ...]:
        """Objects the task is about (drawn emphasised)."""
        return ()

    def markers(self) -> list[Marker]:
        """What figures and the 3-D view draw of the task (goal regions, outlines)."""
        return []

    def describe(self) -> str:
        """One line for scene summaries."""
        return self.type


@dataclass(frozen=True)
class TaskType:
    """One task type as the scene format and the core see it (a module's ``TASK_TYPE``,
    registered by name in :mod:`ocl.tasks`).

    ``fields``: the type's own keys of a scene's ``task:`` section besides the shared
    ``type``, ``timestep``, ``dt`` and ``horizon``; ``parse_params(section, field, scene)``
    reads them (``scene``: the rest of the scene, already parsed, for names of objects) into
    the frozen value that becomes :attr:`ocl.scene.model.TaskSpec.params`, and
    ``dump_params`` writes it back. ``task`` is the :class:`Task` class (its ``Weights``
    are the type's cost weights). ``generate(seed, difficulty=..., objects=..., base=...)``
    draws a random scene of the task on the scene ``base`` (or ``None``: the type has no
    generator; :func:`ocl.catalog.generate` passes the shipped scene :attr:`base` names,
    with the robot asked for placed in it). ``top_level`` are fields a scene file may also
    give at its top level (the reach task's ``target``, as every file wrote it before the
    task section had a type).
    """

    name: str
    description: str
    fields: tuple[str, ...]
    parse_params: Callable[[dict[str, Any], Field, Scene], Any]
    dump_params: Callable[[Any], dict[str, Any]]
    task: type[Task]
    generate: Callable[..., Any] | None = None
    base: str | None = None
    """The shipped scene ``generate`` builds on unless given another (its shelf, robot,
    uncertainty, timing and planner section)."""
    scene_name: Callable[[int, str, int | None], str] | None = None
    """The name ``generate`` gives a scene of ``(seed, difficulty, objects)``."""
    top_level: tuple[str, ...] = ()
    subject: str | None = None
    """The field naming the object the task is about (the reach target, the pushed object),
    for importers that make a new object the task's (``ocl scene import --target``)."""

    @property
    def weights(self) -> type[TaskWeights]:
        return self.task.Weights
