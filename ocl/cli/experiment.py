"""The experiment commands of the ``ocl`` CLI: ``experiment``, ``report``, ``scene generate``.

:func:`add_commands` registers them on the main parser's subcommands and on the
``ocl scene`` subcommands. Handlers are ``fn(args) -> int`` and raise
:class:`~ocl.errors.OCLError` subclasses for user errors (one line, exit 2, in
:func:`ocl.cli.main`).

    ocl scene generate --seed 7 --difficulty hard --out scenes/gen7.yaml
    ocl experiment --scenes 20 --methods ol,rol,cp,cc,ocl --seeds 1 --out runs/paper
    ocl experiment --out runs/paper --resume            # after a crash or a kill
    ocl report runs/paper
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ocl.cli.episode import add_policy_option
from ocl.errors import ConfigError
from ocl.methods import METHODS, POLICY


class ExperimentProgress:
    """A rich bar on stderr (done / total, errors, ETA); one plain line per episode when
    stderr is not a terminal, so that a batch job's log still shows progress."""

    def __init__(self, *, enabled: bool = True) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.enabled, self.tty = enabled, sys.stderr.isatty()
        self._live = enabled and self.tty
        self.console = Console(stderr=True)
        self._bar = Progress(TextColumn("experiment"), BarColumn(),
                             TextColumn("{task.completed}/{task.total} done"),
                             TextColumn("{task.fields[errors]} errors"), TextColumn("ETA"),
                             TimeRemainingColumn(), TimeElapsedColumn(),
                             console=self.console, disable=not (enabled and self.tty))
        self._task: Any = None

    def __enter__(self) -> ExperimentProgress:
        # Never started when off: rich releases before 14.3 write a newline to stderr when a
        # disabled Progress stops, a stray line before an error message.
        if self._live:
            self._bar.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._live:
            self._bar.__exit__(None, None, None)

    def __call__(self, t: Any) -> None:
        """Called with each :class:`ocl.experiment.runner.Tick` (the first before any episode)."""
        if self._task is None:
            self._task = self._bar.add_task("", total=t.total, errors=0)
            if self.enabled and t.skipped:
                self.console.print(f"{t.skipped} episodes already stored, {t.total} to run",
                                   markup=False, highlight=False)
        self._bar.update(self._task, completed=t.done, errors=t.errors)
        o = t.last
        if o is not None and self.enabled and not self.tty:
            what = "ok" if o.status == "ok" else f"ERROR {o.error}"
            self.console.print(f"[{t.done}/{t.total}] {o.scene} {o.method} seed {o.seed}: "
                               f"{what} ({o.finished_at - o.started_at:.1f} s)",
                               markup=False, highlight=False, soft_wrap=True)


def _methods(text: str) -> tuple[str, ...]:
    return tuple(m.strip().lower() for m in text.split(",") if m.strip())


def cmd_experiment(args: argparse.Namespace) -> int:
    """``ocl experiment``: run the episodes into ``--out``, then write the report."""
    from ocl.config import resolve_config
    from ocl.experiment.report import make_report
    from ocl.experiment.runner import experiment_task, run_experiment
    from ocl.outputs import output_folder

    output_folder(args.out, "--out", files=("results.sqlite", "summary.md"))
    config = None
    if args.config is not None or args.set or args.preset:
        kind = experiment_task(Path(args.out), args.scenes, args.task)
        config = resolve_config({}, args.config, args.set, preset=args.preset, task=kind)
    with ExperimentProgress(enabled=not args.no_progress) as bar:
        result = run_experiment(
            args.out, scenes=args.scenes,
            methods=_methods(args.methods) if args.methods is not None else None,
            seeds=args.seeds,
            plan_backend=args.plan_backend, exec_backend=args.exec_backend,
            executor=args.executor, workers=args.workers, resume=args.resume,
            retry_errors=args.retry_errors, difficulty=args.difficulty,
            objects=args.objects, config=config, progress=bar, yes=args.yes, task=args.task,
            policy=args.policy)
    report = make_report(result.out_dir)
    print(f"experiment: {result.total} episodes ({result.ran} run now, {result.skipped} "
          f"already stored, {result.errors} errors now) in {result.store}")
    _print_report(report)
    return 0


