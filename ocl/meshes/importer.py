"""Mesh objects in scenes: import mesh files onto a scene's shelf, and save self-contained
scene folders.

:func:`import_meshes` processes each file with :func:`ocl.meshes.geometry.process_mesh` (load,
repair, convex decomposition cached on disk, mass properties computed once, body frame at
the centre of mass, z up at rest), places the object resting on the shelf at a free spot
or a given pose, and returns the new scene; :func:`save_scene` writes it with its meshes
next to it::

    new.yaml
    meshes/<name>/visual.obj     the repaired mesh (drawn by PyBullet)
    meshes/<name>/part_<k>.obj   convex collision parts, body frame, metres
    meshes/<name>/mesh.json      source, transform, mass properties, decomposition, repairs

Paths inside the folder are written relative to the scene file, so the folder can be moved.
Nothing is written before everything has succeeded: meshes are processed and placed in
memory (parts staged in a temporary folder outside the output), then each mesh folder is
renamed into place and the scene file is written under a temporary name and renamed.

:func:`fill_shelf_with_meshes` is the scene-family generator: it fills a base scene's shelf
with meshes drawn from a list, from a seed.

A free spot is one where the object's footprint disc (radius ``footprint_radius``, the
same test as :func:`ocl.scene.footprints_overlap`) stays :data:`EDGE` inside the shelf,
:data:`GAP` from every other object and :data:`ROBOT_CLEARANCE` from the gripper's start
footprint; among :data:`CANDIDATES` seeded draws the one with the most clearance wins, so
imported objects go to open space.
"""

from __future__ import annotations

import dataclasses
import glob
import json
import math
import os
import re
import shutil
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ocl.catalog import from_dict, save, to_dict
from ocl.errors import SceneError
from ocl.meshes.geometry import (
    SUPPORTED_FORMATS,
    Decomposition,
    DecompositionCache,
    Part,
    ProcessedMesh,
    Rest,
    Scale,
    process_mesh,
    write_obj,
)
from ocl.planning.uncertainty import robot_footprint_objects
from ocl.scene import Mesh, Pose2D, Scene, SceneObject, footprints_overlap
from ocl.tasks import with_subject

EDGE = 0.01
"""m: how far inside the shelf's edges an imported footprint stays."""
GAP = 0.01
"""m: least clearance between an imported footprint and any other object's."""
ROBOT_CLEARANCE = 0.02
"""m: least clearance between an imported footprint and the gripper's start footprint."""
CANDIDATES = 400
"""Seeded positions drawn when looking for a free spot."""
MESH_FOLDER = "meshes"
TARGET_COLOR = (0.1, 0.75, 0.2, 1.0)
PALETTE: tuple[tuple[float, float, float, float], ...] = (
    (0.85, 0.35, 0.2, 1.0), (0.2, 0.4, 0.85, 1.0), (0.9, 0.7, 0.15, 1.0),
    (0.6, 0.3, 0.7, 1.0), (0.3, 0.7, 0.75, 1.0), (0.8, 0.5, 0.6, 1.0),
)


@dataclass(frozen=True)
class MeshImport:
    """One mesh file to import and how.

    ``name`` (default: the file's stem, made unique), ``mass`` (kg) or ``density``
    (kg/m³, times the solid's volume; default: the middle of the scene's mass bounds),
    ``scale`` (see :func:`~ocl.meshes.geometry.process_mesh`), ``friction`` (default: the
    middle of the scene's friction bounds), ``pose`` (default: a free spot), ``rest``.
    """

    path: Path
    name: str | None = None
    mass: float | None = None
    density: float | None = None
    scale: Scale = "auto"
    friction: float | None = None
    pose: Pose2D | None = None
    rest: Rest = "auto"
    color: tuple[float, float, float, float] | None = None


@dataclass(frozen=True, eq=False)
class ImportedObject:
    """An object made from a mesh: its scene object and how its mesh was processed."""

    object: SceneObject
    mesh: ProcessedMesh


# --------------------------------------------------------------------------- placement


def _clearance(scene: Scene, o: SceneObject, others: Sequence[SceneObject]) -> float:
    """Least gap (m) between ``o``'s footprint disc and the shelf edges and other discs."""
    sh, r = scene.shelf, o.shape.footprint_radius
    gaps = [o.pose.x - r - sh.x_min, sh.x_max - o.pose.x - r,
            o.pose.y - r - sh.y_min, sh.y_max - o.pose.y - r]
    gaps += [math.hypot(o.pose.x - p.pose.x, o.pose.y - p.pose.y) - r - p.shape.footprint_radius
             for p in others]
    return min(gaps)


