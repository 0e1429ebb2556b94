"""The Franka Panda: its scene fields, URDF kinematics, footprint and an inverse-kinematics
initial candidate.

The arm is ``pybullet_data/franka_panda/panda.urdf`` (shipped with PyBullet), cleaned once
(:mod:`ocl.robots.urdf`) and built from the same text by both engines. Controls are the
seven arm joints' velocities; the two finger joints are held at half the scene's
``finger_opening`` each. The base is fixed at the scene's ``robot.base = (x, y, z, yaw)``.

- G is the origin of the URDF's ``panda_grasptarget`` frame (0.105 m along the hand's z
  from ``panda_hand``, between the finger pads near their tips); the forward axis is that
  frame's z (the approach direction); φ is measured from the hand origin (:attr:`palm_offset`
  behind G). Observations from the backends carry G and the axis from the engine's own
  kinematics; :meth:`PandaModel.frame_from_joints` is the URDF chain in numpy (no engine).
- Approach candidate: a joint-space straight line, constant velocities over the horizon, to
  an inverse-kinematics pose — G on the given point, the forward
  axis heading from G to it and pitched :data:`APPROACH_PITCH` below horizontal, the fingers'
  opening axis horizontal (so a standing object fits between them), rolled the way the hand
  already is. The IK is damped least squares on the planning engine's Jacobians
  (:mod:`ocl.robots.ik`). Why the pitch: with a horizontal hand the Panda's wrist (link 6,
  joint 6's housing) hangs 0.136 m below G — joint 6 bends one way only — so G could not
  come lower than 14 cm above a shelf it reaches into; pitched 0.5 rad down, the wrist rides
  above the hand and G reaches an object's centre 6 cm above the surface. The goal angle φ
  is measured from the hand origin on the forward axis, so the pitch costs nothing.
- Metric-state entries: G (m), so that ``metric_joints`` weighs the arm in the same units
  as the objects.
- Static contact: every link with collision geometry (``link0``-``link7``, hand, fingers).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ocl.fields import Field, number, vector
from ocl.geometry import matrix_quaternion
from ocl.robots import ik
from ocl.robots.base import GripperFrame, MeshFile, RobotModel, RobotType, VisualPart
from ocl.robots.urdf import Urdf, load_urdf, mesh_vertices, pybullet_data_path, rpy_matrix
from ocl.scene import bounds
from ocl.scene.model import Box, Pose2D, Scene, SceneObject

if TYPE_CHECKING:
    from ocl.backend import Observation, PhysicsBackend

URDF_FILE = "franka_panda/panda.urdf"
"""The Panda's URDF inside ``pybullet_data``."""
ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
GRIPPER_LINK = "panda_grasptarget"
"""The link whose frame origin is G and whose z axis is the forward axis."""
HAND_LINK = "panda_hand"
COLLISION_LINKS = ("panda_link0", "panda_link1", "panda_link2", "panda_link3", "panda_link4",
                   "panda_link5", "panda_link6", "panda_link7", "panda_hand",
                   "panda_leftfinger", "panda_rightfinger")
SERVO_KP = 1.0e4
"""N m/rad: stiffness of each arm joint's servo on the integrated velocity command."""
SERVO_KV = 300.0
"""N m s/rad: its velocity gain. Both engines apply the same law — drive the joint velocity
toward ``u + (SERVO_KP / SERVO_KV) (q_ref − q)``, ``q_ref`` the integrated command, within
the URDF's effort limit: MuJoCo as an ``intvelocity`` servo (``SERVO_KP``) plus a velocity
feed-forward (``SERVO_KV``), PyBullet as the target of its velocity motors. Measured: with
the URDF's 0.1 kg m² link inertias the wrist's reflected inertia is about 0.4-0.8 kg m², the
explicit spring is stable at 5 ms steps, and this ratio (33 /s) makes the engines agree best
when a wrist motor saturates (10-20 gave up to 2x larger differences)."""
APPROACH_PITCH = 0.5
"""rad the approach's forward axis points below horizontal (see the module docstring)."""
# The joint limits are the URDF's (``<limit lower upper velocity>``); tests/test_panda.py
# checks them against the file. The default initial pose is the Panda's usual "ready" pose.
READY = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)
VELOCITY_LIMIT = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
"""rad/s of each arm joint."""
POSITION_LOWER = (-2.9671, -1.8326, -2.9671, -3.1416, -2.9671, -0.0873, -2.9671)
POSITION_UPPER = (2.9671, 1.8326, 2.9671, 0.0, 2.9671, 3.8223, 2.9671)
FINGER_TRAVEL = 0.04
"""m: each finger joint's range is [0, 0.04], so the gap is at most 0.08 m."""
FOOTPRINT_MARGIN = 0.01
"""m above the tallest object or wall up to which arm parts count for footprints."""


