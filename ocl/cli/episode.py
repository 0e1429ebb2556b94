"""The planning and execution commands: the main job (one episode) and ``ocl plan``."""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING, Any

from ocl.methods import ALL_METHODS, PLAN_METHODS, POLICY

if TYPE_CHECKING:
    from ocl.config import PlannerConfig
    from ocl.planning.planner import PlanResult
    from ocl.scene import Scene


def _config(args: argparse.Namespace, scene: Scene) -> PlannerConfig:
    from ocl.config import resolve_config

    return resolve_config(scene.planner_overrides(), args.config, args.set,
                          scene_source=str(scene.source), seed=args.seed, preset=args.preset,
                          task=scene.task.type)


def _cmd_plan(args: argparse.Namespace) -> int:
    from ocl import catalog as scenes
    from ocl.engines import create_backend
    from ocl.execution.budget import plan_steps
    from ocl.execution.methods import planner_kind
    from ocl.planning.planner import Planner
    from ocl.progress import PlanProgress

    scene = scenes.load(args.scene)
    config = _config(args, scene)
    _check_work(plan_steps(scene, config, args.method), scene, args.backend, args.yes,
                f"this plan ({args.method})")
    with create_backend(args.backend, scene) as backend:
        backend.settle()
        planner = Planner(backend, config, planner_kind(args.method))
        with PlanProgress(f"{args.method.upper()} on {args.backend}", config.i_max,
                          enabled=not args.json) as bar:
            result = planner.plan(backend.observe(), progress=bar.update)
    if args.json:
        out = result.to_dict()
        out.update(scene=scene.name, backend=args.backend, method=args.method, seed=config.seed)
        print(json.dumps(out, indent=2))
    else:
        print(describe_plan(result, args.method, planner.task.alpha))
    return 0


def _check_work(steps: int, scene: Scene, engine: str, yes: bool, what: str) -> None:
    """Refuse runaway work (:mod:`ocl.execution.budget`; the planning engine does nearly
    all of an episode's physics), and announce long work on a terminal, beside the progress
    display (where stderr is a pipe or a file, an interrupted command's one line stays the
    only one)."""
    import sys

    from ocl.execution.budget import check_budget, notice, step_cost

    cost = step_cost(scene, engine)
    check_budget(steps, yes=yes, what=what, cost=cost)
    line = notice(steps, what=what, cost=cost)
    if line is not None and sys.stderr.isatty():
        print(f"ocl: note: {line}", file=sys.stderr, flush=True)


def describe_plan(result: PlanResult, method: str, alpha: float) -> str:
    beta = result.config.task.beta
    lines = [f"{method.upper()} plan: {'feasible' if result.feasible else 'NOT feasible'}, "
             f"J = {result.J:.3g}, L_N = {result.terminal_cost:.3g} (alpha {alpha:g}), "
             f"J < beta {beta:g}: {beta > result.J}"]
    if result.segment_metrics is not None:
        lines.append(f"  E^r_e = {result.E_e:.3f}, E^r_m = {result.E_m:.3f}, J_R = "
                     f"{result.J_R:.3g}; robust (E^r_e <= {result.config.threshold:g}): "
                     f"{result.robust}")
        segs = ", ".join(f"{s.start}-{s.end} {'robust' if s.robust else 'non-robust'}"
                         for s in result.segments())
        lines.append(f"  segments: {segs}")
    tried = list(dict.fromkeys(str(s.horizon) for s in result.iterations
                               if s.horizon != result.iterations[0].horizon))
    if tried:
        lines.append(f"  horizon: {result.horizon} steps (the scene's was infeasible; tried "
                     f"{', '.join(tried)} in turn, extend_horizon)")
    lines.append("  controls (joint velocities, m/s and rad/s, one row per control step):")
    for t, u in enumerate(result.controls):
        lines.append(f"    t={t}: " + "  ".join(f"{v:+.3f}" for v in u))
    it = result.iterations
    accepted = sum(s.accepted for s in it[1:])
    lines.append(f"  {len(it) - 1} iterations ({accepted} accepted), {result.physics_steps} "
                 f"physics steps in {result.planning_time:.2f} s "
                 f"({result.physics_steps / max(result.planning_time, 1e-9):,.0f} steps/s)")
    return "\n".join(lines)


def add_config_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, help="seed of every random draw (default: config, 0)")
    p.add_argument("--config", help="YAML/JSON file of planner parameters")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override one planner parameter (repeatable), e.g. --set n_c=8")
    p.add_argument("--preset", choices=["default", "paper"],
                   help="the base of every planner parameter: default (OCL's search) or "
                        "paper (the paper's Table I greedy STO/RobustSTO); also 'preset:' in "
                        "a config file or a scene's planner section")
    p.add_argument("--yes", action="store_true",
                   help="start even when the estimated physics work is far too large (over "
                        "24 h at the reference rate, each step weighted by what the scene's "
                        "objects make it cost; without it such a run is refused)")


