"""The planar parallel-jaw gripper: its scene fields, geometry, mass, kinematics and model.

Joints are slide-x, slide-y (metres, world axes) and hinge-yaw (radians), so the joint
values are the gripper frame's world ``(x, y, yaw)`` and G, the forward axis and the palm
centre follow from them analytically, identically in every engine. Both engines build the
robot from its description (:meth:`PlanarGripperModel.description`): URDF generated from
the scene's gripper geometry (:func:`gripper_urdf`), a chain from the fixed ``world`` link
at the gripper's height through two massive, shapeless carriages (joints ``slide_x``,
``slide_y``, unlimited, within :data:`SLIDE_FORCE_LIMIT`) to the ``gripper`` link (palm and
two fingers as boxes, joint ``yaw`` within :data:`YAW_TORQUE_LIMIT`), driven by the gains
below; PyBullet's velocity motors hold the command itself (no integrated correction).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ocl.fields import Field, parse_flat, ranged, vector
from ocl.robots.base import ConformanceCase, GripperFrame, RobotModel, RobotType, VisualPart
from ocl.robots.description import RobotDescription, Servo, urdf_number
from ocl.robots.urdf import Urdf, parse_urdf
from ocl.scene import bounds
from ocl.scene.model import Box, Pose2D, Scene, SceneObject

if TYPE_CHECKING:
    from ocl.backend import Observation, PhysicsBackend


@dataclass(frozen=True)
class GripperGeometry:
    """The planar parallel-jaw gripper, in its own frame (x forward, z up).

    The palm is a box centred at the robot frame's origin; two fingers of ``finger_length``
    stick out forward from the palm's front face, ``opening`` apart (inner faces). The robot
    frame moves at height ``z`` (palm centre), ``clearance`` above the shelf surface at its
    lowest point. The gripper point G lies between the fingers, ``grasp_depth`` in front of
    the palm's front face; the forward axis is the frame's +x.
    """

    palm_half_extents: tuple[float, float, float] = (0.02, 0.07, 0.03)
    finger_length: float = 0.08
    finger_half_thickness: float = 0.008
    opening: float = 0.10
    mass: float = 1.0
    grasp_depth: float = 0.045
    clearance: float = 0.004

    @property
    def finger_offset_y(self) -> float:
        """|y| of each finger's centre line."""
        return self.opening / 2 + self.finger_half_thickness


@dataclass(frozen=True)
class PlanarParams:
    """The planar gripper's own scene fields (``robot.gripper``)."""

    gripper: GripperGeometry = dataclasses.field(default_factory=GripperGeometry)


CARRIAGE_MASS = 0.1
"""kg of each of the two massive-but-invisible carriages under the gripper link."""
CARRIAGE_INERTIA = (1e-4, 1e-4, 1e-4)
"""kg m² diagonal inertia of each carriage."""
SLIDE_FORCE_LIMIT = 200.0
"""N: most force the x and y joint drives may apply (PyBullet's maxForce, MuJoCo's forcerange)."""
YAW_TORQUE_LIMIT = 50.0
"""N m: most torque the yaw drive may apply."""
# MuJoCo's drives (PyBullet's velocity motors are hard constraints and need no gains): an
# integrated-velocity position servo plus a velocity feed-forward per joint, written here
# once for the MuJoCo backend and the MJCF exporter (docs/design.md, "Velocity control").
SLIDE_KP = 2.0e4
"""N/m stiffness of the x/y position servo on the integrated velocity command."""
SLIDE_KV = 300.0
"""N s/m feed-forward velocity gain of the x/y drives (≈ critical damping for 1.2 kg)."""
YAW_KP = 40.0
"""N m/rad stiffness of the yaw servo."""
YAW_KV = 0.8
"""N m s/rad yaw feed-forward gain."""
COLOR = (0.3, 0.3, 0.35, 1.0)
JOINTS = ("slide_x", "slide_y", "yaw")


@dataclass(frozen=True)
class LinkBox:
    """A box of a robot link, in the link frame: centre ``pos`` and ``half_extents``."""

    name: str
    pos: tuple[float, float, float]
    half_extents: tuple[float, float, float]


def gripper_boxes(g: GripperGeometry) -> tuple[LinkBox, ...]:
    """Palm, left finger, right finger, in the gripper frame (x forward, y left, z up)."""
    px, py, pz = g.palm_half_extents
    fl = g.finger_length / 2
    fy = g.finger_offset_y
    t = g.finger_half_thickness
    return (
        LinkBox("palm", (0.0, 0.0, 0.0), (px, py, pz)),
        LinkBox("finger_left", (px + fl, fy, 0.0), (fl, t, pz)),
        LinkBox("finger_right", (px + fl, -fy, 0.0), (fl, t, pz)),
    )


