"""Mesh geometry for scene import: load, repair, decompose, mass properties (trimesh).

:func:`process_mesh` turns a mesh file (OBJ, STL, PLY, GLB/glTF, DAE, OFF) into a
:class:`ProcessedMesh`: a visual mesh and convex collision parts in the object's *body
frame*, in metres, with the mass properties computed once. Both engines then read the same
part files and set the same numbers (their own mesh inertias disagree, see ``docs/design.md``).

Steps, each recorded in :attr:`ProcessedMesh.notes` when it changes something:

1. **Load** every triangle mesh in the file (an OBJ's objects stay separate), reject empty
   or non-finite geometry.
2. **Repair**: merge duplicate vertices (texture and normal seams split them), drop
   degenerate and duplicate faces and unreferenced vertices, fill small holes, make the
   winding consistent and the normals point outwards.
3. **Convex parts**: a file whose bodies are each convex (an OBJ written by V-HACD, such
   as ``pybullet_data``'s ``random_urdfs``, ``duck_vhacd.obj``, ``teddy2_VHACD_CHs.obj``)
   keeps them as its parts; a convex mesh is its own hull; anything else is decomposed with
   V-HACD 4 (``vhacdx``), cached on disk (:class:`DecompositionCache`). Decomposition runs
   in the file's own units and orientation, so the cache serves any later scale or pose.
4. **Scale** (``"auto"``: a file whose largest extent is already 2-15 cm is taken to be in
   metres; anything else is scaled so its largest extent is :data:`AUTO_SIZE` = 8 cm;
   ``pybullet_data``'s meshes are in assorted units, from 1 unit = 1 m for the mug to
   ~8 units per object for ``random_urdfs``), optionally per axis.
5. **Rest pose**: the body's z axis must point up when the object rests, because the core
   places it upright and counts a tilt past 45° as toppled. ``"auto"`` keeps the file's
   orientation when it is a stable resting pose of the parts' hull (trimesh's quasi-static
   stable poses) and otherwise turns the mesh into its most probable stable pose.
6. **Body frame**: the origin moves to the centre of mass, so ``com`` is zero; the lowest
   point of the collision parts is then ``half_height`` below it, exactly what
   :meth:`ocl.scene.Scene.resting_z` assumes.
7. **Mass properties** per kilogram from the solid (the repaired mesh if it is watertight,
   else the union of its convex parts, overlaps counted twice: < 0.5% on the pybullet_data
   assets), principal moments and the principal frame as a quaternion. The frame is chosen
   closest to the body axes, and is exactly the identity when the tensor is diagonal.

The decomposer and its cache live in :mod:`ocl.meshes.cache`, resting poses and inertial
frames in :mod:`ocl.meshes.pose`; :mod:`ocl.meshes.importer` puts processed meshes into scenes.
"""

from __future__ import annotations

import dataclasses
import hashlib
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ocl.errors import SceneError
from ocl.geometry import quaternion_of
from ocl.meshes.cache import (
    Decomposition,
    DecompositionCache,
    Part,
    decomposer_version,
    default_cache_dir,
)
from ocl.meshes.cache import run_vhacd as _run_vhacd
from ocl.meshes.pose import (
    Rest,
    _trimesh,
    principal_frame,
    rest_rotation,
    topple_margin,
)
from ocl.scene import MassProperties

if TYPE_CHECKING:
    import trimesh

SUPPORTED_FORMATS: dict[str, str] = {
    ".obj": "OBJ", ".stl": "STL", ".ply": "PLY", ".glb": "GLB", ".gltf": "glTF",
    ".dae": "DAE (COLLADA)", ".off": "OFF",
}
MAX_FACES = 50_000
"""The most triangles of a mesh file to import (repair and V-HACD grow with it)."""
AUTO_SIZE = 0.08
"""m: largest extent of an object scaled with ``scale="auto"`` (hand-sized; the gripper
opens 10 cm and the default scene's objects are 6-13 cm)."""
METRE_RANGE = (0.02, 0.15)
"""m: a file whose largest extent lies in this range is taken to be in metres by ``auto``."""
MIN_SIZE = 0.005
"""m: smallest largest-extent of an imported object (smaller ones are not simulable)."""
CONVEX_TOLERANCE = 0.01
"""A body counts as convex when no vertex lies deeper inside its hull than this share of
its size and (closed bodies) its volume is within this share of the hull's."""
MIN_PART_SHARE = 1e-4
"""Convex parts with less than this share of the parts' volume are dropped (slivers)."""
OBJ_DIGITS = 12
"""Significant digits of vertex coordinates in written OBJ files; the mass properties are
computed from the coordinates as written, so both engines read exactly that geometry."""
Scale = float | tuple[float, float, float] | Literal["auto"]


