"""Fuzz every input path of the ``ocl`` CLI; ``python tools/fuzz.py --cases 10000``.

Each case is built from one integer seed, so that any defect replays exactly
(``--only scene --seed-base N``). The inputs: scene files mutated from every shipped scene
(keys removed, wrong types, extreme and non-finite numbers, numbers scaled by powers of
ten, duplicated entries, unknown keys, and damaged text: truncated, binary, deeply nested),
``--set NAME=VALUE`` and ``--config`` files, experiment folders (a truncated or corrupted
``results.sqlite``, a broken file in ``scenes/``), report JSON files (``ocl view``,
``ocl report``) and meshes (``ocl scene import``: empty, non-manifold, degenerate, huge,
wrong extension).

The property of every case: exit status 0, or 2 with exactly one line on stderr; within
:data:`TIME_LIMIT_S`; nothing written on exit 2. Every scene mutant that loads is also
built and stepped in both engines (:func:`simulate`): no exception, and observations
finite, or the rollout reported blown up. ``tests/test_fuzz.py`` runs a CI-sized share.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import json
import random
import sqlite3
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

TIME_LIMIT_S = 60.0
"""The most one case may take (loading, drawing and simulating included)."""

EXTREME = [0, -1, 1e308, -1e308, 1e-300, 10**400, float("nan"), float("inf"), float("-inf"),
           2**63, -(2**63), 86400.0 * 365, 1e-12, 1e12]
WRONG = ["", "x", [], {}, None, True, [1, 2], {"a": 1}, "1e400", [[[[]]]]]
UNKNOWN = "zz_unknown"


@dataclass
class Outcome:
    """One case: what ran, its exit status, stderr lines, seconds, and a defect if any."""

    kind: str
    seed: int
    code: int
    stderr: list[str]
    seconds: float
    simulated: int = 0
    defect: str | None = None


@dataclass
class Counts:
    cases: int = 0
    rejected: int = 0
    accepted: int = 0
    simulated: int = 0
    blown_up: int = 0
    defects: list[Outcome] = field(default_factory=list)
    by_kind: Counter = field(default_factory=Counter)

    def add(self, o: Outcome) -> None:
        self.cases += 1
        self.by_kind[o.kind] += 1
        if o.code == 0:
            self.accepted += 1
        elif o.code == 2:
            self.rejected += 1
        self.simulated += o.simulated
        if o.defect:
            self.defects.append(o)

    def line(self) -> str:
        return (f"cases {self.cases}, rejected {self.rejected}, accepted {self.accepted}, "
                f"simulated {self.simulated} (blown up {self.blown_up}), defects "
                f"{len(self.defects)}")


# ------------------------------------------------------------------------------ the CLI


def run_cli(argv: list[str], watch: list[Path] = ()) -> tuple[int, list[str], float, str | None]:
    """``ocl argv`` in this process: (exit status, stderr lines, seconds, defect or None).

    ``watch``: paths that must not exist after an exit 2."""
    from ocl import cli

    err, out = io.StringIO(), io.StringIO()
    t0 = time.monotonic()
    defect = None
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            code = cli.main(argv)
    except SystemExit as e:
        code = int(e.code or 0) if not isinstance(e.code, str) else 2
    except BaseException as e:  # noqa: BLE001 - anything escaping the CLI is the defect
        code, defect = -1, f"{type(e).__name__}: {e}"[:300]
    seconds = time.monotonic() - t0
    lines = err.getvalue().splitlines()
    if defect is None and code not in (0, 2):
        defect = f"exit status {code}"
    if defect is None and code == 2 and (len(lines) != 1 or not lines[0].startswith("ocl")):
        defect = f"exit 2 with {len(lines)} stderr lines: {lines[:3]}"
    if defect is None and code == 2:
        left = [str(p) for p in watch if p.exists()]
        if left:
            defect = f"exit 2 but wrote {left}"
    if defect is None and seconds > TIME_LIMIT_S:
        defect = f"took {seconds:.1f} s"
    return code, lines, seconds, defect


# ------------------------------------------------------------------------- scene mutants


def shipped_scenes() -> dict[str, str]:
    from ocl.scene import shipped_scenes_dir

    return {p.stem: p.read_text() for p in sorted(shipped_scenes_dir().glob("*.yaml"))}


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path into nested dicts and lists."""
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, (*prefix, i))
    return out


