"""Any robot in MuJoCo, built from its description (:class:`MuJoCoRobot`).

The robot's :class:`~ocl.robots.description.RobotDescription` (``docs/design.md``, "Robots:
one description, two engines") is all this module reads; it knows no robot type. The
backend (:class:`~ocl.backends.mujoco.MuJoCoBackend`) and the MJCF exporter
(:mod:`ocl.mjcf.export`) build with it, so the exported robot is the simulated one.

How the description becomes MuJoCo:

- The cleaned URDF (:meth:`ocl.robots.urdf.Urdf.text`: absolute mesh paths, no visuals, no
  PyBullet contact blocks, massless links without inertia) is read by MuJoCo's own URDF
  parser (``MjSpec.from_string``) with ``fusestatic`` off, so that links on fixed joints keep
  their bodies (the Panda's hand and ``panda_grasptarget``), and attached under a frame at
  the description's base pose with the prefix :data:`PREFIX`. Mesh geoms collide as their
  convex hulls, as PyBullet's URDF meshes do. A root link named ``world`` is the world.
- A diagonal inertia keeps its inertial frame: MuJoCo's parser gives it as a full tensor,
  which compilation would diagonalise again, sorting the moments and turning the frame
  (the tensor is the same; the compiled numbers and PyBullet's principal moments would not
  be). URDF ``<mimic>`` couplings are dropped (the description holds such joints instead).
- It is built right after the static body, before any object, so its driven joints (the
  robot type's joint order, first in the tree) are the first ``n`` entries of ``qpos`` and
  ``qvel``, and its actuators are the scene's first ``2 n``: ``n`` ``intvelocity`` servos
  (gain ``kp``; their activations, the integrated commands, are the first ``n`` of ``act``),
  then ``n`` ``velocity`` feed-forwards (gain ``kv``), both on the joint-velocity command,
  the joint's actuator force limited to its effort (``docs/design.md``, "Velocity control").
- Gravity compensation (when the description asks): ``gravcomp = 1`` on every robot body
  and ``actuatorgravcomp`` on each driven joint, so the drives deliver it within their
  effort limits, as PyBullet's velocity motors hold an arm up.
- Held joints are each held at their value by a joint equality constraint.
- Geoms: the description's friction (sliding; MuJoCo's torsional and rolling defaults) and
  colour, ``condim`` 3; a robot of several links with shapes does not collide with itself
  (PyBullet's URDF default): ``contype = 2, conaffinity = 1``, which still meets every
  other geom (``contype = 1``).
- A site named ``site`` at G whose z axis is the forward axis: the backend's sensors read G
  and the axis from it, ``mj_jacSite`` gives its Jacobians; the static-contact sensor
  matches :attr:`MuJoCoRobot.root_body`'s subtree against the static body.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ocl.geometry import yaw_quaternion
from ocl.robots import description_of
from ocl.robots.description import RobotDescription
from ocl.scene import Scene

PREFIX = "robot/"
"""Names of the attached URDF's elements start with this."""
FRICTION_TAIL = (0.005, 0.0001)
"""Torsional and rolling friction of robot geoms (MuJoCo's defaults)."""


class MuJoCoRobot:
    """A scene's robot in MuJoCo (see the module docstring)."""

    def __init__(self, scene: Scene, description: RobotDescription | None = None) -> None:
        self.desc = description if description is not None else description_of(scene)
        self.root_body = PREFIX + self.desc.root_link
        """The body whose subtree is every robot body that counts for static contact."""

    def joint_names(self) -> list[str]:
        """The driven joints' names in the built model."""
        return [PREFIX + j for j in self.desc.joints]

    def held_joints(self) -> dict[str, float]:
        """Joint name -> the value it is held at (not driven); empty if none."""
        return {PREFIX + name: value for name, value in self.desc.held}

    def build(self, spec: mujoco.MjSpec, site: str) -> None:
        """Add the robot, its actuators and holds and the site ``site`` at G to ``spec``."""
        d = self.desc
        child = mujoco.MjSpec.from_string(d.urdf.text())
        child.compiler.fusestatic = False
        for eq in list(child.equalities):  # URDF mimics: held joints replace them
            child.delete(eq)
        for body in child.bodies:
            full = np.asarray(body.fullinertia, dtype=float)
            if not math.isnan(full[0]) and not full[3:].any():
                body.inertia = full[:3]
                body.fullinertia = [math.nan, 0, 0, 0, 0, 0]
        x, y, z, yaw = d.base
        frame = spec.worldbody.add_frame(pos=[x, y, z], quat=list(yaw_quaternion(yaw)))
        spec.attach(child, frame=frame, prefix=PREFIX)
        if d.gravity_compensation:
            for body in spec.bodies:
                if body.name.startswith(PREFIX):
                    body.gravcomp = 1.0
        alone = len(d.collision_links) > 1  # links that could touch each other
        for geom in spec.geoms:
            if geom.parent.name.startswith(PREFIX):
                if alone:
                    geom.contype, geom.conaffinity = 2, 1
                geom.condim = 3
                geom.friction = [d.friction, *FRICTION_TAIL]
                geom.rgba = list(d.color)
        joints = [spec.joint(name) for name in self.joint_names()]
        for j, effort in zip(joints, d.efforts, strict=True):
            j.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
            j.actfrcrange = [-effort, effort]
            if d.gravity_compensation:
                j.actgravcomp = True
        for j, kp in zip(joints, d.servo.kp, strict=True):
            a = spec.add_actuator(name=f"servo_{j.name}", target=j.name,
                                  trntype=mujoco.mjtTrn.mjTRN_JOINT)
            a.set_to_intvelocity(kp=kp)
        for j, kv in zip(joints, d.servo.kv, strict=True):
            a = spec.add_actuator(name=f"feedforward_{j.name}", target=j.name,
                                  trntype=mujoco.mjtTrn.mjTRN_JOINT)
            a.set_to_velocity(kv=kv)
        for name, value in self.held_joints().items():
            eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=name)
            eq.data[0] = value  # joint1 = polycoef[0]: held there
        spec.body(PREFIX + d.gripper_link).add_site(
            name=site, pos=list(d.gripper_offset), quat=list(d.site_quaternion()))
