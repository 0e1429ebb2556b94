"""Quaternion and rotation helpers, written once for the core and the engine adapters.

Quaternions are ``(w, x, y, z)`` unit quaternions everywhere at OCL's boundary (PyBullet's
own ``(x, y, z, w)`` is converted in its adapter).
"""

from __future__ import annotations

import math

import numpy as np


def yaw_of(quaternions: np.ndarray) -> np.ndarray:
    """Heading (rad) about world z of wxyz quaternions (..., 4)."""
    q = np.asarray(quaternions)
    w, x, y, z = (q[..., i] for i in range(4))
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def tilt(quaternions: np.ndarray) -> np.ndarray:
    """Angle (rad) between each body's z axis and world z, for wxyz quaternions (..., 4):
    the body z axis in world coordinates has z component ``1 - 2(x² + y²)``."""
    q = np.asarray(quaternions, dtype=float)
    cos = 1.0 - 2.0 * (q[..., 1] ** 2 + q[..., 2] ** 2)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """The wxyz quaternion of a turn by ``yaw`` (rad) about z."""
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def turn_about_z(quat: np.ndarray, angle: float) -> np.ndarray:
    """``qz(angle) ⊗ quat``: an orientation (4,) turned about world z by ``angle``."""
    c, s = math.cos(angle / 2), math.sin(angle / 2)
    w, x, y, z = quat
    return np.array([c * w - s * z, c * x - s * y, c * y + s * x, c * z + s * w])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The quaternion product ``a ⊗ b`` of two wxyz quaternions (4,)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


def quat_conj(q: np.ndarray) -> np.ndarray:
    """The conjugate (the inverse, for a unit quaternion) of a wxyz quaternion (4,)."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


def rotate(quat: np.ndarray, v: np.ndarray, inverse: bool = False) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by unit wxyz quaternions ``quat`` (..., 4) (by their
    inverse with ``inverse``)."""
    w = quat[..., :1]
    xyz = -quat[..., 1:] if inverse else quat[..., 1:]
    t = 2 * np.cross(xyz, v)
    return v + w * t + np.cross(xyz, t)


def quaternion_of(rotation: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z), w >= 0, of a rotation matrix (Shepperd's method)."""
    m = rotation
    t = np.trace(m)
    q: tuple[float, ...]
    if t > 0:
        s = 2 * math.sqrt(1 + t)
        q = (s / 4, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s)
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * math.sqrt(max(1e-300, 1 + m[i, i] - m[j, j] - m[k, k]))
        v = [0.0, 0.0, 0.0]
        v[i] = s / 4
        v[j] = (m[j, i] + m[i, j]) / s
        v[k] = (m[k, i] + m[i, k]) / s
        q = ((m[k, j] - m[j, k]) / s, *v)
    qa = np.asarray(q, dtype=float)
    qa /= np.linalg.norm(qa)
    if qa[0] < 0:
        qa = -qa
    return (float(qa[0]), float(qa[1]), float(qa[2]), float(qa[3]))


def matrix_quaternion(m: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z, w >= 0) of rotation matrices (..., 3, 3), for
    drawing robot links (:meth:`ocl.robots.base.RobotModel.visual_parts`); the branches are
    Shepperd's, as in :func:`quaternion_of`, taken in a fixed order."""
    m = np.asarray(m, dtype=float)
    flat = m.reshape(-1, 3, 3)
    out = np.empty((len(flat), 4))
    for i, r in enumerate(flat):
        tr = r[0, 0] + r[1, 1] + r[2, 2]
        if tr > 0:
            s = 2 * math.sqrt(tr + 1)
            q = (s / 4, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s)
        elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
            s = 2 * math.sqrt(1 + r[0, 0] - r[1, 1] - r[2, 2])
            q = ((r[2, 1] - r[1, 2]) / s, s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s)
        elif r[1, 1] > r[2, 2]:
            s = 2 * math.sqrt(1 + r[1, 1] - r[0, 0] - r[2, 2])
            q = ((r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s)
        else:
            s = 2 * math.sqrt(1 + r[2, 2] - r[0, 0] - r[1, 1])
            q = ((r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4)
        qa = np.array(q)
        qa /= np.linalg.norm(qa)
        out[i] = qa if qa[0] >= 0 else -qa
    return out.reshape(*m.shape[:-2], 4)
