"""``ocl scene import-mjcf`` and ``ocl scene export --mjcf``: scenes from and to MuJoCo's
MJCF worlds (:mod:`ocl.mjcf.importer`, :mod:`ocl.mjcf.export`).

:func:`add_commands` registers both on the ``ocl scene`` subcommands. User errors are
:class:`~ocl.errors.SceneError` (one line, exit 2 in :func:`ocl.cli.main`); nothing is
written unless everything succeeded.

    ocl scene import-mjcf shelf.xml --out scenes/shelf.yaml --target goal --robot panda
    ocl scene export default --mjcf default.xml && python -m mujoco.viewer --mjcf default.xml
"""

from __future__ import annotations

import argparse
import math
from typing import Any


def _numbers(count: int | None, what: str) -> Any:
    """An argparse type: comma-separated finite numbers (exactly ``count`` of them)."""

    def parse(text: str) -> tuple[float, ...]:
        try:
            values = tuple(float(v) for v in text.split(","))
        except ValueError:
            values = ()
        if not values or not all(math.isfinite(v) for v in values) or \
                (count is not None and len(values) != count):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return values

    return parse


def cmd_import_mjcf(args: argparse.Namespace) -> int:
    from ocl.mjcf.importer import import_mjcf_file
    from ocl.mjcf.world import count
    from ocl.outputs import SCENE_SUFFIXES, output_file
    from ocl.robots import robot_type
    from ocl.tasks import task_of

    out = output_file(args.out, "--out", suffixes=SCENE_SUFFIXES, what="a scene file",
                      beside=("meshes",))
    result = import_mjcf_file(args.world, args.out, target=args.target, robot=args.robot,
                              base=args.base, initial=args.initial,
                              approximate=args.approximate, settle=args.settle)
    scene = result.scene
    sh = scene.shelf
    kinds: dict[str, int] = {}
    for o in scene.objects:
        kinds[o.shape.kind] = kinds.get(o.shape.kind, 0) + 1
    shown = ", ".join(f"{n} {k}{'es' if k == 'box' and n > 1 else 's' if n > 1 else ''}"
                      for k, n in kinds.items())  # 1 box, 3 boxes, 2 cylinders, 1 mesh
    print(f"{args.world}: {count(len(scene.objects), 'object')} ({shown}); "
          f"{task_of(scene).describe()}")
    print(f"  shelf    {sh.depth:g} x {sh.width:g} m at x {sh.x_min:g}, surface z "
          f"{sh.surface_z:g} m, walls {', '.join(sh.walls) or 'none'}; "
          f"{len(scene.obstacles)} obstacles")
    own = robot_type(scene.robot.type).dump_params(scene.robot.params)
    shown = "".join(f", {k} {v}" for k, v in own.items() if isinstance(v, list))
    print(f"  robot    {scene.robot.type}, initial {list(scene.robot.initial)}{shown}")
    for note in result.notes:
        print(f"  note     {note}")
    for a in result.approximated:
        print(f"  approximated {a}")
    print(f"wrote {args.out}{out.created}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from ocl import catalog as scenes
    from ocl.mjcf.export import export_mjcf
    from ocl.outputs import output_file

    target = output_file(args.mjcf, "--mjcf", suffixes=(".xml",), what="an MJCF file",
                         beside=("meshes",))
    scene = scenes.load(args.scene)
    out = export_mjcf(scene, args.mjcf)
    print(f"wrote {out}{target.created} ({len(scene.objects)} objects, {scene.robot.type}); "
          f"view it with: python -m mujoco.viewer --mjcf {out}")
    return 0


def add_commands(scene_sub: Any) -> None:
    """Register ``import-mjcf`` and ``export`` on ``scene_sub`` (the ``ocl scene``
    subcommands)."""
    p = scene_sub.add_parser(
        "import-mjcf", help="make a scene of a MuJoCo MJCF world (objects, shelf, obstacles)",
        description="Read WORLD.xml with MuJoCo (includes, defaults, childclass, every "
                    "orientation form, compiler angle, meshdir) and write the scene it "
                    "describes: each free body an object (box, upright cylinder or mesh; its "
                    "mass, friction and colour), the static box the objects rest on the "
                    "shelf's surface, OCL's walls where static boxes form them, other static "
                    "boxes obstacles. The world's own robot (bodies with hinge or slide "
                    "joints) is left out and replaced by --robot. What OCL cannot represent "
                    "is one error, or with --approximate its bounding box or cylinder; "
                    "objects that overlap or sink into their support need --settle. "
                    "Writes SCENE (and meshes/ beside it for mesh objects) only if "
                    "everything succeeds.")
    p.add_argument("world", metavar="WORLD.xml", help="the MJCF world")
    p.add_argument("--out", required=True, metavar="SCENE.yaml",
                   help="the scene file to write (.yaml/.yml/.json; its folder is created if "
                        "missing)")
    p.add_argument("--target", metavar="BODY",
                   help="the free body to reach (needed unless the world is an OCL export, "
                        "which records it)")
    p.add_argument("--robot", metavar="NAME",
                   help="the scene's robot, a registered robot type (ocl robots lists them; "
                        "default: the one an OCL export recorded, else planar_gripper), "
                        "standing where its type says in front of the shelf's open side, in "
                        "line with the target, with the task and planner settings of its "
                        "type's shipped scene (default, panda_shelf, kuka_shelf)")
    p.add_argument("--base", type=_numbers(4, "X,Y,Z,YAW (m, m, m, rad)"),
                   metavar="X,Y,Z,YAW",
                   help="an arm's base pose (default: where its type puts it, e.g. the "
                        "Panda 0.5 m in front of the shelf's open side and 0.5 m below its "
                        "surface); values may start with a minus: --base -0.5,0,0,0")
    p.add_argument("--initial", type=_numbers(None, "comma-separated joint values"),
                   metavar="Q1,...",
                   help="initial joint values (planar gripper: X,Y,YAW, default 6 cm in "
                        "front of the shelf in line with the target; an arm: its joints, "
                        "default its shipped scene's); values may start with a minus: "
                        "--initial -0.1,0,0")
    p.add_argument("--settle", action="store_true",
                   help="first simulate the world's objects in MuJoCo (its robot left out) "
                        "until they rest, and import them there: objects that overlap (rigid "
                        "stand-ins of soft ones) or sink into their support are pushed apart "
                        "and up; prints which moved and how far; objects that topple, fall "
                        "off or keep moving are an error naming them")
    p.add_argument("--approximate", action="store_true",
                   help="bound each body OCL cannot represent by a box or cylinder (and leave "
                        "out tendons, constraints, flexes) instead of refusing it; prints "
                        "what it approximated")
    p.set_defaults(handler=cmd_import_mjcf)

    p = scene_sub.add_parser(
        "export", help="write a scene as a MuJoCo MJCF world",
        description="Write SCENE as a self-contained MJCF world: objects on free joints, the "
                    "shelf and obstacles as static boxes, the robot with its servos, mesh "
                    "files in meshes/ beside it; the world OCL's MuJoCo backend simulates. "
                    "Open it with: python -m mujoco.viewer --mjcf OUT.xml. "
                    "'ocl scene import-mjcf OUT.xml' reads the scene back.")
    p.add_argument("scene", metavar="SCENE", help="a scene file or a shipped scene name")
    p.add_argument("--mjcf", required=True, metavar="OUT.xml",
                   help="the MJCF file to write (its folder is created if missing)")
    p.set_defaults(handler=cmd_export)
