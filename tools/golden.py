"""Record and check golden JSON reports of ``ocl --json`` and ``ocl plan --json``.

A golden file is one run's report with its wall-time fields removed and the versions of
the engines and numpy it was made with (``recorded_with``); its name says which run it is
(:func:`argv_of`): ``paper_plan_ol_seed0.json`` is ``ocl plan --json --method ol --seed 0
--preset paper``, ``default_episode_cc_pybullet_seed1.json`` is ``ocl --json --method cc
--plan-backend pybullet --seed 1 --preset default``.

Checking a file reruns its run and compares:

- under the engine releases it records (mujoco and pybullet), **exactly**: same seed and
  same engines give the same bits;
- under any other engine release, **within the drift of a release**: every key, list
  length, integer, boolean, string and null exactly, every float within the tolerance of
  its field (:data:`TOLERANCES`, measured between mujoco 4.0.1 and 4.1.0 and checked
  against 4.2.0; pybullet 3.2.6 and 3.2.7, and numpy 1.26 and 2.4, gave identical bits;
  ``docs/design.md``, "Engine releases").

``python tools/golden.py record DIR [NAME...] [--which SET]`` writes one file per run (the
names given, or a set), ``check DIR`` reruns every file in DIR and compares (``--exact``:
exactly whatever the versions), ``diff A B`` prints how far two recordings of the same runs
are apart, per field family. Used to prove that a refactor changed no behaviour
(``record`` before, ``check`` after) and, on the files in ``tests/golden``, by the golden
tests.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.metadata
import io
import json
import math
import re
import sys
from pathlib import Path
from typing import Any

from ocl.methods import METHODS, PLAN_METHODS  # the CLI's own names (numpy-free)

WALL = {"planning_time", "execution_time", "replanning_time", "replan_times", "wall_time"}
"""Report fields that measure wall time: removed, they differ between identical runs."""
VERSIONED = ("mujoco", "numpy", "pybullet")
"""The distributions whose versions decide the bits of a run."""
META = "recorded_with"

ENGINES = ("mujoco", "pybullet")

TOLERANCES: dict[str, tuple[float, float]] = {
    # field family (a report's top-level key): (absolute, relative) tolerance; a float
    # passes when |golden - new| <= absolute + relative * max(|golden|, |new|). Each is
    # about twice the largest drift between mujoco 4.0.1 and 4.1.0 measured on 43 runs
    # whose decisions hold across them (docs/design.md, "Golden reports across engine
    # releases"); the measured maximum is in the comment.
    "controls": (1e-3, 0.0),              # 3.2e-5: the plans a search decides
    "plan_controls": (1e-3, 0.0),         # 3.2e-5
    "plan_joints": (0.01, 0.0),           # 1.2e-3 (m, rad)
    "executed_joints": (0.01, 0.0),       # 2.2e-3
    "plan_positions": (0.02, 0.0),        # 4.5e-3 m
    "executed_positions": (0.02, 0.0),    # 4.9e-3 m
    "metric_samples": (0.02, 0.0),        # 8.6e-3 m
    "executed_quaternions": (0.2, 0.0),   # 0.097
    "terminal_cost": (2.0, 0.1),          # 1.14 (cm² + w_phi deg²)
    "J": (2.0, 0.1),                      # 0.90
    "J_R": (2.0, 0.1),                    # 0.90
    "E_e": (0.2, 0.1),                    # 0.023
    "E_m": (0.2, 0.1),                    # 0.099
    "segment_metrics": (0.2, 0.1),        # 0.020
    "iterations": (10.0, 0.1),            # 4.1: every sample's cost, rejected ones too
}
"""Cross-release tolerance of every float field family; a family missing here compares
exactly (``true_params``, ``motion_time``, ``open_loop_fraction``: no physics in them)."""
ENGINES_VERSIONED = ("mujoco", "pybullet")
"""The versions that decide whether a golden file compares exactly. numpy is recorded too,
for the reader: numpy 1.26.4 and 2.4.6 gave identical bits on 56 runs."""


def versions() -> dict[str, str]:
    """The installed versions of :data:`VERSIONED`."""
    out = {}
    for name in VERSIONED:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def same_engines(a: dict, b: dict) -> bool:
    """Whether two reports were made with the same engine releases."""
    va, vb = a.get(META) or {}, b.get(META) or {}
    return all(va.get(k) == vb.get(k) for k in ENGINES_VERSIONED)


def strip(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: strip(v) for k, v in value.items() if k not in WALL}
    if isinstance(value, list):
        return [strip(v) for v in value]
    return value


def run_json(argv: list[str]) -> dict:
    """``ocl ARGV`` in this process; its JSON report without wall times."""
    from ocl import cli

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = cli.main(argv)
    if code != 0:
        raise SystemExit(f"ocl {' '.join(argv)} exited {code}")
    return strip(json.loads(buf.getvalue()))


_NAME = re.compile(r"(?P<preset>paper|default)_(?:plan_(?P<pm>[a-z]+)|"
                   r"episode_(?P<em>[a-z]+)_(?P<engine>[a-z]+))_seed(?P<seed>\d+)\.json")


def argv_of(name: str) -> list[str]:
    """The ``ocl`` arguments of the run a golden file is named after."""
    m = _NAME.fullmatch(name)
    if m is None:
        raise ValueError(f"{name}: not a golden file name (e.g. paper_plan_ol_seed0.json, "
                         f"default_episode_cc_pybullet_seed1.json)")
    common = ["--json", "--seed", m["seed"], "--preset", m["preset"]]
    if m["pm"]:
        return ["plan", "--method", m["pm"], *common]
    return ["--method", m["em"], "--plan-backend", m["engine"], *common]


def names(which: str) -> list[str]:
    """The runs of a set: ``paper`` (every method in both directions and three plan
    methods over three seeds, seed 0, the paper preset), ``default`` (the same with the
    default search), ``all`` (both)."""
    presets = {"paper": ("paper",), "default": ("default",), "all": ("paper", "default")}
    if which not in presets:
        raise ValueError(f"unknown set {which!r}; valid: {', '.join(presets)}")
    out = []
    for preset in presets[which]:
        out += [f"{preset}_episode_{m}_{e}_seed0.json" for e in ENGINES for m in METHODS]
        out += [f"{preset}_plan_{m}_seed{s}.json" for m in PLAN_METHODS for s in (0, 1, 2)]
    return out


def record(name: str) -> dict:
    """Run ``name``'s run: its report with :data:`META`."""
    return {META: versions(), **run_json(argv_of(name))}


