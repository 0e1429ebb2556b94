"""The Franka Panda in PyBullet (:class:`PandaBuilder`, a
:class:`~ocl.backends._pybullet_robots.PyBulletRobotBuilder`): the cleaned URDF built as a
multibody, velocity motors.

Building (every state load rebuilds the world, see :mod:`ocl.backends.pybullet`):
``loadURDF`` parses the meshes and computes their hulls each time (15-20 ms a load), so the
robot is instead created with ``createMultiBody`` from the parsed URDF
(:func:`ocl.robots.panda.panda_urdf`, the same cleaned file MuJoCo loads): link frames,
joint axes and limits, masses and the URDF's inertias (``URDF_USE_INERTIA_FROM_FILE``
semantics), each link's collision hull from vertices computed once per client (Bullet's own
reduction of the OBJ, e.g. 900 -> 152 points for ``link4``). Measured: link frames equal
``loadURDF``'s bit for bit, contact distances within 5e-6 m, and a rebuild costs ~2.6 ms.

Control: the seven arm joints use ``VELOCITY_CONTROL`` with the URDF's effort limits
(87 N m / 12 N m). A saturated velocity motor loses the position it could not follow, while
MuJoCo's ``intvelocity`` servo wins it back; so that both engines track the *integrated*
command, the target velocity of every physics step is ``u + K (q_ref - q)`` with
``q_ref`` the integrated command (state) and ``K`` = :data:`POSITION_CORRECTION` — the
law MuJoCo's servo follows (:data:`ocl.robots.panda.SERVO_KV`). In free space without
saturation the correction stays at round-off. The fingers are held at half
the scene's ``finger_opening`` by ``POSITION_CONTROL`` with the URDF's 20 N.

Robot state (``4 n + 4`` values, ``n = 7``): joint values, joint velocities, the velocity
command, ``q_ref``, the two finger positions, the two finger velocities.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ocl.backend import GripperKinematics
from ocl.errors import BackendError
from ocl.robots.panda import (
    ARM_JOINTS,
    FINGER_JOINTS,
    GRIPPER_LINK,
    SERVO_KP,
    SERVO_KV,
    panda_urdf,
)
from ocl.scene import Scene

POSITION_CORRECTION = SERVO_KP / SERVO_KV
"""1/s: rate of the integrated-command correction, MuJoCo's ``kp / kv`` (33 /s: 0.17 per 5 ms
step, well inside the discrete loop's stability limit of 2)."""
FINGER_FORCE = 20.0
"""N: the URDF's effort limit of the finger joints."""
ROBOT_COLOR = (0.85, 0.85, 0.88, 1.0)
STATIC_FRICTION = 1.0


def _quat(pb: Any, rpy: tuple[float, float, float]) -> list[float]:
    return list(pb.getQuaternionFromEuler(rpy))