def _fits(scene: Scene, o: SceneObject, others: Sequence[SceneObject],
          robot: Sequence[SceneObject]) -> bool:
    sh, r = scene.shelf, o.shape.footprint_radius + EDGE
    if not (sh.x_min + r <= o.pose.x <= sh.x_max - r and sh.y_min + r <= o.pose.y <= sh.y_max - r):
        return False
    if any(footprints_overlap(o, part, ROBOT_CLEARANCE) for part in robot):
        return False
    return not any(footprints_overlap(o, p, GAP) for p in others)


def free_spot(scene: Scene, obj: SceneObject, rng: np.random.Generator,
              others: Sequence[SceneObject] | None = None) -> Pose2D | None:
    """A free pose for ``obj`` on ``scene``'s shelf (see the module docstring), its yaw
    kept, or None when none of :data:`CANDIDATES` draws is free."""
    others = scene.objects if others is None else others
    robot = robot_footprint_objects(scene, np.asarray(scene.robot.initial, dtype=float))
    sh, r = scene.shelf, obj.shape.footprint_radius + EDGE
    if sh.x_min + r > sh.x_max - r or sh.y_min + r > sh.y_max - r:
        return None
    best, best_gap = None, -math.inf
    xs = rng.uniform(sh.x_min + r, sh.x_max - r, CANDIDATES)
    ys = rng.uniform(sh.y_min + r, sh.y_max - r, CANDIDATES)
    for x, y in zip(xs, ys, strict=True):
        o = dataclasses.replace(obj, pose=Pose2D(round(float(x), 4), round(float(y), 4),
                                                 obj.pose.yaw))
        if _fits(scene, o, others, robot):
            gap = _clearance(scene, o, others)
            if gap > best_gap:
                best, best_gap = o.pose, gap
    return best


def _check_size(scene: Scene, path: Path, m: ProcessedMesh) -> None:
    """An object larger than the shelf is a wrong scale, not a placement problem."""
    sh = scene.shelf
    across = 2 * m.footprint_radius
    room = min(sh.depth, sh.width)
    if across + 2 * EDGE > room or m.extents[2] > max(sh.depth, sh.width):
        scale = m.transform["scale"]
        shown = f"{scale[0]:g}" if len(set(scale)) == 1 else ",".join(f"{s:g}" for s in scale)
        raise SceneError(f"{path}: at scale {shown} the object is {across:.3g} m across and "
                         f"{m.extents[2]:.3g} m tall, larger than the shelf ({sh.depth:g} x "
                         f"{sh.width:g} m): check the file's units or pass --scale")


# ------------------------------------------------------------------------------ import


_NAME = re.compile(r"[^A-Za-z0-9_-]+")


def _unique_name(wanted: str, taken: set[str]) -> str:
    base = _NAME.sub("_", wanted).strip("_") or "mesh"
    name, k = base, 2
    while name in taken:
        name, k = f"{base}_{k}", k + 1
    return name


def _positive(v: float | None, what: str, path: Path) -> float | None:
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
        raise SceneError(f"{path}: {what} must be a positive number, got {v!r}")
    return float(v)


def _stage(m: ProcessedMesh, folder: Path) -> Mesh:
    """Write ``m``'s visual, parts and ``mesh.json`` into ``folder``; the scene shape."""
    folder.mkdir(parents=True, exist_ok=True)
    comment = f"OCL import of {m.source.name}, body frame (origin at the centre of mass), m"
    write_obj(folder / "visual.obj", m.visual, comment)
    parts = []
    for k, p in enumerate(m.parts):
        write_obj(folder / f"part_{k}.obj", p, f"{comment}, convex part {k}")
        parts.append(str(folder / f"part_{k}.obj"))
    (folder / "mesh.json").write_text(json.dumps(m.info(), indent=2) + "\n")
    return Mesh(str(folder / "visual.obj"), 1.0, m.half_height, m.footprint_radius,
                parts=tuple(parts), mass_properties=m.mass_properties())