def dumps(report: dict) -> str:
    return json.dumps(report, indent=1, sort_keys=True) + "\n"


def _family(path: str) -> str:
    return re.split(r"[.\[]", path, maxsplit=1)[0]


def compare(golden: dict, new: dict, *, exact: bool | None = None,
            tolerances: dict[str, tuple[float, float]] | None = None) -> list[str]:
    """Where ``new`` differs from ``golden`` (empty: they agree), leaving out
    :data:`META`. ``exact`` (default: when both were recorded with the same versions)
    compares every float exactly; else each float within ``tolerances`` (default
    :data:`TOLERANCES`; a family missing there compares exactly)."""
    if exact is None:
        exact = same_engines(golden, new)
    table = {} if exact else (TOLERANCES if tolerances is None else tolerances)
    out: list[str] = []

    def walk(a: Any, b: Any, path: str) -> None:
        if isinstance(a, dict) and isinstance(b, dict):
            for k in sorted(set(a) | set(b), key=str):
                if k == META and not path:
                    continue
                where = f"{path}.{k}" if path else str(k)
                if k not in a or k not in b:
                    out.append(f"{where}: only in the {'new' if k in b else 'golden'} report")
                else:
                    walk(a[k], b[k], where)
        elif isinstance(a, list) and isinstance(b, list):
            if len(a) != len(b):
                out.append(f"{path}: {len(a)} entries in the golden report, {len(b)} now")
                return
            for i, (x, y) in enumerate(zip(a, b, strict=True)):
                walk(x, y, f"{path}[{i}]")
        elif isinstance(a, float) and isinstance(b, float):
            atol, rtol = table.get(_family(path), (0.0, 0.0))
            if not (a == b or abs(a - b) <= atol + rtol * max(abs(a), abs(b))):
                out.append(f"{path}: {a!r} in the golden report, {b!r} now (tolerance "
                           f"{atol:g} + {rtol:g} x |value|)")
        elif type(a) is not type(b) or a != b:
            out.append(f"{path}: {a!r} in the golden report, {b!r} now")

    walk(golden, new, "")
    return out


