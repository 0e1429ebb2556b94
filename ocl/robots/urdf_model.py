"""A robot model computed from the robot's description: :class:`UrdfModel`.

Everything the core asks of a robot (:class:`~ocl.robots.base.RobotModel`) follows from its
:class:`~ocl.robots.description.RobotDescription` and a few choices a subclass sets as class
attributes, so that a robot on a fixed base (an arm such as the Panda or the KUKA, or a
gantry) is its URDF, its description and a handful of constants:

- kinematics: the URDF chain in numpy (:meth:`link_frames`, held joints at their values,
  the root at the description's base); G and the forward axis from the gripper link; the
  palm point, from which a task measures the angle φ, is the origin of :attr:`palm_link`, or
  :attr:`palm_distance` behind G on the forward axis;
- candidates: a joint-space straight line (constant velocities) to an inverse-kinematics
  pose — G on the point, the forward axis heading from G toward it and pitched
  :attr:`approach_pitch` below horizontal, the frame's y axis (an arm's finger opening)
  horizontal, on the side it already is — by damped least squares on the planning engine's
  Jacobians (:mod:`ocl.robots.ik`);
- footprint: one box per link with collision shapes, around the shapes' points between the
  shelf surface and :data:`FOOTPRINT_MARGIN` above the tallest object or wall, in the frame
  of the gripper's heading (the links of a reaching arm line up with it);
- the 3-D view: each link with collision shapes, drawn with its meshes (or, for a link of
  primitives, each box);
- metric-state entries: G (m), so that ``metric_joints`` weighs the robot in the same units
  as the objects.
"""

from __future__ import annotations

import functools
import math
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ocl.geometry import matrix_quaternion
from ocl.robots import ik
from ocl.robots.base import GripperFrame, MeshFile, RobotModel, VisualPart
from ocl.robots.urdf import Urdf, rpy_matrix, shape_points
from ocl.scene.model import Box, Pose2D, Scene, SceneObject

if TYPE_CHECKING:
    from ocl.backend import Observation, PhysicsBackend

FOOTPRINT_MARGIN = 0.01
"""m above the tallest object or wall up to which robot parts count for footprints."""


def base_transform(base: tuple[float, float, float, float]) -> np.ndarray:
    """(4, 4) world pose of the robot's root link from ``(x, y, z, yaw)``."""
    x, y, z, yaw = base
    t = np.eye(4)
    t[:3, :3] = rpy_matrix((0.0, 0.0, yaw))
    t[:3, 3] = (x, y, z)
    return t


@functools.cache
def _link_points(urdf: Urdf, link: str) -> np.ndarray:
    """(n, 4) homogeneous points of ``link``'s collision shapes in its link frame."""
    pts = [shape_points(c) for c in urdf.link(link).collisions]
    v = np.concatenate(pts) if pts else np.zeros((0, 3))
    return np.hstack([v, np.ones((len(v), 1))])


