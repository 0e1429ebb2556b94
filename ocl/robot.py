"""The planar gripper's geometry, mass properties and analytic kinematics.

(The interface the core uses for every robot type is :mod:`ocl.robots`; its planar model,
:class:`ocl.robots.planar.PlanarGripperModel`, is built on the functions here.)

Both engines build the robot from these numbers, so they simulate the same body. For the
planar gripper the kinematics are analytic (joints are the gripper frame's world x, y, yaw),
so the gripper point G and its forward axis come from joint values alone, identically for
every backend.

The planar gripper is a chain of three links: ``slide_x`` (a carriage moving along world x),
``slide_y`` (moving along world y) and ``gripper`` (turning about z), whose frame is at the
palm's centre. Each carriage carries :data:`CARRIAGE_MASS` and no geometry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocl.scene import GripperGeometry, Scene

CARRIAGE_MASS = 0.1
"""kg of each of the two massive-but-invisible carriages under the gripper link."""
CARRIAGE_INERTIA = (1e-4, 1e-4, 1e-4)
"""kg m² diagonal inertia of each carriage."""
SLIDE_FORCE_LIMIT = 200.0
"""N: most force the x and y joint drives may apply (PyBullet's maxForce, MuJoCo's forcerange)."""
YAW_TORQUE_LIMIT = 50.0
"""N m: most torque the yaw drive may apply."""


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