# ------------------------------------------------------------------------------ values

__all__ = ["SUPPORTED_FORMATS", "Decomposition", "DecompositionCache", "Part", "ProcessedMesh",
           "Rest", "default_cache_dir", "principal_frame", "process_mesh", "quaternion_of",
           "topple_margin", "write_obj"]


@dataclass(frozen=True, eq=False)
class ProcessedMesh:
    """A mesh ready for a scene, in its body frame (origin at the centre of mass, z up at
    rest), in metres.

    visual: the repaired mesh; parts: the convex collision parts; volume (m³) and
    inertia (3, 3) per kilogram about the centre of mass in body axes, of the solid named by
    ``mass_source``; principal moments (3,) and ``frame`` (w, x, y, z) of the same tensor;
    half_height: centre of mass above the parts' lowest point; footprint_radius: the x-y
    radius about the origin that bounds parts and visual; ``transform``: body = rotation @
    (scale * file) + offset; ``decomposition``: how the parts were made (``method`` one of
    ``convex``, ``pre-decomposed``, ``vhacdx``; for ``vhacdx`` its parameters, cache key,
    whether the cache answered and the seconds spent).
    """

    source: Path
    sha256: str
    visual: Part
    parts: tuple[Part, ...]
    volume: float
    inertia: np.ndarray
    principal: tuple[float, float, float]
    frame: tuple[float, float, float, float]
    half_height: float
    footprint_radius: float
    extents: tuple[float, float, float]
    transform: dict[str, list]
    decomposition: dict[str, Any]
    mass_source: str
    notes: tuple[str, ...]

    @property
    def cache_hit(self) -> bool:
        """Whether the convex decomposition came from the cache (False: none was needed)."""
        return bool(self.decomposition.get("cache_hit", False))

    def mass_properties(self) -> MassProperties:
        return MassProperties(self.principal, (0.0, 0.0, 0.0), self.frame, self.volume)

    def info(self) -> dict[str, Any]:
        """What ``mesh.json`` records next to the written parts (plain JSON data)."""
        return {
            "source": str(self.source), "sha256": self.sha256,
            "transform": self.transform, "extents": list(self.extents),
            "half_height": self.half_height, "footprint_radius": self.footprint_radius,
            "mass_properties": {
                "per_kg": True, "source": self.mass_source, "volume": self.volume,
                "com": [0.0, 0.0, 0.0], "inertia_tensor": self.inertia.tolist(),
                "principal_inertia": list(self.principal), "principal_frame": list(self.frame),
            },
            "decomposition": self.decomposition, "notes": list(self.notes),
        }


# ----------------------------------------------------------------------------- loading


def _check_file(path: Path) -> None:
    if not path.exists():
        raise SceneError(f"{path}: mesh file not found")
    if not path.is_file():
        raise SceneError(f"{path}: not a file")
    if path.suffix.lower() not in SUPPORTED_FORMATS:
        raise SceneError(f"{path}: unsupported mesh format {path.suffix or '(no suffix)'!r}; "
                         f"supported: {', '.join(SUPPORTED_FORMATS)}")


def _load_pieces(path: Path) -> list[trimesh.Trimesh]:
    """Every triangle mesh in the file, placed by the file's scene graph, unprocessed."""
    tm = _trimesh()
    suffix = path.suffix.lower()
    kwargs: dict[str, Any] = {"process": False}
    if suffix == ".obj":  # keep an OBJ's objects apart: they may be convex parts already
        kwargs.update(split_objects=True, group_material=False)
    try:
        # trimesh >= 4.6 names the scene loader; older releases reach it through load()
        load_scene = getattr(tm, "load_scene", None)
        loaded = (load_scene(str(path), **kwargs) if load_scene is not None
                  else tm.load(str(path), force="scene", **kwargs))
        pieces = [g for g in loaded.dump() if isinstance(g, tm.Trimesh)]
    except ImportError as e:
        raise SceneError(f"{path}: reading {SUPPORTED_FORMATS[suffix]} files needs the "
                         f"Python package {e.name or 'that trimesh asks for'} (pip install "
                         f"'ocl[meshes]')") from None
    except Exception as e:  # trimesh raises assorted errors for malformed files
        reason = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise SceneError(f"{path}: cannot read this {SUPPORTED_FORMATS[suffix]} file "
                         f"({reason})") from None
    pieces = [p for p in pieces if len(p.faces) > 0]
    if not pieces:
        raise SceneError(f"{path}: the file holds no triangles (empty geometry)")
    for p in pieces:
        if not np.all(np.isfinite(p.vertices)):
            raise SceneError(f"{path}: the mesh has non-finite vertex coordinates (NaN or inf)")
        if np.any(p.faces < 0) or np.any(p.faces >= len(p.vertices)):
            raise SceneError(f"{path}: the mesh has faces that index missing vertices")
    return pieces