class UrdfModel(RobotModel):
    """A robot model computed from :meth:`description` (see the module docstring)."""

    goal_axes = (0, 1, 2)
    approach_pitch: ClassVar[float] = 0.0
    """rad the approach's forward axis points below horizontal."""
    palm_link: ClassVar[str | None] = None
    """The link whose origin is the palm point (``None``: :attr:`palm_distance` behind G)."""
    palm_distance: ClassVar[float] = 0.0
    """m from the palm point forward to G, when there is no :attr:`palm_link`."""
    gripper_links: ClassVar[tuple[str, ...]] = ()
    """Links drawn as the gripper (figures fill them; the rest is outlined)."""

    def __init__(self, scene: Scene) -> None:
        super().__init__(scene)
        self.desc = self.description()
        self.urdf = self.desc.urdf
        self.base = base_transform(self.desc.base)
        robot = scene.robot
        limits = [self.urdf.joint(j) for j in self.desc.joints]
        self.lower = np.array(robot.position_lower if robot.position_lower is not None else
                              [j.lower if j.limited else -math.inf for j in limits])
        self.upper = np.array(robot.position_upper if robot.position_upper is not None else
                              [j.upper if j.limited else math.inf for j in limits])
        self._gripper = np.append(np.asarray(self.desc.gripper_offset, dtype=float), 1.0)
        self._forward = np.asarray(self.desc.forward, dtype=float)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.gripper_links:  # the footprint parts figures fill
            cls.gripper_parts = tuple(f"robot_{k}" for k in cls.gripper_links)

    @property
    def palm_offset(self) -> float:
        if self.palm_link is None:
            return self.palm_distance
        frames = self.link_frames(np.array(self.robot.initial, dtype=float))
        g, _ = self._point_axis(frames)
        return float(np.linalg.norm(g - frames[self.palm_link][:3, 3]))

    def link_frames(self, joints: np.ndarray) -> dict[str, np.ndarray]:
        """World frames (..., 4, 4) of every link at driven joints (..., n) (URDF chain,
        held joints at their values)."""
        joints = np.asarray(joints, dtype=float)
        values = {n: joints[..., i] for i, n in enumerate(self.desc.joints)}
        for n, v in self.desc.held:
            values[n] = np.full(joints.shape[:-1], v)
        return self.urdf.link_frames(values, self.base)

    def _point_axis(self, frames: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """G and the forward axis (..., 3) from link frames."""
        t = frames[self.desc.gripper_link]
        if not self._gripper[:3].any() and tuple(self._forward) == (0.0, 0.0, 1.0):
            return t[..., :3, 3].copy(), t[..., :3, 2].copy()  # the link frame itself
        return (t @ self._gripper)[..., :3], t[..., :3, :3] @ self._forward

    def frame_from_joints(self, joints: np.ndarray) -> GripperFrame:
        frames = self.link_frames(joints)
        g, axis = self._point_axis(frames)
        palm = (frames[self.palm_link][..., :3, 3].copy() if self.palm_link is not None
                else g - self.palm_distance * axis)
        return GripperFrame(g, axis, palm)

    def metric_entries(self, obs: Observation) -> np.ndarray:
        return self.gripper_frame(obs).point

    # -- planning --------------------------------------------------------------------------

    def approach_rotation(self, point: np.ndarray, toward: np.ndarray,
                          current: np.ndarray | None = None) -> np.ndarray:
        """(3, 3) G's frame approaching ``toward`` from ``point``: forward (z) heading from
        ``point`` toward ``toward``, :attr:`approach_pitch` below horizontal; y horizontal,
        on the side of ``current``'s y (no half turn of the hand)."""
        heading = math.atan2(toward[1] - point[1], toward[0] - point[0])
        return self._rotation(heading, current)

    def _rotation(self, heading: float, current: np.ndarray | None) -> np.ndarray:
        c = math.cos(self.approach_pitch)
        z = np.array([c * math.cos(heading), c * math.sin(heading),
                      -math.sin(self.approach_pitch)])
        y = np.array([-math.sin(heading), math.cos(heading), 0.0])
        if current is not None and float(current[:, 1] @ y) < 0:
            y = -y
        return np.column_stack([np.cross(y, z), y, z])

    def approach_joints(self, backend: PhysicsBackend, obs: Observation,
                        point: np.ndarray) -> ik.IKResult:
        """Inverse kinematics from ``obs``'s joints to G on ``point`` (3,), approached as
        :meth:`approach_rotation` says, on ``backend``'s kinematics."""
        q0 = np.asarray(obs.joints, dtype=float)
        here = backend.gripper_kinematics(q0)
        goal = np.asarray(point, dtype=float)
        rot = self.approach_rotation(here.point, goal, here.rotation)
        return ik.solve(backend.gripper_kinematics, q0, goal, rot, self.lower, self.upper)

    def approach_candidate(self, backend: PhysicsBackend, obs: Observation,
                           point: np.ndarray, horizon: int) -> np.ndarray:
        q0 = np.asarray(obs.joints, dtype=float)
        goal = self.approach_joints(backend, obs, point).joints
        u = (goal - q0) / (horizon * self.scene.task.dt)
        u = np.clip(u, self.robot.velocity_lower, self.robot.velocity_upper)
        return np.tile(u, (horizon, 1))

    def pose_joints(self, backend: PhysicsBackend, joints: np.ndarray, point: np.ndarray,
                    heading: np.ndarray) -> np.ndarray:
        q0 = np.asarray(joints, dtype=float)
        here = backend.gripper_kinematics(q0)
        rot = self._rotation(math.atan2(float(heading[1]), float(heading[0])), here.rotation)
        return ik.solve(backend.gripper_kinematics, q0, np.asarray(point, dtype=float), rot,
                        self.lower, self.upper).joints

    # -- geometry --------------------------------------------------------------------------

    def footprint(self, joints: np.ndarray) -> list[SceneObject]:
        """One box per link with collision shapes, around their points between the shelf
        surface and :data:`FOOTPRINT_MARGIN` above the tallest object or wall, in the frame
        of the gripper's heading."""
        scene = self.scene
        frames = self.link_frames(np.asarray(joints, dtype=float))
        axis = self._point_axis(frames)[1]
        heading = math.atan2(axis[1], axis[0]) if np.hypot(axis[0], axis[1]) > 1e-6 else 0.0
        c, s = math.cos(heading), math.sin(heading)
        surface = scene.shelf.surface_z
        tallest = max([2 * o.shape.half_height for o in scene.objects]
                      + [scene.shelf.wall_height])
        out = []
        for link in self.desc.collision_links:
            pts = (_link_points(self.urdf, link) @ frames[link].T)[:, :3]
            low = pts[(pts[:, 2] > surface) & (pts[:, 2] < surface + tallest
                                                + FOOTPRINT_MARGIN)]
            if len(low) == 0:
                continue
            a = low[:, 0] * c + low[:, 1] * s  # along the heading
            b = -low[:, 0] * s + low[:, 1] * c
            ca, cb = (a.max() + a.min()) / 2, (b.max() + b.min()) / 2
            half = (max((a.max() - a.min()) / 2, 1e-4), max((b.max() - b.min()) / 2, 1e-4),
                    max((low[:, 2].max() - low[:, 2].min()) / 2, 1e-4))
            out.append(SceneObject(f"robot_{link}", Box(half),
                                   Pose2D(ca * c - cb * s, ca * s + cb * c, heading)))
        return out

    def visual_parts(self, joints: np.ndarray) -> list[VisualPart]:
        """One part per link with collision meshes, drawn with those meshes, and one per box
        of a link of primitives; :attr:`gripper_links` are the gripper."""
        frames = self.link_frames(joints)
        out = []
        for link in self.desc.collision_links:
            t = frames[link]
            gripper = link in self.gripper_links
            shapes = self.urdf.link(link).collisions
            meshes = tuple(MeshFile(c.mesh, rpy_matrix(c.rpy) * np.asarray(c.scale),
                                    np.asarray(c.xyz)) for c in shapes if c.shape == "mesh")
            if meshes:
                out.append(VisualPart(link, t[:, :3, 3].copy(),
                                      matrix_quaternion(t[:, :3, :3]), gripper=gripper,
                                      meshes=meshes))
            for k, c in enumerate(x for x in shapes if x.shape != "mesh"):
                part = t @ np.vstack([np.column_stack([rpy_matrix(c.rpy), c.xyz]),
                                      [0, 0, 0, 1]])
                half = (c.size if c.shape == "box" else
                        (c.size[0], c.size[0], c.size[1]) if c.shape == "cylinder"
                        else (c.size[0],) * 3)
                out.append(VisualPart(c.name or f"{link}_{k}", part[:, :3, 3].copy(),
                                      matrix_quaternion(part[:, :3, :3]), gripper=gripper,
                                      half_extents=(half[0], half[1], half[2])))
        return out
