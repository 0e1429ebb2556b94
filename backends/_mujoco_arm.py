"""The Franka Panda in MuJoCo (:class:`PandaBuilder`): the cleaned URDF attached to the
scene's spec. Its builder keeps the conventions of :mod:`ocl.backends._mujoco_robots`.

Modelling choices (measured in ``tests/test_panda.py``; see also ``docs/design.md``):

- The URDF text is :meth:`ocl.robots.urdf.Urdf.text` (absolute mesh paths, no visuals, no
  PyBullet contact blocks, massless links without inertia), parsed by ``MjSpec.from_string``
  with ``fusestatic`` off so that ``panda_hand`` and ``panda_grasptarget`` keep their bodies.
  It is attached under a frame at the scene's base pose with the prefix ``robot/``. Mesh
  geoms collide as their convex hulls, as PyBullet's URDF meshes do.
- Control: each arm joint has an ``intvelocity`` servo (the joint-velocity command
  integrated into a stiff position servo, gain :data:`ARM_KP`) plus a ``velocity`` actuator
  on the same command as feed-forward (:data:`ARM_KV`), the scheme of the planar gripper.
  The joint's total actuator force is limited to the URDF's effort (87 N m, joints 1-4;
  12 N m, joints 5-7) — the same limits PyBullet's motors get. Its force is
  ``kv (u + (kp / kv)(act − q) − q̇)``: a velocity servo toward the command plus a position
  correction at rate ``kp / kv``, the law PyBullet's velocity motors are given.
- Gravity: every robot body has ``gravcomp = 1`` and each arm joint ``actgravcomp``, so the
  compensation is delivered *by the actuators* and counts against the effort limit, as when
  PyBullet's velocity motors hold the arm up. Measured at the panda_shelf start over 2 s
  of zero commands: 1e-13 rad of drift; without it the servo sags by the gravity torque
  over ``ARM_KP`` (2 mrad, 1.7 mm at G; PyBullet: 7e-6 rad).
- Fingers: the URDF's mimic equality is removed and each finger joint is held at half the
  scene's ``finger_opening`` by a joint equality constraint (position-held, no control).
- The robot does not collide with itself (PyBullet's URDF default): robot geoms get
  ``contype = 2, conaffinity = 1``, which still meets every other geom (``contype = 1``).
"""

from __future__ import annotations

import mujoco

from ocl.geometry import yaw_quaternion
from ocl.robots.panda import (
    ARM_JOINTS,
    FINGER_JOINTS,
    GRIPPER_LINK,
    SERVO_KP,
    SERVO_KV,
    panda_urdf,
)
from ocl.scene import Scene

PREFIX = "robot/"
"""Names of the attached URDF's elements start with this."""
ROOT_BODY = PREFIX + "panda_link0"
"""The robot's root body: its subtree is every link that counts for static contact."""
GRIPPER_BODY = PREFIX + GRIPPER_LINK
ARM_KP = SERVO_KP
"""N m/rad stiffness of each arm joint's position servo on the integrated command (see
:data:`ocl.robots.panda.SERVO_KP`: PyBullet's motors follow the same law)."""
ARM_KV = SERVO_KV
"""N m s/rad feed-forward velocity gain of each arm joint (implicit in ``implicitfast``)."""
ROBOT_COLOR = (0.85, 0.85, 0.88, 1.0)


class PandaBuilder:
    """The Panda's MuJoCo builder (:class:`~ocl.backends._mujoco_robots.MuJoCoRobotBuilder`)."""

    root_body = ROOT_BODY

    def __init__(self, scene: Scene) -> None:
        self.scene = scene

    def build(self, spec: mujoco.MjSpec, site: str) -> None:
        """Attach the Panda, its actuators and its finger holds to ``spec`` (see the
        module), and the site ``site`` at G."""
        scene = self.scene
        urdf = panda_urdf()
        child = mujoco.MjSpec.from_string(urdf.text())
        child.compiler.fusestatic = False
        for eq in list(child.equalities):  # the fingers' mimic: each finger is held instead
            child.delete(eq)
        x, y, z, yaw = scene.robot.base
        frame = spec.worldbody.add_frame(pos=[x, y, z], quat=list(yaw_quaternion(yaw)))
        spec.attach(child, frame=frame, prefix=PREFIX)
        for body in spec.bodies:
            if body.name.startswith(PREFIX):
                body.gravcomp = 1.0
        for geom in spec.geoms:
            if geom.parent.name.startswith(PREFIX):
                geom.contype, geom.conaffinity = 2, 1
                geom.condim = 3
                geom.friction = [1.0, 0.005, 0.0001]
                geom.rgba = list(ROBOT_COLOR)
        joints = [spec.joint(PREFIX + n) for n in ARM_JOINTS]
        for j, name in zip(joints, ARM_JOINTS, strict=True):
            effort = urdf.joint(name).effort
            j.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
            j.actfrcrange = [-effort, effort]
            j.actgravcomp = True
        for j in joints:
            a = spec.add_actuator(name=f"servo_{j.name}", target=j.name,
                                  trntype=mujoco.mjtTrn.mjTRN_JOINT)
            a.set_to_intvelocity(kp=ARM_KP)
        for j in joints:
            a = spec.add_actuator(name=f"feedforward_{j.name}", target=j.name,
                                  trntype=mujoco.mjtTrn.mjTRN_JOINT)
            a.set_to_velocity(kv=ARM_KV)
        for name in FINGER_JOINTS:
            eq = spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=PREFIX + name)
            eq.data[0] = scene.robot.finger_opening / 2  # joint1 = polycoef[0]: held open
        spec.body(GRIPPER_BODY).add_site(name=site)

    def held_joints(self) -> dict[str, float]:
        """The finger joints at half the scene's ``finger_opening`` each (m)."""
        w = self.scene.robot.finger_opening / 2
        return {PREFIX + name: w for name in FINGER_JOINTS}
