"""``ocl view``: the interactive 3-D browser view of an episode or a scene, and ``ocl --view``.

:func:`add_commands` registers ``view`` on the main parser's subcommands; the main job calls
:func:`require_viewer` before its episode and :func:`view_episode` after it. Everything
needs the optional ``view`` extra (viser); without it ``ocl view`` is one line, exit 2.

    ocl view episode/                          # the folder written by `ocl --out episode`
    ocl view runs/paper --episode gen_s3_medium/ocl/0
    ocl view scenes/my_meshes.yaml             # a scene at rest
    ocl view episode/ --export episode.html    # one self-contained HTML file
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, TextIO

from ocl.errors import ConfigError, SceneError

INSTALL_HINT = 'needs the optional viewer: pip install "ocl[view]"'


def require_viewer(what: str = "the 3-D view") -> None:
    """Raise a one-line :class:`ConfigError` (``what`` needs ...) if the ``view`` extra is
    not installed."""
    try:
        import trimesh  # noqa: F401
        import viser  # noqa: F401
    except ImportError:
        raise ConfigError(f"{what} {INSTALL_HINT}") from None


FILE_BYTES = 16 * 1024 * 1024
"""The largest report file read (as :data:`ocl.scene.bounds.FILE_BYTES`)."""


def _is_report(path: Path) -> bool:
    try:
        if path.stat().st_size > FILE_BYTES:
            return False
        data = json.loads(path.read_text())
    except (OSError, ValueError, RecursionError):
        return False
    return isinstance(data, dict) and "executed_joints" in data


def _parse_episode(text: str) -> tuple[str, str, int]:
    parts = text.strip("/").split("/")
    try:
        scene, method, seed = parts
        return scene, method, int(seed)
    except ValueError:
        raise ConfigError(f"--episode {text!r}: expected SCENE/METHOD/SEED, e.g. "
                          f"gen_s0_medium/ocl/0") from None


def load_source(source: str, *, episode: str | None = None,
                scene_file: str | None = None) -> tuple[Any, Any]:
    """``(scene, report or None)`` for ``ocl view``'s argument: an episode folder (its
    ``report.json``), a report JSON file, an experiment folder with ``episode``
    (``SCENE/METHOD/SEED``), or a scene file or shipped scene name. ``scene_file`` overrides
    the scene a report names."""
    # The only imports of other OCL modules here (the package is being restructured).
    from ocl import catalog as scenes
    from ocl.execution.episode import EpisodeReport
    from ocl.experiment.store import STORE, ResultStore

    path = Path(source)
    report_file: Path | None = None
    if path.is_dir() and (path / STORE).is_file():
        if episode is None:
            with ResultStore(path / STORE, create=False) as store:
                keys = sorted(store.keys("ok"))
            shown = ", ".join(f"{s}/{m}/{n}" for s, m, n in keys[:4])
            more = f" and {len(keys) - 4} more" if len(keys) > 4 else ""
            raise ConfigError(f"{path} is an experiment folder: choose an episode with "
                              f"--episode SCENE/METHOD/SEED (stored: {shown or 'none'}{more})")
        name, method, seed = _parse_episode(episode)
        with ResultStore(path / STORE, create=False) as store:
            row = next((r for r in store.rows()
                        if (r.scene, r.method, r.seed) == (name, method, seed)), None)
        if row is None:
            raise ConfigError(f"{path}: no stored episode {episode} (see `ocl report {path}`)")
        if row.status != "ok" or row.report is None:
            raise ConfigError(f"{path}: episode {episode} failed and has no report: "
                              f"{row.error}")
        try:
            report = EpisodeReport.from_dict(row.report)
        except (ValueError, KeyError, TypeError, AttributeError) as e:
            raise ConfigError(f"{path}/{STORE}: episode {episode}: not a readable episode "
                              f"report ({type(e).__name__}: {e})") from None
        scene = scenes.load(scene_file or path / "scenes" / f"{name}.yaml")
        return scene, report
    if episode is not None:
        raise ConfigError(f"--episode is for experiment folders (with {STORE}); {source} is not "
                          f"one")
    if path.is_dir():
        report_file = path / "report.json"
        if not report_file.is_file():
            raise ConfigError(f"{path}: holds neither report.json (an episode, `ocl --out "
                              f"DIR`) nor {STORE} (an experiment)")
    elif path.suffix == ".json" and path.is_file() and _is_report(path):
        report_file = path
    if report_file is None:
        return scenes.load(scene_file or source), None
    try:
        report = EpisodeReport.from_json(report_file.read_text())
    except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError) as e:
        raise ConfigError(f"{report_file}: not a readable episode report "
                          f"({type(e).__name__}: {e})") from None
    if scene_file is not None:
        return scenes.load(scene_file), report
    try:
        return scenes.load(report.scene), report
    except SceneError:
        raise SceneError(f"{report_file}: an episode of scene {report.scene!r}, which is not a "
                         f"shipped scene: give its file with --scene FILE") from None


def serve(scene: Any, report: Any | None, *, host: str, port: int, step: int = 0,
          out: TextIO | None = None) -> int:
    """Serve the view until Ctrl-C (KeyboardInterrupt propagates to the CLI: exit 130)."""
    from ocl.view.scene3d import build_view
    from ocl.view.server import ViewServer

    view = build_view(scene, report)
    frame = step if step >= 0 else view.frames + step
    server = ViewServer(view, host, port, frame=frame)
    out = out or sys.stdout
    try:
        print(f"view: {server.url}  ({view.title}; Ctrl-C stops)", file=out, flush=True)
        server.serve_forever()
    finally:
        server.close()
    return 0


def view_episode(scene: Any, report: Any, *, json_output: bool = False) -> int:
    """``ocl --view``: serve the episode just run on the default host and port."""
    from ocl.view.server import DEFAULT_HOST, DEFAULT_PORT

    return serve(scene, report, host=DEFAULT_HOST, port=DEFAULT_PORT,
                 out=sys.stderr if json_output else sys.stdout)


def check_report(report: Any, scene: Any, where: str) -> None:
    """A report read from a file must fit its scene: trajectories of the scene's joints and
    objects, of one length, finite; segments within the plan. One error otherwise."""
    import numpy as np

    n, k = scene.robot.n_joints, len(scene.objects)

    def array(name: str, tail: tuple[int, ...] | None, value: Any = None) -> Any:
        value = getattr(report, name) if value is None else value
        try:
            a = np.asarray(value, dtype=float)
        except (ValueError, TypeError, OverflowError):
            a = None
        if a is None or a.ndim < 2 or len(a) == 0 or not np.isfinite(a).all() or (
                tail is not None and a.shape[1:] != tail) or (tail is None and a.shape[-1] != 3):
            shape = f"(T, {', '.join(map(str, tail))})" if tail else "(..., 3)"
            raise ConfigError(f"{where}: {name}: expected finite numbers of shape {shape} "
                              f"for scene {scene.name!r}")
        return a

    lengths = {len(array(f, t)) for f, t in (("executed_joints", (n,)),
                                             ("executed_positions", (k, 3)),
                                             ("executed_quaternions", (k, 4)))}
    if len(lengths) != 1:
        raise ConfigError(f"{where}: executed_joints, _positions and _quaternions differ in "
                          f"length")
    # A controller's episode (policy, planned: false) has no plan, and so no segments.
    steps = len(array("plan_joints", (n,))) if report.planned else 0
    if report.metric_samples is not None:
        array("metric_samples", None)
    if any(not 0 <= a <= b < steps for a, b, _ in report.segments):
        raise ConfigError(f"{where}: segments: expected steps within the plan's {steps}")
    if report.true_params is not None and not isinstance(report.true_params, dict):
        raise ConfigError(f"{where}: true_params: expected a mapping of the execution "
                          f"world's parameters")
    scales = (report.true_params or {}).get("size_scale")
    if scales is not None:
        sizes = np.asarray(scales, dtype=object)
        if sizes.shape != (k,) or not all(isinstance(x, int | float) and 0 < x < 10
                                          for x in sizes):
            raise ConfigError(f"{where}: true_params.size_scale: expected {k} scale factors")
    if not isinstance(report.method, str) or not isinstance(report.scene, str):
        raise ConfigError(f"{where}: method and scene: expected names")


def cmd_view(args: argparse.Namespace) -> int:
    from ocl.outputs import output_file

    target = output_file(args.export, "--export", suffixes=(".html", ".htm"),
                         what="an HTML file") if args.export is not None else None
    require_viewer()
    scene, report = load_source(args.source, episode=args.episode, scene_file=args.scene)
    if report is not None:
        check_report(report, scene, args.source)
    if args.export:
        from ocl.view.export import export_html
        from ocl.view.scene3d import build_view

        view = build_view(scene, report)
        path = export_html(view, args.export)
        created = target.created if target is not None else ""
        print(f"wrote {path}{created} ({view.title}, {view.frames} steps; opens without OCL)")
        return 0
    return serve(scene, report, host=args.host, port=args.port, step=args.step)


def add_commands(sub: Any) -> None:
    """Register ``ocl view`` on the main parser's subcommands."""
    from ocl.view.server import DEFAULT_HOST, DEFAULT_PORT

    p = sub.add_parser(
        "view", help="interactive 3-D browser view of an episode or a scene",
        description="Serve an interactive 3-D view of an episode (plan, segments, metric "
                    "samples, execution, with a time slider) or of a scene at rest, and "
                    "print its URL; Ctrl-C stops it. Needs pip install \"ocl[view]\".")
    p.add_argument("source", help="an episode folder (`ocl --out DIR`) or its report.json, "
                                  "an experiment folder (with --episode), or a scene file "
                                  "or shipped scene name")
    p.add_argument("--episode", metavar="SCENE/METHOD/SEED",
                   help="the stored episode of an experiment folder, e.g. gen_s0_medium/ocl/0")
    p.add_argument("--scene", metavar="FILE",
                   help="the episode's scene file (default: the experiment's scenes/ copy, "
                        "or the shipped scene the report names)")
    p.add_argument("--host", default=DEFAULT_HOST,
                   help=f"address to bind (default: {DEFAULT_HOST}, this machine only)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT,
                   help=f"port to bind; the next free one if it is taken (default: "
                        f"{DEFAULT_PORT})")
    p.add_argument("--step", type=int, default=0,
                   help="executed step shown first (default: 0, the start; -1: the end)")
    p.add_argument("--export", metavar="PATH.html",
                   help="write one self-contained HTML file that plays the episode (opens "
                        "without OCL or a network) instead of serving; its folder is created "
                        "if missing")
    p.set_defaults(handler=cmd_view)
