"""The planar gripper's model: analytic kinematics, a straight-line initial candidate.

Joints are the gripper frame's world ``(x, y, yaw)``, so G, the forward axis and the palm
centre follow from joint values alone (:func:`ocl.robot.gripper_point`), identically in
every engine; :meth:`PlanarGripperModel.gripper_frame` therefore always uses the joints
(never an observation's engine-reported G), which keeps every cost exactly what it was
before robot models existed.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ocl.backend import Observation
from ocl.robot import gripper_boxes, gripper_height, gripper_point, gripper_point_offset
from ocl.robots.base import GripperFrame, RobotModel
from ocl.scene import Box, Pose2D, Scene, SceneObject

if TYPE_CHECKING:
    from ocl.backend import PhysicsBackend


def straight_candidate(scene: Scene, obs: Observation, horizon: int) -> np.ndarray:
    """Constant joint velocities that drive the gripper straight to the pre-grasp pose —
    G on the target's centre, facing it from where the gripper stands — over ``horizon``
    control steps, clipped to the velocity bounds. (N, 3)."""
    q0 = np.asarray(obs.joints, dtype=float)
    o = obs.positions[scene.target_index]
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


class PlanarGripperModel(RobotModel):
    """The parallel-jaw gripper moving at a fixed height (slide-x, slide-y, hinge-yaw)."""

    type = "planar_gripper"
    goal_axes = (0, 1)  # the gripper moves in a plane: r_GO and φ are measured in x-y
    static_contact_links = ("gripper",)  # palm and both fingers (the carriages have no shape)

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
    def pregrasp_half_width(self) -> float:
        return self.robot.gripper.opening / 2

    def initial_candidate(self, backend: PhysicsBackend, obs: Observation,
                          horizon: int) -> np.ndarray:
        return straight_candidate(self.scene, obs, horizon)

    def footprint(self, joints: np.ndarray) -> list[SceneObject]:
        return gripper_footprint_objects(self.scene, joints)