def import_meshes(scene: Scene, requests: Sequence[MeshImport], staging: str | Path, *,
                  target: bool = False, seed: int = 0,
                  decomposition: Decomposition | None = None,
                  cache: DecompositionCache | None = None) -> tuple[Scene, list[ImportedObject]]:
    """``scene`` with one object per request, resting on the shelf; the processed files go
    to ``staging`` (a scratch folder: :func:`save_scene` copies them next to the scene).

    ``target``: the (single) imported object becomes the scene's target. ``seed`` drives
    the free-spot search. Raises :class:`~ocl.errors.SceneError` (one line, naming the file)
    for any bad input; ``staging`` may then hold partial files, the output nothing.
    """
    if not requests:
        raise SceneError("scene import: no mesh files given")
    if target and len(requests) != 1:
        raise SceneError(f"scene import: --target needs exactly one mesh, got {len(requests)}")
    cache = cache if cache is not None else DecompositionCache()
    rng = np.random.default_rng(seed)
    taken = set(scene.object_names)
    objects = list(scene.objects)
    u = scene.uncertainty
    out: list[ImportedObject] = []
    for i, req in enumerate(requests):
        path = Path(req.path)
        mass = _positive(req.mass, "mass", path)
        density = _positive(req.density, "density", path)
        if mass is not None and density is not None:
            raise SceneError(f"{path}: give a mass or a density, not both")
        friction = _positive(req.friction, "friction", path)
        m = process_mesh(path, scale=req.scale, rest=req.rest, decomposition=decomposition,
                         cache=cache)
        _check_size(scene, path, m)
        name = _unique_name(req.name or path.stem, taken)
        if req.name is not None and name != req.name:
            raise SceneError(f"{path}: object name {req.name!r} is taken or not of letters, "
                             f"digits, '_' and '-' (objects: {', '.join(sorted(taken))})")
        if density is not None:
            mass = density * m.volume
        mass = mass if mass is not None else round(sum(u.mass) / 2, 6)
        color = req.color or (TARGET_COLOR if target else PALETTE[i % len(PALETTE)])
        shape = _stage(m, Path(staging) / name)
        obj = SceneObject(name, shape, req.pose or Pose2D(0.0, 0.0, 0.0), mass,
                          friction if friction is not None else round(sum(u.friction) / 2, 6),
                          color)
        if req.pose is None:
            pose = free_spot(scene, obj, rng, objects)
            if pose is None:
                raise SceneError(f"{path}: no free spot on the shelf for {name!r} "
                                 f"({2 * m.footprint_radius:.3f} m across) among "
                                 f"{len(objects)} objects; give one with --pose x,y,yaw")
            obj = dataclasses.replace(obj, pose=pose)
        else:
            robot = robot_footprint_objects(scene, np.asarray(scene.robot.initial, dtype=float))
            if not _fits(scene, obj, objects, robot):
                raise SceneError(f"{path}: pose ({req.pose.x}, {req.pose.y}) for {name!r} is "
                                 f"not free: the object must be {EDGE:g} m inside the shelf, "
                                 f"{GAP:g} m from other objects and {ROBOT_CLEARANCE:g} m from "
                                 f"the gripper")
        taken.add(name)
        objects.append(obj)
        out.append(ImportedObject(obj, m))
    new = scene.replace(objects=tuple(objects))
    if target:
        new = with_subject(new, out[0].object.name)
    # The loader's own checks (layout, files, mass properties) on exactly what will be saved.
    from_dict(to_dict(new), source=f"<import into {scene.name}>")
    return new, out


# -------------------------------------------------------------------------------- save


def _mesh_files(shape: Mesh) -> list[Path]:
    """Every file of a mesh object: visual, parts, and a ``mesh.json`` beside the parts."""
    files = [Path(shape.file), *(Path(p) for p in shape.parts)]
    info = Path(shape.parts[0]).parent / "mesh.json" if shape.parts else None
    if info is not None and info.is_file():
        files.append(info)
    return files


def _same_files(folder: Path, files: dict[str, Path]) -> bool:
    if not folder.is_dir() or {p.name for p in folder.iterdir()} != set(files):
        return False
    return all((folder / n).read_bytes() == src.read_bytes() for n, src in files.items())


