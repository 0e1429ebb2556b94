"""Ctrl-C and SIGTERM, sent for real to running commands: exit 130 / 143 with one line, no
process left behind, no partial output file, the store resumable.

SIGINT goes to the command's whole process group, as a terminal's Ctrl-C does; SIGTERM to
the command's process alone, as ``kill PID`` does. Nothing here asserts wall time: the
waits are generous upper limits only.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _procs import descendants, stored_rows

from ocl.catalog import save

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").is_file(),
                                reason="needs Linux /proc")

ROOT = Path(__file__).resolve().parents[1]
TINY = ["--set", "n_c=2", "--set", "n_w=1", "--set", "s=2", "--set", "i_max=1", "--set",
        "sto_s=2", "--set", "sto_i_max=1", "--set", "mpc_iterations=1"]


def session_processes(sid: int) -> list[int]:
    """Live processes of session ``sid`` (the command and everything it started)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == sid and fields[0] != "Z":
            out.append(int(stat.parent.name))
    return out


def interrupt(argv: list[str], sig: int, ready, tmp: Path, min_children: int = 0,
              settle: float = 3.0, exit_times: list[float] | None = None, cpu: float = 0.0):
    """Start ``ocl argv``, wait until ``ready()`` (and ``min_children`` processes below it,
    and ``cpu`` CPU-seconds spent by it and them), send ``sig``; return (exit status, stderr
    lines, processes of its session left). ``exit_times`` gets the seconds from the signal
    to the command's exit."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "ocl.cli", *argv], cwd=tmp, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and proc.poll() is None:
        below = descendants(proc.pid)
        if ready() and len(below) >= min_children and (
                not cpu or sum(map(cpu_seconds, [proc.pid, *below])) >= cpu):
            break
        time.sleep(0.2)
    assert proc.poll() is None, proc.stderr.read().decode()
    time.sleep(settle)  # well inside the work
    sent = time.monotonic()
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=120)
        if exit_times is not None:
            exit_times.append(time.monotonic() - sent)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise AssertionError(f"{argv}: still running 120 s after the signal") from None
    left: list[int] = []
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        left = session_processes(proc.pid)
        if not left:
            break
        time.sleep(0.2)
    for p in left:  # leave nothing behind even when the test fails
        os.kill(p, signal.SIGKILL)
    return proc.returncode, err.decode().splitlines(), left


EXPECTED = {signal.SIGINT: (130, "ocl: interrupted"), signal.SIGTERM: (143, "ocl: terminated")}
SIGNALS = [signal.SIGINT, signal.SIGTERM]


def _check(code, lines, left, sig) -> None:
    assert (code, lines) == (EXPECTED[sig][0], [EXPECTED[sig][1]]), (code, lines)
    assert left == []


@pytest.mark.parametrize("sig", SIGNALS, ids=["SIGINT", "SIGTERM"])
def test_main_job(tmp_path, sig) -> None:
    out = tmp_path / "episode"
    # A long plan (racing makes the default one quick), so that the signal lands mid-run.
    code, lines, left = interrupt(["--plan-backend", "mujoco", "--exec-backend", "pybullet",
                                   "--json", "--out", str(out), "--set", "i_max=400", "--set",
                                   "threshold=1e-9"], sig,
                                  lambda: True, tmp_path)
    _check(code, lines, left, sig)
    assert not out.exists() or not [p for p in out.iterdir() if p.suffix == ".tmp"]


@pytest.mark.parametrize("sig", SIGNALS, ids=["SIGINT", "SIGTERM"])
def test_plan_with_the_pybullet_worker_pool(tmp_path, sig) -> None:
    # Never robust enough to stop (threshold 1e-9): the plan runs its 400 iterations.
    code, lines, left = interrupt(["plan", "--backend", "pybullet", "--json", "--set",
                                   "i_max=400", "--set", "threshold=1e-9"], sig,
                                  lambda: True, tmp_path, min_children=2)
    _check(code, lines, left, sig)


@pytest.mark.parametrize("sig", SIGNALS, ids=["SIGINT", "SIGTERM"])
def test_bench(tmp_path, sig) -> None:
    code, lines, left = interrupt(["bench", "backends", "--repeats", "1"], sig, lambda: True,
                                  tmp_path)
    _check(code, lines, left, sig)


@pytest.mark.parametrize("executor", ["local", "ray"])
@pytest.mark.parametrize("sig", SIGNALS, ids=["SIGINT", "SIGTERM"])
def test_experiment(tmp_path, sig, executor) -> None:
    if executor == "ray":
        pytest.importorskip("ray")
    out = tmp_path / "exp"
    argv = ["experiment", "--scenes", "2", "--methods", "ol,cc", "--seeds", "10",
            "--out", str(out),
            "--plan-backend", "mujoco", "--exec-backend", "mujoco", "--no-progress",
            "--executor", executor, "--workers", "2", *TINY]
    code, lines, left = interrupt(argv, sig, lambda: stored_rows(out) >= 1, tmp_path,
                                  settle=0.3)
    _check(code, lines, left, sig)
    assert not list(out.glob("*.tmp"))
    db = sqlite3.connect(out / "results.sqlite")
    assert db.execute("PRAGMA integrity_check").fetchone() == ("ok",)
    db.close()
    # The store is resumable: the same experiment finishes, every episode once.
    done = subprocess.run([sys.executable, "-m", "ocl.cli", "experiment", "--out", str(out),
                           "--resume", "--no-progress"], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    assert "experiment: 40 episodes" in done.stdout
    with sqlite3.connect(out / "results.sqlite") as db2:
        keys = db2.execute("SELECT scene, method, seed FROM episodes").fetchall()
    assert len(keys) == len(set(keys)) == 40


# ------------------------------------------------------------ a large world, long batches

_spec = importlib.util.spec_from_file_location("ocl_object_cost_tool",
                                               ROOT / "tools" / "object_cost.py")
assert _spec is not None and _spec.loader is not None
object_cost = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(object_cost)

PROMPT_S = 8.0
"""The most seconds from the signal to the exit of a command in a large world: a generous
bound on what should take a second or two (before the batches were bounded, a MuJoCo batch
of this plan ran on for minutes after the signal, and the PyBullet workers were awaited for
5 s each)."""


def cpu_seconds(pid: int) -> float:
    """CPU time (user + system) of process ``pid`` and its threads so far."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


