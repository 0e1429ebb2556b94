"""The experiment runner and its store: every episode once, kill -9 and resume, crashes."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from _cli import run_cli
from _procs import descendants

from ocl.catalog import from_dict, generate_scene, to_dict
from ocl.config import PlannerConfig
from ocl.errors import BackendError, ConfigError
from ocl.execution.episode import EpisodeReport
from ocl.experiment.runner import EpisodeTask, run_experiment, run_local, run_task
from ocl.experiment.store import EpisodeOutcome, ResultStore

TINY = PlannerConfig(n_c=2, n_w=1, s=2, i_max=1, sto_s=2, sto_i_max=1, mpc_iterations=1,
                     cc_step_budget=1.2)
FAST = {"plan_backend": "mujoco", "exec_backend": "mujoco", "config": TINY}


def rows(out: Path) -> list[tuple]:
    """(scene, method, seed, status, finished_at) of every stored row, straight from SQLite."""
    db = sqlite3.connect(out / "results.sqlite")
    try:
        return db.execute("SELECT scene, method, seed, status, finished_at FROM episodes "
                          "ORDER BY scene, method, seed").fetchall()
    finally:
        db.close()


def unstartable(scene):
    """``scene`` with an object where the gripper's fingers start: every episode crashes."""
    d = to_dict(scene)
    d["name"] = "unstartable"
    d["objects"].append({"name": "in_the_way", "shape": "box",
                         "half_extents": [0.02, 0.02, 0.05], "pose": [0.02, 0.058, 0.0]})
    return from_dict(d)


def test_every_episode_runs_once_into_the_store(tmp_path) -> None:
    ticks = []
    r = run_experiment(tmp_path, scenes=2, methods=("ol", "cc"), seeds=2, progress=ticks.append,
                       **FAST)
    assert (r.total, r.ran, r.skipped, r.errors) == (8, 8, 0, 0)
    stored = rows(tmp_path)
    assert [k[:3] for k in stored] == sorted(
        (f"gen-medium-{i:04d}", m, s) for i in range(2) for m in ("cc", "ol") for s in range(2))
    assert {k[3] for k in stored} == {"ok"}
    assert sorted(p.name for p in (tmp_path / "scenes").iterdir()) == [
        "gen-medium-0000.yaml", "gen-medium-0001.yaml"]
    assert ticks[0].last is None and ticks[0].total == 8
    assert [t.done for t in ticks[1:]] == list(range(1, 9))
    with ResultStore(tmp_path / "results.sqlite") as store:
        for row in store.rows():
            rep = EpisodeReport.from_dict(row.report)
            assert (rep.scene, rep.method, rep.seed) == (row.scene, row.method, row.seed)
        assert store.meta()["plan_backend"] == "mujoco"


def test_existing_results_are_never_overwritten(tmp_path) -> None:
    run_experiment(tmp_path, scenes=1, methods=("ol",), **FAST)
    before = rows(tmp_path)
    with pytest.raises(ConfigError, match="already holds an experiment .1 episodes stored.; "
                                          "pass --resume"):
        run_experiment(tmp_path, scenes=1, methods=("ol",), **FAST)
    # A resume continues exactly the stored experiment: a contradicting setting is refused.
    with pytest.raises(ConfigError, match="was run with --methods ol, this run asks for ol,cp"):
        run_experiment(tmp_path, scenes=1, methods=("ol", "cp"), resume=True, **FAST)
    again = run_experiment(tmp_path, resume=True)  # every setting from the store
    assert (again.total, again.ran, again.skipped) == (1, 0, 1)
    assert rows(tmp_path) == before  # the ol row is untouched
    with pytest.raises(ConfigError, match="was run with --plan-backend mujoco, this run asks "
                                          "for pybullet"):
        run_experiment(tmp_path, scenes=1, methods=("ol",), resume=True, plan_backend="pybullet",
                       exec_backend="mujoco", config=TINY)
    with pytest.raises(ConfigError, match="was run with another planner config"):
        run_experiment(tmp_path, scenes=1, methods=("ol",), resume=True, plan_backend="mujoco",
                       exec_backend="mujoco", config=TINY.replace(n_c=3))
    with pytest.raises(ConfigError, match="was run with --seeds 1, this run asks for 2"):
        run_experiment(tmp_path, resume=True, seeds=2)
    with pytest.raises(ConfigError, match="was run with --difficulty medium"):
        run_experiment(tmp_path, resume=True, difficulty="hard")


