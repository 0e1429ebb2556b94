"""The shape OCL gives a free body of a MuJoCo world (:mod:`ocl.mjcf.importer`).

A body whose one colliding geom is a box standing on a face becomes a box, an upright
cylinder a cylinder (MuJoCo's half-length is OCL's ``half_height``), each with its pose at
the geom's centre. A body of box and mesh geoms becomes a mesh object: MuJoCo collides every
mesh geom as its convex hull, so each colliding geom is one convex part, written as an OBJ
file in the object's body frame (origin at the body's centre of mass, z up, turned by the
body's yaw), and the non-colliding geoms, if any, are its drawn mesh; the mass properties are
MuJoCo's own (explicit ``<inertial>`` or computed from the geoms), so both engines get the
world's numbers. Anything else (a sphere, a capsule, a lying cylinder, a tilted box, a mix of
geoms OCL has no parts for) raises :class:`Unrepresentable`, and with ``--approximate`` the
body becomes the box, or (round geoms on one vertical axis) the cylinder, that bounds it.

Mesh vertices are read from the mesh file itself where MuJoCo's compiled vertices confirm
the reading (its own are float32): a round trip through MJCF then writes the same parts.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ocl.errors import SceneError
from ocl.mjcf.world import Geom, World, clean, quat_matrix, rot_z, twist_yaw


class Unrepresentable(Exception):
    """OCL has no shape for this body (the message says why)."""


@dataclass(frozen=True)
class Fit:
    """An object's shape fields as a scene file writes them, its pose ``(x, y, yaw)``, the
    world height of its lowest point, and the colliding geom that holds it up."""

    shape: dict[str, Any]
    pose: tuple[float, float, float]
    bottom: float
    contact: Geom


def lowest_geom(world: World, geoms: list[Geom]) -> tuple[float, Geom]:
    """The lowest point (world z) of ``geoms`` and the geom it belongs to."""
    up = np.array([0.0, 0.0, 1.0])
    lows = [(world.interval(g, up)[0], g) for g in geoms]
    return min(lows, key=lambda t: t[0])


def fit_primitive(world: World, geoms: list[Geom]) -> Fit | None:
    """A box or upright cylinder for one colliding geom; None when the geoms are meshes
    or boxes that need parts; raises :class:`Unrepresentable` otherwise."""
    kinds = sorted({g.kind for g in geoms})
    if len(geoms) > 1:
        if set(kinds) <= {"box", "mesh"}:
            return None
        raise Unrepresentable(f"{len(geoms)} colliding geoms ({', '.join(kinds)}): OCL makes "
                              f"one object of several geoms only from boxes and meshes")
    g = geoms[0]
    bottom, _ = lowest_geom(world, geoms)
    if g.kind == "box":
        up = world.upright_box(g)
        if up is None:
            raise Unrepresentable(f"its box is tilted {world.tilt(g):.1f}° from standing on a "
                                  f"face (not upright)")
        c, half, yaw = up
        return Fit({"shape": "box", "half_extents": [clean(h) for h in half]},
                   (clean(c[0]), clean(c[1]), clean(yaw)), bottom, g)
    if g.kind == "cylinder":
        turn = world.upright_cylinder(g)
        if turn is None:
            raise Unrepresentable(f"its cylinder's axis is {world.tilt(g):.1f}° from vertical "
                                  f"(OCL's cylinders stand upright)")
        return Fit({"shape": "cylinder", "radius": clean(g.size[0]),
                    "half_height": clean(g.size[1])},
                   (clean(g.pos[0]), clean(g.pos[1]), clean(turn)), bottom, g)
    if g.kind == "mesh":
        return None
    raise Unrepresentable(f"a {g.kind} geom (OCL has boxes, upright cylinders and meshes)")


def bound(world: World, geoms: list[Geom], yaw: float) -> tuple[dict[str, Any], np.ndarray]:
    """The cylinder (round geoms on one vertical axis) or the box (turned by ``yaw``) that
    bounds ``geoms``: scene-file shape fields and the shape's world centre (3,)."""
    round_ = all(g.kind == "sphere" or (g.kind in ("cylinder", "capsule")
                                        and world.upright_cylinder(g) is not None)
                 for g in geoms)
    if round_ and all(np.allclose(g.pos[:2], geoms[0].pos[:2], atol=1e-6) for g in geoms):
        lo, hi = world.aabb(geoms)
        r = max(float(g.size[0]) for g in geoms)
        centre = np.array([geoms[0].pos[0], geoms[0].pos[1], (lo[2] + hi[2]) / 2])
        return {"shape": "cylinder", "radius": clean(r),
                "half_height": clean((hi[2] - lo[2]) / 2)}, centre
    lo, hi = world.aabb(geoms, yaw)
    centre = rot_z(yaw) @ ((lo + hi) / 2)
    return {"shape": "box", "half_extents": [clean(h) for h in (hi - lo) / 2]}, centre


def describe(shape: dict[str, Any]) -> str:
    """``box 6 x 4 x 12 cm`` / ``cylinder r 3 cm, 12 cm tall`` for messages."""
    if shape["shape"] == "box":
        return "box " + " x ".join(f"{200 * h:.3g}" for h in shape["half_extents"]) + " cm"
    return (f"cylinder r {100 * shape['radius']:.3g} cm, {200 * shape['half_height']:.3g} cm "
            f"tall")


