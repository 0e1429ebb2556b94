"""Resting poses and inertial frames of imported meshes (numpy; trimesh for stable poses).

:func:`rest_rotation` chooses how an object rests on the shelf (see
:mod:`ocl.meshes.geometry`): a pose counts as stable when a tilt of
:data:`MIN_TOPPLE_MARGIN` cannot topple it (:func:`topple_margin`), because a pose balanced
on a narrow ridge rocks over in soft-contact engines. :func:`principal_frame` and
:func:`ocl.geometry.quaternion_of` turn an inertia tensor into the principal moments and
frame that both engines are given.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ocl.errors import SceneError

if TYPE_CHECKING:
    import trimesh

Rest = Literal["auto", "file", "stable"]

MIN_TOPPLE_MARGIN = math.radians(10.0)
"""A resting pose counts as stable when tilting it by less than this cannot topple it (a
pose balanced on a narrow ridge rocks over in soft-contact engines)."""
LEVEL_ANGLE = 5.0
"""deg: ``rest="auto"`` levels the file's orientation onto a stable face this close to it
(decomposed parts are bumpy at the scale of a voxel)."""
SUPPORT_TOLERANCE = 1e-3
"""Points within this share of the object's size above its lowest point support it."""
ROCK_ANGLE = math.radians(3.0)
"""Hull faces within this angle of the resting face support the body too."""


def _trimesh() -> Any:
    """trimesh, imported on first use: only mesh import needs it."""
    try:
        import trimesh
    except ImportError:
        raise SceneError("mesh import needs trimesh, scipy, networkx and vhacdx: pip install "
                         "'ocl[meshes]'") from None
    return trimesh


def _hull_2d(points: np.ndarray) -> np.ndarray:
    """Convex hull (k, 2) of 2-D points, counter-clockwise (Andrew's monotone chain)."""
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) < 3:
        return np.array(pts)

    def chain(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for q in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (q[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (q[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(q)
        return out

    lower, upper = chain(pts), chain(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def topple_margin(vertices: np.ndarray, faces: np.ndarray, com: np.ndarray) -> float:
    """The tilt (rad) that topples a convex hull resting on its bottom: ``atan(d / h)`` with
    ``d`` the distance from the centre of mass's projection to the edge of the support
    polygon (negative outside) and ``h`` its height above the support. The support is the
    lowest points and every face whose normal lies within :data:`ROCK_ANGLE` of straight
    down: a rock that small brings them into contact (decomposed parts are bumpy at the
    scale of a voxel). ``vertices`` (n, 3), ``faces`` (m, 3) of the hull and ``com`` (3,)
    in the resting orientation, z up."""
    z = vertices[:, 2]
    size = float(np.max(vertices.max(axis=0) - vertices.min(axis=0)))
    tri = vertices[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    flat = faces[normals[:, 2] <= -math.cos(ROCK_ANGLE)].ravel()
    low = np.flatnonzero(z <= z.min() + SUPPORT_TOLERANCE * size)
    poly = _hull_2d(vertices[np.union1d(flat, low)][:, :2])
    if len(poly) < 3:
        return -math.pi / 2  # resting on a point or an edge
    edges = np.roll(poly, -1, axis=0) - poly
    outward = np.stack([edges[:, 1], -edges[:, 0]], axis=1)  # a CCW polygon's outside
    outward /= np.linalg.norm(outward, axis=1, keepdims=True)
    inside = float(np.min(np.einsum("ij,ij->i", poly - com[None, :2], outward)))
    return math.atan2(inside, float(com[2] - z.min()))


def _turn_up(up: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) that turns the unit vector ``up`` to +z (Rodrigues), so
    an object keeps its heading as far as it can."""
    up = up / np.linalg.norm(up)
    axis = np.cross(up, [0.0, 0.0, 1.0])
    s, c = float(np.linalg.norm(axis)), float(up[2])
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * kx + (1 - c) * kx @ kx


def rest_rotation(hull: trimesh.Trimesh, com: np.ndarray, rest: Rest, notes: list[str]
                   ) -> np.ndarray:
    """(3, 3) rotation that makes the object rest with its body z axis up (see the module
    docstring): the file's orientation levelled onto its nearest stable face when that is
    within :data:`LEVEL_ANGLE` and a tilt of :data:`MIN_TOPPLE_MARGIN` does not topple it
    (``auto``), else the most probable stable pose that such a tilt does not topple."""
    v, f = np.asarray(hull.vertices, dtype=float), np.asarray(hull.faces)
    if rest == "file":
        if topple_margin(v, f, com) < MIN_TOPPLE_MARGIN:
            notes.append("the file's orientation is not a stable resting pose (kept, rest=file)")
        return np.eye(3)
    tm = _trimesh()
    transforms, probs = tm.poses.compute_stable_poses(hull, center_mass=com)
    if len(transforms) == 0:
        notes.append("no stable resting pose found: kept the file's orientation")
        return np.eye(3)
    # transforms[k] maps the mesh into pose k; its third row is the mesh-frame direction that
    # ends up pointing up. Its heading is arbitrary: keep the file's, turning as little as can.
    rotations = [_turn_up(np.asarray(t[2, :3], dtype=float)) for t in transforms]
    margins = np.array([topple_margin(v @ r.T, f, r @ com) for r in rotations])
    tilts = np.degrees(np.arccos(np.clip([t[2, 2] for t in transforms], -1.0, 1.0)))
    robust = margins >= MIN_TOPPLE_MARGIN
    near = np.flatnonzero(robust & (tilts <= LEVEL_ANGLE))
    if rest == "auto" and near.size:
        best = int(near[np.argmin(tilts[near])])
        if tilts[best] > 1e-3:
            notes.append(f"levelled by {tilts[best]:.2f} deg onto its resting face")
        return rotations[best]
    best = (int(np.flatnonzero(robust)[np.argmax(np.asarray(probs)[robust])]) if robust.any()
            else int(np.argmax(margins)))
    notes.append(f"turned {tilts[best]:.0f} deg into a stable resting pose (p = "
                 f"{probs[best]:.2f}, topples past {math.degrees(margins[best]):.0f} deg)"
                 + ("; the file's orientation is not stable" if rest == "auto" else ""))
    return rotations[best]


def principal_frame(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Principal moments (3,) and axes (3, 3) (columns, right-handed) of a symmetric
    tensor, with the axes matched to the body axes (permutation and signs closest to the
    identity), and exactly the identity when the tensor is diagonal to round-off."""
    inertia = 0.5 * (inertia + inertia.T)
    diag = np.diag(inertia).copy()
    off = inertia - np.diag(diag)
    if np.max(np.abs(off)) <= 1e-12 * np.max(np.abs(diag)):
        return diag, np.eye(3)
    moments, axes = np.linalg.eigh(inertia)
    perms = [(0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)]
    best = max(perms, key=lambda p: sum(abs(axes[i, p[i]]) for i in range(3)))
    axes, moments = axes[:, best], moments[list(best)]
    axes = axes * np.where(np.diag(axes) < 0, -1.0, 1.0)[None]
    if np.linalg.det(axes) < 0:
        k = int(np.argmin(np.abs(np.diag(axes))))
        axes[:, k] *= -1
    return moments, axes
