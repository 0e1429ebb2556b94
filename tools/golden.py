"""Record (or check) golden JSON reports of ``ocl --json`` and ``ocl plan --json``.

Wall-time fields are removed, so two runs of the same code on the same seeds give byte-equal
files. ``python tools/golden.py record DIR`` writes one file per run; ``check DIR`` reruns and
compares, printing every file that differs. Used to prove that a refactor changed no
behaviour (and by the golden tests, on a subset).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
from pathlib import Path

WALL = {"planning_time", "execution_time", "replanning_time", "wall_time"}
PRESET = ["--set", "preset=paper"]
"""Every golden run uses the paper's search, which the default search must not change."""

EPISODES = [(m, p) for p in ("mujoco", "pybullet") for m in ("ol", "rol", "cp", "cc", "ocl")]
PLANS = [(m, s) for m in ("ol", "rol", "cp") for s in (0, 1, 2)]


def strip(value):
    if isinstance(value, dict):
        return {k: strip(v) for k, v in value.items() if k not in WALL}
    if isinstance(value, list):
        return [strip(v) for v in value]
    return value


def run_json(argv: list[str]) -> dict:
    from ocl import cli

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = cli.main(argv)
    if code != 0:
        raise SystemExit(f"ocl {' '.join(argv)} exited {code}")
    return strip(json.loads(buf.getvalue()))


def runs(which: str) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    if which in ("all", "episodes"):
        for method, plan in EPISODES:
            out[f"episode_{method}_{plan}.json"] = ["--json", "--method", method,
                                                    "--plan-backend", plan, "--seed", "0",
                                                    *PRESET]
    if which in ("all", "plans"):
        for method, seed in PLANS:
            out[f"plan_{method}_seed{seed}.json"] = ["plan", "--json", "--method", method,
                                                     "--seed", str(seed), *PRESET]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=["record", "check"])
    ap.add_argument("dir")
    ap.add_argument("--which", choices=["all", "episodes", "plans"], default="all")
    ap.add_argument("--ignore", action="append", default=[], metavar="KEY",
                    help="top-level report key left out of the comparison (repeatable), e.g. "
                         "config, whose fields grow with new parameters")
    args = ap.parse_args()
    folder = Path(args.dir)
    folder.mkdir(parents=True, exist_ok=True)
    bad = 0
    for name, argv in runs(args.which).items():
        text = json.dumps(run_json(argv), indent=1, sort_keys=True) + "\n"
        path = folder / name
        if args.action == "record":
            path.write_text(text)
            print("recorded", path, flush=True)
        else:
            old = json.loads(path.read_text())
            new = json.loads(text)
            for key in args.ignore:
                old.pop(key, None)
                new.pop(key, None)
            same = old == new
            bad += not same
            print("same" if same else "DIFFERS", path, flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
