"""The inspection commands: ``ocl backends``, ``ocl tasks``, ``ocl robots``,
``ocl optimizers``, ``ocl scene show``, ``ocl bench``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ocl.scene import Scene


def _cmd_backends(args: argparse.Namespace) -> int:
    from ocl.engines import backend_versions

    versions = backend_versions()
    if args.json:
        print(json.dumps(versions, indent=2))
    else:
        width = max((len(n) for n in versions), default=0)
        for name, version in versions.items():
            print(f"{name:<{width}}  {version}")
    return 0


def _plugin_rows(names: list[str], module_of: Any, describe: Any) -> list[dict[str, Any]]:
    """One row per registered plugin: its name, module and ``describe(name)``'s fields (a
    plugin that cannot be loaded is listed as unavailable, not fatal)."""
    rows = []
    for name in names:
        try:
            rows.append({"name": name, "module": module_of(name), **describe(name)})
        except Exception as e:  # noqa: BLE001 - a broken plugin is listed, not fatal
            rows.append({"name": name, "module": module_of(name),
                         "description": f"unavailable: {e}"})
    return rows


def _print_rows(rows: list[dict[str, Any]], as_json: bool, middle: Any = None) -> None:
    """``rows`` as JSON, or one aligned line each: name, module, ``middle(row)``, what."""
    if as_json:
        print(json.dumps(rows, indent=2))
        return
    width = max(len(r["name"]) for r in rows)
    mod = max(len(r["module"]) for r in rows)
    for r in rows:
        extra = f"{middle(r)}  " if middle is not None else ""
        print(f"{r['name']:<{width}}  {r['module']:<{mod}}  {extra}{r['description']}")


def _cmd_tasks(args: argparse.Namespace) -> int:
    from ocl.tasks import available_tasks, module_of, task_type

    rows = _plugin_rows(available_tasks(), module_of,
                        lambda n: {"description": task_type(n).description})
    _print_rows(rows, args.json)
    return 0


def _cmd_robots(args: argparse.Namespace) -> int:
    from ocl.robots import available_robots, module_of, robot_type

    rows = _plugin_rows(available_robots(), module_of,
                        lambda n: {"joints": len(robot_type(n).joint_names),
                                   "description": robot_type(n).summary})
    _print_rows(rows, args.json, lambda r: f"{r.get('joints', '-'):>2} joints")
    return 0


def _cmd_optimizers(args: argparse.Namespace) -> int:
    import dataclasses

    from ocl.optimizers import available_optimizers, module_of, optimizer_type

    rows: list[dict[str, Any]] = []
    for name in available_optimizers():
        try:
            kind = optimizer_type(name)
            params = {f.metadata.get("name", f.name): f.default
                      for f in dataclasses.fields(kind.params_type)}  # type: ignore[arg-type]
            rows.append({"name": name, "module": module_of(name),
                         "description": kind.describe, "parameters": params})
        except Exception as e:  # noqa: BLE001 - a broken plugin is listed, not fatal
            rows.append({"name": name, "module": module_of(name),
                         "description": f"unavailable: {e}", "parameters": {}})
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        width = max(len(r["name"]) for r in rows)
        mod = max(len(r["module"]) for r in rows)
        for r in rows:
            shown = ", ".join(f"{k}={v}" for k, v in r["parameters"].items()) or "none"
            print(f"{r['name']:<{width}}  {r['module']:<{mod}}  {r['description']}")
            print(f"{'':<{width}}  {'':<{mod}}  parameters: {shown}")
    return 0


def _cmd_scene_show(args: argparse.Namespace) -> int:
    from ocl import catalog as scenes
    from ocl.outputs import FIGURE_SUFFIXES, output_file

    def figure(path: str) -> Any:
        return output_file(path, "--out", suffixes=FIGURE_SUFFIXES, what="a figure file")

    out = figure(args.out) if args.out is not None else None
    scene = scenes.load(args.scene)
    out = out or figure(f"scene_{scene.name}.png")
    from ocl.viz import scene_figure

    print(describe_scene(scene))
    scene_figure(scene, out.prepare())
    print(f"figure: {out.path}{out.created}")
    return 0


def describe_scene(scene: Scene) -> str:
    """A human-readable summary of a scene."""
    from ocl.tasks import task_of

    task = task_of(scene)
    key = set(task.key_objects())
    u, t, sh, r = scene.uncertainty, scene.task, scene.shelf, scene.robot
    lines = [
        f"scene {scene.name!r} ({scene.source or 'in memory'})",
        f"  robot    {r.type}, initial {list(r.initial)}, velocity bounds "
        f"{list(r.velocity_lower)} .. {list(r.velocity_upper)}",
        f"  shelf    x {sh.x_min:g}..{sh.x_max:g} m, y {sh.y_min:g}..{sh.y_max:g} m, surface "
        f"z {sh.surface_z:g} m, walls {', '.join(sh.walls) or 'none'}; "
        f"{len(scene.obstacles)} extra obstacles",
        f"  task     {task.describe()}; N = {t.horizon} steps of dt = {t.dt:g} s "
        f"({t.horizon * t.dt:g} s), timestep {t.timestep:g} s ({t.substeps} substeps)",
        f"  bounds   mass {list(u.mass)} kg, friction {list(u.friction)}, size scale "
        f"{list(u.size_scale)}; pose noise {u.pose.position:g} m, {u.pose.yaw:g} rad",
        f"  objects  {len(scene.objects)}:",
    ]
    for o in scene.objects:
        s = o.shape
        if s.kind == "box":
            dims = f"half extents {list(s.half_extents)}"
        elif s.kind == "cylinder":
            dims = f"radius {s.radius:g}, half height {s.half_height:g}"
        else:
            dims = f"{Path(s.file).name} x{s.scale:g}"
        flag = " *task*" if o.name in key else ("" if o.movable else " (fixed)")
        lines.append(f"    {o.name:<16} {s.kind:<8} {dims:<34} at ({o.pose.x:.3f}, "
                     f"{o.pose.y:.3f}, {o.pose.yaw:.2f}) m={o.mass:g} kg mu={o.friction:g}"
                     f"{flag}")
    return "\n".join(lines)


MAX_REPEATS = 100
"""The most timing repeats of ``ocl bench``."""
MAX_BUDGET = 100.0
"""The largest budget factor of ``ocl bench search``."""


def _cmd_bench(args: argparse.Namespace) -> int:
    if args.what == "search":
        return _cmd_bench_search(args)
    from ocl import bench
    from ocl.errors import ConfigError

    if args.repeats is not None and not 1 <= args.repeats <= MAX_REPEATS:
        raise ConfigError(f"--repeats {args.repeats}: expected an integer in [1, {MAX_REPEATS}]")
    if args.scaling and args.what != "planner":
        raise ConfigError("--scaling belongs to 'ocl bench planner'")
    backends = args.backend.split(",") if args.backend else None

    def tick(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    result = bench.run(args.what, scene=args.scene, repeats=args.repeats, backends=backends,
                       scaling=args.scaling, progress=tick)
    print(json.dumps(result, indent=2) if args.json else bench.format_result(result))
    return 0


def _cmd_bench_search(args: argparse.Namespace) -> int:
    from ocl.bench_search import DEFAULT_SCENES, format_search, run_search, search_figure
    from ocl.errors import ConfigError

    def floats(text: str) -> tuple[float, ...]:
        try:
            values = tuple(float(x) for x in text.split(",") if x.strip())
        except ValueError:
            values = ()
        if not values or not all(0 < v <= MAX_BUDGET for v in values):
            raise ConfigError(f"--budgets {text!r}: expected comma-separated numbers in "
                              f"(0, {MAX_BUDGET:g}]")
        return values

    from ocl.outputs import output_folder

    target = output_folder(args.out or "bench_search", "--out",
                           files=("search.json", "search.png"))
    out = target.path

    def tick(variant: str, kind: str, budget: float, row: dict[str, Any]) -> None:
        if not args.json:
            print(f"  {variant:<24}{kind:<8}x{budget:<4g} {row['scene']:<20} "
                  f"{'feasible' if row['feasible'] else 'infeasible':<10} L_N "
                  f"{row['goal_cost'] if row['goal_cost'] is not None else float('nan'):7.2f}"
                  f"  {row['planning_time_s']:6.2f} s", file=sys.stderr, flush=True)

    result = run_search(args.scenes or DEFAULT_SCENES,
                        tuple(v.strip() for v in args.variants.split(",") if v.strip()),
                        tuple(m.strip() for m in args.planners.split(",") if m.strip()),
                        floats(args.budgets), args.backend or "mujoco", progress=tick,
                        task=args.task or "reach", difficulty=args.difficulty or "medium",
                        objects=args.objects)
    target.prepare()
    figure = search_figure(result, out / "search.png")
    tmp = out / ".search.json.tmp"
    tmp.write_text(json.dumps(result, indent=1) + "\n")
    tmp.replace(out / "search.json")
    print(json.dumps(result, indent=2) if args.json else format_search(result))
    if not args.json:
        print(f"wrote {out / 'search.json'}, {figure}{target.created}")
    return 0


def add_commands(sub: Any) -> Any:
    """Register ``backends``, ``tasks``, ``robots``, ``scene show`` on ``sub``; return the
    ``scene`` subcommands (other modules add theirs)."""
    p = sub.add_parser("backends", help="list the registered physics engines")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(handler=_cmd_backends)

    p = sub.add_parser("tasks", help="list the registered tasks (OCL's own and plugins)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(handler=_cmd_tasks)

    p = sub.add_parser("optimizers", help="list the registered optimisers and their "
                                          "parameters (choose one with --set optimizer=NAME)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(handler=_cmd_optimizers)
    p = sub.add_parser("robots", help="list the registered robot types (OCL's own and plugins)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(handler=_cmd_robots)

    scene = sub.add_parser("scene", help="inspect scenes").add_subparsers(
        dest="scene_command", metavar="SUBCOMMAND", required=True)
    p = scene.add_parser("show", help="print a scene summary and write a top-down PNG")
    p.add_argument("scene", help="a scene file (YAML/JSON) or a shipped scene name")
    p.add_argument("--out", help="figure file: .png, .pdf, .svg, .jpg, ... (default: "
                                 "scene_<name>.png; its folder is created if missing)")
    p.set_defaults(handler=_cmd_scene_show)
    return scene


def add_bench(sub: Any) -> None:
    p = sub.add_parser("bench", help="benchmarks (not tests): physics throughput, memory")
    p.add_argument("what", choices=["backends", "planner", "search"],
                   help="backends: physics steps/s single-core vs batched; planner: RobustSTO "
                        "efficiency against the batched limit, ol/rol/cp planning times, peak "
                        "memory (with --scaling also the N_c x N_w x workers table); search: "
                        "first-plan feasibility and goal cost of optimiser variants against "
                        "planning time (anytime curves, search.json and search.png in --out)")
    p.add_argument("--backend", help="comma-separated backends (default: every registered; "
                                     "search: mujoco)")
    p.add_argument("--scene", default="default", help="scene name or file")
    p.add_argument("--repeats", type=int, default=None,
                   help="timing repeats, the best is kept (default: 3 for backends, 1 for "
                        "planner)")
    p.add_argument("--scaling", action="store_true",
                   help="planner: also time a RobustSTO iteration for N_c, N_w in 2, 4, 8 "
                        "with 1 worker and with all (18 rows per engine, progress on stderr; "
                        "minutes)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--scenes", metavar="N|A:B|PATH",
                   help="search: scene set (count, seed range A:B or scene files; default "
                        "1000:1010, the scenes the defaults were chosen on)")
    p.add_argument("--variants", default="paper,default",
                   help="search: comma-separated search variants (default: paper,default): "
                        "the one-change ablations of ocl.bench_search.VARIANTS, or optimiser "
                        "names (cem, mppi, ...: the default search with that optimiser)")
    p.add_argument("--planners", default="sto,robust",
                   help="search: planner kinds (default: sto,robust)")
    p.add_argument("--task", help="search: the task of a generated scene set (default: reach)")
    p.add_argument("--difficulty", choices=("easy", "medium", "hard"),
                   help="search: the level of a generated scene set (default: medium)")
    p.add_argument("--objects", type=int,
                   help="search: objects of a generated scene set (default: the level's)")
    p.add_argument("--budgets", default="1",
                   help="search: budget levels, factors on every iteration count (default: 1)")
    p.add_argument("--out", help="search: folder for search.json and search.png "
                                 "(default: bench_search)")
    p.set_defaults(handler=_cmd_bench)
