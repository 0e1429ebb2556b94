"""The planar gripper in MuJoCo: two massive, shapeless carriages and the gripper link.

Built from the numbers of :mod:`ocl.robots.planar` (geometry, mass properties, carriages,
force limits): bodies ``robot_x`` (slide x, at the gripper's height), ``robot_y`` (slide
y) and ``gripper`` (hinge about z: the palm and the two fingers as boxes, the site of G
``grasp_depth`` in front of the palm, its z axis the gripper's forward x). Control, as for
every robot in this adapter (:mod:`ocl.backends._mujoco_robots`): an ``intvelocity`` servo
(``SLIDE_KP``, ``YAW_KP``) plus a ``velocity`` feed-forward (``SLIDE_KV``, ``YAW_KV``) per
joint, within the joint's force limit; the gains are :mod:`ocl.robots.planar`'s, which the
MJCF exporter writes too.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ocl.robots.planar import (
    CARRIAGE_INERTIA,
    CARRIAGE_MASS,
    SLIDE_FORCE_LIMIT,
    SLIDE_KP,
    SLIDE_KV,
    YAW_KP,
    YAW_KV,
    YAW_TORQUE_LIMIT,
    gripper_boxes,
    gripper_height,
    gripper_mass_properties,
    gripper_point_offset,
)
from ocl.scene import Scene

ROOT_BODY = "robot_x"
"""The first carriage: its subtree is the whole robot."""


class PlanarGripperBuilder:
    """The planar gripper's MuJoCo builder
    (:class:`~ocl.backends._mujoco_robots.MuJoCoRobotBuilder`)."""

    root_body = ROOT_BODY

    def __init__(self, scene: Scene) -> None:
        self.scene = scene

    def build(self, spec: mujoco.MjSpec, site: str) -> None:
        g = self.scene.robot.gripper
        limits = (SLIDE_FORCE_LIMIT, SLIDE_FORCE_LIMIT, YAW_TORQUE_LIMIT)
        gains = ((SLIDE_KP, SLIDE_KV), (SLIDE_KP, SLIDE_KV), (YAW_KP, YAW_KV))
        parent = spec.worldbody
        joints = []
        for name, axis, jtype in (("robot_x", [1, 0, 0], mujoco.mjtJoint.mjJNT_SLIDE),
                                  ("robot_y", [0, 1, 0], mujoco.mjtJoint.mjJNT_SLIDE),
                                  ("gripper", [0, 0, 1], mujoco.mjtJoint.mjJNT_HINGE)):
            body = parent.add_body(name=name)
            body.explicitinertial = True
            if name == "robot_x":
                body.pos = [0, 0, gripper_height(self.scene)]
            if name == "gripper":
                # G's site: its z axis is the gripper's forward x (a turn of 90° about y).
                body.add_site(name=site, pos=[gripper_point_offset(g), 0, 0],
                              quat=[np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0])
                mass, com, inertia = gripper_mass_properties(g)
                body.mass, body.ipos, body.inertia = mass, list(com), list(inertia)
                for b in gripper_boxes(g):
                    body.add_geom(name=f"robot_{b.name}", type=mujoco.mjtGeom.mjGEOM_BOX,
                                  pos=list(b.pos), size=list(b.half_extents),
                                  friction=[1.0, 0.005, 0.0001], rgba=[0.3, 0.3, 0.35, 1])
            else:
                body.mass, body.inertia = CARRIAGE_MASS, list(CARRIAGE_INERTIA)
            j = body.add_joint(name=f"joint_{name}", type=jtype, axis=axis)
            joints.append(j)
            parent = body
        for j, limit in zip(joints, limits, strict=True):
            j.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
            j.actfrcrange = [-limit, limit]
        for j, (kp, _) in zip(joints, gains, strict=True):
            a = spec.add_actuator(name=f"servo_{j.name}", target=j.name,
                                  trntype=mujoco.mjtTrn.mjTRN_JOINT)
            a.set_to_intvelocity(kp=kp)
        for j, (_, kv) in zip(joints, gains, strict=True):
            a = spec.add_actuator(name=f"feedforward_{j.name}", target=j.name,
                                  trntype=mujoco.mjtTrn.mjTRN_JOINT)
            a.set_to_velocity(kv=kv)

    def held_joints(self) -> dict[str, float]:
        return {}  # no finger joints: the fingers are part of the gripper link