def panda_urdf() -> Urdf:
    """The cleaned Panda URDF (read once a process)."""
    return load_urdf(pybullet_data_path() / URDF_FILE)


def base_transform(base: tuple[float, float, float, float]) -> np.ndarray:
    """(4, 4) world pose of the robot's root link from ``(x, y, z, yaw)``."""
    x, y, z, yaw = base
    t = np.eye(4)
    t[:3, :3] = rpy_matrix((0.0, 0.0, yaw))
    t[:3, 3] = (x, y, z)
    return t


@functools.cache
def _link_points(link: str) -> np.ndarray:
    """(n, 4) homogeneous collision-mesh vertices of ``link`` in its link frame."""
    pts = []
    for c in panda_urdf().link(link).collisions:
        v = mesh_vertices(c.mesh) @ rpy_matrix(c.rpy).T + np.asarray(c.xyz)
        pts.append(v)
    v = np.concatenate(pts) if pts else np.zeros((0, 3))
    return np.hstack([v, np.ones((len(v), 1))])


class PandaModel(RobotModel):
    """The Franka Panda on a fixed base, seven joint-velocity controls."""

    type = "panda"
    goal_axes = (0, 1, 2)
    static_contact_links = COLLISION_LINKS
    gripper_parts = ("robot_panda_hand", "robot_panda_leftfinger", "robot_panda_rightfinger")

    def __init__(self, scene: Scene) -> None:
        super().__init__(scene)
        self.urdf = panda_urdf()
        self.base = base_transform(self.robot.base)
        self.lower = np.array(POSITION_LOWER)
        self.upper = np.array(POSITION_UPPER)

    @property
    def finger_position(self) -> float:
        """Each finger joint's held value (m): half the opening."""
        return self.robot.finger_opening / 2

    @property
    def grasp_half_width(self) -> float:
        return self.robot.finger_opening / 2

    @property
    def palm_offset(self) -> float:
        j = next(j for j in self.urdf.joints if j.child == GRIPPER_LINK)
        return float(np.linalg.norm(j.xyz))

    def link_frames(self, joints: np.ndarray) -> dict[str, np.ndarray]:
        """World frames (..., 4, 4) of every link at arm joints (..., 7) (URDF chain)."""
        joints = np.asarray(joints, dtype=float)
        values = {n: joints[..., i] for i, n in enumerate(ARM_JOINTS)}
        for n in FINGER_JOINTS:
            values[n] = np.full(joints.shape[:-1], self.finger_position)
        return self.urdf.link_frames(values, self.base)

    def frame_from_joints(self, joints: np.ndarray) -> GripperFrame:
        frames = self.link_frames(joints)
        g = frames[GRIPPER_LINK]
        return GripperFrame(g[..., :3, 3].copy(), g[..., :3, 2].copy(),
                            frames[HAND_LINK][..., :3, 3].copy())

    def metric_entries(self, obs: Observation) -> np.ndarray:
        return self.gripper_frame(obs).point

    # -- planning --------------------------------------------------------------------------

    def approach_rotation(self, point: np.ndarray, toward: np.ndarray,
                          current: np.ndarray | None = None) -> np.ndarray:
        """(3, 3) gripper axes approaching ``toward`` from ``point``: forward (z) heading
        from ``point`` toward ``toward``, :data:`APPROACH_PITCH` below horizontal; opening
        axis (y) horizontal, on the side of ``current``'s y (no half turn of the hand)."""
        heading = math.atan2(toward[1] - point[1], toward[0] - point[0])
        return self._rotation(heading, current)

    def _rotation(self, heading: float, current: np.ndarray | None) -> np.ndarray:
        c = math.cos(APPROACH_PITCH)
        z = np.array([c * math.cos(heading), c * math.sin(heading), -math.sin(APPROACH_PITCH)])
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
        """One box per link, around the link's collision-mesh vertices that lie between the
        shelf surface and :data:`FOOTPRINT_MARGIN` above the tallest object or wall, in the
        frame of the gripper's heading (the approach direction; links of a reaching arm
        line up with it, so these boxes hug them)."""
        scene = self.scene
        frames = self.link_frames(np.asarray(joints, dtype=float))
        axis = frames[GRIPPER_LINK][:3, 2]
        heading = math.atan2(axis[1], axis[0]) if np.hypot(axis[0], axis[1]) > 1e-6 else 0.0
        c, s = math.cos(heading), math.sin(heading)
        surface = scene.shelf.surface_z
        tallest = max([2 * o.shape.half_height for o in scene.objects]
                      + [scene.shelf.wall_height])
        out = []
        for link in COLLISION_LINKS:
            pts = (_link_points(link) @ frames[link].T)[:, :3]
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
        """One part per link with collision meshes (:data:`COLLISION_LINKS`), drawn with those
        meshes; the hand and the fingers are the gripper."""
        frames = self.link_frames(joints)
        out = []
        for link in COLLISION_LINKS:
            meshes = tuple(MeshFile(c.mesh, rpy_matrix(c.rpy), np.asarray(c.xyz))
                           for c in self.urdf.link(link).collisions)
            if not meshes:
                continue
            t = frames[link]
            out.append(VisualPart(link, t[:, :3, 3].copy(), matrix_quaternion(t[:, :3, :3]),
                                  gripper=f"robot_{link}" in (self.gripper_parts or ()),
                                  meshes=meshes))
        return out


