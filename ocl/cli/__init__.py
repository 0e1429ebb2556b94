"""The ``ocl`` command line. Every :class:`~ocl.errors.OCLError` becomes one line on stderr
and exit status 2; a traceback means a bug in OCL. Ctrl-C (SIGINT) and SIGTERM stop a
command with one line and exit status 130 or 143, after the cleanup every command does on
its way out (worker processes stopped, output files only ever replaced whole); a second
signal during that cleanup is ignored. docs/design.md, "Bad input and interrupts".

The commands live in one module per group (:mod:`~ocl.cli.episode`, :mod:`~ocl.cli.info`,
:mod:`~ocl.cli.experiment`, :mod:`~ocl.cli.scene_import`, :mod:`~ocl.cli.mjcf`,
:mod:`~ocl.cli.view`, :mod:`~ocl.cli.workbench`); each
imports what its handler needs only when it runs, so that ``ocl --help`` stays fast.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import signal
import sys
from collections.abc import Callable, Sequence

from ocl.cli import episode, experiment, info, mjcf, scene_import, view, workbench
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
    mjcf.add_commands(scene)
    view.add_commands(sub)
    workbench.add_commands(sub)
    return parser


NEGATIVE = re.compile(r"-\.?\d")
"""A value that starts with a minus and a digit: ``-0.9,0.6,0``, ``-1``, ``-.5``, ``-1e-3``."""


def value_options(parser: argparse.ArgumentParser) -> tuple[set[str], set[str]]:
    """The long options of ``parser`` and its subcommands that take a value, and all of
    them (for argparse's unambiguous abbreviations)."""
    takes, every = set(), set()
    todo = [parser]
    while todo:
        p = todo.pop()
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                todo += list(a.choices.values())
                continue
            names = {o for o in a.option_strings if o.startswith("--")}
            every |= names
            if a.nargs != 0:
                takes |= names
    return takes, every


def join_negative_values(argv: Sequence[str], parser: argparse.ArgumentParser) -> list[str]:
    """``--initial -0.9,0.6,0`` as ``--initial=-0.9,0.6,0``, for every option that takes a
    value: argparse reads a word that starts with a minus as an option unless it is a
    plain negative number, and then says ``expected one argument``."""
    takes, every = value_options(parser)
    out: list[str] = []
    i = 0
    while i < len(argv):
        word = argv[i]
        if word == "--":
            out += argv[i:]
            break
        name = word
        if word.startswith("--") and "=" not in word and word not in every:
            matches = [o for o in every if o.startswith(word)]
            name = matches[0] if len(matches) == 1 else word
        if name in takes and i + 1 < len(argv) and NEGATIVE.match(argv[i + 1]):
            out.append(f"{word}={argv[i + 1]}")
            i += 2
            continue
        out.append(word)
        i += 1
    return out


PATH_ARGUMENTS = {"scene": "scene", "world": "WORLD.xml", "out": "--out", "mjcf": "--mjcf",
                  "export": "--export", "video": "--video", "config": "--config",
                  "into": "--into", "scenes": "--scenes", "dir": "DIR", "source": "SOURCE",
                  "meshes": "MESH", "cache": "--cache"}
"""The arguments (by their ``dest``) that name files or folders, for :func:`_check_paths`."""


def _check_paths(args: argparse.Namespace) -> None:
    """Every path argument is one a file system can hold (no NUL byte, no name over 255
    bytes): one line here, not an exception wherever the path is first opened."""
    from ocl.outputs import check_path_text

    for dest, option in PATH_ARGUMENTS.items():
        value = getattr(args, dest, None)
        for text in value if isinstance(value, list) else [value]:
            if isinstance(text, str):
                check_path_text(text, option)


class Terminated(BaseException):
    """Raised in the main thread by SIGTERM, so that a terminated command cleans up as an
    interrupted one does (a BaseException, like KeyboardInterrupt: no handler swallows it)."""


def _install_signal_handlers() -> dict[int, object]:
    """SIGINT raises KeyboardInterrupt and SIGTERM :class:`Terminated`, once; later signals
    are ignored so that the cleanup they started runs to its end. Returns the old handlers."""
    fired: list[int] = []

    def handler(signum: int, frame: object) -> None:
        if fired:
            return
        fired.append(signum)
        raise KeyboardInterrupt if signum == signal.SIGINT else Terminated

    old: dict[int, object] = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        # (not in the main thread, where ocl.cli.main may be called from, signals stay as
        # they are)
        with contextlib.suppress(ValueError):
            old[sig] = signal.signal(sig, handler)
    return old


def main(argv: Sequence[str] | None = None) -> int:
    # MuJoCo picks its OpenGL backend when first imported; EGL renders without a display.
    os.environ.setdefault("MUJOCO_GL", "egl")
    old = _install_signal_handlers()
    try:
        parser = build_parser()
        words = sys.argv[1:] if argv is None else list(argv)
        args = parser.parse_args(join_negative_values(words, parser))
        _check_paths(args)
        handler: Handler | None = getattr(args, "handler", None)
        if handler is None:
            parser.print_help()
            return 0
        return handler(args)
    except OCLError as e:
        # one line, whatever a message quotes (a file's text, a database's error)
        text = " ".join(str(e).splitlines())
        print(f"ocl: error: {text}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ocl: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("ocl: terminated", file=sys.stderr)
        return 143
    except BrokenPipeError:
        # The reader went away (``ocl ... | head``): not an error of ours; keep Python from
        # complaining again when it flushes stdout at exit.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)  # type: ignore[arg-type]



__all__ = ["build_parser", "main"]