def test_a_crashing_episode_is_recorded_and_the_others_finish(tmp_path) -> None:
    good = generate_scene(0)
    r = run_experiment(tmp_path, scenes=[unstartable(good), good], methods=("ol", "ocl"),
                       **FAST)
    assert (r.total, r.ran, r.errors) == (4, 4, 2)
    with ResultStore(tmp_path / "results.sqlite") as store:
        by = {(x.scene, x.method): x for x in store.rows()}
    assert {k for k, x in by.items() if x.status == "error"} == {("unstartable", "ol"),
                                                                 ("unstartable", "ocl")}
    err = by[("unstartable", "ol")]
    assert err.report is None and err.error.startswith("ExecutionError: scene 'unstartable': "
                                                       "the robot cannot start")
    assert by[("gen-medium-0000", "ocl")].status == "ok"
    # Errors are kept on resume, and re-run (replacing their row, still once) when asked.
    assert run_experiment(tmp_path, scenes=[unstartable(good), good], methods=("ol", "ocl"),
                          resume=True, **FAST).ran == 0
    again = run_experiment(tmp_path, scenes=[unstartable(good), good], methods=("ol", "ocl"),
                           resume=True, retry_errors=True, **FAST)
    assert (again.ran, again.errors) == (2, 2) and len(rows(tmp_path)) == 4


def die_on_cc(task: EpisodeTask) -> EpisodeOutcome:
    """A worker that dies outright (as a segfault would) on every CC episode."""
    if task.method == "cc":
        os._exit(3)
    return run_task(task)


def test_a_dying_worker_loses_only_its_episode(tmp_path) -> None:
    scene = generate_scene(1)
    tasks = [EpisodeTask(scene, m, 0, "mujoco", "mujoco", TINY) for m in ("ol", "cc", "cp")]
    got: list[EpisodeOutcome] = []
    run_local(tasks, 2, got.append, fn=die_on_cc)
    by = {o.method: o for o in got}
    assert len(got) == 3 and set(by) == {"ol", "cc", "cp"}
    assert by["cc"].status == "error" and "worker process died" in by["cc"].error
    assert by["ol"].status == by["cp"].status == "ok"


RUNNER = """
import sys
from ocl.config import PlannerConfig
from ocl.experiment.runner import run_experiment

if __name__ == "__main__":
    run_experiment(sys.argv[1], scenes=3, plan_backend="mujoco", exec_backend="mujoco",
                   workers=2, config=PlannerConfig(n_c=2, n_w=1, s=2, i_max=1, sto_s=2,
                                                   sto_i_max=1, mpc_iterations=1,
                                                   cc_step_budget=1.2))
"""


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_sigkill_mid_run_then_resume_stores_every_episode_exactly_once(tmp_path) -> None:
    script = tmp_path / "runner.py"
    script.write_text(textwrap.dedent(RUNNER))
    out = tmp_path / "exp"
    proc = subprocess.Popen([sys.executable, str(script), str(out)], stderr=subprocess.PIPE)
    deadline = time.monotonic() + 90
    stored = 0
    while time.monotonic() < deadline and proc.poll() is None:
        if (out / "results.sqlite").is_file():
            try:
                stored = len(rows(out))
            except sqlite3.OperationalError:  # the table is being created
                stored = 0
            if stored >= 1:
                break
        time.sleep(0.02)
    assert proc.poll() is None, proc.stderr.read().decode()
    workers = descendants(proc.pid)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    proc.stderr.close()
    before = rows(out)
    assert 1 <= len(before) < 15
    # The runner's workers notice their parent is gone and exit: no orphans left behind.
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(Path(f"/proc/{p}").exists() for p in workers):
        time.sleep(0.1)
    alive = [p for p in workers if Path(f"/proc/{p}/status").exists()
             and "zombie" not in Path(f"/proc/{p}/status").read_text()]
    assert not alive
    db = sqlite3.connect(out / "results.sqlite")
    assert db.execute("PRAGMA integrity_check").fetchone() == ("ok",)
    db.close()

    r = run_experiment(out, scenes=3, resume=True, workers=2, **FAST)
    after = rows(out)
    assert (r.total, r.ran, r.skipped) == (15, 15 - len(before), len(before))
    keys = [k[:3] for k in after]
    assert len(keys) == len(set(keys)) == 15
    assert set(keys) == {(f"gen-medium-{i:04d}", m, 0) for i in range(3)
                         for m in ("ol", "rol", "cp", "cc", "ocl")}
    assert set(before) <= set(after)  # stored rows were not written again