def gripper_mass_properties(g: GripperGeometry) -> tuple[float, np.ndarray, np.ndarray]:
    """``(mass, com (3,), inertia (3,))`` of the gripper link: mass ``g.mass`` spread over
    its boxes in proportion to volume; the inertia is the diagonal about the COM, in the
    gripper frame's axes (the boxes are axis-aligned and symmetric in y, so it is diagonal).
    """
    boxes = gripper_boxes(g)
    vols = np.array([8 * np.prod(b.half_extents) for b in boxes])
    masses = g.mass * vols / vols.sum()
    centres = np.array([b.pos for b in boxes])
    com = (masses[:, None] * centres).sum(axis=0) / g.mass
    inertia = np.zeros(3)
    for m, b, c in zip(masses, boxes, centres, strict=True):
        hx, hy, hz = b.half_extents
        own = m / 3 * np.array([hy**2 + hz**2, hx**2 + hz**2, hx**2 + hy**2])
        r = c - com
        inertia += own + m * (np.dot(r, r) - r**2)  # parallel-axis theorem, diagonal part
    return g.mass, com, inertia


def gripper_height(scene: Scene) -> float:
    """World z of the gripper frame: the palm's lowest face is ``clearance`` above the shelf."""
    g = scene.robot.gripper
    return scene.shelf.surface_z + g.clearance + g.palm_half_extents[2]


def gripper_point_offset(g: GripperGeometry) -> float:
    """x of the gripper point G in the gripper frame: ``grasp_depth`` past the palm's front."""
    return g.palm_half_extents[0] + g.grasp_depth


def gripper_point(scene: Scene, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gripper point G and forward unit axis, world frame, from joint values.

    joints: (..., 3) planar-gripper joint values (x, y, yaw)
    returns: G (..., 3), forward (..., 3)
    """
    joints = np.asarray(joints, dtype=float)
    x, y, yaw = joints[..., 0], joints[..., 1], joints[..., 2]
    off = gripper_point_offset(scene.robot.gripper)
    c, s = np.cos(yaw), np.sin(yaw)
    z = np.full_like(x, gripper_height(scene))
    g = np.stack([x + off * c, y + off * s, z], axis=-1)
    forward = np.stack([c, s, np.zeros_like(c)], axis=-1)
    return g, forward


def gripper_footprint(scene: Scene, joints: np.ndarray) -> list[np.ndarray]:
    """World x-y corners (4, 2) of each gripper box at ``joints`` (3,), for figures and
    overlap checks."""
    x, y, yaw = (float(v) for v in joints)
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    out = []
    for b in gripper_boxes(scene.robot.gripper):
        hx, hy = b.half_extents[:2]
        corners = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]]) + b.pos[:2]
        out.append(corners @ rot.T + [x, y])
    return out


def approach_candidate(scene: Scene, obs: Observation, point: np.ndarray,
                       horizon: int) -> np.ndarray:
    """Constant joint velocities that drive the gripper straight to G on ``point``, facing
    it from where the gripper stands, over ``horizon`` control steps, clipped to the
    velocity bounds. (N, 3)."""
    q0 = np.asarray(obs.joints, dtype=float)
    o = np.asarray(point, dtype=float)
    heading = math.atan2(o[1] - q0[1], o[0] - q0[0])
    off = gripper_point_offset(scene.robot.gripper)
    goal = np.array([o[0] - off * math.cos(heading), o[1] - off * math.sin(heading), heading])
    delta = goal - q0
    delta[2] = math.remainder(delta[2], 2 * math.pi)
    u = delta / (horizon * scene.task.dt)
    u = np.clip(u, scene.robot.velocity_lower, scene.robot.velocity_upper)
    return np.tile(u, (horizon, 1))


def gripper_footprint_objects(scene: Scene, joints: np.ndarray) -> list[SceneObject]:
    """The gripper's boxes at ``joints`` (3,) as footprints, for overlap checks."""
    x, y, yaw = (float(v) for v in joints[:3])
    c, s = math.cos(yaw), math.sin(yaw)
    out = []
    for b in gripper_boxes(scene.robot.gripper):
        cx, cy = x + c * b.pos[0] - s * b.pos[1], y + s * b.pos[0] + c * b.pos[1]
        out.append(SceneObject(f"robot_{b.name}", Box(b.half_extents), Pose2D(cx, cy, yaw)))
    return out


@functools.cache
def gripper_urdf(g: GripperGeometry) -> Urdf:
    """The planar gripper of geometry ``g`` as URDF (see the module docstring): the
    carriages' inertials at their frames, the gripper link's at the centre of mass of its
    boxes (:func:`gripper_mass_properties`), every number written to read back exactly."""
    n = urdf_number

    def triple(v: tuple[float, ...] | list[float] | np.ndarray) -> str:
        return " ".join(n(float(x)) for x in v)

    def inertial(mass: float, com: tuple[float, ...] | np.ndarray, diag: tuple[float, ...]
                 | np.ndarray) -> str:
        ixx, iyy, izz = (n(float(x)) for x in diag)
        return (f'<inertial><origin xyz="{triple(com)}"/><mass value="{n(mass)}"/>'
                f'<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/>'
                f'</inertial>')

    def joint(name: str, kind: str, parent: str, child: str, axis: str, effort: float,
              velocity: float) -> str:
        return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
                f'<child link="{child}"/><axis xyz="{axis}"/>'
                f'<limit effort="{n(effort)}" velocity="{n(velocity)}"/></joint>')

    mass, com, diag = gripper_mass_properties(g)
    boxes = "".join(f'<collision name="{b.name}"><origin xyz="{triple(b.pos)}"/><geometry>'
                    f'<box size="{triple([2 * h for h in b.half_extents])}"/></geometry>'
                    f'</collision>' for b in gripper_boxes(g))
    carriage = inertial(CARRIAGE_MASS, (0.0, 0.0, 0.0), CARRIAGE_INERTIA)
    vx, vy, vyaw = bounds.PLANAR_VELOCITY_LIMIT
    return parse_urdf(
        f'<robot name="planar_gripper"><link name="world"/>'
        f'<link name="carriage_x">{carriage}</link><link name="carriage_y">{carriage}</link>'
        f'<link name="gripper">{inertial(mass, com, diag)}{boxes}</link>'
        + joint("slide_x", "prismatic", "world", "carriage_x", "1 0 0", SLIDE_FORCE_LIMIT, vx)
        + joint("slide_y", "prismatic", "carriage_x", "carriage_y", "0 1 0",
                SLIDE_FORCE_LIMIT, vy)
        + joint("yaw", "continuous", "carriage_y", "gripper", "0 0 1", YAW_TORQUE_LIMIT, vyaw)
        + "</robot>")