def _repair(mesh: trimesh.Trimesh, notes: list[str], label: str) -> trimesh.Trimesh | None:
    """Repair in place (see the module docstring); None when nothing is left."""
    n_vertices, n_faces = len(mesh.vertices), len(mesh.faces)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    if len(mesh.vertices) < n_vertices:
        notes.append(f"{label}: merged {n_vertices - len(mesh.vertices)} duplicate vertices")
    keep = mesh.nondegenerate_faces()
    if not keep.all():
        notes.append(f"{label}: removed {int((~keep).sum())} degenerate faces")
        mesh.update_faces(keep)
    keep = mesh.unique_faces()
    if not keep.all():
        notes.append(f"{label}: removed {int((~keep).sum())} duplicate faces")
        mesh.update_faces(keep)
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        notes.append(f"{label}: dropped (every face was degenerate)")
        return None
    if not mesh.is_watertight:
        before = len(mesh.faces)
        mesh.fill_holes()
        if len(mesh.faces) > before:
            notes.append(f"{label}: filled holes with {len(mesh.faces) - before} faces")
        if not mesh.is_watertight:
            notes.append(f"{label}: not watertight (open surface)")
    faces = mesh.faces.copy()
    mesh.fix_normals()
    if faces.shape != mesh.faces.shape or not np.array_equal(faces, mesh.faces):
        notes.append(f"{label}: made the face winding consistent and the normals outward")
    if n_faces != len(mesh.faces) or n_vertices != len(mesh.vertices):
        mesh.remove_unreferenced_vertices()
    return mesh


def _hull(vertices: np.ndarray) -> trimesh.Trimesh | None:
    """The convex hull of points, or None when they span no volume."""
    tm = _trimesh()
    try:
        # A flat set makes trimesh divide by its zero volume: that is the answer, not a bug.
        with np.errstate(invalid="ignore", divide="ignore"):
            hull = tm.convex.convex_hull(np.asarray(vertices, dtype=float))
            ok = bool(hull.volume > 0)
    except Exception:  # qhull refuses flat or degenerate point sets
        return None
    return hull if ok else None


def _depth_inside(points: np.ndarray, hull: trimesh.Trimesh) -> np.ndarray:
    """(n,) distance of each point below the hull's surface (0 on it, < 0 outside)."""
    normals = hull.face_normals
    offsets = np.einsum("ij,ij->i", normals, hull.triangles[:, 0])
    out = np.empty(len(points))
    for lo in range(0, len(points), 4096):  # bounded memory: n x faces at a time
        chunk = points[lo:lo + 4096]
        out[lo:lo + 4096] = np.min(offsets[None] - chunk @ normals.T, axis=1)
    return out


def _is_convex(mesh: trimesh.Trimesh) -> bool:
    hull = _hull(mesh.vertices)
    if hull is None:
        return False
    size = float(np.max(hull.extents))
    if np.max(_depth_inside(mesh.vertices, hull)) > CONVEX_TOLERANCE * size:
        return False
    return not (mesh.is_watertight and mesh.volume < (1 - CONVEX_TOLERANCE) * hull.volume)


# ------------------------------------------------------------------------------ frames


def _scale_vector(scale: Scale, extents: np.ndarray, path: Path) -> np.ndarray:
    if isinstance(scale, str):
        if scale != "auto":
            raise SceneError(f"{path}: scale must be 'auto', a positive number or three, got "
                             f"{scale!r}")
        largest = float(np.max(extents))
        if METRE_RANGE[0] <= largest <= METRE_RANGE[1]:
            return np.ones(3)
        s = AUTO_SIZE / largest
        return np.full(3, float(f"{s:.3g}"))  # three digits: a readable scale in the files
    v = np.broadcast_to(np.asarray(scale, dtype=float), (3,)).copy() \
        if np.ndim(scale) == 0 or np.size(scale) == 3 else None
    if v is None or not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise SceneError(f"{path}: scale must be a positive finite number (or three), got "
                         f"{scale!r}")
    return v


