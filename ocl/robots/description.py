"""A robot as the engines build it: its URDF and what the URDF cannot say.

A robot type's model gives one :class:`RobotDescription` per scene
(:meth:`ocl.robots.base.RobotModel.description`): the URDF (a file, or text generated from
the type's scene fields, as the planar gripper's palm and fingers are), which joints are
driven and in which order, which are held at fixed values, the drive (:class:`Servo`), where
the gripper point G and the forward axis are, the root of the links that count for static
contact, the surface friction, the colour, and whether the drives carry the arm's weight.
One generic builder per engine reads it (``backends/_mujoco_robot.py``,
``backends/_pybullet_robot.py``); no engine module knows any robot type. What each engine
makes of each part, and why: ``docs/design.md``, "Robots: one description, two engines".

Conventions the builders rely on, checked when a description is made:

- the driven joints (:attr:`RobotDescription.joints`, the robot type's joint order) move
  (revolute, continuous or prismatic) and come first in the URDF's tree order, so that
  they lead MuJoCo's ``qpos``;
- held joints move and are not driven, and every moving joint is driven or held (the
  state holds exactly these); ``<mimic>`` tags are not modelled (hold the joint);
- inertias are diagonal in their inertial frame (PyBullet takes only principal moments);
- no joint has ``<dynamics friction>`` (PyBullet has no joint friction; MuJoCo would model
  it, and the engines would differ).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ocl.errors import SceneError
from ocl.robots.urdf import Urdf


@dataclass(frozen=True)
class Servo:
    """The drive of the driven joints, one law for both engines.

    Each joint's command is a velocity ``u``. MuJoCo drives it with an integrated-velocity
    position servo of stiffness ``kp`` plus a velocity feed-forward of gain ``kv``: the force
    ``kv (u + (kp / kv)(q_ref − q) − q̇)``, ``q_ref`` the integrated command, within
    ``effort`` (N or N m; default: the URDF's ``<limit effort>``). PyBullet's velocity motor
    (a hard constraint) gets the same effort limit and, when ``integrated``, the target
    ``u + (kp / kv)(q_ref − q)`` every physics step, so that it wins back what a saturated
    motor lost, as MuJoCo's servo does; otherwise the target ``u``, set once per control
    step (the planar gripper's drives never saturate).
    """

    kp: tuple[float, ...]
    kv: tuple[float, ...]
    effort: tuple[float, ...] | None = None
    integrated: bool = True


@dataclass(frozen=True, eq=False)
class RobotDescription:
    """Everything both engines need to build and drive one robot (see the module).

    ``base``: the root link's world pose ``(x, y, z, yaw)``; ``gripper_link``,
    ``gripper_offset`` (m, link frame) and ``forward`` (a unit axis in the link frame): G
    and the forward axis; ``held``: ``(joint, value)`` pairs; ``contact_root``: the link
    whose subtree is every link that counts for static contact (default: the URDF's root;
    a root named ``world`` is the world itself, as MuJoCo reads it, so such a robot names
    its first moving link); ``friction``: the links' sliding friction (1, so that an
    object's own coefficient governs: ``docs/design.md``, "Friction combination");
    ``gravity_compensation``: the drives carry the links' weight (MuJoCo: ``gravcomp`` and
    ``actuatorgravcomp``; PyBullet's velocity motors hold the arm anyway).
    """

    urdf: Urdf
    joints: tuple[str, ...]
    servo: Servo
    gripper_link: str
    gripper_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    forward: tuple[float, float, float] = (0.0, 0.0, 1.0)
    base: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    held: tuple[tuple[str, float], ...] = ()
    contact_root: str = ""
    friction: float = 1.0
    color: tuple[float, float, float, float] = (0.85, 0.85, 0.88, 1.0)
    gravity_compensation: bool = False

    def __post_init__(self) -> None:
        u = self.urdf
        where = f"robot description {u.name!r} ({u.path})"

        def fail(what: str) -> SceneError:
            return SceneError(f"{where}: {what}")

        moving = [j.name for j in u.joints if j.moves]
        n = len(self.joints)
        if not n or moving[:n] != list(self.joints):
            raise fail(f"the driven joints {list(self.joints)} must be the first moving joints "
                       f"of the tree, in order (its moving joints: {moving})")
        for name, _ in self.held:
            if name not in moving or name in self.joints:
                raise fail(f"held joint {name!r} is not a moving joint that is not driven")
        free = [j for j in moving if j not in self.joints and j not in self.held_values]
        if free:
            raise fail(f"joints {free} are neither driven nor held (the state would not hold "
                       f"them)")
        for j in u.joints:
            if j.friction != 0.0:
                raise fail(f"joint {j.name!r} has <dynamics friction>, which PyBullet cannot "
                           f"model")
        for link in u.links:
            if any(v != 0 for v in link.inertial.inertia[3:]):
                raise fail(f"link {link.name!r} has products of inertia; give its inertia in "
                           f"its principal frame (the inertial origin's rpy)")
        u.link(self.gripper_link)
        u.link(self.root_link)
        if self.root_link == "world":
            raise fail("a root link named 'world' is the world itself (MuJoCo reads it so): "
                       "name the link whose subtree is the robot as contact_root")
        if len(self.servo.kp) != n or len(self.servo.kv) != n or (
                self.servo.effort is not None and len(self.servo.effort) != n):
            raise fail(f"the servo needs one kp, kv (and effort) per driven joint ({n})")
        if not all(v > 0 for v in (*self.servo.kp, *self.servo.kv, *self.efforts)):
            raise fail("servo gains and effort limits must be positive (a joint without "
                       "<limit effort> needs Servo.effort)")
        if abs(float(np.linalg.norm(self.forward)) - 1.0) > 1e-9:
            raise fail(f"the forward axis {self.forward} is not a unit vector")

    @property
    def efforts(self) -> tuple[float, ...]:
        """N or N m: each driven joint's effort limit."""
        if self.servo.effort is not None:
            return self.servo.effort
        return tuple(self.urdf.joint(j).effort for j in self.joints)

    @property
    def root_link(self) -> str:
        """The link whose subtree counts for static contact."""
        return self.contact_root or self.urdf.root

    @property
    def held_values(self) -> dict[str, float]:
        return dict(self.held)

    @property
    def collision_links(self) -> tuple[str, ...]:
        """The links with collision shapes, in file order."""
        return tuple(k.name for k in self.urdf.links if k.collisions)

    def site_quaternion(self) -> tuple[float, float, float, float]:
        """(w, x, y, z) turning the link frame's z onto :attr:`forward`: the frame of G,
        whose z is the forward axis (MuJoCo's site; the rotation gripper kinematics give)."""
        z = np.array([0.0, 0.0, 1.0])
        f = np.asarray(self.forward, dtype=float)
        axis = np.cross(z, f)
        s = float(np.linalg.norm(axis))
        angle = float(np.arctan2(s, float(z @ f)))
        if s == 0.0:
            if angle == 0.0:
                return (1.0, 0.0, 0.0, 0.0)
            axis, s = np.array([1.0, 0.0, 0.0]), 1.0  # forward is -z: half a turn about x
        k = axis / s
        c, h = float(np.cos(angle / 2)), float(np.sin(angle / 2))
        return (c, float(h * k[0]), float(h * k[1]), float(h * k[2]))

    def site_rotation(self) -> np.ndarray:
        """(3, 3) the rotation of :meth:`site_quaternion`."""
        w, x, y, z = self.site_quaternion()
        return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def urdf_number(v: float) -> str:
    """A number for generated URDF text, written so that it reads back exactly."""
    if not math.isfinite(v):
        raise ValueError(f"not a finite number: {v}")
    return repr(float(v))
