"""A compound mesh object for the conformance suite, made without any mesh library.

:func:`write_l_block` writes an L-shaped block of two convex box parts (OBJ files) with
its exact mass properties, in the body frame the importer uses (origin at the centre of
mass, flat bottom ``half_height`` below it). Its inertia tensor is *not* diagonal in the
body frame (the L's product of inertia), so a backend must handle the principal frame;
and it has two parts, so PyBullet must build a compound. :func:`l_block_object` gives the
scene-file entry of such an object, for :func:`ocl.conformance.tiny_scene`.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np

from ocl.mesh_cache import Part
from ocl.mesh_geometry import write_obj
from ocl.mesh_pose import principal_frame, quaternion_of

PARTS = (
    # (centre, half extents) in the block's own frame, metres: a bar along x and a stub
    # along +y at its +x end; they touch on the plane y = 0 and do not overlap.
    ((0.0, -0.01, 0.0), (0.03, 0.01, 0.02)),
    ((0.02, 0.02, 0.0), (0.01, 0.02, 0.02)),
)
"""The two boxes of the L (6 x 2 cm bar, 2 x 4 cm stub, 4 cm tall)."""


def _box(centre: np.ndarray, half: np.ndarray) -> Part:
    corners = np.array(list(itertools.product((-1, 1), repeat=3)), dtype=float)
    vertices = centre + corners * half
    # Outward-wound triangles of the cube whose corners are indexed (x, y, z) bits.
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return Part(vertices, faces)


def write_l_block(folder: str | Path) -> dict[str, Any]:
    """Write the L block's parts into ``folder``; its scene-file shape fields (``shape``,
    ``file``, ``parts``, ``half_height``, ``footprint_radius``, ``mass_properties``)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    centres = np.array([c for c, _ in PARTS])
    halves = np.array([h for _, h in PARTS])
    volumes = np.prod(2 * halves, axis=1)
    share = volumes / volumes.sum()  # mass per kg of each part
    com = (share[:, None] * centres).sum(axis=0)
    inertia = np.zeros((3, 3))
    for w, c, h in zip(share, centres, halves, strict=True):
        own = np.diag([h[1] ** 2 + h[2] ** 2, h[0] ** 2 + h[2] ** 2, h[0] ** 2 + h[1] ** 2]) / 3
        r = c - com
        inertia += w * (own + np.dot(r, r) * np.eye(3) - np.outer(r, r))  # parallel axes
    moments, axes = principal_frame(inertia)
    files = []
    parts = [_box(c - com, h) for c, h in PARTS]
    for k, part in enumerate(parts):
        files.append(str(folder / f"part_{k}.obj"))
        write_obj(Path(files[-1]), part, f"conformance L block, part {k}")
    visual = folder / "visual.obj"
    faces = np.concatenate([parts[0].faces, parts[1].faces + len(parts[0].vertices)])
    write_obj(visual, Part(np.concatenate([p.vertices for p in parts]), faces),
              "conformance L block")
    all_v = np.concatenate([p.vertices for p in parts])
    return {
        "shape": "mesh", "file": str(visual), "parts": files,
        "half_height": float(-all_v[:, 2].min()),
        "footprint_radius": float(np.max(np.hypot(all_v[:, 0], all_v[:, 1]))),
        "mass_properties": {"inertia": [float(m) for m in moments], "com": [0.0, 0.0, 0.0],
                            "frame": list(quaternion_of(axes)),
                            "volume": float(volumes.sum())},
    }


def l_block_object(folder: str | Path, name: str = "lblock", pose: tuple = (0.15, 0.0, 0.0),
                   **fields: Any) -> dict[str, Any]:
    """A scene-file object entry for the L block (written into ``folder``)."""
    return {"name": name, **write_l_block(folder), "pose": list(pose), **fields}
