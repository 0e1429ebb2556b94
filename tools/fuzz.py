"""Fuzz every input path of the ``ocl`` CLI; ``python tools/fuzz.py --cases 10000``.

Each case is built from one integer seed, so that any defect replays exactly
(``--only scene --seed-base N``). The inputs: scene files mutated from every shipped scene
(keys removed, wrong types, extreme and non-finite numbers, numbers scaled by powers of
ten, duplicated entries, unknown keys, and damaged text: truncated, binary, deeply nested),
``--set NAME=VALUE`` and ``--config`` files, experiment folders (a truncated or corrupted
``results.sqlite``, a broken file in ``scenes/``), report JSON files (``ocl view``,
``ocl report``) and meshes (``ocl scene import``: empty, non-manifold, degenerate, huge,
wrong extension); and, in :mod:`fuzz_worlds`, MJCF worlds (``ocl scene import-mjcf`` on
mutated exports and the benchmark world: numbers, elements, the ``ocl_scene`` record,
encodings, includes), the task sections of every registered task type, the output paths of
every command that writes, and ``ocl experiment``'s arguments.

The property of every case (:func:`fuzz_core.run_cli`): exit status 0, or 2 with exactly one
line on stderr (what engines print on the C-level stderr counted too, and nothing there on
exit 0), no ``MUJOCO_LOG.TXT`` left in the working folder; within :data:`TIME_LIMIT_S`;
nothing written on exit 2. Every scene mutant that loads is also built and stepped in both
engines (:func:`simulate`): no exception, and observations finite, or the rollout reported
blown up. ``tests/test_fuzz.py`` runs a CI-sized share."""

from __future__ import annotations

import argparse
import json
import random
import sqlite3
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))  # its sibling modules

from fuzz_core import (  # noqa: E402
    WRONG,
    Counts,
    Outcome,
    experiment_template,
    mutate_scene,
    nested,
    run_cli,
    scene_text,
    shipped_scenes,
    simulate,
)
from fuzz_worlds import case_arguments, case_mjcf, case_output, case_task  # noqa: E402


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
        raw = nested(rng.choice((100, 10_000)), suffix == ".json").encode()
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
    "mjcf": case_mjcf, "task": case_task, "output": case_output, "arguments": case_arguments,
}
SHARE = {"scene": 0.35, "set": 0.06, "config": 0.06, "experiment": 0.05, "report": 0.04,
         "mesh": 0.04, "mjcf": 0.2, "task": 0.1, "output": 0.06, "arguments": 0.04}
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
