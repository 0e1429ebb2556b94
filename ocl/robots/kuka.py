"""The KUKA LBR iiwa: its scene fields, its description and its model.

The arm is ``pybullet_data/kuka_iiwa/model.urdf`` (shipped with PyBullet: seven revolute
joints with 300 N m effort limits and 0.5 N m s/rad joint damping, STL collision meshes, no
gripper), cleaned once (:mod:`ocl.robots.urdf`). Its description is that file, the seven
joints driven by the Panda's servo law (:data:`SERVO_KP`, :data:`SERVO_KV`, PyBullet
tracking the integrated command), the drives carrying the arm's weight, the base fixed at
the scene's ``robot.base = (x, y, z, yaw)``; everything else is
:class:`~ocl.robots.urdf_model.UrdfModel`'s:

- G, with no gripper to hold it: a tool point on link 7's axis, :data:`TOOL` in front of
  the flange (the face of link 7, :data:`FLANGE` along its z from the joint-7 frame, where
  a tool would be mounted): the point a short tool (a suction cup, a pusher) would put on
  an object. The forward axis is link 7's z; φ is measured from the flange centre. At a
  reach's goal, G on a target's centre, the flange stands :data:`TOOL` from it, just off a
  3 cm-radius target's surface, so the pre-grasp pose can be reached without pushing the
  target away; pushing, the flange meets an object half its radius before G passes its
  centre, as the push task's candidates expect of a gripper's palm.
- Approach: pitched :data:`APPROACH_PITCH` below horizontal, as the Panda (the wrist, link
  6's housing 16 cm behind G, then rides above the surface rather than into it).
- Static contact: every link (``link_0``-``link_7``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ocl.fields import Field, number, vector
from ocl.robots.base import ConformanceCase, RobotType
from ocl.robots.description import RobotDescription, Servo
from ocl.robots.urdf import Urdf, load_urdf, pybullet_data_path
from ocl.robots.urdf_model import UrdfModel
from ocl.scene import bounds

URDF_FILE = "kuka_iiwa/model.urdf"
"""The KUKA's URDF inside ``pybullet_data``."""
JOINTS = tuple(f"lbr_iiwa_joint_{i}" for i in range(1, 8))
GRIPPER_LINK = "lbr_iiwa_link_7"
FLANGE = 0.045
"""m along link 7's z from its frame to the flange face (the top of ``link_7.stl``)."""
TOOL = 0.035
"""m from the flange face forward to G, the tool point."""
SERVO_KP = 1.0e4
"""N m/rad: each joint's servo stiffness on the integrated command (the Panda's)."""
SERVO_KV = 300.0
"""N m s/rad: its velocity gain; the ratio (33 /s) keeps the explicit spring stable at 5 ms
steps on link 7's 0.001 kg m² (``docs/design.md``, "Velocity control")."""
APPROACH_PITCH = 0.5
"""rad the approach's forward axis points below horizontal."""
COLOR = (0.95, 0.5, 0.15, 1.0)
# The joint limits are the URDF's (tests/test_kuka.py checks them against the file).
POSITION_LIMIT = (2.96705972839, 2.09439510239, 2.96705972839, 2.09439510239,
                  2.96705972839, 2.09439510239, 3.05432619099)
VELOCITY_LIMIT = (10.0,) * 7
"""rad/s of each joint (the URDF's)."""
READY = (0.0, -0.4051, 0.0, -1.6152, 0.0, 0.8608, 0.0)
"""The default initial joints (``kuka_shelf``'s): with the base where :func:`place` puts it,
G above the shelf's front edge 6 cm over the surface, pitched :data:`APPROACH_PITCH` down,
facing into the shelf: the inverse kinematics of that pose from a seed in the arm's
vertical plane (joints 1, 3, 5, 7 at 0), each joint at least 14% of its range from its
limits (the elbow, joint 4, is the nearest)."""


def kuka_urdf() -> Urdf:
    """The cleaned KUKA URDF (read once a process)."""
    return load_urdf(pybullet_data_path() / URDF_FILE)