def place_meshes(scene: Scene, folder: str | Path) -> tuple[Scene, list[Path]]:
    """``scene`` with every mesh object's files in ``folder/meshes/<name>/``, and the mesh
    folders this call created.

    Files already inside ``folder/meshes`` stay where they are; others are copied (a folder
    of the same name with other content is never overwritten: ``<name>-2`` is used). Each
    new folder is assembled under a temporary name and renamed into place whole; on failure
    the folders created so far are removed again.
    """
    root = Path(folder).absolute() / MESH_FOLDER
    plans: list[tuple[int, Path, dict[str, Path]]] = []
    used: set[str] = set()
    for o in scene.objects:  # folders in use by meshes already in place are not free
        if isinstance(o.shape, Mesh) and Path(o.shape.file).absolute().is_relative_to(root):
            used.add(Path(o.shape.file).absolute().relative_to(root).parts[0])
    for k, o in enumerate(scene.objects):
        if not isinstance(o.shape, Mesh):
            continue
        files = _mesh_files(o.shape)
        if all(f.absolute().is_relative_to(root) for f in files):
            continue
        named: dict[str, Path] = {}
        for f in files:
            if not f.is_file():
                raise SceneError(f"mesh file {f} of object {o.name!r} not found")
            if f.name in named and named[f.name] != f:
                raise SceneError(f"object {o.name!r} has two mesh files named {f.name}")
            named[f.name] = f
        base, n = _NAME.sub("_", o.name), 2
        target = root / base
        while target.name in used or (target.exists() and not _same_files(target, named)):
            target, n = root / f"{base}-{n}", n + 1
        used.add(target.name)
        plans.append((k, target, named))

    objects = list(scene.objects)
    created: list[Path] = []
    if not plans:
        return scene, created
    root.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".ocl-staging-", dir=root))
    try:
        for k, target, named in plans:
            o = objects[k]
            assert isinstance(o.shape, Mesh)
            if not target.exists():
                tmp = staging / target.name
                tmp.mkdir()
                for fname, src in named.items():
                    shutil.copyfile(src, tmp / fname)
                os.rename(tmp, target)
                created.append(target)
            moved = {src: target / n for n, src in named.items()}
            shape = dataclasses.replace(
                o.shape, file=str(moved[Path(o.shape.file)]),
                parts=tuple(str(moved[Path(p)]) for p in o.shape.parts))
            objects[k] = dataclasses.replace(o, shape=shape)
    except BaseException:
        for target in created:
            shutil.rmtree(target, ignore_errors=True)
        raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return scene.replace(objects=tuple(objects)), created


def save_scene(scene: Scene, path: str | Path) -> Path:
    """Write ``scene`` to ``path`` with its mesh files in ``<path's folder>/meshes/``
    (:func:`place_meshes`), every path relative to the scene file: a movable folder. The
    scene file is written atomically after the mesh folders; if that fails, the folders
    this call created are removed."""
    path = Path(path)
    placed, created = place_meshes(scene, path.parent)
    try:
        save(placed, path)
    except BaseException:
        for folder in created:
            shutil.rmtree(folder, ignore_errors=True)
        raise
    return path


def import_into(scene: Scene, requests: Sequence[MeshImport], out: str | Path, *,
                target: bool = False, seed: int = 0,
                decomposition: Decomposition | None = None,
                cache: DecompositionCache | None = None) -> tuple[Scene, list[ImportedObject]]:
    """:func:`import_meshes` then :func:`save_scene` to ``out``: what ``ocl scene import``
    does. Returns the scene as saved (mesh paths inside ``out``'s folder)."""
    out = Path(out)
    if out.suffix not in (".yaml", ".yml", ".json"):
        raise SceneError(f"{out}: the new scene file must end in .yaml, .yml or .json")
    with tempfile.TemporaryDirectory(prefix="ocl-import-") as staging:
        new, imported = import_meshes(scene, requests, staging, target=target, seed=seed,
                                      decomposition=decomposition, cache=cache)
        new = new.replace(name=out.stem, source=str(out))
        save_scene(new, out)
    from ocl.catalog import load

    saved = load(out)
    return saved, [ImportedObject(saved.object(i.object.name), i.mesh) for i in imported]


# ----------------------------------------------------------------------------- fill


def mesh_files(pattern: str | Path) -> list[Path]:
    """Mesh files named by a folder (searched recursively), a glob pattern or a file, in
    sorted order; only :data:`~ocl.meshes.geometry.SUPPORTED_FORMATS`."""
    p = Path(pattern)
    if p.is_dir():
        found = [q for q in p.rglob("*") if q.is_file()]
    elif p.is_file():
        found = [p]
    else:
        found = [Path(q) for q in glob.glob(str(pattern), recursive=True)]
    files = sorted(q for q in found if q.suffix.lower() in SUPPORTED_FORMATS)
    if not files:
        raise SceneError(f"{pattern}: no mesh files ({', '.join(SUPPORTED_FORMATS)}) found")
    return files


