"""Ctrl-C and SIGTERM, sent for real to running commands: exit 130 / 143 with one line, no
process left behind, no partial output file, the store resumable.

SIGINT goes to the command's whole process group, as a terminal's Ctrl-C does; SIGTERM to
the command's process alone, as ``kill PID`` does. Nothing here asserts wall time: the
waits are generous upper limits only.
"""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _procs import descendants, stored_rows

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").is_file(),
                                reason="needs Linux /proc")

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
              settle: float = 3.0):
    """Start ``ocl argv``, wait until ``ready()`` (and ``min_children`` processes below it),
    send ``sig``; return (exit status, stderr lines, processes of its session left)."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "ocl.cli", *argv], cwd=tmp, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and proc.poll() is None:
        if ready() and len(descendants(proc.pid)) >= min_children:
            break
        time.sleep(0.2)
    assert proc.poll() is None, proc.stderr.read().decode()
    time.sleep(settle)  # well inside the work
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=120)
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
