"""The robot model: everything the core asks of a robot type, in one small interface.

The planner, the costs, the executor, the uncertainty model and the figures never look at
joint values directly; they ask the scene's :class:`RobotModel` (:func:`robot_model`):

- :meth:`~RobotModel.gripper_frame`: the gripper point G, the forward axis and the "palm"
  point behind G from which the goal angle φ is measured, for observations (...,);
- :meth:`~RobotModel.frame_from_joints`: the same from joint values alone, with no engine
  (analytic for the planar gripper, the URDF's forward kinematics for an arm);
- :attr:`~RobotModel.goal_axes`: the world components a task measures G's distance in;
- :meth:`~RobotModel.approach_candidate` and :meth:`~RobotModel.waypoint_candidate`: controls
  (N, m) that bring G to a point, for the candidates a task starts its searches from;
- :meth:`~RobotModel.footprint`: boxes of the robot in the x-y plane, for start checks and
  for drawing perturbed states that do not overlap the robot;
- :meth:`~RobotModel.metric_entries`: the robot's entries of a metric state
  (``metric_joints``);
- :attr:`~RobotModel.static_contact_links`: the links whose touching a static obstacle
  counts as a collision (the backends sense exactly these);
- :meth:`~RobotModel.visual_parts`: the robot's rigid parts, their shapes and their world
  poses at joint values, for the 3-D view (:mod:`ocl.view.scene3d`).

Two implementations: :class:`ocl.robots.planar.PlanarGripperModel` and
:class:`ocl.robots.panda.PandaModel`. :class:`RobotType` gathers a type's scene fields, their
validation and its model; see :mod:`ocl.robots` for how a new type is added.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ocl.fields import Field
from ocl.scene.footprint import footprints_overlap
from ocl.scene.model import Box, Pose2D, Scene, SceneObject

if TYPE_CHECKING:
    from ocl.backend import Observation, PhysicsBackend


@dataclass(frozen=True, eq=False)
class GripperFrame:
    """The gripper's frame as the costs see it, world frame, arrays (..., 3).

    point: the gripper point G; axis: the forward unit axis; palm: the point on the forward
    axis behind G (the palm centre / hand origin) from which a task measures the angle φ to
    a point — measured from G itself it would be undefined when G reaches the point.
    """

    point: np.ndarray
    axis: np.ndarray
    palm: np.ndarray


@dataclass(frozen=True, eq=False)
class MeshFile:
    """A mesh file placed in a part's frame: its vertices ``v`` (m) are drawn at
    ``v @ rotation.T + offset``."""

    path: str
    rotation: np.ndarray
    """(3, 3)"""
    offset: np.ndarray
    """(3,)"""


@dataclass(frozen=True, eq=False)
class VisualPart:
    """One rigid part of the robot as the 3-D view draws it, at ``T`` joint configurations.

    ``positions`` (T, 3) and ``quaternions`` (T, 4, wxyz) are the world pose of the part's
    frame; its shape, in that frame, is the box of ``half_extents`` centred on it or, when
    ``meshes`` is not empty, those mesh files together. ``gripper``: the part belongs to the
    gripper (drawn dark) rather than to an arm (drawn lighter).
    """

    name: str
    positions: np.ndarray
    quaternions: np.ndarray
    gripper: bool
    half_extents: tuple[float, float, float] = (0.0, 0.0, 0.0)
    meshes: tuple[MeshFile, ...] = ()


class RobotModel(ABC):
    """What the core needs of one robot type; see the module docstring.

    One instance serves one scene; build it with :func:`robot_model`.
    """

    type: ClassVar[str] = "abstract"
    goal_axes: ClassVar[tuple[int, ...]] = (0, 1, 2)
    """World components of ``r_GO`` and φ (the planar gripper moves in x-y only)."""
    static_contact_links: ClassVar[tuple[str, ...]] = ()
    """Links that count for robot–static-obstacle contact."""
    gripper_parts: ClassVar[tuple[str, ...] | None] = None
    """Names of the :meth:`footprint` parts that are the gripper (figures fill them and
    outline the rest); ``None``: every part."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.robot = scene.robot

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.robot.joint_names

    @property
    def n_joints(self) -> int:
        return self.robot.n_joints

    # -- kinematics ------------------------------------------------------------------------

    @abstractmethod
    def frame_from_joints(self, joints: np.ndarray) -> GripperFrame:
        """The gripper frame at joint values ``joints`` (..., n_q), computed without an
        engine."""

    def gripper_frame(self, obs: Observation) -> GripperFrame:
        """The gripper frame of observations (...,): the engine's G and axis when the
        observation carries them, else :meth:`frame_from_joints`."""
        if obs.gripper_point is None or obs.gripper_axis is None:
            return self.frame_from_joints(obs.joints)
        return GripperFrame(obs.gripper_point, obs.gripper_axis,
                            obs.gripper_point - self.palm_offset * obs.gripper_axis)

    @property
    def grasp_half_width(self) -> float:
        """m: half the width of the space between the fingers, from G's axis."""
        return 0.04

    @property
    def palm_offset(self) -> float:
        """m from the palm point back to G along the forward axis."""
        return 0.0

    # -- planning --------------------------------------------------------------------------

    @abstractmethod
    def approach_candidate(self, backend: PhysicsBackend, obs: Observation,
                           point: np.ndarray, horizon: int) -> np.ndarray:
        """Constant joint velocities (horizon, n_q) that bring G from where it is in ``obs``
        to ``point`` (3,), the forward axis heading from the gripper toward it, over the
        horizon, within the velocity bounds. ``backend`` is the planning engine, for models
        that need its kinematics."""

    @abstractmethod
    def pose_joints(self, backend: PhysicsBackend, joints: np.ndarray, point: np.ndarray,
                    heading: np.ndarray) -> np.ndarray:
        """Joint values (n_q,) near ``joints`` that put G at ``point`` (3,) with the forward
        axis along the horizontal direction ``heading`` (3,)."""

    def waypoint_candidate(self, backend: PhysicsBackend, obs: Observation,
                           waypoints: list[tuple[np.ndarray, np.ndarray]],
                           horizon: int) -> np.ndarray:
        """Piecewise-constant joint velocities (horizon, n_q) through ``waypoints``, each a
        (point, heading) for G (:meth:`pose_joints`), one leg after another, each leg's
        share of the horizon in proportion to G's straight-line distance, every step within
        the velocity bounds (a leg too fast for its share is slowed, arriving late)."""
        q = np.asarray(obs.joints, dtype=float)
        goals = []
        for point, heading in waypoints:
            q = self.pose_joints(backend, q, np.asarray(point, float), np.asarray(heading, float))
            goals.append(q)
        g0 = self.gripper_frame(obs).point
        points = [g0] + [np.asarray(p, dtype=float) for p, _ in waypoints]
        lengths = np.array([np.linalg.norm(b - a) for a, b in zip(points[:-1], points[1:],
                                                                       strict=True)])
        share = lengths / lengths.sum() if lengths.sum() > 0 else \
            np.full(len(lengths), 1.0 / len(lengths))
        steps = np.maximum(1, np.round(share * horizon)).astype(int)
        while steps.sum() > horizon and steps.max() > 1:
            steps[int(np.argmax(steps))] -= 1
        dt = self.scene.task.dt
        lo, hi = np.array(self.robot.velocity_lower), np.array(self.robot.velocity_upper)
        out, q = [], np.asarray(obs.joints, dtype=float)
        for goal, n in zip(goals, steps, strict=True):
            u = np.clip((goal - q) / (n * dt), lo, hi)
            out += [u] * int(n)
            q = q + u * n * dt
        while len(out) < horizon:
            out.append(np.zeros_like(out[-1]))
        return np.array(out[:horizon])

    def metric_entries(self, obs: Observation) -> np.ndarray:
        """(..., d) the robot's part of a metric state (used with ``metric_joints``)."""
        return obs.joints

    # -- geometry --------------------------------------------------------------------------

    @abstractmethod
    def footprint(self, joints: np.ndarray) -> list[SceneObject]:
        """The robot at joint values ``joints`` (n_q,) as boxes in the x-y plane (the parts
        low enough to meet objects on the shelf), for overlap checks."""

    @abstractmethod
    def visual_parts(self, joints: np.ndarray) -> list[VisualPart]:
        """The robot's rigid parts at joint values ``joints`` (T, n_q), posed for drawing
        (no engine: the same kinematics as :meth:`frame_from_joints`)."""

    def start_overlaps(self) -> list[str]:
        """What the robot overlaps at its initial joints: ``"<part> overlaps object X"`` /
        ``"<part> overlaps the static obstacle X"`` (empty when it starts free)."""
        scene = self.scene
        parts = self.footprint(np.array(self.robot.initial))
        out = []
        for o in scene.objects:
            out += [f"its {p.name} overlaps object {o.name!r}" for p in parts
                    if footprints_overlap(p, o)]
        for b in scene.static_boxes[1:]:  # the surface itself lies below the robot's parts
            wall = SceneObject(b.name, Box(b.half_extents), Pose2D(b.pos[0], b.pos[1], b.yaw))
            out += [f"its {p.name} overlaps the static obstacle {b.name!r}" for p in parts
                    if footprints_overlap(p, wall)]
        return out