class PlanarGripperModel(RobotModel):
    """The parallel-jaw gripper moving at a fixed height (slide-x, slide-y, hinge-yaw)."""

    type = "planar_gripper"
    goal_axes = (0, 1)  # the gripper moves in a plane: r_GO and φ are measured in x-y

    def description(self) -> RobotDescription:
        """:func:`gripper_urdf` at the gripper's height; G ``grasp_depth`` in front of the
        palm on the gripper link's x axis, the forward axis; the carriages' subtree counts
        for static contact (palm and fingers: the carriages have no shape)."""
        g = self.robot.gripper
        return RobotDescription(
            urdf=gripper_urdf(g), joints=JOINTS,
            servo=Servo((SLIDE_KP, SLIDE_KP, YAW_KP), (SLIDE_KV, SLIDE_KV, YAW_KV),
                        integrated=False),
            gripper_link="gripper", gripper_offset=(gripper_point_offset(g), 0.0, 0.0),
            forward=(1.0, 0.0, 0.0), base=(0.0, 0.0, gripper_height(self.scene), 0.0),
            contact_root="carriage_x", color=COLOR)

    def reach_start(self) -> tuple[float, float]:
        """The finger tips' x-y at the initial joints (the palm sweeps what lies beyond)."""
        g = self.robot.gripper
        x0, y0, yaw0 = self.robot.initial[:3]
        reach = g.palm_half_extents[0] + g.finger_length
        return (x0 + reach * math.cos(yaw0), y0 + reach * math.sin(yaw0))

    def drawing_x_min(self) -> float:
        return float(self.robot.initial[0]) - 0.08

    def frame_from_joints(self, joints: np.ndarray) -> GripperFrame:
        joints = np.asarray(joints, dtype=float)
        g, forward = gripper_point(self.scene, joints)
        palm = np.stack([joints[..., 0], joints[..., 1],
                         np.full(joints.shape[:-1], gripper_height(self.scene))], axis=-1)
        return GripperFrame(g, forward, palm)

    def gripper_frame(self, obs: Observation) -> GripperFrame:
        return self.frame_from_joints(obs.joints)

    @property
    def palm_offset(self) -> float:
        return gripper_point_offset(self.robot.gripper)

    @property
    def grasp_half_width(self) -> float:
        return self.robot.gripper.opening / 2

    def approach_candidate(self, backend: PhysicsBackend, obs: Observation,
                           point: np.ndarray, horizon: int) -> np.ndarray:
        return approach_candidate(self.scene, obs, point, horizon)

    def pose_joints(self, backend: PhysicsBackend, joints: np.ndarray, point: np.ndarray,
                    heading: np.ndarray) -> np.ndarray:
        yaw = math.atan2(float(heading[1]), float(heading[0]))
        yaw = float(joints[2]) + math.remainder(yaw - float(joints[2]), 2 * math.pi)
        off = gripper_point_offset(self.robot.gripper)
        return np.array([point[0] - off * math.cos(yaw), point[1] - off * math.sin(yaw), yaw])

    def footprint(self, joints: np.ndarray) -> list[SceneObject]:
        return gripper_footprint_objects(self.scene, joints)

    def visual_parts(self, joints: np.ndarray) -> list[VisualPart]:
        """Palm and fingers, each a box turned by the yaw joint at the gripper's height."""
        joints = np.asarray(joints, dtype=float)
        z = gripper_height(self.scene)
        x, y, yaw = joints[:, 0], joints[:, 1], joints[:, 2]
        c, s = np.cos(yaw), np.sin(yaw)
        quat = np.zeros((*yaw.shape, 4))
        quat[..., 0] = np.cos(yaw / 2)
        quat[..., 3] = np.sin(yaw / 2)
        out = []
        for b in gripper_boxes(self.robot.gripper):
            px, py, pz = b.pos
            pos = np.stack([x + c * px - s * py, y + s * px + c * py, np.full_like(x, z + pz)],
                           -1)
            out.append(VisualPart(b.name, pos, quat, gripper=True, half_extents=b.half_extents))
        return out


