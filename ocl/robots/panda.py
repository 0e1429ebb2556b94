"""The Franka Panda: its scene fields, URDF kinematics, footprint and an inverse-kinematics
initial candidate.

The arm is ``pybullet_data/franka_panda/panda.urdf`` (shipped with PyBullet), cleaned once
(:mod:`ocl.robots.urdf`); its description (:meth:`PandaModel.description`) is that file, the
seven arm joints driven by the servo law below, the two finger joints held at half the
scene's ``finger_opening`` each, the drives carrying the arm's weight, and the base fixed at
the scene's ``robot.base = (x, y, z, yaw)``. Everything else is :class:`~ocl.robots.
urdf_model.UrdfModel`'s, configured here:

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

from dataclasses import dataclass
from typing import Any

import numpy as np

from ocl.fields import Field, number, vector
from ocl.robots.base import ConformanceCase, RobotType
from ocl.robots.description import RobotDescription, Servo
from ocl.robots.urdf import Urdf, load_urdf, pybullet_data_path
from ocl.robots.urdf_model import UrdfModel
from ocl.scene import bounds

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
the URDF's effort limit (:class:`~ocl.robots.description.Servo`). Measured: with the URDF's
0.1 kg m² link inertias the wrist's reflected inertia is about 0.4-0.8 kg m², the explicit
spring is stable at 5 ms steps, and this ratio (33 /s) makes the engines agree best when a
wrist motor saturates (10-20 gave up to 2x larger differences)."""
APPROACH_PITCH = 0.5
"""rad the approach's forward axis points below horizontal (see the module docstring)."""
COLOR = (0.85, 0.85, 0.88, 1.0)
# The joint limits are the URDF's (``<limit lower upper velocity>``); tests/test_panda.py
# checks them against the file. The default initial pose is the Panda's usual "ready" pose.
READY = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)
VELOCITY_LIMIT = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
"""rad/s of each arm joint."""
POSITION_LOWER = (-2.9671, -1.8326, -2.9671, -3.1416, -2.9671, -0.0873, -2.9671)
POSITION_UPPER = (2.9671, 1.8326, 2.9671, 0.0, 2.9671, 3.8223, 2.9671)
FINGER_TRAVEL = 0.04
"""m: each finger joint's range is [0, 0.04], so the gap is at most 0.08 m."""


def panda_urdf() -> Urdf:
    """The cleaned Panda URDF (read once a process)."""
    return load_urdf(pybullet_data_path() / URDF_FILE)


class PandaModel(UrdfModel):
    """The Franka Panda on a fixed base, seven joint-velocity controls."""

    type = "panda"
    approach_pitch = APPROACH_PITCH
    palm_link = HAND_LINK
    gripper_links = (HAND_LINK, "panda_leftfinger", "panda_rightfinger")

    def description(self) -> RobotDescription:
        """The URDF; the arm joints driven (:data:`SERVO_KP`, :data:`SERVO_KV`, the URDF's
        efforts, PyBullet tracking the integrated command); the fingers held at half the
        opening; G at ``panda_grasptarget``; gravity carried by the drives."""
        w = self.robot.finger_opening / 2
        return RobotDescription(
            urdf=panda_urdf(), joints=ARM_JOINTS,
            servo=Servo((SERVO_KP,) * len(ARM_JOINTS), (SERVO_KV,) * len(ARM_JOINTS)),
            gripper_link=GRIPPER_LINK, base=self.robot.base,
            held=tuple((f, w) for f in FINGER_JOINTS), color=COLOR,
            gravity_compensation=True)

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


def place(x_min: float, y: float, surface_z: float) -> dict[str, Any]:
    """The base 0.5 m before the shelf's front edge and 0.5 m below its surface, facing +x
    (``panda_shelf``'s: from there ``panda_shelf``'s initial joints put G above the front
    edge at a target's pre-grasp height)."""
    return {"base": [x_min - 0.5, y, surface_z - 0.5, 0.0]}


CONFORMANCE = ConformanceCase(
    # Lifts the hand back out of the shelf and swings it about: G moves 7-10 cm, no joint
    # faster than 0.4 rad/s, consecutive controls at most 0.5 rad/s apart.
    free=((0.2, -0.4, 0.2, -0.3, 0.3, -0.2, 0.4),
          (0.3, -0.3, 0.0, -0.4, 0.4, -0.3, 0.3),
          (-0.1, -0.2, -0.3, 0.1, -0.1, 0.2, -0.1),
          (-0.3, 0.1, -0.2, 0.3, -0.4, 0.2, -0.3),
          (0.1, 0.2, 0.2, 0.1, 0.1, -0.2, 0.2)),
    push=(0.1, 0.0), wall=(0.1, 0.0, -0.08), scene="panda_shelf",
    tolerances={
        "gripper_frame": (1e-6, "the engines' G and forward axis equal the URDF chain "
                                "computed in numpy; MuJoCo agrees to 1e-15, PyBullet to "
                                "~1e-8 (it composes the URDF's rpy in single-precision "
                                "quaternions)"),
        "velocity_tracking": (2e-3, "G follows the forward kinematics of the integrated "
                                    "joint-velocity command within 2 mm in free space "
                                    "(measured: < 0.1 mm in both engines) when consecutive "
                                    "controls differ by at most ~0.5 rad/s; larger steps "
                                    "saturate the URDF's 12 N m wrist motors on its 0.1 kg m² "
                                    "links"),
    })
"""The arm in ``panda_shelf``, a box in front of the hand, the wall under the surface."""

ROBOT_TYPE = RobotType(
    name="panda", joint_names=ARM_JOINTS, initial=READY,
    velocity_lower=tuple(-v for v in VELOCITY_LIMIT), velocity_upper=VELOCITY_LIMIT,
    fields=("base", "finger_opening"), fields_hint="the Panda has 'base' and 'finger_opening'",
    parse_params=_parse_params, dump_params=_dump_params, model=PandaModel,
    position_lower=POSITION_LOWER, position_upper=POSITION_UPPER,
    velocity_limit=VELOCITY_LIMIT,
    summary="the Franka Panda of pybullet_data (7 joints, fingers held open)",
    scene="panda_shelf", place=place, retreat="base", conformance=CONFORMANCE)
