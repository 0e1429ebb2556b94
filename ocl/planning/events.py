"""Events read off observations, the same way for every engine.

Toppling and dropping are properties of object poses, so they are computed here from
engine-independent observations rather than by each backend. (Robot–static contact and
blow-up need the engine and come with :class:`ocl.backend.RolloutResult`.)
"""

from __future__ import annotations

import numpy as np

from ocl.scene import Scene


def tilt(quaternions: np.ndarray) -> np.ndarray:
    """Angle (rad) between each object's body z axis and world z.

    quaternions: (..., 4) wxyz unit quaternions; returns (...,).
    The body z axis in world coordinates has z component ``1 - 2(x² + y²)``.
    """
    q = np.asarray(quaternions, dtype=float)
    cos = 1.0 - 2.0 * (q[..., 1] ** 2 + q[..., 2] ** 2)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def toppled(scene: Scene, quaternions: np.ndarray) -> np.ndarray:
    """(..., K) bool: an object's up axis is tilted past ``task.topple_angle`` (45°).

    Objects that start tilted (none in a valid scene) would count; fixed objects never do.
    """
    out = tilt(quaternions) > scene.task.topple_angle
    return out & np.array(scene.movable_mask)


def dropped(scene: Scene, positions: np.ndarray) -> np.ndarray:
    """(..., K) bool: an object fell off the support surface.

    An object counts as dropped when its centre is more than ``task.drop_margin`` past the
    surface's edge, or ``drop_margin`` below the surface top.
    """
    sh, m = scene.shelf, scene.task.drop_margin
    p = np.asarray(positions, dtype=float)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    off = ((x < sh.x_min - m) | (x > sh.x_max + m) | (y < sh.y_min - m) | (y > sh.y_max + m)
           | (z < sh.surface_z - m))
    return off & np.array(scene.movable_mask)