class PandaBuilder:
    """The Panda in one client: builds it on every load (from collision hulls computed there
    once), drives it and reads it back."""

    provides_kinematics: ClassVar[bool] = True

    @staticmethod
    def state_size(scene: Scene) -> int:
        """``4 n + 4`` (see the module docstring)."""
        return 4 * scene.robot.n_joints + 4

    @staticmethod
    def state(scene: Scene, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        w = scene.robot.finger_opening / 2
        return np.concatenate([q, qd, qd, q, [w, w], [0.0, 0.0]])

    def __init__(self, pb: Any, kw: dict[str, int], scene: Scene, render: bool) -> None:
        self.pb, self.kw, self.scene, self.render = pb, kw, scene, render
        self.body = -1
        n = scene.robot.n_joints
        self.cmd = np.zeros(n)
        self.q_ref = np.zeros(n)  # the integrated command
        self.urdf = panda_urdf()
        for link in self.urdf.links:
            if any(v != 0 for v in link.inertial.inertia[3:]):
                raise BackendError(f"pybullet: link {link.name!r} of {self.urdf.path} has "
                                   f"products of inertia; only diagonal inertias are built")
        # Bullet reduces an OBJ to its hull's vertices when it loads the file; read them
        # back once and build every later world from the vertices (no file parsing).
        self.hulls: dict[str, list[list[float]]] = {}
        for link in self.urdf.links:
            if not link.collisions:
                continue
            shape = pb.createCollisionShape(pb.GEOM_MESH, fileName=link.collisions[0].mesh, **kw)
            body = pb.createMultiBody(0.0, shape, -1, [0, 0, 0], **kw)
            self.hulls[link.name] = [list(v) for v in pb.getMeshData(body, -1, **kw)[1]]
            pb.removeBody(body, **kw)
        names = [j.child for j in self.urdf.joints]
        self.index = {n: i for i, n in enumerate(names)}  # link name -> link index
        self.arm = [self.index[self.urdf.joint(j).child] for j in ARM_JOINTS]
        self.fingers = [self.index[self.urdf.joint(j).child] for j in FINGER_JOINTS]
        self.gripper = self.index[GRIPPER_LINK]

    def _shapes(self, link: str) -> tuple[int, int]:
        pb, kw = self.pb, self.kw
        col = self.urdf.link(link).collisions
        if not col:
            return -1, -1
        c = col[0]
        shape = pb.createCollisionShape(pb.GEOM_MESH, vertices=self.hulls[link],
                                        collisionFramePosition=list(c.xyz),
                                        collisionFrameOrientation=_quat(pb, c.rpy), **kw)
        vis = -1
        if self.render:
            vis = pb.createVisualShape(pb.GEOM_MESH, fileName=c.mesh, rgbaColor=list(ROBOT_COLOR),
                                       visualFramePosition=list(c.xyz),
                                       visualFrameOrientation=_quat(pb, c.rpy), **kw)
        return shape, vis

    def build(self, s: np.ndarray) -> int:
        """Create the robot in robot state ``s`` (4 n + 4,); return its body id."""
        pb, kw, urdf = self.pb, self.kw, self.urdf
        n = len(ARM_JOINTS)
        types = {"revolute": pb.JOINT_REVOLUTE, "prismatic": pb.JOINT_PRISMATIC,
                 "fixed": pb.JOINT_FIXED}
        links: dict[str, list[Any]] = {k: [] for k in (
            "linkMasses", "linkCollisionShapeIndices", "linkVisualShapeIndices",
            "linkPositions", "linkOrientations", "linkInertialFramePositions",
            "linkInertialFrameOrientations", "linkParentIndices", "linkJointTypes",
            "linkJointAxis")}
        for j in urdf.joints:
            link = urdf.link(j.child)
            col, vis = self._shapes(link.name)
            links["linkMasses"].append(link.inertial.mass)
            links["linkCollisionShapeIndices"].append(col)
            links["linkVisualShapeIndices"].append(vis)
            links["linkPositions"].append(list(j.xyz))
            links["linkOrientations"].append(_quat(pb, j.rpy))
            links["linkInertialFramePositions"].append(list(link.inertial.xyz))
            links["linkInertialFrameOrientations"].append(_quat(pb, link.inertial.rpy))
            links["linkParentIndices"].append(0 if j.parent == urdf.root
                                              else self.index[j.parent] + 1)
            links["linkJointTypes"].append(types[j.type])
            links["linkJointAxis"].append(list(j.axis))
        root = urdf.link(urdf.root)
        col, vis = self._shapes(root.name)
        x, y, z, yaw = self.scene.robot.base
        robot = pb.createMultiBody(0.0, col, vis, [x, y, z], _quat(pb, (0.0, 0.0, yaw)),
                                   baseInertialFramePosition=list(root.inertial.xyz), **links,
                                   **kw)
        # Body-wide settings in a call of their own (PyBullet 3.2.7 applies a link's mass to
        # the base when damping or activationState come in the same call).
        pb.changeDynamics(robot, -1, linearDamping=0.0, angularDamping=0.0,
                          activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING,
                          lateralFriction=STATIC_FRICTION, restitution=0.0,
                          spinningFriction=0.0, rollingFriction=0.0, **kw)
        for i, j in enumerate(urdf.joints):
            link = urdf.link(j.child)
            dyn: dict[str, Any] = {"mass": link.inertial.mass,
                                   "localInertiaDiagonal": list(link.inertial.inertia[:3])}
            if j.type in ("revolute", "prismatic"):
                dyn.update(jointLowerLimit=j.lower, jointUpperLimit=j.upper)
            pb.changeDynamics(robot, i, lateralFriction=STATIC_FRICTION, restitution=0.0,
                              spinningFriction=0.0, rollingFriction=0.0, jointDamping=0.0,
                              **dyn, **kw)
        movable = self.arm + self.fingers
        # Joints come with a braking default motor: switch it off before driving them.
        pb.setJointMotorControlArray(robot, movable, pb.VELOCITY_CONTROL,
                                     targetVelocities=[0.0] * len(movable),
                                     forces=[0.0] * len(movable), **kw)
        q = [*s[0:n], *s[4 * n:4 * n + 2]]
        qd = [*s[n:2 * n], *s[4 * n + 2:4 * n + 4]]
        pb.resetJointStatesMultiDof(robot, movable, [[v] for v in q],
                                    targetVelocities=[[v] for v in qd], **kw)
        width = self.scene.robot.finger_opening / 2
        pb.setJointMotorControlArray(robot, self.fingers, pb.POSITION_CONTROL,
                                     targetPositions=[width, width],
                                     forces=[FINGER_FORCE, FINGER_FORCE], **kw)
        self.body = robot
        self.cmd, self.q_ref = s[2 * n:3 * n].copy(), s[3 * n:4 * n].copy()
        return robot

    def command(self, u: np.ndarray) -> None:
        """Hold the velocity command ``u`` (n,); the motors are set every physics step."""
        self.cmd = np.array(u, dtype=float)

    def substep(self, h: float) -> None:
        """Velocity motors for one physics step of ``h`` s, ``u + K (q_ref - q)`` within
        the efforts, and the integrated command advanced by it."""
        pb, kw = self.pb, self.kw
        q = np.array([st[0] for st in pb.getJointStates(self.body, self.arm, **kw)])
        efforts = [self.urdf.joint(j).effort for j in ARM_JOINTS]
        pb.setJointMotorControlArray(self.body, self.arm, pb.VELOCITY_CONTROL,
                                     targetVelocities=self.cmd
                                     + POSITION_CORRECTION * (self.q_ref - q),
                                     forces=efforts, **kw)
        self.q_ref = self.q_ref + self.cmd * h

    def read(self) -> np.ndarray:
        """The robot state (``4 n + 4``,): arm joint values and velocities, the command,
        ``q_ref``, finger values and velocities."""
        pb, kw = self.pb, self.kw
        arm = pb.getJointStates(self.body, self.arm, **kw)
        fingers = pb.getJointStates(self.body, self.fingers, **kw)
        return np.concatenate([np.array([a[0] for a in arm]), np.array([a[1] for a in arm]),
                               self.cmd, self.q_ref, np.array([f[0] for f in fingers]),
                               np.array([f[1] for f in fingers])])

    def _link_frame(self) -> tuple[np.ndarray, np.ndarray]:
        """G (3,) and the rotation (3, 3) of the gripper link, from Bullet's kinematics."""
        pb, kw = self.pb, self.kw
        st = pb.getLinkState(self.body, self.gripper, computeForwardKinematics=True, **kw)
        return (np.array(st[4]), np.array(pb.getMatrixFromQuaternion(st[5])).reshape(3, 3))

    def gripper_frame(self) -> tuple[np.ndarray, np.ndarray]:
        g, rot = self._link_frame()
        return g, rot[:, 2].copy()

    def kinematics(self, joints: np.ndarray) -> GripperKinematics:
        """G, the gripper frame and its Jacobians at arm ``joints`` (n,), the fingers held:
        moves the robot there without stepping."""
        q = np.asarray(joints, dtype=float)
        width = self.scene.robot.finger_opening / 2
        movable = self.arm + self.fingers
        self.pb.resetJointStatesMultiDof(self.body, movable,
                                         [[v] for v in (*q, width, width)], **self.kw)
        point, rot = self._link_frame()
        jp, jr = self._jacobian(q)
        return GripperKinematics(point, rot, jp, jr)

    def _jacobian(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(3, n) position and rotation Jacobians of the gripper link's origin."""
        pb, kw = self.pb, self.kw
        width = self.scene.robot.finger_opening / 2
        q = [*map(float, joints), width, width]
        zeros = [0.0] * len(q)
        # The gripper link is massless with its inertial frame at the link origin, so the
        # COM-relative point (0, 0, 0) is G itself.
        jt, jr = pb.calculateJacobian(self.body, self.gripper, [0.0, 0.0, 0.0], q, zeros,
                                      zeros, **kw)
        n = len(ARM_JOINTS)
        return np.array(jt)[:, :n], np.array(jr)[:, :n]
