"""The ``ocl`` command line. Every :class:`~ocl.errors.OCLError` becomes one line on stderr
and exit status 2; a traceback means a bug in OCL."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ocl.errors import OCLError

Handler = Callable[[argparse.Namespace], int]


def _cmd_backends(args: argparse.Namespace) -> int:
    from ocl.backend import backend_versions

    versions = backend_versions()
    if args.json:
        print(json.dumps(versions, indent=2))
    else:
        width = max((len(n) for n in versions), default=0)
        for name, version in versions.items():
            print(f"{name:<{width}}  {version}")
    return 0


def _cmd_scene_show(args: argparse.Namespace) -> int:
    from ocl import scene as scenes
    from ocl.viz import scene_figure

    scene = scenes.load(args.scene)
    out = Path(args.out) if args.out else Path(f"scene_{scene.name}.png")
    print(describe_scene(scene))
    scene_figure(scene, out)
    print(f"figure: {out}")
    return 0


def describe_scene(scene) -> str:  # noqa: ANN001 - Scene, imported lazily
    """A human-readable summary of a scene."""
    u, t, sh, r = scene.uncertainty, scene.task, scene.shelf, scene.robot
    lines = [
        f"scene {scene.name!r} ({scene.source or 'in memory'})",
        f"  robot    {r.type}, initial {list(r.initial)}, velocity bounds "
        f"{list(r.velocity_lower)} .. {list(r.velocity_upper)}",
        f"  shelf    x {sh.x_min:g}..{sh.x_max:g} m, y {sh.y_min:g}..{sh.y_max:g} m, surface "
        f"z {sh.surface_z:g} m, walls {', '.join(sh.walls) or 'none'}; "
        f"{len(scene.obstacles)} extra obstacles",
        f"  task     N = {t.horizon} steps of dt = {t.dt:g} s ({t.horizon * t.dt:g} s), "
        f"timestep {t.timestep:g} s ({t.substeps} substeps)",
        f"  bounds   mass {list(u.mass)} kg, friction {list(u.friction)}, size scale "
        f"{list(u.size_scale)}; pose noise {u.pose.position:g} m, {u.pose.yaw:g} rad",
        f"  objects  {len(scene.objects)} (target {scene.target!r}):",
    ]
    for o in scene.objects:
        s = o.shape
        if s.kind == "box":
            dims = f"half extents {list(s.half_extents)}"
        elif s.kind == "cylinder":
            dims = f"radius {s.radius:g}, half height {s.half_height:g}"
        else:
            dims = f"{Path(s.file).name} x{s.scale:g}"
        flag = " *target*" if o.name == scene.target else ("" if o.movable else " (fixed)")
        lines.append(f"    {o.name:<16} {s.kind:<8} {dims:<34} at ({o.pose.x:.3f}, "
                     f"{o.pose.y:.3f}, {o.pose.yaw:.2f}) m={o.mass:g} kg mu={o.friction:g}"
                     f"{flag}")
    return "\n".join(lines)


def _cmd_bench(args: argparse.Namespace) -> int:
    from ocl import bench

    backends = args.backend.split(",") if args.backend else None
    result = bench.run(args.what, scene=args.scene, repeats=args.repeats, backends=backends)
    print(json.dumps(result, indent=2) if args.json else bench.format_result(result))
    return 0


PLAN_METHODS = {"ol": "sto", "rol": "robust", "cp": "cp"}


def _config(args: argparse.Namespace, scene) -> Any:  # noqa: ANN001
    from ocl.config import resolve_config

    return resolve_config(scene.planner_overrides(), args.config, args.set,
                          scene_source=str(scene.source), seed=args.seed)


def _cmd_plan(args: argparse.Namespace) -> int:
    from ocl import scene as scenes
    from ocl.backend import create_backend
    from ocl.planner import Planner
    from ocl.progress import PlanProgress

    scene = scenes.load(args.scene)
    config = _config(args, scene)
    with create_backend(args.backend, scene) as backend:
        backend.settle()
        planner = Planner(backend, config, PLAN_METHODS[args.method])
        with PlanProgress(f"{args.method.upper()} on {args.backend}", config.i_max,
                          enabled=not args.json) as bar:
            result = planner.plan(backend.observe(), progress=bar.update)
    if args.json:
        out = result.to_dict()
        out.update(scene=scene.name, backend=args.backend, method=args.method, seed=config.seed)
        print(json.dumps(out, indent=2))
    else:
        print(describe_plan(result, args.method))
    return 0


def describe_plan(result, method: str) -> str:  # noqa: ANN001 - PlanResult
    lines = [f"{method.upper()} plan: {'feasible' if result.feasible else 'NOT feasible'}, "
             f"J = {result.J:.3g}, L_N = {result.terminal_cost:.3g} (alpha "
             f"{result.config.alpha:g}), J < beta {result.config.beta:g}: "
             f"{result.config.beta > result.J}"]
    if result.segment_metrics is not None:
        lines.append(f"  E^r_e = {result.E_e:.3f}, E^r_m = {result.E_m:.3f}, J_R = "
                     f"{result.J_R:.3g}; robust (E^r_e <= {result.config.threshold:g}): "
                     f"{result.robust}")
        segs = ", ".join(f"{s.start}-{s.end} {'robust' if s.robust else 'non-robust'}"
                         for s in result.segments())
        lines.append(f"  segments: {segs}")
    lines.append("  controls (joint velocities, m/s and rad/s, one row per control step):")
    for t, u in enumerate(result.controls):
        lines.append(f"    t={t}: " + "  ".join(f"{v:+.3f}" for v in u))
    it = result.iterations
    accepted = sum(s.accepted for s in it[1:])
    lines.append(f"  {len(it) - 1} iterations ({accepted} accepted), {result.physics_steps} "
                 f"physics steps in {result.planning_time:.2f} s "
                 f"({result.physics_steps / max(result.planning_time, 1e-9):,.0f} steps/s)")
    return "\n".join(lines)


def _add_config_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, help="seed of every random draw (default: config, 0)")
    p.add_argument("--config", help="YAML/JSON file of planner parameters")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override one planner parameter (repeatable), e.g. --set n_c=8")


def _run_main_job(args: argparse.Namespace) -> int:
    from ocl import scene as scenes
    from ocl.backend import backend_class
    from ocl.executor import OTHER_ENGINE, Episode
    from ocl.progress import EpisodeProgress

    scene = scenes.load(args.scene)
    backend_class(args.plan_backend)
    exec_backend = args.exec_backend or OTHER_ENGINE.get(args.plan_backend, args.plan_backend)
    backend_class(exec_backend)
    config = _config(args, scene)
    if args.view:
        from ocl.view.cli import require_viewer

        require_viewer()
    out = Path(args.out) if args.out else None
    with EpisodeProgress(args.method, enabled=not args.json) as bar:
        episode = Episode(scene, args.method, plan_backend=args.plan_backend,
                          exec_backend=exec_backend, seed=config.seed, config=config,
                          progress=bar.update, video=args.video)
        report = episode.run()
    if out is not None:
        from ocl.viz import episode_figure

        out.mkdir(parents=True, exist_ok=True)
        episode_figure(scene, report, out / "episode.png")
        report.save(out / "report.json")
    print(report.to_json() if args.json else report.summary())
    if out is not None and not args.json:
        print(f"  wrote       {out / 'report.json'}, {out / 'episode.png'}")
    if args.video and not args.json:
        print(f"  video       {args.video}")
    if args.view:
        from ocl.view.cli import view_episode

        return view_episode(scene, report, json_output=args.json)
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with OCL's error format: one line on stderr, exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="ocl",
        description="Robust physics-based manipulation by interleaving open and "
                    "closed-loop execution. Without a COMMAND, runs one episode: plan in "
                    "--plan-backend, execute in --exec-backend.")
    parser.add_argument("--scene", default="default",
                        help="scene name or file for the main job (default: default)")
    parser.add_argument("--plan-backend", default="mujoco",
                        help="engine the robot plans in (default: mujoco)")
    parser.add_argument("--exec-backend", default=None,
                        help="engine that plays the real world (default: the other engine)")
    parser.add_argument("--method", default="ocl", choices=["ol", "rol", "cp", "cc", "ocl"],
                        help="execution method (default: ocl)")
    parser.add_argument("--out", help="folder for report.json and episode.png")
    parser.add_argument("--json", action="store_true", help="print the episode report as JSON")
    parser.add_argument("--video", metavar="PATH.gif",
                        help="record the execution world as an animated GIF (25 fps)")
    parser.add_argument("--view", action="store_true",
                        help="after the episode, serve its interactive 3-D view (as `ocl "
                             "view`, on 127.0.0.1:8080) until Ctrl-C; needs ocl[view]")
    _add_config_options(parser)
    parser.set_defaults(handler=_run_main_job)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("backends", help="list the registered physics engines")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(handler=_cmd_backends)

    scene = sub.add_parser("scene", help="inspect scenes").add_subparsers(
        dest="scene_command", metavar="SUBCOMMAND", required=True)
    p = scene.add_parser("show", help="print a scene summary and write a top-down PNG")
    p.add_argument("scene", help="a scene file (YAML/JSON) or a shipped scene name")
    p.add_argument("--out", help="PNG path (default: scene_<name>.png)")
    p.set_defaults(handler=_cmd_scene_show)

    p = sub.add_parser("plan", help="plan once with STO/RobustSTO and print the plan")
    p.add_argument("--scene", default="default", help="scene name or file (default: default)")
    p.add_argument("--backend", default="mujoco", help="physics backend (default: mujoco)")
    p.add_argument("--method", default="rol", choices=list(PLAN_METHODS),
                   help="ol: STO on J; rol: RobustSTO on J_R; cp: RobustSTO with the "
                        "nominal-model metrics only (default: rol)")
    p.add_argument("--json", action="store_true", help="print the plan as JSON")
    _add_config_options(p)
    p.set_defaults(handler=_cmd_plan)

    p = sub.add_parser("bench", help="benchmarks (not tests): physics throughput, memory")
    p.add_argument("what", choices=["backends", "planner"],
                   help="backends: physics steps/s single-core vs batched; planner: RobustSTO "
                        "efficiency against the batched limit, ol/rol/cp planning times, "
                        "N_c x N_w x workers scaling, peak memory")
    p.add_argument("--backend", help="comma-separated backends (default: every registered)")
    p.add_argument("--scene", default="default", help="scene name or file")
    p.add_argument("--repeats", type=int, default=3, help="timing repeats (best is kept)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(handler=_cmd_bench)

    from ocl.cli_experiment import add_commands

    add_commands(sub, scene)
    from ocl.cli_scene_import import add_commands as add_scene_import_commands

    add_scene_import_commands(scene)
    from ocl.view.cli import add_commands as add_view_commands

    add_view_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    # MuJoCo picks its OpenGL backend when first imported; EGL renders without a display.
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = build_parser()
    args = parser.parse_args(argv)
    handler: Handler | None = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return 0
    try:
        return handler(args)
    except OCLError as e:
        print(f"ocl: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ocl: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (``ocl ... | head``): not an error of ours; keep Python from
        # complaining again when it flushes stdout at exit.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