def _print_report(report: Any) -> None:
    text = report.summary_md.read_text()
    table = [ln for ln in text.splitlines() if ln.startswith("|")]
    errors = sum(s.errors for s in report.methods)
    print("\n".join(table))
    print(f"summary: {report.summary_md} (with the paper's claims and {errors} errors "
          f"listed), {report.summary_csv}")
    pngs = [p.name for p in report.figures if p.suffix == ".png"]
    folder = report.summary_md.parent
    print(f"figures: {folder}/{{{','.join(pngs)}}} (and .pdf)" if pngs else "figures: none")


def cmd_report(args: argparse.Namespace) -> int:
    """``ocl report DIR``: statistics and figures from a result store."""
    from ocl.experiment.report import make_report
    from ocl.outputs import output_folder

    folder = Path(args.dir)
    if not folder.is_dir():
        raise ConfigError(f"{folder}: no such experiment folder")
    output_folder(folder, "ocl report", files=("summary.md", "summary.csv"))
    _print_report(make_report(folder))
    return 0


def cmd_scene_generate(args: argparse.Namespace) -> int:
    """``ocl scene generate``: one random scene of a task from a seed, written to ``--out``."""
    from ocl.catalog import generate, save
    from ocl.outputs import SCENE_SUFFIXES, output_file
    from ocl.tasks import task_of

    target = output_file(args.out, "--out", suffixes=SCENE_SUFFIXES, what="a scene file",
                         beside=("meshes",) if args.meshes else ())
    out = target.path
    if args.meshes:
        return _generate_from_meshes(args, out)
    generated = generate(args.seed, task=args.task or "reach", objects=args.objects,
                         difficulty=args.difficulty, robot=args.robot)
    save(generated.scene, target.prepare())
    print(f"wrote {out}{target.created}: "
          f"{generated.summary(task_of(generated.scene).describe())}")
    return 0


def _generate_from_meshes(args: argparse.Namespace, out: Path) -> int:
    """``--meshes``: the default shelf filled with imported meshes; the deepest is the
    target (:func:`ocl.meshes.importer.fill_shelf_with_meshes`)."""
    from ocl.catalog import load, with_robot
    from ocl.meshes.importer import fill_shelf_with_meshes, save_scene

    count = args.objects if args.objects is not None else 6
    scene = fill_shelf_with_meshes(with_robot(load("default"), args.robot), args.meshes,
                                   args.seed, out.parent, count=count)
    scene = scene.replace(name=f"meshes-{args.seed:04d}")
    save_scene(scene, out)
    from ocl.tasks import task_of

    print(f"wrote {out}: {len(scene.objects)} mesh objects from {args.meshes}; "
          f"{task_of(scene).describe()}")
    return 0


# Written out rather than imported from ocl.tasks.layout, which loads numpy: registering
# commands must not slow down every ``ocl`` call. The generator validates against the real
# list; tests/test_experiment.py checks these agree.
LEVELS = ("easy", "medium", "hard")
LEVELS_HELP = "easy: 5 objects, 1 blocker; medium: 8, 1-2; hard: 11, 2-3"