@pytest.mark.parametrize("backend", ["mujoco", "pybullet"])
def test_a_plan_in_a_world_of_200_objects_stops_promptly(tmp_path, backend) -> None:
    """A RobustSTO batch of 315 rollouts among 200 objects takes minutes: SIGTERM during it
    exits within :data:`PROMPT_S`, with one line and no process left."""
    path = tmp_path / "packed.yaml"
    scene = object_cost.packed(200)
    save(scene.replace(robot=dataclasses.replace(scene.robot, initial=(
        -0.12, *scene.robot.initial[1:]))), path)
    argv = ["plan", "--scene", str(path), "--backend", backend, "--method", "rol", "--json",
            "--set", "sto_i_max=0", "--set", "s=16", "--set", "n_c=8", "--set", "racing=false",
            "--set", "i_max=20", "--set", "threshold=1e-9"]
    times: list[float] = []
    # well into the planner's batches: start-up and the first small batch take a few
    # CPU-seconds
    code, lines, left = interrupt(argv, signal.SIGTERM, lambda: True, tmp_path,
                                  min_children=2 if backend == "pybullet" else 0, settle=0.5,
                                  cpu=15.0, exit_times=times)
    assert code == 143 and lines[-1] == "ocl: terminated" and left == [], (code, lines)
    assert times[0] < PROMPT_S, f"exited {times[0]:.1f} s after SIGTERM"


@pytest.mark.parametrize("cut", ["one row per thread per call", "the sequential reference"])
def test_a_batch_cut_into_bounded_calls_is_the_same_bit_for_bit(cut: str) -> None:
    """However the MuJoCo backend cuts a batch into native calls, the result is the one
    ``mujoco.rollout`` gives for the whole batch at once."""
    import numpy as np

    from ocl.backend import RolloutBatch, WorldParams, draw_world_params
    from ocl.catalog import load
    from ocl.conformance._common import obs_diff
    from ocl.engines import create_backend

    scene = load("default")
    rng = np.random.default_rng(3)
    lo, hi = np.array(scene.robot.velocity_lower), np.array(scene.robot.velocity_upper)
    with create_backend("mujoco", scene, workers=2) as whole, \
            create_backend("mujoco", scene, workers=2) as cut_up:
        worlds = (WorldParams.nominal(scene), *draw_world_params(scene, rng, 2))
        batch = RolloutBatch(worlds, np.arange(13) % 3, np.tile(whole.get_state(), (13, 1)),
                             rng.uniform(lo, hi, size=(13, 5, len(lo))))
        whole.call_s = 1e9  # after its first, measuring call: the rest at once
        whole.rollout(batch)
        a = whole.rollout(batch)
        if cut == "the sequential reference":
            cut_up.row_s = 0.0
        else:
            cut_up.call_s = 1e-9
        b = cut_up.rollout(batch)
    assert obs_diff(a.observations, b.observations) == 0.0
    assert np.array_equal(a.static_contact, b.static_contact)
    assert np.array_equal(a.blown_up, b.blown_up)