def _get(node: Any, path: tuple) -> Any:
    for k in path:
        node = node[k]
    return node


def mutate_scene(data: dict, rng: random.Random) -> dict:
    """One to three structural mutations of a scene's data."""
    d = copy.deepcopy(data)
    for _ in range(rng.choice((1, 1, 2, 3))):
        paths = _paths(d)
        if not paths:
            break
        path = rng.choice(paths)
        parent, key = _get(d, path[:-1]), path[-1]
        value = parent[key]
        op = rng.choice(("remove", "wrong", "extreme", "scale", "scale", "duplicate", "unknown",
                         "nudge"))
        if op == "remove":
            del parent[key]
        elif op == "wrong":
            parent[key] = copy.deepcopy(rng.choice(WRONG))
        elif op == "extreme":
            parent[key] = rng.choice(EXTREME)
        elif op in ("scale", "nudge") and isinstance(value, int | float) \
                and not isinstance(value, bool):
            factor = 10.0 ** rng.randint(-4, 4) if op == "scale" else rng.uniform(0.5, 1.5)
            parent[key] = value * factor if value else rng.uniform(-1, 1)
        elif op == "duplicate" and isinstance(value, list) and value:
            value.append(copy.deepcopy(rng.choice(value)))
        elif op == "duplicate" and isinstance(parent, list):
            parent.append(copy.deepcopy(value))
        elif isinstance(value, dict):
            value[UNKNOWN] = 1
        elif isinstance(parent, dict):
            parent[UNKNOWN if op == "unknown" else key] = rng.choice(EXTREME + WRONG)
    return d


def _nested(depth: int, json_style: bool) -> str:
    return "[" * depth + "]" * depth if json_style else "a: " + "[" * depth + "]" * depth


def scene_text(rng: random.Random, base: str, suffix: str) -> bytes:
    """The bytes of one mutated scene file (YAML or JSON)."""
    data = yaml.safe_load(base)
    roll = rng.random()
    if roll < 0.08:  # damaged text
        raw = base.encode() if suffix != ".json" else json.dumps(data).encode()
        choice = rng.randrange(5)
        if choice == 0:
            return raw[:rng.randrange(len(raw))]
        if choice == 1:
            return bytes(rng.randrange(256) for _ in range(rng.randint(1, 400)))
        if choice == 2:
            return _nested(rng.choice((50, 5000, 100_000)), suffix == ".json").encode()
        if choice == 3:
            i = rng.randrange(len(raw))
            return raw[:i] + bytes([rng.randrange(256)]) + raw[i + 1:]
        return b"\xff\xfe" + raw
    d = mutate_scene(data, rng)
    if suffix == ".json":
        return json.dumps(d, default=str).encode()
    return yaml.safe_dump(d, sort_keys=False).encode()


def simulate(scene: Any, rng: random.Random, steps: int = 2) -> tuple[int, int, str | None]:
    """Build ``scene`` in both engines and roll out random controls within its bounds:
    (engines simulated, rollouts blown up, defect or None)."""
    import numpy as np

    from ocl.backend import RolloutBatch, WorldParams
    from ocl.engines import create_backend

    lo = np.asarray(scene.robot.velocity_lower)
    hi = np.asarray(scene.robot.velocity_upper)
    u = np.array([[rng.uniform(a, b) for a, b in zip(lo, hi, strict=True)]
                  for _ in range(steps)])
    done = blown = 0
    for engine in ("mujoco", "pybullet"):
        try:
            with create_backend(engine, scene, workers=1) as be:
                for c in u[:1]:
                    be.step(c)
                obs = be.observe()
                batch = RolloutBatch((WorldParams.nominal(scene),), np.zeros(1, dtype=int),
                                     be.get_state()[None], u[None])
                result = be.rollout(batch)
            finite = bool(np.all(result.observations.is_finite()))
            if result.blown_up[0]:
                blown += 1
            elif not finite or not bool(np.all(obs.is_finite())):
                return done, blown, f"{engine}: non-finite observation, not reported blown up"
            done += 1
        except Exception as e:  # noqa: BLE001 - an exception here is the defect
            from ocl.errors import OCLError

            if isinstance(e, OCLError) and "cannot start" in str(e):
                done += 1  # a start pose the engine refuses, said in one line
                continue
            return done, blown, f"{engine}: {type(e).__name__}: {e}"[:300]
    return done, blown, None