def add_commands(sub: Any, scene_sub: Any) -> None:
    """Register ``experiment`` and ``report`` on ``sub`` (the ``ocl`` subcommands) and
    ``generate`` on ``scene_sub`` (the ``ocl scene`` subcommands)."""
    p = sub.add_parser("experiment", help="run methods x generated scenes x seeds into a "
                                          "kill-safe result store, then write the report")
    p.add_argument("--out", required=True, help="experiment folder (store, scenes, report; "
                                                "created if missing)")
    p.add_argument("--scenes", metavar="N|A:B|PATH",
                   help="a count of generated scenes (seeds 0..N-1), a seed range A:B (seeds "
                        "A..B-1), or scene files: one file, a folder or a glob pattern in "
                        "quotes (default: 20; with --resume, the stored experiment's scenes)")
    p.add_argument("--methods",
                   help=f"comma-separated methods (default: {','.join(METHODS)}; with "
                        f"--resume, the stored experiment's); add {POLICY} to run the "
                        f"controller --policy names beside them")
    add_policy_option(p)
    p.add_argument("--seeds", type=int, help="episode seeds per scene and method (default: "
                                             "1; with --resume, the stored experiment's)")
    p.add_argument("--resume", action="store_true",
                   help="continue the experiment in --out: run only the missing episodes, "
                        "with every setting it was started with (a flag that contradicts "
                        "one is an error); with nothing stored there it needs --scenes")
    p.add_argument("--retry-errors", action="store_true",
                   help="with --resume, also re-run episodes stored as errors")
    p.add_argument("--executor", choices=["local", "ray"], default="local",
                   help="local processes (default) or Ray tasks (RAY_ADDRESS, else a local "
                        "Ray; pip install 'ocl[cluster]')")
    p.add_argument("--workers", type=int,
                   help="local: parallel episode processes (default 1); ray: most tasks in "
                        "flight (default: the cluster decides)")
    p.add_argument("--plan-backend", help="planning engine (default mujoco)")
    p.add_argument("--exec-backend", default=None,
                   help="execution engine (default: pybullet for a mujoco plan, mujoco for "
                        "any other)")
    p.add_argument("--task", help="task type of the generated scenes, and of the scene "
                                  "files (default: reach; ocl tasks lists them)")
    p.add_argument("--difficulty", choices=list(LEVELS),
                   help=f"generated scenes ({LEVELS_HELP}; default: medium)")
    p.add_argument("--objects", type=int, help="clutter objects besides the task's own "
                                               "(default: the difficulty's)")
    p.add_argument("--config", help="YAML/JSON file of planner parameters for every episode")
    p.add_argument("--preset", choices=["default", "paper"],
                   help="planner preset of every episode: paper = the paper's Table I search "
                        "(default: each scene's planner section over the defaults)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="override one planner parameter (repeatable)")
    p.add_argument("--no-progress", action="store_true", help="no progress display")
    p.add_argument("--yes", action="store_true",
                   help="start even when the estimated physics work is far too large (over "
                        "24 h at the reference rate, each step weighted by what the scene's "
                        "objects make it cost; without it such a run is refused)")
    p.set_defaults(handler=cmd_experiment)

    p = sub.add_parser("report", help="summary table and figures of an experiment folder")
    p.add_argument("dir", help="the experiment folder (holding results.sqlite)")
    p.set_defaults(handler=cmd_report)

    p = scene_sub.add_parser("generate", help="generate a random scene of a task from a seed "
                                              "(reach: the straight reach blocked)")
    p.add_argument("--seed", type=int, required=True, help="generator seed (>= 0)")
    p.add_argument("--task", help="task type (default: reach; ocl tasks lists them)")
    p.add_argument("--objects", type=int, help="clutter objects besides the task's own "
                                               "(default: the difficulty's)")
    p.add_argument("--difficulty", choices=list(LEVELS), default="medium",
                   help=f"{LEVELS_HELP} (default: medium)")
    p.add_argument("--robot", metavar="NAME",
                   help="the robot (a registered robot type, ocl robots lists them; default: "
                        "the task's shipped scene's, the planar gripper), standing where its "
                        "type says in front of the shelf, with its type's timing and planner "
                        "settings; the scene's name ends in -NAME")
    p.add_argument("--out", required=True, help="scene file to write (.yaml, .yml or .json; "
                                                "its folder is created if missing)")
    p.add_argument("--meshes", metavar="DIR_OR_PATTERN",
                   help="fill the shelf with meshes from a folder or glob pattern instead "
                        "(e.g. pybullet_data's random_urdfs/*/*.obj); --objects sets how many "
                        "(default 6); needs pip install 'ocl[meshes]'")
    p.set_defaults(handler=cmd_scene_generate)