def fill_shelf_with_meshes(base_scene: Scene, mesh_paths: Sequence[str | Path] | str | Path,
                           seed: int, out_dir: str | Path, *, count: int = 5,
                           keep_objects: bool = False, target: bool = True,
                           decomposition: Decomposition | None = None,
                           cache: DecompositionCache | None = None) -> Scene:
    """A scene on ``base_scene``'s shelf (robot, uncertainty, task, planner kept) holding
    ``count`` objects drawn (with replacement when there are fewer files) from
    ``mesh_paths`` (files, or one folder / glob pattern), placed at free spots from
    ``seed``. ``keep_objects``: keep the base's objects too (else the shelf starts empty);
    ``target``: the object placed deepest into the shelf (largest x) is the target, green;
    otherwise the base's target must be kept. The processed meshes are written to
    ``out_dir/meshes/`` only after everything succeeded; save the returned scene in
    ``out_dir`` (:func:`ocl.scene.save` or :func:`save_scene`) for relative paths.

    The same ``(base_scene, mesh files, seed, count)`` gives an equal scene (decompositions
    come from the cache after the first time).
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise SceneError(f"mesh scene: seed must be an integer >= 0, got {seed!r}")
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise SceneError(f"mesh scene: count must be an integer >= 1, got {count!r}")
    if not keep_objects and not target:
        raise SceneError("mesh scene: without the base's objects an imported target is needed")
    paths = (mesh_files(mesh_paths) if isinstance(mesh_paths, str | Path)
             else [Path(p) for p in mesh_paths])
    if not paths:
        raise SceneError("mesh scene: no mesh files given")
    rng = np.random.default_rng(int(seed))
    chosen = ([paths[i] for i in rng.permutation(len(paths))[:count]] if len(paths) >= count
              else [paths[int(i)] for i in rng.integers(0, len(paths), count)])
    # An empty shelf is not a valid Scene (it needs a target), so the first import starts
    # from the base with its objects and those are dropped again below.
    requests = [MeshImport(p, rest="auto") for p in chosen]
    cache = cache if cache is not None else DecompositionCache()
    out_dir = Path(out_dir)
    with tempfile.TemporaryDirectory(prefix="ocl-fill-") as staging:
        others: list[SceneObject] = list(base_scene.objects) if keep_objects else []
        placed: list[ImportedObject] = []
        start = base_scene if keep_objects else base_scene.replace(objects=())
        taken = {o.name for o in others}
        for k, req in enumerate(requests):
            m = process_mesh(req.path, scale=req.scale, rest=req.rest,
                             decomposition=decomposition, cache=cache)
            _check_size(base_scene, req.path, m)
            name = _unique_name(req.path.stem, taken)
            yaw = round(float(rng.uniform(-math.pi, math.pi)), 4)
            shape = _stage(m, Path(staging) / name)
            u = base_scene.uncertainty
            obj = SceneObject(name, shape, Pose2D(0.0, 0.0, yaw), round(sum(u.mass) / 2, 6),
                              round(sum(u.friction) / 2, 6), PALETTE[k % len(PALETTE)])
            pose = free_spot(start, obj, rng, others)
            if pose is None:
                raise SceneError(f"mesh scene: no free spot for {name!r} from "
                                 f"{req.path} after {len(placed)} objects; use fewer objects")
            obj = dataclasses.replace(obj, pose=pose)
            others.append(obj)
            taken.add(name)
            placed.append(ImportedObject(obj, m))
        objects = list(others)
        subject = None
        if target:
            subject = max(placed, key=lambda i: i.object.pose.x).object.name
            objects = [dataclasses.replace(o, color=TARGET_COLOR) if o.name == subject
                       else o for o in objects]
        scene = base_scene.replace(
            name=f"{base_scene.name}-meshes-{int(seed):04d}", objects=tuple(objects),
            source=None, uncertainty=dataclasses.replace(base_scene.uncertainty, per_object=()))
        if subject is not None:
            scene = with_subject(scene, subject)
        from_dict(to_dict(scene), source=f"<mesh scene from seed {seed}>")
        return place_meshes(scene, out_dir)[0]


__all__ = [
    "Decomposition", "DecompositionCache", "ImportedObject", "MeshImport", "Part",
    "fill_shelf_with_meshes", "free_spot", "import_into", "import_meshes", "mesh_files",
    "place_meshes", "save_scene",
]