# ------------------------------------------------------------------------------- meshes


def _trimesh() -> Any:
    try:
        import trimesh
    except ImportError:
        raise SceneError("importing MJCF mesh geoms needs trimesh: pip install "
                         "'ocl[meshes]'") from None
    return trimesh


def _mesh_file(world: World, g: Geom) -> Path | None:
    """The file of a mesh geom's mesh, resolved as MuJoCo does (absolute, or under the
    compiler's meshdir / assetdir, relative to the world file's folder)."""
    mesh = int(world.model.geom_dataid[g.id])
    if mesh >= len(world.spec.meshes):
        return None
    file = world.spec.meshes[mesh].file
    if not file:
        return None
    p = Path(file)
    if not p.is_absolute():
        p = Path(world.path).parent / (world.spec.meshdir or "") / p
    return p if p.is_file() else None


def mesh_points(world: World, g: Geom) -> tuple[np.ndarray, np.ndarray]:
    """World vertices (n, 3) and triangles (m, 3) of a mesh geom: the file's own float64
    coordinates when MuJoCo's compiled (float32) vertices confirm them, else MuJoCo's."""
    pos, rot = world.mesh_frame(g.id)
    m = world.model
    mesh = int(m.geom_dataid[g.id])
    compiled = world.local_vertices(g.id) @ rot.T + pos
    faces = world.local_faces(g.id)
    path = _mesh_file(world, g)
    if path is not None and path.suffix.lower() in (".obj", ".stl"):
        try:
            loaded = _trimesh().load(str(path), process=False, force="mesh")
            v = np.asarray(loaded.vertices, dtype=float) * m.mesh_scale[mesh]
            f = np.asarray(loaded.faces, dtype=np.int64)
        except Exception:  # an unreadable file: MuJoCo's reading stands
            return compiled, faces
        local = (v - m.mesh_pos[mesh]) @ quat_matrix(m.mesh_quat[mesh])
        exact = local @ rot.T + pos
        size = float(np.ptp(compiled, axis=0).max()) + 1e-12
        if len(exact) and np.allclose(exact.min(axis=0), compiled.min(axis=0), atol=1e-5 * size) \
                and np.allclose(exact.max(axis=0), compiled.max(axis=0), atol=1e-5 * size):
            return exact, f
    return compiled, faces


def _box_points(g: Geom) -> np.ndarray:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return (signs * g.size) @ g.rot.T + g.pos


def _primitive_mesh(g: Geom) -> Any:
    """A drawable triangle mesh (world frame) of a non-mesh visual geom."""
    tm = _trimesh()
    s = g.size
    if g.kind == "box":
        mesh = tm.creation.box(extents=2 * s)
    elif g.kind == "cylinder":
        mesh = tm.creation.cylinder(radius=s[0], height=2 * s[1], sections=32)
    elif g.kind == "capsule":
        mesh = tm.creation.capsule(height=2 * s[1], radius=s[0])
    elif g.kind in ("sphere", "ellipsoid"):
        mesh = tm.creation.icosphere(subdivisions=2, radius=1.0)
        mesh.apply_scale(s if g.kind == "ellipsoid" else s[0])
    else:
        return None
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = g.rot, g.pos
    mesh.apply_transform(t)
    return mesh


def _as_written(v: np.ndarray) -> np.ndarray:
    from ocl.meshes.geometry import OBJ_DIGITS

    return np.char.mod(f"%.{OBJ_DIGITS}g", v).astype(float)


def _mass_properties(world: World, bodies: list[int], frame: np.ndarray,
                     com: np.ndarray) -> tuple[list[float], list[float]]:
    """Principal moments per kg and their frame (w, x, y, z) of ``bodies`` together, about
    their centre of mass ``com``, in the axes ``frame`` (3, 3): MuJoCo's inertia."""
    from ocl.geometry import quaternion_of
    from ocl.meshes.pose import principal_frame

    m = world.model
    mass = float(sum(m.body_mass[b] for b in bodies))
    root_q = world.body_quat(bodies[0])
    if len(bodies) == 1 and abs(root_q[1]) < 1e-12 and abs(root_q[2]) < 1e-12:
        # the body frame is OCL's (upright): MuJoCo's principal inertia, as compiled
        b = bodies[0]
        q = np.asarray(m.body_iquat[b], dtype=float)
        return [float(i) / mass for i in m.body_inertia[b]], list(q / np.linalg.norm(q))
    total = np.zeros((3, 3))
    for b in bodies:
        r = world.body_com(b) - com
        total += world.body_inertia_world(b) + m.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
    moments, axes = principal_frame(frame.T @ total @ frame / mass)
    return [float(i) for i in moments], list(quaternion_of(axes))