def case_scene(seed: int, tmp: Path, sim: bool = True) -> Outcome:
    rng = random.Random(seed)
    scenes = shipped_scenes()
    name = rng.choice(sorted(scenes))
    suffix = rng.choice((".yaml", ".yaml", ".json"))
    path = tmp / f"mutant{suffix}"
    path.write_bytes(scene_text(rng, scenes[name], suffix))
    png = tmp / "out.png"
    png.unlink(missing_ok=True)
    code, lines, secs, defect = run_cli(["scene", "show", str(path), "--out", str(png)], [png])
    o = Outcome("scene", seed, code, lines, secs, defect=defect)
    if code == 0 and defect is None and sim:
        from ocl.catalog import load

        done, blown, o.defect = simulate(load(path), rng)
        o.simulated, o.code = done, 0
        o.stderr = [f"blown up: {blown}"] if blown else []
    return o


# ------------------------------------------------------------------ configs and --set


def _value(rng: random.Random) -> str:
    return rng.choice(["0", "-1", "1", "8", "1e400", "nan", ".inf", "-.inf", "[]", "[0.1, -1]",
                       "{a: 1}", "", "true", "x" * 50, "9" * 400, "[" * 2000, "0.5", "null",
                       "mean", "cvar:0.5", "cvar:2", "paper", "\x00", "1e-300", "99999999"])


def case_set(seed: int, tmp: Path) -> Outcome:
    """``ocl plan --set NAME=VALUE`` with parameters that are refused before planning (the
    accepted ones are cut short: ``i_max=0`` keeps a case fast)."""
    from ocl.config import parameter_names

    rng = random.Random(seed)
    names = [*parameter_names(), "alpha", "zz", "", "=x"]
    sets = [f"{rng.choice(names)}={_value(rng)}" for _ in range(rng.randint(1, 3))]
    if rng.random() < 0.1:
        sets.append(rng.choice(["novalue", "=", "a==b"]))
    argv = ["plan", "--method", "ol", "--json"]
    for s in sets:
        argv += ["--set", s]
    argv += ["--set", "i_max=0", "--set", "sto_i_max=0", "--set", "s=1", "--set", "sto_s=1"]
    code, lines, secs, defect = run_cli(argv)
    return Outcome("set", seed, code, lines, secs, defect=defect)


def case_config(seed: int, tmp: Path) -> Outcome:
    rng = random.Random(seed)
    suffix = rng.choice((".yaml", ".json", ".yml"))
    path = tmp / f"config{suffix}"
    roll = rng.random()
    if roll < 0.3:
        raw = bytes(rng.randrange(256) for _ in range(rng.randint(0, 300)))
    elif roll < 0.4:
        raw = _nested(rng.choice((100, 10_000)), suffix == ".json").encode()
    else:
        from ocl.config import PlannerConfig

        d: Any = {k: v for k, v in PlannerConfig().to_dict().items() if rng.random() < 0.2}
        d = mutate_scene({"planner": d}, rng) if d else rng.choice(WRONG)
        raw = (json.dumps(d, default=str) if suffix == ".json"
               else yaml.safe_dump(d)).encode()
    path.write_bytes(raw)
    argv = ["plan", "--method", "ol", "--json", "--config", str(path), "--set", "i_max=0",
            "--set", "sto_i_max=0", "--set", "s=1", "--set", "sto_s=1"]
    code, lines, secs, defect = run_cli(argv)
    return Outcome("config", seed, code, lines, secs, defect=defect)


# ------------------------------------------------------- experiment folders and reports


_TEMPLATE: dict[str, Path] = {}


