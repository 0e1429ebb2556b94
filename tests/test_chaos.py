"""Chaos on the result store: an experiment SIGKILLed at random moments, resumed each time.

Every episode must end up stored exactly once, none lost, and the final summary must equal
that of an uninterrupted run on the same seeds (wall times aside). CI kills it
:data:`KILLS` times; ``OCL_CHAOS_KILLS=20 pytest tests/test_chaos.py`` runs the full
twenty. Tiny scenes and a tiny planner config (mujoco -> mujoco) keep each life short.
"""

from __future__ import annotations

import csv
import os
import random
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _procs import stored_rows
from _scenes import free_scene, reach_scene

from ocl.catalog import save

KILLS = int(os.environ.get("OCL_CHAOS_KILLS", "3"))
SEEDS = 20
"""Episode seeds: 2 scenes x 2 methods x 20 seeds = 80 episodes, enough for 20 kills."""
TINY = ["--set", "n_c=2", "--set", "n_w=1", "--set", "s=2", "--set", "i_max=1", "--set",
        "sto_s=2", "--set", "sto_i_max=1", "--set", "mpc_iterations=1",
        "--set", "cc_step_budget=1.2"]
WALL = {"planning_time", "execution_time", "replanning_time", "replan_times", "motion_time",
        "planning_time_s", "execution_time_s", "wall_time"}


def _experiment(out: Path, scenes: Path, resume: bool) -> list[str]:
    """The experiment's command; a resume of a store that holds its settings names none
    (it must continue exactly the stored experiment)."""
    cmd = [sys.executable, "-m", "ocl.cli", "experiment", "--out", str(out), "--no-progress"]
    if resume and stored_rows(out, "meta") > 0:
        return [*cmd, "--resume"]
    return [*cmd, "--scenes", str(scenes), "--methods", "ol,cc", "--seeds", str(SEEDS),
            "--plan-backend", "mujoco", "--exec-backend", "mujoco", *TINY,
            *(["--resume"] if resume else [])]


def _keys(out: Path) -> list[tuple]:
    if not (out / "results.sqlite").is_file():
        return []
    db = sqlite3.connect(out / "results.sqlite")
    try:
        return db.execute("SELECT scene, method, seed FROM episodes").fetchall()
    except sqlite3.OperationalError:  # killed before the table was created
        return []
    finally:
        db.close()


def _summary(out: Path) -> list[dict]:
    with open(out / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return [{k: v for k, v in r.items() if not any(w in k for w in ("time", "wall"))}
            for r in rows]


def _reports(out: Path) -> dict:
    import json

    db = sqlite3.connect(out / "results.sqlite")
    try:
        rows = db.execute("SELECT scene, method, seed, status, report FROM episodes").fetchall()
    finally:
        db.close()
    out_rows = {}
    for s, m, n, st, r in rows:
        d = json.loads(r) if r else None
        if d is not None:
            d = {k: v for k, v in d.items() if k not in WALL}
        out_rows[(s, m, n)] = (st, d)
    return out_rows


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").is_file(), reason="needs Linux /proc")
def test_random_sigkills_lose_and_duplicate_nothing(tmp_path) -> None:
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    save(reach_scene().replace(name="reach"), scenes / "reach.yaml")
    save(free_scene().replace(name="free"), scenes / "free.yaml")
    rng = random.Random(20)

    # The uninterrupted run on the same seeds.
    calm = tmp_path / "calm"
    done = subprocess.run(_experiment(calm, scenes, False), capture_output=True, text=True,
                          timeout=900)
    assert done.returncode == 0, done.stderr

    out = tmp_path / "chaos"
    lives, stored_at_kill = 0, []
    for _ in range(KILLS):
        proc = subprocess.Popen(_experiment(out, scenes, lives > 0 or out.exists()),
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                start_new_session=True)
        lives += 1
        # A random moment: during start-up, or a random number of episodes further on,
        # then a random fraction of a second into the next one.
        more = rng.choice((0, 0, 1, 1, 2))
        target = len(_keys(out)) + more
        deadline = time.monotonic() + (rng.uniform(0.0, 3.0) if more == 0 else 300)
        while proc.poll() is None and time.monotonic() < deadline and (
                more == 0 or len(_keys(out)) < target):
            time.sleep(0.05)
        if more:
            time.sleep(rng.uniform(0.0, 0.2))
        if proc.poll() is not None:  # finished before its kill: nothing more to break
            err = proc.stderr.read().decode()
            proc.stderr.close()
            assert proc.returncode == 0, err
            continue
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        proc.stderr.close()
        keys = _keys(out)
        assert len(keys) == len(set(keys))  # never a duplicate, at any moment
        stored_at_kill.append(len(keys))
    final = subprocess.run(_experiment(out, scenes, True), capture_output=True, text=True,
                           timeout=900)
    assert final.returncode == 0, final.stderr
    keys = _keys(out)
    expected = {(s, m, n) for s in ("free", "reach") for m in ("ol", "cc")
                for n in range(SEEDS)}
    assert len(keys) == len(set(keys)) == len(expected) and set(keys) == expected
    assert stored_at_kill == sorted(stored_at_kill)  # none lost between kills
    assert _reports(out) == _reports(calm)
    assert _summary(out) == _summary(calm)
    print(f"chaos: {KILLS} kills, {lives} lives, stored at each kill {stored_at_kill}")
