"""What every fuzz case shares (``tools/fuzz.py`` runs them): the property a case checks
(:func:`run_cli`: exit 0, or 2 with one line on stderr, nothing written, in time), its
:class:`Outcome` and the run's :class:`Counts`, the structural mutations of nested data
(:func:`mutate_scene`, used for scene files, configs, reports and an MJCF world's
``ocl_scene`` record) and the stepping of every accepted scene in both engines
(:func:`simulate`).
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import os
import random
import sys
import tempfile
import time
from collections import Counter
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
    log = Path("MUJOCO_LOG.TXT")
    had_log = log.exists()
    with tempfile.TemporaryFile() as native:  # what engines print on the C-level stderr
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(native.fileno(), 2)
        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
                code = cli.main(argv)
        except SystemExit as e:
            code = int(e.code or 0) if not isinstance(e.code, str) else 2
        except BaseException as e:  # noqa: BLE001 - anything escaping the CLI is the defect
            code, defect = -1, f"{type(e).__name__}: {e}"[:300]
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        native.seek(0)
        printed = native.read().decode("utf-8", "replace").splitlines()
    seconds = time.monotonic() - t0
    lines = err.getvalue().splitlines() + [f"(native) {ln}" for ln in printed if ln.strip()]
    if defect is None and not had_log and log.exists():
        log.unlink()
        defect = "MuJoCo wrote MUJOCO_LOG.TXT into the working folder"
    if defect is None and code not in (0, 2):
        defect = f"exit status {code}"
    if defect is None and code == 2 and (len(lines) != 1 or not lines[0].startswith("ocl")):
        defect = f"exit 2 with {len(lines)} stderr lines: {lines[:3]}"
    if defect is None and code == 0 and any(ln.startswith("(native)") or "Warning: " in ln
                                            for ln in lines):
        defect = f"exit 0 with stray stderr lines: {lines[:2]}"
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
            try:
                parent[key] = value * factor if value else rng.uniform(-1, 1)
            except OverflowError:  # an integer of hundreds of digits, from EXTREME
                parent[key] = float("inf")
        elif op == "duplicate" and isinstance(value, list) and value:
            value.append(copy.deepcopy(rng.choice(value)))
        elif op == "duplicate" and isinstance(parent, list):
            parent.append(copy.deepcopy(value))
        elif isinstance(value, dict):
            value[UNKNOWN] = 1
        elif isinstance(parent, dict):
            parent[UNKNOWN if op == "unknown" else key] = rng.choice(EXTREME + WRONG)
    return d


def nested(depth: int, json_style: bool) -> str:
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
            return nested(rng.choice((50, 5000, 100_000)), suffix == ".json").encode()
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
