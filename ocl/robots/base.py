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
- :meth:`~RobotModel.visual_parts`: the robot's rigid parts, their shapes and their world
  poses at joint values, for the 3-D view (:mod:`ocl.view.scene3d`);
- :meth:`~RobotModel.description`: the robot as both engines build it (its URDF and what the
  URDF cannot say, :class:`~ocl.robots.description.RobotDescription`).

Two kinds of implementation: :class:`ocl.robots.planar.PlanarGripperModel` (analytic) and
:class:`ocl.robots.urdf_model.UrdfModel`, everything computed from the description (the
Panda's and the KUKA's models configure it). :class:`RobotType` gathers a type's scene fields,
their validation, its model, where it stands in front of a shelf and its conformance case;
see :mod:`ocl.robots` for how a type is found.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ocl.fields import Field
from ocl.scene.footprint import footprints_overlap
from ocl.scene.model import Box, Pose2D, Scene, SceneObject

if TYPE_CHECKING:
    from ocl.backend import Observation, PhysicsBackend
    from ocl.robots.description import RobotDescription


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

    # -- the engines' robot ----------------------------------------------------------------

    @abstractmethod
    def description(self) -> RobotDescription:
        """The robot as both engines build it: its URDF, driven and held joints, drive, G,
        contact root, friction, colour (:mod:`ocl.robots.description`)."""

    # -- geometry --------------------------------------------------------------------------

    @abstractmethod
    def footprint(self, joints: np.ndarray) -> list[SceneObject]:
        """The robot at joint values ``joints`` (n_q,) as boxes in the x-y plane (the parts
        low enough to meet objects on the shelf), for overlap checks."""

    @abstractmethod
    def visual_parts(self, joints: np.ndarray) -> list[VisualPart]:
        """The robot's rigid parts at joint values ``joints`` (T, n_q), posed for drawing
        (no engine: the same kinematics as :meth:`frame_from_joints`)."""

    def reach_start(self) -> tuple[float, float]:
        """x-y of the robot's front at its initial joints, where a straight reach starts
        (generators put blockers between it and the goal): G."""
        g = self.frame_from_joints(np.array(self.robot.initial, dtype=float)).point
        return float(g[0]), float(g[1])

    def drawing_x_min(self) -> float:
        """The least x a top-down figure shows so that the robot's start is in it: 0.2 m
        behind G (an arm's lower links reach back toward its base)."""
        g = self.frame_from_joints(np.array(self.robot.initial, dtype=float)).point
        return float(g[0]) - 0.2

    def start_overlaps(self, objects: bool = True) -> list[str]:
        """What the robot overlaps at its initial joints: ``"<part> overlaps object X"``
        (with ``objects``) / ``"<part> overlaps the static obstacle X"`` (empty when it
        starts free)."""
        scene = self.scene
        parts = self.footprint(np.array(self.robot.initial))
        out = []
        for o in scene.objects if objects else ():
            out += [f"its {p.name} overlaps object {o.name!r}" for p in parts
                    if footprints_overlap(p, o)]
        for b in scene.static_boxes[1:]:  # the surface itself lies below the robot's parts
            wall = SceneObject(b.name, Box(b.half_extents), Pose2D(b.pos[0], b.pos[1], b.yaw))
            out += [f"its {p.name} overlaps the static obstacle {b.name!r}" for p in parts
                    if footprints_overlap(p, wall)]
        return out


@dataclass(frozen=True)
class ConformanceCase:
    """A robot type's tiny scenes and control sequences for the conformance suite's robot
    checks (:mod:`ocl.conformance.robots`, ``check_backend(name, robot=TYPE)``).

    ``scene``: a shipped scene's name (or a scene file) whose robot section, shelf and task
    timing the checks use; ``None``: a small shelf (0.4 x 0.6 m, three walls) with the
    type's default robot at ``initial`` (default: the type's). ``free`` (T, m): a
    joint-velocity sequence that stays in free space from the initial joints; ``push``: x-y
    of a box the robot reaches through in ``push_steps`` control steps; ``wall``: a point
    inside a static obstacle to drive G into. ``frame_span``: offsets ``(low, high)`` from
    the initial joints within which the gripper-frame check draws joint values (``None``:
    within the joint position limits). ``tolerances``: check name -> ``(value, reason)``
    where this robot is held to another tolerance than the suite's.
    """

    free: tuple[tuple[float, ...], ...]
    push: tuple[float, float]
    wall: tuple[float, float, float]
    scene: str | None = None
    initial: tuple[float, ...] | None = None
    push_steps: int = 5
    frame_span: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    tolerances: Mapping[str, tuple[float, str]] = field(default_factory=dict)


@dataclass(frozen=True)
class RobotType:
    """One robot type as the scene format and the core see it (one per module, as its
    ``ROBOT_TYPE``, registered by name in :mod:`ocl.robots`).

    ``joint_names`` and the defaults of ``initial`` and the velocity bounds come before any
    engine or URDF is read; arms also give their joint position and velocity limits, which
    the scene parser enforces. ``fields`` are the type's own keys in a scene's ``robot:``
    section, read by ``parse_params(section, field)`` into the frozen value that becomes
    :attr:`ocl.scene.model.Robot.params` and written back by ``dump_params``;
    ``fields_hint`` says in a few words which fields the type has (for the error on a field
    of another type). ``model`` is the :class:`RobotModel` class; ``summary`` one line for
    ``ocl robots``.

    Where the robot stands in scenes OCL makes (``ocl scene import-mjcf``, ``ocl scene
    generate --robot``): ``scene``, a shipped scene's name whose robot section, task timing
    and planner section such a scene takes; ``place(x_min, y, surface_z)``, the robot
    section's fields that stand it in front of a shelf whose open front edge is at
    ``x = x_min``, in line with ``y``, its surface at ``surface_z`` (``None``: the robot
    section as it is); ``retreat``, the field whose first value moves the robot back along
    -x, in steps, while its start overlaps something. ``conformance``: its
    :class:`ConformanceCase` (``None``: the suite has no robot checks for it).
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
    summary: str = ""
    scene: str | None = None
    place: Callable[[float, float, float], dict[str, Any]] | None = None
    retreat: str = "initial"
    conformance: ConformanceCase | None = None

    @property
    def is_arm(self) -> bool:
        """Whether the robot is an arm on a fixed base (it has joint position limits)."""
        return self.position_lower is not None
