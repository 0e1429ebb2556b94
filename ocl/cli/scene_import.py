"""``ocl scene import``: put mesh files (OBJ, STL, PLY, GLB, DAE) on a scene's shelf.

:func:`add_commands` registers the subcommand on the ``ocl scene`` subcommands. The
handler raises :class:`~ocl.errors.OCLError` subclasses for user errors (one line, exit 2
in :func:`ocl.cli.main`); nothing is written unless everything succeeded.

    ocl scene import mug.obj --into default --out scenes/mug/mug.yaml --target
    ocl scene import a.obj b.stl --into scene.yaml --out new.yaml --density 600
    ocl scene import duck.obj --into default --out d/duck.yaml --pose 0.3,0.1,0 --scale 0.05
"""

from __future__ import annotations

import argparse
import json
import math
import warnings
from pathlib import Path
from typing import Any

from ocl.errors import SceneError


def _scale(text: str) -> Any:
    """``auto``, ``S`` or ``SX,SY,SZ`` (positive numbers)."""
    if text == "auto":
        return "auto"
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) not in (1, 3) or not all(math.isfinite(v) and v > 0 for v in values):
        raise argparse.ArgumentTypeError(f"expected 'auto', S or SX,SY,SZ (positive numbers), "
                                         f"got {text!r}")
    return values[0] if len(values) == 1 else tuple(values)


def _pose(text: str) -> Any:
    from ocl.scene import Pose2D

    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected X,Y,YAW (metres, metres, radians), got "
                                         f"{text!r}")
    return Pose2D(*values)


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def _per_mesh(values: list | None, n: int, option: str) -> list:
    """One value per mesh: none given, or exactly one per mesh."""
    if not values:
        return [None] * n
    if len(values) != n:
        raise SceneError(f"scene import: {option} given {len(values)} times for {n} meshes "
                         f"(give it once per mesh, in order)")
    return values


def cmd_scene_import(args: argparse.Namespace) -> int:
    from ocl import catalog as scenes
    from ocl.meshes.geometry import Decomposition, DecompositionCache
    from ocl.meshes.importer import MeshImport, import_into
    from ocl.outputs import SCENE_SUFFIXES, output_file
    from ocl.tasks import subject_of, task_type

    output_file(args.out, "--out", suffixes=SCENE_SUFFIXES, what="a scene file",
                beside=("meshes",))
    base = scenes.load(args.into)
    meshes = [Path(m) for m in args.meshes]
    names = _per_mesh(args.name, len(meshes), "--name")
    poses = _per_mesh(args.pose, len(meshes), "--pose")
    requests = [MeshImport(path=m, name=n, mass=args.mass, density=args.density,
                           scale=args.scale, friction=args.friction, pose=p, rest=args.rest)
                for m, n, p in zip(meshes, names, poses, strict=True)]
    cache = DecompositionCache(args.cache) if args.cache else DecompositionCache()
    decomposition = Decomposition(max_parts=args.max_parts)
    with warnings.catch_warnings():
        # trimesh's numeric warnings on degenerate input would be stray stderr lines: the
        # importer says what it repaired, or fails with one error
        warnings.simplefilter("ignore", RuntimeWarning)
        scene, imported = import_into(base, requests, args.out, target=args.target,
                                      seed=args.seed, decomposition=decomposition,
                                      cache=cache)
    if args.json:
        print(json.dumps({"scene": str(args.out), "objects": [
            {"name": i.object.name, "pose": [i.object.pose.x, i.object.pose.y,
                                             i.object.pose.yaw],
             "mass": i.object.mass, "friction": i.object.friction,
             "parts": list(i.object.shape.parts),  # type: ignore[union-attr]
             **i.mesh.info()} for i in imported]},
            indent=2))
        return 0
    subject, field = subject_of(scene), task_type(scene.task.type).subject
    mark = f" *{field}*"
    for i in imported:
        o, m = i.object, i.mesh
        d = m.decomposition
        if d["method"] == "convex":
            how = "convex: 1 part"
        elif d["method"] == "pre-decomposed":
            how = f"{len(m.parts)} convex bodies of the file"
        else:
            spent = "cache hit" if d.get("cache_hit") else f"{d.get('seconds', 0):.1f} s"
            how = f"{len(m.parts)} parts by V-HACD ({spent})"
        scale = m.transform["scale"]
        shown = f"{scale[0]:g}" if len(set(scale)) == 1 else ",".join(f"{s:g}" for s in scale)
        ex = m.extents
        print(f"{o.name}: {m.source.name} x{shown} -> {1000 * ex[0]:.0f} x {1000 * ex[1]:.0f} x "
              f"{1000 * ex[2]:.0f} mm, {how}; mass {o.mass:.3g} kg, mu {o.friction:g}, at "
              f"({o.pose.x:.3f}, {o.pose.y:.3f}, {o.pose.yaw:.2f})"
              f"{mark if o.name == subject else ''}")
        for note in m.notes:
            print(f"    {note}")
    print(f"wrote {args.out} ({len(scene.objects)} objects) and its meshes/ folder")
    return 0


def add_commands(scene_sub: Any) -> None:
    """Register ``import`` on ``scene_sub`` (the ``ocl scene`` subcommands)."""
    p = scene_sub.add_parser(
        "import", help="import mesh files (OBJ/STL/PLY/GLB/DAE) onto a scene's shelf",
        description="Load, repair and measure each mesh (trimesh), decompose non-convex ones "
                    "into convex parts (V-HACD, cached), and place each object resting on "
                    "the shelf at a free spot or --pose. Writes NEW_SCENE and its meshes/ "
                    "folder only if everything succeeds.")
    p.add_argument("meshes", nargs="+", metavar="MESH", help="mesh files")
    p.add_argument("--into", required=True, metavar="SCENE",
                   help="the scene to add to (file or shipped name, e.g. default)")
    p.add_argument("--out", required=True, metavar="NEW_SCENE",
                   help="the new scene file (.yaml/.json); meshes go to meshes/ beside it")
    p.add_argument("--name", action="append",
                   help="object name (once per mesh; default: the file's stem)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--mass", type=_positive, help="mass in kg (default: the middle of the "
                                                      "scene's mass bounds)")
    group.add_argument("--density", type=_positive,
                       help="density in kg/m^3 (mass = density x the solid's volume)")
    p.add_argument("--scale", type=_scale, default="auto",
                   help="auto (default: a file 2-15 cm across is in metres, others are "
                        "scaled to 8 cm), S, or SX,SY,SZ")
    p.add_argument("--friction", type=_positive,
                   help="friction coefficient (default: the middle of the scene's bounds)")
    p.add_argument("--pose", type=_pose, action="append", metavar="X,Y,YAW",
                   help="pose on the shelf (once per mesh; default: a free spot)")
    p.add_argument("--target", action="store_true",
                   help="the (single) imported object becomes the scene's target")
    p.add_argument("--rest", choices=["auto", "file", "stable"], default="auto",
                   help="resting orientation: auto (the file's if stable, else the most "
                        "probable stable pose; default), file, stable")
    p.add_argument("--seed", type=int, default=0, help="seed of the free-spot search")
    p.add_argument("--max-parts", type=int, default=16,
                   help="most convex parts per object (default 16)")
    p.add_argument("--cache", metavar="DIR",
                   help="decomposition cache (default: $OCL_CACHE_DIR or ~/.cache/ocl/meshes)")
    p.add_argument("--json", action="store_true", help="print what was imported as JSON")
    p.set_defaults(handler=cmd_scene_import)