@dataclass(frozen=True)
class RobotType:
    """One robot type as the scene format and the core see it (one per module in
    :mod:`ocl.robots`, as its ``ROBOT_TYPE``).

    ``joint_names`` and the defaults of ``initial`` and the velocity bounds come before any
    engine or URDF is read; arms also give their joint position and velocity limits, which
    the scene parser enforces. ``fields`` are the type's own keys in a scene's ``robot:``
    section, read by ``parse_params(section, field)`` into the frozen value that becomes
    :attr:`ocl.scene.model.Robot.params` and written back by ``dump_params``;
    ``fields_hint`` says in a few words which fields the type has (for the error on a field
    of another type). ``model`` is the :class:`RobotModel` class.
    """

    name: str
    joint_names: tuple[str, ...]
    initial: tuple[float, ...]
    velocity_lower: tuple[float, ...]
    velocity_upper: tuple[float, ...]
    fields: tuple[str, ...]
    fields_hint: str
    parse_params: Callable[[dict[str, Any], Field], Any]
    dump_params: Callable[[Any], dict[str, Any]]
    model: type[RobotModel]
    position_lower: tuple[float, ...] | None = None
    position_upper: tuple[float, ...] | None = None
    velocity_limit: tuple[float, ...] | None = None

    @property
    def is_arm(self) -> bool:
        """Whether the robot is an arm on a fixed base (it has joint position limits)."""
        return self.position_lower is not None
