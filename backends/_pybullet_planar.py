"""The planar gripper in PyBullet: a fixed-base multibody of two shapeless carriages and
the gripper link, driven by velocity motors.

Built from the numbers of :mod:`ocl.robots.planar` (geometry, mass properties, carriages,
force limits): the base sits at the gripper's height, links 0 and 1 are the x and y
carriages (prismatic), link 2 the gripper (revolute about z: the palm and the two fingers
as one compound of boxes, its inertial frame at their centre of mass). The x, y and yaw
joints use ``VELOCITY_CONTROL`` at the command within :data:`SLIDE_FORCE_LIMIT` /
:data:`YAW_TORQUE_LIMIT`, set once per control step (Bullet's velocity motor holds the
position itself, see ``docs/design.md``). G is ``grasp_depth`` in front of the palm on the
gripper link's x axis, the forward axis.

Robot state (:data:`STATE_SIZE` values): the three joint values, their velocities and the
velocity command in force (Bullet does not store it; the build re-issues it).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ocl.backend import GripperKinematics
from ocl.errors import BackendError
from ocl.robots.planar import (
    CARRIAGE_INERTIA,
    CARRIAGE_MASS,
    SLIDE_FORCE_LIMIT,
    YAW_TORQUE_LIMIT,
    gripper_boxes,
    gripper_height,
    gripper_mass_properties,
    gripper_point_offset,
)
from ocl.scene import Scene

STATE_SIZE = 9
"""Robot entries of the full state: joint values, joint velocities, velocity command."""
ROBOT_FRICTION = 1.0
"""lateralFriction of the robot's links: 1, like the static boxes', so that products give
each object's own coefficient (see ``docs/design.md``)."""
ROBOT_COLOR = (0.25, 0.25, 0.3, 1.0)
JOINTS = [0, 1, 2]
"""Link (and joint) indices of the x carriage, the y carriage and the gripper."""


class PlanarGripperBuilder:
    """The planar gripper in one client
    (:class:`~ocl.backends._pybullet_robots.PyBulletRobotBuilder`)."""

    provides_kinematics: ClassVar[bool] = False

    @staticmethod
    def state_size(scene: Scene) -> int:
        return STATE_SIZE

    @staticmethod
    def state(scene: Scene, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return np.concatenate([q, qd, qd])

    def __init__(self, pb: Any, kw: dict[str, int], scene: Scene, render: bool) -> None:
        self.pb, self.kw, self.scene, self.render = pb, kw, scene, render
        self.body = -1
        self.cmd = np.zeros(3)

    def build(self, s: np.ndarray) -> int:
        """Create the robot in robot state ``s`` (9,): joints, joint velocities, command."""
        pb, kw = self.pb, self.kw
        boxes = gripper_boxes(self.scene.robot.gripper)
        mass, com, inertia = gripper_mass_properties(self.scene.robot.gripper)
        n = len(boxes)
        args = {"shapeTypes": [pb.GEOM_BOX] * n,
                "halfExtents": [list(b.half_extents) for b in boxes]}
        # createMultiBody places a link's collision shapes in the *link* frame (measured:
        # they do not move with linkInertialFramePositions), so the boxes keep their gripper-
        # frame positions while the inertial frame sits at the COM; the link frame, and thus
        # the joint value, stays the gripper frame.
        col = pb.createCollisionShapeArray(
            **args, collisionFramePositions=[list(b.pos) for b in boxes], **kw)
        vis = -1
        if self.render:
            vis = pb.createVisualShapeArray(
                **args, visualFramePositions=[list(b.pos) for b in boxes],
                rgbaColors=[list(ROBOT_COLOR)] * n, **kw)
        robot = pb.createMultiBody(
            0.0, -1, -1, [0.0, 0.0, gripper_height(self.scene)], [0, 0, 0, 1],
            linkMasses=[CARRIAGE_MASS, CARRIAGE_MASS, mass],
            linkCollisionShapeIndices=[-1, -1, col], linkVisualShapeIndices=[-1, -1, vis],
            linkPositions=[[0, 0, 0]] * 3, linkOrientations=[[0, 0, 0, 1]] * 3,
            linkInertialFramePositions=[[0, 0, 0], [0, 0, 0], list(com)],
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * 3,
            linkParentIndices=[0, 1, 2],  # 0 is the base: a chain base -> x -> y -> yaw
            linkJointTypes=[pb.JOINT_PRISMATIC, pb.JOINT_PRISMATIC, pb.JOINT_REVOLUTE],
            linkJointAxis=[[1, 0, 0], [0, 1, 0], [0, 0, 1]], **kw)
        # Body-wide settings go in a call of their own: PyBullet 3.2.7 applies a link's
        # ``mass`` to the *base* when damping or activationState come in the same call.
        pb.changeDynamics(robot, -1, linearDamping=0.0, angularDamping=0.0,
                          activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING, **kw)
        for link, (m, diag) in enumerate(((CARRIAGE_MASS, CARRIAGE_INERTIA),
                                          (CARRIAGE_MASS, CARRIAGE_INERTIA),
                                          (mass, tuple(inertia)))):
            pb.changeDynamics(robot, link, mass=m, localInertiaDiagonal=diag,
                              lateralFriction=ROBOT_FRICTION, restitution=0.0,
                              spinningFriction=0.0, rollingFriction=0.0, jointDamping=0.0,
                              **kw)
        # Joints come with a braking default motor: switch it off before driving them.
        pb.setJointMotorControlArray(robot, JOINTS, pb.VELOCITY_CONTROL,
                                     targetVelocities=[0.0] * 3, forces=[0.0] * 3, **kw)
        pb.resetJointStatesMultiDof(robot, JOINTS, [[v] for v in s[0:3]],
                                    targetVelocities=[[v] for v in s[3:6]], **kw)
        self.body = robot
        self.command(s[6:9])
        return robot

    def command(self, u: np.ndarray) -> None:
        """Velocity motors at ``u`` (3,) until the next command."""
        self.cmd = np.array(u, dtype=float)
        self.pb.setJointMotorControlArray(
            self.body, JOINTS, self.pb.VELOCITY_CONTROL, targetVelocities=self.cmd,
            forces=[SLIDE_FORCE_LIMIT, SLIDE_FORCE_LIMIT, YAW_TORQUE_LIMIT], **self.kw)

    def substep(self, h: float) -> None:
        """Nothing to do between physics steps: Bullet's motors hold the command."""

    def read(self) -> np.ndarray:
        joints = self.pb.getJointStates(self.body, JOINTS, **self.kw)
        return np.concatenate([[j[0] for j in joints], [j[1] for j in joints], self.cmd])

    def gripper_frame(self) -> tuple[np.ndarray, np.ndarray]:
        pb = self.pb
        st = pb.getLinkState(self.body, 2, computeForwardKinematics=True, **self.kw)
        forward = np.array(pb.getMatrixFromQuaternion(st[5])).reshape(3, 3)[:, 0]
        off = gripper_point_offset(self.scene.robot.gripper)
        return np.array(st[4]) + off * forward, forward

    def kinematics(self, joints: np.ndarray) -> GripperKinematics:
        raise BackendError("pybullet: gripper kinematics are provided for arms only")
