"""Mesh conformance checks, on a compound mesh object made without any mesh library.

:func:`write_l_block` writes an L-shaped block of two convex box parts (OBJ files) with
its exact mass properties, in the body frame the importer uses (origin at the centre of
mass, flat bottom ``half_height`` below it). Its inertia tensor is *not* diagonal in the
body frame (the L's product of inertia), so a backend must handle the principal frame;
and it has two parts, so PyBullet must build a compound. :func:`l_block_object` gives the
scene-file entry of such an object, for :func:`ocl.conformance.tiny_scene`.
The mesh checks replay, batch, settle and turn it.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ocl.backend import Observation
from ocl.conformance._common import (
    Check,
    Factory,
    Tolerance,
    batch_vs_sequential,
    replay_mid_push,
    tiny_scene,
)
from ocl.geometry import quaternion_of
from ocl.meshes.cache import Part
from ocl.meshes.geometry import write_obj
from ocl.meshes.pose import principal_frame
from ocl.scene import Scene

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
    parts = [_box(c - com, np.asarray(h)) for c, h in PARTS]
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


TOLERANCES: dict[str, Tolerance] = {
    "mesh_replay": Tolerance(
        0.0, "restore-then-replay of a push on a two-part compound mesh reproduces the "
             "trajectory, as for primitives"),
    "mesh_batch_matches_sequential": Tolerance(
        0.0, "parallel rollouts of a compound mesh in randomised worlds (mass, friction, "
             "size scale) equal the sequential reference"),
    "mesh_rest": Tolerance(
        1e-3, "a settled compound mesh (flat bottom, two convex parts) drifts < 1 mm over 2 s"),
    "mesh_resting_height": Tolerance(
        5e-4, "a settled mesh's body frame rests half_height above the shelf within the "
              "soft contact's sink (< 0.1 mm in MuJoCo)"),
    "mesh_principal_frame": Tolerance(
        2e-3, "a mesh whose inertia is not diagonal in its body frame (an L block, principal "
              "axes at 45°) reports its body frame's orientation: at rest it keeps its scene "
              "yaw and stays upright (soft contact and creep turn it < 1e-3 rad in 3 s; a "
              "principal-frame mix-up shows as 0.79 rad)"),
}


ENGINE_TOLERANCES: dict[tuple[str, str], Tolerance] = {
    ("pybullet", "mesh_replay"): Tolerance(
        0.0, "exact like primitives because the backend rebuilds the world from the state on "
             "every load; Bullet's own saveState/restoreState does not replay compounds "
             "(bullet3#4387; measured on the L block: 1e-4 m and 5e-3 rad/s apart after 0.2 s, "
             "a box 2.5e-10)"),
    ("pybullet", "mesh_resting_height"): Tolerance(
        1.2e-3, "Bullet pads every convex hull with its 1 mm collision margin (outside the "
                "hull, unlike boxes), and changeDynamics cannot change a compound's children's "
                "margins: a mesh rests 1.0 mm high (measured on 30 pybullet_data meshes)"),
}


# ---------------------------------------------------------------------------- mesh checks


@contextlib.contextmanager
def _mesh_scene(yaw: float = 0.0) -> Iterator[Scene]:
    """A tiny scene with the L block (a two-part compound mesh whose inertia is not diagonal
    in its body frame) in front of the gripper, and a box."""
    with tempfile.TemporaryDirectory(prefix="ocl-conformance-") as folder:
        yield tiny_scene([
            l_block_object(folder, pose=(0.15, 0.0, yaw), mass=0.6, friction=0.3),
            {"name": "box", "shape": "box", "half_extents": [0.03, 0.03, 0.04],
             "pose": [0.3, -0.15, 0.0]}])


def check_mesh_replay(make: Factory) -> tuple[float, str]:
    """As :func:`check_replay`, with the gripper pushing the compound mesh."""
    with _mesh_scene() as scene, make(scene) as be:
        diff, first = replay_mid_push(be)
        moved = float(np.linalg.norm(first[-1].positions[0] - first[0].positions[0]))
        return diff, f"mid-push, the block moved {moved:.3f} m"


def check_mesh_batch_matches_sequential(make: Factory) -> tuple[float, str]:
    with _mesh_scene() as scene, make(scene, workers=2) as be:
        diff = batch_vs_sequential(be, 11, 4, [0.2, -0.1, -0.5], [0.5, 0.1, 0.5],
                                   contacts=False)
        return diff, "4 pushes of the block over 3 worlds (sizes scaled)"


def _settled_mesh(make: Factory, yaw: float = 0.0) -> tuple[Scene, Observation, Observation]:
    """The mesh scene's observations after 1 s of settling and 2 s more."""
    with _mesh_scene(yaw) as scene, make(scene) as be:
        for _ in range(5):
            be.step([0, 0, 0])
        settled = be.observe()
        for _ in range(10):
            be.step([0, 0, 0])
        return scene, settled, be.observe()


def check_mesh_rest(make: Factory) -> tuple[float, str]:
    _, a, b = _settled_mesh(make)
    return float(np.linalg.norm(b.positions[0] - a.positions[0])), "2 s, L block"


def check_mesh_resting_height(make: Factory) -> tuple[float, str]:
    scene, a, _ = _settled_mesh(make)
    want = scene.resting_z(scene.objects[0])
    z = float(a.positions[0, 2])
    return abs(z - want), f"body frame at z = {z:.5f} m, half_height says {want:.5f} m"


def check_mesh_principal_frame(make: Factory) -> tuple[float, str]:
    yaw = 0.3
    _, _, b = _settled_mesh(make, yaw)
    q = b.quaternions[0]
    got = math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2))
    tilt = 2 * math.asin(min(1.0, math.hypot(q[1], q[2])))
    err = max(abs(got - yaw), tilt)
    return err, f"yaw {got:.6f} rad (scene {yaw}), tilt {tilt:.2e} rad after 3 s"


CHECKS: dict[str, Check] = {
    "mesh_replay": check_mesh_replay,
    "mesh_batch_matches_sequential": check_mesh_batch_matches_sequential,
    "mesh_rest": check_mesh_rest,
    "mesh_resting_height": check_mesh_resting_height,
    "mesh_principal_frame": check_mesh_principal_frame,
}
"""Checks that measure a deviation: pass when ``measured <= tolerance``."""


