"""Mesh objects in the MuJoCo backend (see :class:`ocl.scene.Mesh`).

Each convex part is its own mesh asset and its own collision geom on the object's body:
MuJoCo collides a mesh geom with its convex hull, and for a multi-object OBJ it would keep
only the first object's faces (upstream mujoco#911), so one file per part, one geom per
part. Every part geom gets the object's friction, ``priority = 1`` and ``condim = 3``,
exactly as a primitive object's single geom, so the friction rules are the same.

Mass properties are never MuJoCo's own (they disagree with PyBullet's by a factor of five
on these meshes): the body is ``explicitinertial`` with the world's mass, the importer's
centre of mass as ``ipos``, its principal frame as ``iquat`` and principal moments times
the mass as ``inertia`` (scaled with the world's size scale squared). The meshes' own
inertia mode is ``convex`` (the parts are convex), which only keeps MuJoCo's compiler from
rejecting thin parts; the values are not used. A world's size scale sets every part mesh's
``scale``, and the spec is recompiled for that world (a compiled model cannot rescale a
mesh).

Contacts. A scene with mesh objects disables ``nativeccd``, and mesh part geoms get a
contact time constant of :data:`MESH_TIMECONST` = 0.01 s (the stiffest MuJoCo allows at
the default 5 ms step). MuJoCo 4's native single-shot multi-contact gave some resting
convex parts contact points 0.6-1.9 mm deep where the part barely touched the shelf, and
those objects walked across it; thin rods (1.6-2 cm across, small roll inertia) chattered
on the facets of their hull with the default 0.02 s. Measured on 54 ``pybullet_data``
meshes, drift over 2 s after settling: native pipeline worst 58 mm (3 above 0.5 mm);
legacy pipeline worst 1.5 mm (2 above 0.5 mm); legacy with 0.01 s worst 0.08 mm; the legacy
pipeline costs about 40% more time per step on a lone mesh. Boxes and cylinders in a mesh
scene use the legacy pipeline too (their own time constant is unchanged).
"""

from __future__ import annotations

import mujoco
import numpy as np

from ocl.errors import BackendError
from ocl.scene import Mesh, Scene, SceneObject

MESH_TIMECONST = 0.01
"""s: contact time constant of mesh part geoms (MuJoCo's default is 0.02 s); MuJoCo raises
it to twice the timestep when that is larger (``refsafe``)."""

Part = tuple[mujoco.MjsGeom, mujoco.MjsMesh]


def set_options(spec: mujoco.MjSpec, scene: Scene) -> None:
    """Scenes with mesh objects use MuJoCo's legacy convex collision pipeline (libccd with
    multi-run multi-contact) instead of the native one (GJK/EPA with single-shot
    multi-contact); see the module docstring."""
    if any(isinstance(o.shape, Mesh) for o in scene.objects):
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_NATIVECCD)


def check_mesh(o: SceneObject) -> None:
    """A mesh object the engine can build: convex parts and mass properties are given."""
    if isinstance(o.shape, Mesh) and not o.shape.simulable:
        raise BackendError(f"mujoco: object {o.name!r}: mesh {o.shape.file} has no convex "
                           f"parts or mass properties; make them with 'ocl scene import'")


def add_parts(spec: mujoco.MjSpec, body: mujoco.MjsBody, o: SceneObject) -> list[Part]:
    """One mesh asset and one collision geom per convex part of ``o`` on ``body``."""
    assert isinstance(o.shape, Mesh)
    out = []
    for k, file in enumerate(o.shape.parts):
        mesh = spec.add_mesh(name=f"mesh_{o.name}_{k}", file=file)
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
        geom = body.add_geom(name=f"{o.name}_part{k}", type=mujoco.mjtGeom.mjGEOM_MESH,
                             meshname=mesh.name, rgba=list(o.color), condim=3, priority=1,
                             solref=[MESH_TIMECONST, 1.0])
        out.append((geom, mesh))
    return out


def configure(body: mujoco.MjsBody, parts: list[Part], shape: Mesh, mass: float,
              friction: float) -> None:
    """Set one world's values on a mesh object: ``shape`` is already scaled by the world's
    size scale (:meth:`ocl.scene.Mesh.scaled`), ``mass`` and ``friction`` are the world's."""
    mp = shape.mass_properties
    if mp is None:
        raise BackendError(f"mujoco: mesh {shape.file} has no mass properties")
    for geom, mesh in parts:
        mesh.scale = [shape.scale] * 3
        geom.friction = [friction, 0.005, 0.0001]
    q = np.asarray(mp.frame, dtype=float)
    body.mass = mass
    body.ipos = list(mp.com)
    body.iquat = list(q / np.linalg.norm(q))
    body.inertia = [mass * i for i in mp.inertia]