# ------------------------------------------------------------------------------ scene fields


@dataclass(frozen=True)
class PandaParams:
    """The Panda's own scene fields: the fixed base's world pose ``(x, y, z, yaw)`` and the
    gap ``finger_opening`` (m) the fingers are held open at (each finger joint at half)."""

    base: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    finger_opening: float = 0.076


def _parse_params(d: dict[str, Any], f: Field) -> PandaParams:
    default = PandaParams()
    base: tuple[float, ...] = default.base
    if "base" in d:
        base = vector(d["base"], f / "base", 4, within=bounds.POSITION, unit="m")
        number(base[3], f / "base" / 3, within=bounds.ANGLE, unit="rad")
    opening = default.finger_opening
    if "finger_opening" in d:
        opening = number(d["finger_opening"], f / "finger_opening", positive=True)
        if opening > 2 * FINGER_TRAVEL:
            raise (f / "finger_opening").fail(
                f"a gap of at most {2 * FINGER_TRAVEL} m (each finger travels "
                f"{FINGER_TRAVEL} m)", opening)
    return PandaParams((base[0], base[1], base[2], base[3]), opening)


def _dump_params(params: PandaParams) -> dict[str, Any]:
    return {"base": list(params.base), "finger_opening": params.finger_opening}


ROBOT_TYPE = RobotType(
    name="panda", joint_names=ARM_JOINTS, initial=READY,
    velocity_lower=tuple(-v for v in VELOCITY_LIMIT), velocity_upper=VELOCITY_LIMIT,
    fields=("base", "finger_opening"), fields_hint="arms have 'base' and 'finger_opening'",
    parse_params=_parse_params, dump_params=_dump_params, model=PandaModel,
    position_lower=POSITION_LOWER, position_upper=POSITION_UPPER,
    velocity_limit=VELOCITY_LIMIT)