def _run_main_job(args: argparse.Namespace) -> int:
    from ocl import catalog as scenes
    from ocl.engines import backend_class, default_exec_backend
    from ocl.execution.budget import episode_steps
    from ocl.execution.executor import Episode
    from ocl.outputs import output_folder, output_video
    from ocl.progress import EpisodeProgress

    check_policy_option(args.policy, [args.method])
    out = output_folder(args.out, "--out", files=("report.json", "episode.png")) \
        if args.out is not None else None
    video = output_video(args.video, "--video") if args.video is not None else None
    scene = scenes.load(args.scene)
    backend_class(args.plan_backend)
    exec_backend = args.exec_backend or default_exec_backend(args.plan_backend)
    backend_class(exec_backend)
    config = _config(args, scene)
    _check_work(episode_steps(scene, config, args.method), scene, args.plan_backend,
                args.yes, f"this episode ({args.method})")
    if args.view:
        from ocl.cli.view import require_viewer

        require_viewer()
    with EpisodeProgress(args.method, enabled=not args.json) as bar:
        episode = Episode(scene, args.method, plan_backend=args.plan_backend,
                          exec_backend=exec_backend, seed=config.seed, config=config,
                          progress=bar.update, video=args.video, policy=args.policy)
        report = episode.run()
    if out is not None:
        from ocl.viz import episode_figure

        folder = out.prepare()
        episode_figure(scene, report, folder / "episode.png")
        report.save(folder / "report.json")
    print(report.to_json() if args.json else report.summary())
    if out is not None and not args.json:
        print(f"  wrote       {out.path / 'report.json'}, {out.path / 'episode.png'}"
              f"{out.created}")
    if video is not None and not args.json:
        print(f"  video       {video.path}{video.created}")
    if args.view:
        from ocl.cli.view import view_episode

        return view_episode(scene, report, json_output=args.json)
    return 0


POLICY_HELP = ("the controller --method policy runs: MODULE:CALLABLE, importable from the "
               "current folder or the import path, a callable from the observation (a flat "
               "float64 array: the robot's joints, their velocities, then each object's "
               "position and quaternion wxyz; as the ocl/Clutter-v0 environment gives it) "
               "to the robot's joint velocities")


def add_policy_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy", metavar="MODULE:CALLABLE", help=POLICY_HELP)


def check_policy_option(policy: str | None, methods: list[str] | tuple[str, ...]) -> None:
    """``--policy`` goes with the method ``policy`` and it with ``--policy`` (one line)."""
    from ocl.experiment.request import check_policy

    check_policy(policy, methods, hint=f"add --method {POLICY}")


def add_main_job(parser: argparse.ArgumentParser) -> None:
    """The main job's options, on the top-level parser."""
    parser.add_argument("--scene", default="default",
                        help="scene name or file for the main job (default: default)")
    parser.add_argument("--plan-backend", default="mujoco",
                        help="engine the robot plans in (default: mujoco)")
    parser.add_argument("--exec-backend", default=None,
                        help="engine that plays the real world (default: pybullet for a "
                             "mujoco plan, mujoco for any other)")
    parser.add_argument("--method", default="ocl", choices=list(ALL_METHODS),
                        help="execution method (default: ocl); policy: the controller "
                             "--policy names")
    add_policy_option(parser)
    parser.add_argument("--out", help="folder for report.json and episode.png (created if "
                                      "missing)")
    parser.add_argument("--json", action="store_true", help="print the episode report as JSON")
    parser.add_argument("--video", metavar="PATH.gif|PATH.mp4",
                        help="record the execution world as a video, its format by the "
                             "suffix: an animated GIF, or an MP4 (needs pip install "
                             "\"ocl[video]\"); 25 frames per simulated second; its folder is "
                             "created if missing")
    parser.add_argument("--view", action="store_true",
                        help="after the episode, serve its interactive 3-D view (as `ocl "
                             "view`, on 127.0.0.1:8080) until Ctrl-C; needs ocl[view]")
    add_config_options(parser)
    parser.set_defaults(handler=_run_main_job)


def add_plan(sub: Any) -> None:
    p = sub.add_parser("plan", help="plan once with STO/RobustSTO and print the plan")
    p.add_argument("--scene", default="default", help="scene name or file (default: default)")
    p.add_argument("--backend", default="mujoco", help="physics backend (default: mujoco)")
    p.add_argument("--method", default="rol", choices=list(PLAN_METHODS),
                   help="ol: STO on J; rol: RobustSTO on J_R; cp: RobustSTO with the "
                        "nominal-model metrics only (default: rol)")
    p.add_argument("--json", action="store_true", help="print the plan as JSON")
    add_config_options(p)
    p.set_defaults(handler=_cmd_plan)
