"""``ocl workbench``: the live planning workbench in the browser (:mod:`ocl.workbench`).

Needs the optional ``view`` extra (viser), as ``ocl view`` does; without it the command is
one line, exit 2. The scene, engines and every planner setting are checked before the page
is served (one line, exit 2, for a bad one), and Ctrl-C stops it (exit 130, one line) after
cancelling a running plan and joining every thread.

    ocl workbench                              # the default scene
    ocl workbench push_default --method cc     # start from a scene and a method
    ocl workbench scenes/mine.yaml --set n_c=8 --config tuned.yaml
"""

from __future__ import annotations

import argparse
from typing import Any

from ocl.cli.episode import add_config_options
from ocl.cli.view import require_viewer
from ocl.methods import METHODS


def cmd_workbench(args: argparse.Namespace) -> int:
    require_viewer("the workbench")
    from ocl import catalog
    from ocl.config import resolve_config
    from ocl.engines import backend_class, default_exec_backend
    from ocl.workbench.server import Workbench

    scene = catalog.load(args.scene)
    backend_class(args.plan_backend)
    exec_backend = args.exec_backend or default_exec_backend(args.plan_backend)
    backend_class(exec_backend)

    def configure(s: Any, preset: str, seed: int) -> Any:
        """A scene's config with this command's --config and --set on top."""
        return resolve_config(s.planner_overrides(), args.config, args.set,
                              scene_source=str(s.source or s.name), task=s.task.type,
                              preset=preset, seed=seed)

    start = resolve_config(scene.planner_overrides(), args.config, args.set,
                           scene_source=str(scene.source), seed=args.seed, preset=args.preset,
                           task=scene.task.type)
    bench = Workbench(scene, args.scene, method=args.method, plan_backend=args.plan_backend,
                      exec_backend=exec_backend, preset=start.preset, seed=start.seed,
                      configure=configure, host=args.host, port=args.port,
                      save_path=args.save, yes=args.yes)
    try:
        print(f"workbench: {bench.url}  (scene {scene.name!r}; Ctrl-C stops)", flush=True)
        bench.serve_forever()
    finally:
        bench.close()
    return 0


def add_commands(sub: Any) -> None:
    """Register ``ocl workbench`` on the main parser's subcommands."""
    from ocl.view.server import DEFAULT_HOST, DEFAULT_PORT

    p = sub.add_parser(
        "workbench", help="live planning workbench in the browser: every parameter a "
                          "control, plan / execute / compare / save",
        description="Serve a browser workbench: pick the scene, method, engines, seed and "
                    "preset, set every planner parameter with a control generated from its "
                    "declared rule, plan (progress live; the plan's segments, divergence "
                    "values and sampled positions drawn), execute the episode and play it, "
                    "keep a run to compare the next with, and save the settings as a config "
                    "file for `ocl --config`. Prints its URL; Ctrl-C stops it. Needs pip "
                    "install \"ocl[view]\".")
    p.add_argument("scene", nargs="?", default="default",
                   help="the scene it starts with: a shipped name or a file (default: "
                        "default)")
    p.add_argument("--method", default="ocl", choices=list(METHODS),
                   help="the method it starts with (default: ocl)")
    p.add_argument("--plan-backend", default="mujoco",
                   help="engine the robot plans in (default: mujoco)")
    p.add_argument("--exec-backend", default=None,
                   help="engine that plays the real world (default: the other engine)")
    p.add_argument("--host", default=DEFAULT_HOST,
                   help=f"address to bind (default: {DEFAULT_HOST}, this machine only)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT,
                   help=f"port to bind; the next free one if it is taken (default: "
                        f"{DEFAULT_PORT})")
    p.add_argument("--save", default="workbench.yaml", metavar="PATH",
                   help="where 'save config' writes, until changed in the page (default: "
                        "workbench.yaml)")
    add_config_options(p)
    p.set_defaults(handler=cmd_workbench)