def experiment_template(tmp_root: Path) -> Path:
    """A small finished experiment (1 tiny scene x ol, mujoco -> mujoco), made once."""
    if "exp" in _TEMPLATE:
        return _TEMPLATE["exp"]
    from ocl.config import PlannerConfig
    from ocl.conformance import tiny_scene
    from ocl.experiment.runner import run_experiment

    out = tmp_root / "template"
    scene = tiny_scene().replace(name="tiny")
    run_experiment(out, scenes=[scene], methods=("ol",), plan_backend="mujoco",
                   exec_backend="mujoco",
                   config=PlannerConfig(n_c=1, n_w=0, s=1, i_max=0, sto_s=1, sto_i_max=0))
    _TEMPLATE["exp"] = out
    return out


def _copy_tree(src: Path, dst: Path) -> None:
    import shutil

    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns(".lock", "*.png", "*.pdf"))


def _damage_store(path: Path, rng: random.Random) -> None:
    raw = path.read_bytes()
    choice = rng.randrange(5)
    if choice == 0:
        path.write_bytes(raw[:rng.randrange(len(raw))])
    elif choice == 1:
        b = bytearray(raw)
        for _ in range(rng.randint(1, 50)):
            b[rng.randrange(len(b))] = rng.randrange(256)
        path.write_bytes(bytes(b))
    elif choice == 2:
        path.write_bytes(b"")
    else:  # a well-formed database holding malformed rows
        db = sqlite3.connect(path)
        report = rng.choice(["{", "[]", "null", '{"scene": 1}', json.dumps({"x": [1] * 3}),
                             "1e400", '"text"'])
        if choice == 3:
            db.execute("UPDATE episodes SET report = ?", (report,))
        else:
            db.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)",
                       (rng.choice(["scenes", "methods", "seeds", "config", "scene_set"]),
                        rng.choice(["{", "[]", "null", "5", '"x"', '[1, 2]', '{"a": 1}'])))
        db.commit()
        db.close()


def case_experiment(seed: int, tmp: Path) -> Outcome:
    """``ocl report DIR`` or ``ocl experiment --out DIR --resume`` on a damaged folder."""
    rng = random.Random(seed)
    folder = tmp / "exp"
    _copy_tree(experiment_template(tmp.parent), folder)
    resume = rng.random() < 0.5
    if rng.random() < 0.6:
        # (a resume of a store whose settings were rewritten may be a real, long experiment:
        # those are only reported)
        _damage_store(folder / "results.sqlite", rng)
        resume = False
    else:
        scene_file = next((folder / "scenes").glob("*.yaml"))
        scene_file.write_bytes(scene_text(rng, scene_file.read_text(), ".yaml"))
    if not resume:
        argv = ["report", str(folder)]
        watch = [folder / "summary.md.tmp"]
    else:
        argv = ["experiment", "--out", str(folder), "--resume", "--no-progress"]
        watch = []
    code, lines, secs, defect = run_cli(argv, watch)
    return Outcome("experiment", seed, code, lines, secs, defect=defect)


def case_report(seed: int, tmp: Path) -> Outcome:
    """``ocl view report.json --export`` on a mutated episode report."""
    rng = random.Random(seed)
    folder = experiment_template(tmp.parent)
    from ocl.experiment.store import ResultStore

    with ResultStore(folder / "results.sqlite") as store:
        report = store.rows()[0].report
    path = tmp / "report.json"
    if rng.random() < 0.15:
        path.write_bytes(bytes(rng.randrange(256) for _ in range(rng.randint(0, 300))))
    else:
        d = mutate_scene(report, rng)
        d["executed_joints"] = d.get("executed_joints", [])  # stays a report to ocl view
        path.write_text(json.dumps(d, default=str))
    html = tmp / "view.html"
    html.unlink(missing_ok=True)
    argv = ["view", str(path), "--scene", str(folder / "scenes" / "tiny.yaml"),
            "--export", str(html)]
    code, lines, secs, defect = run_cli(argv, [html])
    return Outcome("report", seed, code, lines, secs, defect=defect)


# ----------------------------------------------------------------------------- meshes