def fit_mesh(world: World, bodies: list[int], collide: list[Geom], visual: list[Geom],
             folder: Path) -> tuple[Fit, list[str]]:
    """A mesh object of ``collide`` (boxes and meshes: one convex part each, its hull),
    drawn as ``visual`` (or as its parts): part and visual OBJ files written into
    ``folder``; the fit and notes."""
    from ocl.meshes.cache import Part
    from ocl.meshes.geometry import MAX_FACES, write_obj

    tm = _trimesh()
    m = world.model
    notes: list[str] = []
    mass = float(sum(m.body_mass[b] for b in bodies))
    com = sum((m.body_mass[b] * world.body_com(b) for b in bodies), np.zeros(3)) / mass
    yaw = twist_yaw(world.body_quat(bodies[0]))
    frame = rot_z(yaw)

    def local(p: np.ndarray) -> np.ndarray:
        return (p - com) @ frame

    parts = []
    for g in collide:
        pts = _box_points(g) if g.kind == "box" else mesh_points(world, g)[0]
        try:
            hull = tm.convex.convex_hull(local(pts))
            ok = hull.volume > 0
        except Exception:  # qhull refuses a flat point set
            ok = False
        if not ok:
            raise Unrepresentable(f"its geom {g.name!r} encloses no volume")
        parts.append(Part(_as_written(np.asarray(hull.vertices)), np.asarray(hull.faces)))
    drawn = []
    for g in visual:
        if g.kind == "mesh":
            v, f = mesh_points(world, g)
            drawn.append(tm.Trimesh(local(v), f, process=False))
        else:
            prim = _primitive_mesh(g)
            if prim is not None:
                drawn.append(tm.Trimesh(local(np.asarray(prim.vertices)), prim.faces,
                                        process=False))
    if sum(len(d.faces) for d in drawn) > MAX_FACES:
        notes.append(f"its drawn mesh has more than {MAX_FACES} triangles: drawn as its "
                     f"convex parts")
        drawn = []
    if not drawn:
        drawn = [tm.Trimesh(p.vertices, p.faces, process=False) for p in parts]
    vis = tm.util.concatenate(drawn) if len(drawn) > 1 else drawn[0]
    visual_part = Part(_as_written(np.asarray(vis.vertices)), np.asarray(vis.faces))
    folder.mkdir(parents=True, exist_ok=True)
    files = []
    for k, p in enumerate(parts):
        write_obj(folder / f"part_{k}.obj", p, f"OCL import of MJCF geom {collide[k].name}, "
                                               f"convex part {k}, body frame, m")
        files.append(str(folder / f"part_{k}.obj"))
    write_obj(folder / "visual.obj", visual_part, "OCL import of an MJCF body, drawn mesh")
    inertia, quat = _mass_properties(world, bodies, frame, com)
    lowest = min(float(p.vertices[:, 2].min()) for p in parts)
    radius = max(float(np.max(np.hypot(v[:, 0], v[:, 1])))
                 for v in [p.vertices for p in parts] + [visual_part.vertices])
    # The solid's volume (informational: mass and inertia are MuJoCo's): the drawn mesh's
    # when it is closed, as the mesh importer measures it, else the parts' (overlaps twice).
    solid = tm.Trimesh(visual_part.vertices, visual_part.faces, process=False)
    volume = (float(solid.volume) if solid.is_watertight and solid.volume > 0 else
              sum(float(tm.Trimesh(p.vertices, p.faces, process=False).volume) for p in parts))
    shape = {"shape": "mesh", "file": str(folder / "visual.obj"), "scale": 1.0,
             "half_height": -lowest, "footprint_radius": radius, "parts": files,
             "mass_properties": {"inertia": inertia, "com": [0.0, 0.0, 0.0], "frame": quat,
                                 "volume": abs(volume)}}
    contact = lowest_geom(world, collide)[1]
    return Fit(shape, (clean(com[0]), clean(com[1]), clean(yaw)), com[2] + lowest,
               contact), notes


def colour(world: World, geoms: list[Geom]) -> list[float]:
    """RGBA of the first drawn geom (a geom's own colour, or its material's when the geom
    keeps MuJoCo's default grey), to 6 decimals (MuJoCo keeps colours as float32)."""
    m = world.model
    g = geoms[0].id
    rgba = np.asarray(m.geom_rgba[g], dtype=float)
    mat = int(m.geom_matid[g])
    if mat >= 0 and np.allclose(rgba, [0.5, 0.5, 0.5, 1.0]):
        rgba = np.asarray(m.mat_rgba[mat], dtype=float)
    return [round(min(1.0, max(0.0, float(c))), 6) for c in rgba]


def friction_against(world: World, geom: Geom, surface: Geom | None) -> float:
    """The sliding friction MuJoCo gives contacts of ``geom`` with ``surface``: the geom of
    higher priority decides, equal priorities take the larger coefficient."""
    m = world.model
    own = float(m.geom_friction[geom.id][0])
    if surface is None:
        return own
    other = float(m.geom_friction[surface.id][0])
    pa, pb = int(m.geom_priority[geom.id]), int(m.geom_priority[surface.id])
    if pa != pb:
        return own if pa > pb else other
    return max(own, other)


__all__ = ["Fit", "Unrepresentable", "bound", "colour", "describe", "fit_mesh",
           "fit_primitive", "friction_against", "lowest_geom"]