def test_bad_settings_are_one_clear_error(tmp_path) -> None:
    with pytest.raises(ConfigError, match="methods must be distinct names from ol, rol, cp"):
        run_experiment(tmp_path, methods=("ol", "xx"))
    with pytest.raises(ConfigError, match="seeds must be an integer >= 1, got 0"):
        run_experiment(tmp_path, seeds=0)
    with pytest.raises(ConfigError, match="executor must be local or ray, got 'slurm'"):
        run_experiment(tmp_path, executor="slurm")
    with pytest.raises(BackendError, match="unknown physics backend 'bullet'"):
        run_experiment(tmp_path, plan_backend="bullet")
    with pytest.raises(ConfigError, match="scenes must be an integer >= 1"):
        run_experiment(tmp_path / "x", scenes=0, **FAST)


def test_ray_missing_names_the_extra(tmp_path, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ConfigError, match=r"pip install 'ocl\[cluster\]'"):
        run_experiment(tmp_path, scenes=1, methods=("ol",), executor="ray", **FAST)


def test_ray_executor_on_a_local_ray(tmp_path) -> None:
    ray = pytest.importorskip("ray")
    if ray.is_initialized():
        pytest.skip("a Ray session is already active in this process")
    r = run_experiment(tmp_path, scenes=1, methods=("ol", "ocl"), seeds=2, executor="ray",
                       workers=2, **FAST)
    assert (r.total, r.ran, r.errors) == (4, 4, 0)
    assert {k[3] for k in rows(tmp_path)} == {"ok"} and len(rows(tmp_path)) == 4
    assert not ray.is_initialized()  # the runner shut down the Ray it started


def test_cli_experiment_and_report(tmp_path, capsys) -> None:
    out = tmp_path / "exp"
    argv = ["experiment", "--scenes", "1", "--methods", "OL,ocl", "--out", str(out),
            "--plan-backend", "mujoco", "--exec-backend", "mujoco", "--no-progress",
            "--set", "n_c=2", "--set", "n_w=1", "--set", "s=2", "--set", "i_max=1",
            "--set", "mpc_iterations=1"]
    assert run_cli(argv) == 0
    text = capsys.readouterr().out
    assert "experiment: 2 episodes (2 run now, 0 already stored, 0 errors now)" in text
    assert "| OL |" in text and "| OCL |" in text and str(out / "summary.md") in text
    assert run_cli(argv) == 2
    err = capsys.readouterr().err
    assert "already holds an experiment" in err and len(err.strip().splitlines()) == 1
    assert run_cli([*argv, "--resume"]) == 0
    assert "(0 run now, 2 already stored" in capsys.readouterr().out
    assert run_cli(["report", str(out)]) == 0
    assert "summary:" in capsys.readouterr().out
    assert run_cli(["report", str(tmp_path / "nothing")]) == 2
    assert "no such experiment folder" in capsys.readouterr().err
    assert run_cli(["experiment", "--out", str(tmp_path / "e2"), "--workers", "0"]) == 2
    assert "workers must be an integer >= 1, got 0" in capsys.readouterr().err


def test_cli_lists_match_the_real_ones() -> None:
    from ocl.cli import experiment as cli_experiment
    from ocl.tasks.layout import DIFFICULTIES

    assert tuple(DIFFICULTIES) == cli_experiment.LEVELS
    for d in DIFFICULTIES.values():
        assert f"{d.name}: {d.objects}" in cli_experiment.LEVELS_HELP