def _mesh_bytes(rng: random.Random) -> tuple[str, bytes]:
    kind = rng.randrange(7)
    if kind == 0:
        return ".obj", b""
    if kind == 1:  # one triangle: degenerate as a solid
        return ".obj", b"v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nf 1 2 3\n"
    if kind == 2:  # collinear vertices
        return ".obj", b"v 0 0 0\nv 0.01 0 0\nv 0.02 0 0\nf 1 2 3\n"
    if kind == 3:  # non-manifold: three faces on one edge
        return ".obj", (b"v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0 -0.05 0\nv 0 0 0.05\n"
                        b"f 1 2 3\nf 1 2 4\nf 1 2 5\n")
    if kind == 4:  # a cube with many vertices, or absurd coordinates
        n = rng.choice((20_000, 200_000))
        scale = rng.choice((0.05, 1e30, 1e-30))
        verts = "".join(f"v {rng.random() * scale} {rng.random() * scale} "
                        f"{rng.random() * scale}\n" for _ in range(n))
        faces = "".join(f"f {i} {i + 1} {i + 2}\n" for i in range(1, n - 1, 3))
        return ".obj", (verts + faces).encode()
    if kind == 5:
        return rng.choice((".txt", ".mesh", "", ".yaml")), b"v 0 0 0\n"
    return rng.choice((".stl", ".ply", ".glb", ".dae", ".obj")), bytes(
        rng.randrange(256) for _ in range(rng.randint(1, 500)))


def case_mesh(seed: int, tmp: Path) -> Outcome:
    rng = random.Random(seed)
    suffix, raw = _mesh_bytes(rng)
    mesh = tmp / f"mesh{suffix}"
    mesh.write_bytes(raw)
    out = tmp / "imported" / "scene.yaml"
    if out.parent.exists():
        import shutil

        shutil.rmtree(out.parent)
    argv = ["scene", "import", str(mesh), "--into", "default", "--out", str(out),
            "--cache", str(tmp / "cache"), "--max-parts", "2"]
    code, lines, secs, defect = run_cli(argv, [out])
    return Outcome("mesh", seed, code, lines, secs, defect=defect)


CASES: dict[str, Callable[[int, Path], Outcome]] = {
    "scene": case_scene, "set": case_set, "config": case_config,
    "experiment": case_experiment, "report": case_report, "mesh": case_mesh,
}
SHARE = {"scene": 0.6, "set": 0.1, "config": 0.1, "experiment": 0.08, "report": 0.07,
         "mesh": 0.05}
"""The share of each input path in a mixed run."""


def run(cases: int, seed_base: int = 0, only: str | None = None,
        log: Callable[[str], None] | None = None) -> Counts:
    counts = Counts()
    kinds = [only] if only else list(SHARE)
    weights = [1.0] if only else [SHARE[k] for k in kinds]
    pick = random.Random(seed_base)
    with tempfile.TemporaryDirectory(prefix="ocl-fuzz-") as root:
        for i in range(cases):
            kind = pick.choices(kinds, weights)[0]
            tmp = Path(root) / f"case-{i % 4}"
            tmp.mkdir(exist_ok=True)
            o = CASES[kind](seed_base + i, tmp)
            counts.add(o)
            if o.stderr and o.stderr[0].startswith("blown up"):
                counts.blown_up += 1
            if o.defect and log:
                log(f"DEFECT {o.kind} seed {o.seed}: {o.defect}")
            if log and (i + 1) % 100 == 0:
                log(f"[{i + 1}/{cases}] {counts.line()}")
    return counts


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", type=int, default=1000)
    p.add_argument("--seed-base", type=int, default=0)
    p.add_argument("--only", choices=list(CASES))
    args = p.parse_args()
    t0 = time.monotonic()
    counts = run(args.cases, args.seed_base, args.only,
                 log=lambda s: print(s, file=sys.stderr, flush=True))
    print(counts.line())
    print("by input path: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.by_kind.items())))
    print(f"{time.monotonic() - t0:.0f} s")
    for d in counts.defects:
        print(f"  {d.kind} seed {d.seed}: {d.defect}")
    return 1 if counts.defects else 0


if __name__ == "__main__":
    sys.exit(main())
