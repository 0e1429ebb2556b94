"""The ``ocl`` command line. Every :class:`~ocl.errors.OCLError` becomes one line on stderr
and exit status 2; a traceback means a bug in OCL.

The commands live in one module per group (:mod:`~ocl.cli.episode`, :mod:`~ocl.cli.info`,
:mod:`~ocl.cli.experiment`, :mod:`~ocl.cli.scene_import`); each imports what its handler
needs only when it runs, so that ``ocl --help`` stays fast.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence

from ocl.cli import episode, experiment, info, scene_import, view
from ocl.errors import OCLError

Handler = Callable[[argparse.Namespace], int]


class _Parser(argparse.ArgumentParser):
    """argparse with OCL's error format: one line on stderr, exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]  # argparse: NoReturn
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="ocl",
        description="Robust physics-based manipulation by interleaving open and "
                    "closed-loop execution. Without a COMMAND, runs one episode: plan in "
                    "--plan-backend, execute in --exec-backend.")
    episode.add_main_job(parser)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    scene = info.add_commands(sub)
    episode.add_plan(sub)
    info.add_bench(sub)
    experiment.add_commands(sub, scene)
    scene_import.add_commands(scene)
    view.add_commands(sub)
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



__all__ = ["build_parser", "main"]