def _as_written(vertices: np.ndarray) -> np.ndarray:
    """Coordinates as :func:`write_obj` writes them (so mass properties match the files)."""
    return np.char.mod(f"%.{OBJ_DIGITS}g", vertices).astype(float)


def write_obj(path: Path, part: Part, comment: str = "") -> None:
    """A plain OBJ (vertices and triangles only), read alike by MuJoCo and PyBullet."""
    lines = [f"# {comment}"] if comment else []
    lines += [" ".join(["v", *(f"{x:.{OBJ_DIGITS}g}" for x in v)]) for v in part.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in part.faces]
    path.write_text("\n".join(lines) + "\n")


# ---------------------------------------------------------------------------- pipeline


def process_mesh(path: str | Path, *, scale: Scale = "auto", rest: Rest = "auto",
                 decomposition: Decomposition | None = None,
                 cache: DecompositionCache | None = None) -> ProcessedMesh:
    """Load, repair, decompose and measure one mesh file; see the module docstring.

    ``scale``: ``"auto"``, a number, or three per-axis factors applied to the file's
    coordinates; ``rest``: ``"auto"``, ``"file"`` (keep the file's orientation) or
    ``"stable"`` (the most probable stable pose); ``cache``: where decompositions are kept
    (default: :func:`default_cache_dir`). Raises :class:`~ocl.errors.SceneError` with one
    line naming the file for every bad input.
    """
    path = Path(path)
    if rest not in ("auto", "file", "stable"):
        raise SceneError(f"{path}: rest must be 'auto', 'file' or 'stable', got {rest!r}")
    _check_file(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise SceneError(f"{path}: cannot read mesh file ({e.strerror})") from None
    tm = _trimesh()
    decomposition = decomposition or Decomposition()
    cache = cache if cache is not None else DecompositionCache()
    notes: list[str] = []
    pieces = []
    raw = _load_pieces(path)
    faces = sum(len(p.faces) for p in raw)
    if faces > MAX_FACES:
        raise SceneError(f"{path}: {faces} triangles, more than the {MAX_FACES} an object may "
                         f"have (decomposing it would take very long): simplify the mesh "
                         f"first")
    for i, piece in enumerate(raw):
        repaired = _repair(piece, notes, f"body {i}" if len(raw) > 1 else "mesh")
        if repaired is not None:
            pieces.append(repaired)
    if not pieces:
        raise SceneError(f"{path}: no non-degenerate triangles left after repair")
    merged = pieces[0] if len(pieces) == 1 else tm.util.concatenate(pieces)
    extents = np.asarray(merged.extents, dtype=float)
    hull = _hull(merged.vertices)
    if hull is None or hull.volume <= 1e-9 * float(np.max(extents)) ** 3:
        raise SceneError(f"{path}: the mesh has zero volume (flat or degenerate geometry "
                         f"cannot rest or collide as a solid)")

    # -- convex parts, in file units
    if len(pieces) == 1:
        split = [p for p in merged.split(only_watertight=False) if len(p.faces) >= 4]
        if len(split) > 1:
            pieces = split
    info: dict[str, Any]
    convex_bodies = len(pieces) > 1 and all(_is_convex(p) for p in pieces)
    if convex_bodies and len(pieces) > decomposition.max_parts:
        notes.append(f"the file's {len(pieces)} convex bodies are more than max_parts = "
                     f"{decomposition.max_parts}: decomposed again")
    if convex_bodies and len(pieces) <= decomposition.max_parts:
        parts = [Part(h.vertices, h.faces) for h in (_hull(p.vertices) for p in pieces)
                 if h is not None]
        info = {"method": "pre-decomposed"}
        notes.append(f"the file's {len(pieces)} bodies are convex: used as the parts")
    elif _is_convex(merged):
        parts = [Part(hull.vertices, hull.faces)]
        info = {"method": "convex"}
    else:
        key = cache.key(merged.vertices, merged.faces, decomposition)
        t0 = time.perf_counter()
        cached = cache.get(key)
        if cached is not None:
            cache.hits += 1
            parts = cached
        else:
            cache.misses += 1
            parts = _run_vhacd(merged.vertices, merged.faces, decomposition)
            if not cache.put(key, parts):
                notes.append(f"could not write the decomposition cache in {cache.folder}")
        # Re-hull every part: outward winding and no interior points, whatever V-HACD gave.
        parts = [Part(h.vertices, h.faces) for h in (_hull(p.vertices) for p in parts)
                 if h is not None]
        if not parts:
            raise SceneError(f"{path}: the convex decomposition returned no solid parts")
        info = {"method": "vhacdx", "decomposer": decomposer_version(),
                "params": dataclasses.asdict(decomposition), "cache_key": key,
                "cache_hit": cached is not None, "seconds": round(time.perf_counter() - t0, 3)}

    # -- scale, rest pose, body frame
    s = _scale_vector(scale, extents, path)
    if float(np.max(extents * s)) < MIN_SIZE:
        raise SceneError(f"{path}: at scale {_show_scale(s)} the object is "
                         f"{1000 * float(np.max(extents * s)):.2g} mm across, smaller than "
                         f"{1000 * MIN_SIZE:g} mm: not simulable (check the file's units)")
    parts = [Part(p.vertices * s, p.faces) for p in parts]
    visual_v = np.asarray(merged.vertices, dtype=float) * s
    visual_f = np.asarray(merged.faces, dtype=np.int64)

    solid_watertight = bool(merged.is_watertight and merged.volume > 0)
    if solid_watertight:
        solid = tm.Trimesh(visual_v, visual_f, process=False)
        mass_source = "mesh" if info["method"] != "pre-decomposed" else "parts"
    else:
        solid = tm.util.concatenate([tm.Trimesh(p.vertices, p.faces, process=False)
                                     for p in parts])
        mass_source = "parts"
        notes.append("mass properties from the convex parts (the mesh is not watertight)")
    if mass_source == "parts" and len(parts) > 1:
        notes.append("overlaps between parts count twice in the mass properties")
    part_hull = _hull(np.concatenate([p.vertices for p in parts]))
    if part_hull is None or solid.volume <= 0:
        raise SceneError(f"{path}: the mesh has zero volume after processing")
    rot = rest_rotation(part_hull, np.asarray(solid.center_mass), rest, notes)

    def to_body(v: np.ndarray) -> np.ndarray:
        return v @ rot.T

    parts = [Part(to_body(p.vertices), p.faces) for p in parts]
    visual_v = to_body(visual_v)
    solid = tm.Trimesh(to_body(np.asarray(solid.vertices)), solid.faces, process=False)
    com = np.asarray(solid.center_mass, dtype=float)
    parts = [Part(_as_written(p.vertices - com), p.faces) for p in parts]
    visual = Part(_as_written(visual_v - com), visual_f)
    solid = tm.Trimesh(_as_written(np.asarray(solid.vertices) - com), solid.faces,
                       process=False)

    # -- drop slivers, measure
    volumes = np.array([max(0.0, _hull_volume(p.vertices)) for p in parts])
    keep = volumes >= MIN_PART_SHARE * volumes.sum()
    if not keep.all():
        notes.append(f"dropped {int((~keep).sum())} sliver parts")
        parts = [p for p, k in zip(parts, keep, strict=True) if k]
    volume = float(solid.volume)
    inertia = np.asarray(solid.moment_inertia, dtype=float) / volume
    moments, axes = principal_frame(inertia)
    lowest = min(float(p.vertices[:, 2].min()) for p in parts)
    radius = max(float(np.max(np.hypot(v[:, 0], v[:, 1])))
                 for v in [p.vertices for p in parts] + [visual.vertices])
    all_v = np.concatenate([p.vertices for p in parts])
    body_extents = all_v.max(axis=0) - all_v.min(axis=0)
    offset = -com
    return ProcessedMesh(
        source=path.absolute(), sha256=hashlib.sha256(data).hexdigest(), visual=visual,
        parts=tuple(parts), volume=volume, inertia=inertia,
        principal=(float(moments[0]), float(moments[1]), float(moments[2])),
        frame=quaternion_of(axes), half_height=-lowest, footprint_radius=radius,
        extents=(float(body_extents[0]), float(body_extents[1]), float(body_extents[2])),
        transform={"scale": s.tolist(), "rotation": rot.tolist(), "offset": offset.tolist()},
        decomposition=info, mass_source=mass_source, notes=tuple(notes))


def _hull_volume(vertices: np.ndarray) -> float:
    hull = _hull(vertices)
    return 0.0 if hull is None else float(hull.volume)


def _show_scale(s: np.ndarray) -> str:
    return f"{s[0]:g}" if np.all(s == s[0]) else ",".join(f"{x:g}" for x in s)