def drift(a: dict, b: dict) -> tuple[list[str], dict[str, float]]:
    """Two recordings of one run: their structural differences (keys, lengths, integers,
    booleans, strings, nulls) and the largest float difference per field family."""
    families = {_family(k) for k in a} | set(TOLERANCES)
    structural = compare(a, b, exact=False,
                         tolerances={f: (math.inf, 0.0) for f in families})
    worst: dict[str, float] = {}

    def walk(x: Any, y: Any, path: str) -> None:
        if isinstance(x, dict) and isinstance(y, dict):
            for k in set(x) & set(y):
                if k != META:
                    walk(x[k], y[k], f"{path}.{k}" if path else k)
        elif isinstance(x, list) and isinstance(y, list) and len(x) == len(y):
            for u, v in zip(x, y, strict=True):
                walk(u, v, path + "[]")
        elif isinstance(x, float) and isinstance(y, float):
            f = _family(path)
            worst[f] = max(worst.get(f, 0.0), abs(x - y))

    walk(a, b, "")
    return structural, worst


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="action", required=True)
    p = sub.add_parser("record", help="run and write golden files")
    p.add_argument("dir", type=Path)
    p.add_argument("names", nargs="*", help="golden file names (default: the --which set)")
    p.add_argument("--which", default="all", help="paper, default or all (default: all)")
    p = sub.add_parser("check", help="rerun every golden file in DIR and compare")
    p.add_argument("dir", type=Path)
    p.add_argument("--exact", action="store_true",
                   help="compare exactly whatever the engine versions")
    p.add_argument("--ignore", action="append", default=[], metavar="KEY",
                   help="top-level report key left out of the comparison (repeatable), e.g. "
                        "config, whose fields change with new parameters")
    p = sub.add_parser("diff", help="how far two recordings of the same runs are apart")
    p.add_argument("dir", type=Path)
    p.add_argument("other", type=Path)
    args = ap.parse_args()
    if args.action == "record":
        args.dir.mkdir(parents=True, exist_ok=True)
        for name in args.names or names(args.which):
            (args.dir / name).write_text(dumps(record(name)))
            print("recorded", args.dir / name, flush=True)
        return 0
    if args.action == "diff":
        for path in sorted(args.dir.glob("*.json")):
            other = args.other / path.name
            if not other.exists():
                continue
            structural, worst = drift(json.loads(path.read_text()),
                                      json.loads(other.read_text()))
            top = ", ".join(f"{k} {v:.2g}" for k, v in sorted(worst.items(),
                                                               key=lambda kv: -kv[1]) if v)
            print(f"{path.name}: {len(structural)} structural; {top or 'no float moved'}")
            for line in structural[:5]:
                print("   ", line)
        return 0
    bad = 0
    for path in sorted(args.dir.glob("*.json")):
        golden = json.loads(path.read_text())
        new = record(path.name)
        for key in args.ignore:
            golden.pop(key, None)
            new.pop(key, None)
        exact = True if args.exact else same_engines(golden, new)
        diffs = compare(golden, new, exact=exact)
        mode = "exactly" if exact else \
            f"within tolerance (recorded with {golden.get(META)}, now {new.get(META)})"
        bad += bool(diffs)
        print(f"{'same' if not diffs else 'DIFFERS'} {mode}: {path}", flush=True)
        for line in diffs[:10]:
            print("   ", line)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