# ------------------------------------------------------------------------------ scene fields


def _parse_params(d: dict[str, Any], f: Field) -> PlanarParams:
    size = ranged(bounds.GRIPPER_SIZE, "m")
    offset = ranged(bounds.GRIPPER_OFFSET, "m")
    gripper = parse_flat(GripperGeometry, d.get("gripper"), f / "gripper", {
        "palm_half_extents": lambda v, f: vector(v, f, 3, within=bounds.GRIPPER_SIZE,
                                                 unit="m"),
        "finger_length": size, "finger_half_thickness": ranged(bounds.FINGER_THICKNESS, "m"),
        "opening": size, "mass": ranged(bounds.MASS, "kg"), "grasp_depth": offset,
        "clearance": offset,
    })
    return PlanarParams(gripper)


def _dump_params(params: PlanarParams) -> dict[str, Any]:
    g = dataclasses.asdict(params.gripper)
    return {"gripper": {k: list(v) if isinstance(v, tuple) else v for k, v in g.items()}}


def place(x_min: float, y: float, surface_z: float) -> dict[str, Any]:
    """The gripper frame (the palm's centre) 6 cm before the shelf's front edge, in line
    with ``y``, facing into the shelf (with the default geometry the finger tips are then
    4 cm inside the front edge)."""
    return {"initial": [x_min - 0.06, y, 0.0]}


CONFORMANCE = ConformanceCase(
    free=((0.2, 0.1, 0.8), (0.2, -0.1, -0.4), (0.1, 0.0, 0.0)),
    push=(0.15, 0.0), wall=(0.2, 0.32, 0.0), initial=(-0.12, 0.0, 0.0),
    frame_span=((-0.05, -0.05, -math.pi), (0.05, 0.05, math.pi)),
    tolerances={"gripper_frame": (
        1e-6, "the engines' G and forward axis (MuJoCo: a site; PyBullet: the gripper link's "
              "frame) equal the analytic x, y, yaw kinematics (MuJoCo to 1e-16; PyBullet to "
              "2e-7: its link transforms pass through single-precision quaternions)")})
"""The small shelf, a box ahead of the gripper, the left wall to drive into."""

ROBOT_TYPE = RobotType(
    name="planar_gripper", joint_names=JOINTS,
    initial=(-0.12, 0.0, 0.0), velocity_lower=(-0.5, -0.5, -math.pi),
    velocity_upper=(0.5, 0.5, math.pi), fields=("gripper",),
    velocity_limit=bounds.PLANAR_VELOCITY_LIMIT,
    fields_hint="the planar gripper has 'gripper'", parse_params=_parse_params,
    dump_params=_dump_params, model=PlanarGripperModel,
    summary="the paper's planar parallel-jaw gripper (slide x, slide y, yaw; palm and "
            "fingers from the scene's gripper fields)",
    scene="default", place=place, retreat="initial", conformance=CONFORMANCE)