class KukaModel(UrdfModel):
    """The KUKA LBR iiwa on a fixed base, seven joint-velocity controls, G at a tool point."""

    type = "kuka_iiwa"
    approach_pitch = APPROACH_PITCH
    palm_distance = TOOL
    gripper_links = (GRIPPER_LINK,)

    def description(self) -> RobotDescription:
        """The URDF; every joint driven; G :data:`TOOL` in front of the flange on link 7's
        axis; gravity carried by the drives."""
        return RobotDescription(
            urdf=kuka_urdf(), joints=JOINTS,
            servo=Servo((SERVO_KP,) * len(JOINTS), (SERVO_KV,) * len(JOINTS)),
            gripper_link=GRIPPER_LINK, gripper_offset=(0.0, 0.0, FLANGE + TOOL),
            base=self.robot.base, color=COLOR, gravity_compensation=True)

    @property
    def grasp_half_width(self) -> float:
        """m: the flange's radius (what lies within it between the flange and G is in the
        tool's way)."""
        return 0.05


# ------------------------------------------------------------------------------ scene fields


@dataclass(frozen=True)
class KukaParams:
    """The KUKA's own scene field: the fixed base's world pose ``(x, y, z, yaw)``."""

    base: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)


def _parse_params(d: dict[str, Any], f: Field) -> KukaParams:
    if "base" not in d:
        return KukaParams()
    base = vector(d["base"], f / "base", 4, within=bounds.POSITION, unit="m")
    number(base[3], f / "base" / 3, within=bounds.ANGLE, unit="rad")
    return KukaParams((base[0], base[1], base[2], base[3]))


def _dump_params(params: KukaParams) -> dict[str, Any]:
    return {"base": list(params.base)}


def place(x_min: float, y: float, surface_z: float) -> dict[str, Any]:
    """The base 0.35 m before the shelf's front edge and 0.75 m below its surface, facing +x
    (``kuka_shelf``'s: from there :data:`READY` puts G above the front edge at a target's
    pre-grasp height, and every pre-grasp at 50-75% of a 0.5 m deep shelf within 0.16 m of
    the base's line is reachable; 0.5 m before and below, as the Panda stands, the elbow
    would start 7° from its limit and the back corners would be out of reach)."""
    return {"base": [x_min - 0.35, y, surface_z - 0.75, 0.0]}


CONFORMANCE = ConformanceCase(
    # Backs the tool out of the shelf and swings it about, no joint faster than 0.4 rad/s,
    # consecutive controls at most 0.5 rad/s apart.
    free=((0.2, -0.3, 0.2, -0.3, 0.3, -0.2, 0.4),
          (0.3, -0.3, 0.0, -0.4, 0.4, -0.3, 0.3),
          (-0.1, -0.2, -0.3, 0.1, -0.1, 0.2, -0.1),
          (-0.3, 0.1, -0.2, 0.3, -0.4, 0.2, -0.3),
          (0.1, 0.2, 0.2, 0.1, 0.1, -0.2, 0.2)),
    push=(0.1, 0.0), wall=(0.1, 0.0, -0.08), scene="kuka_shelf")
"""The arm in ``kuka_shelf``, a box in front of the flange, the wall under the surface."""

ROBOT_TYPE = RobotType(
    name="kuka_iiwa", joint_names=JOINTS, initial=READY,
    velocity_lower=tuple(-v for v in VELOCITY_LIMIT), velocity_upper=VELOCITY_LIMIT,
    fields=("base",), fields_hint="the KUKA has 'base'", parse_params=_parse_params,
    dump_params=_dump_params, model=KukaModel,
    position_lower=tuple(-v for v in POSITION_LIMIT), position_upper=POSITION_LIMIT,
    velocity_limit=VELOCITY_LIMIT,
    summary="the KUKA LBR iiwa of pybullet_data (7 joints, no gripper: G at a tool point "
            "3.5 cm in front of the flange)",
    scene="kuka_shelf", place=place, retreat="base", conformance=CONFORMANCE)
