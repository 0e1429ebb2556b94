"""Bad experiment arguments (issue 27): everything is checked before anything is created,
and a run that ends before its first episode leaves nothing it created."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from _cli import run_cli

from ocl.catalog import load
from ocl.config import PlannerConfig
from ocl.errors import ConfigError
from ocl.experiment import executors
from ocl.experiment.runner import run_experiment
from ocl.experiment.workspace import Workspace

TINY = ["--set", "n_c=2", "--set", "n_w=1", "--set", "s=2", "--set", "i_max=1", "--set",
        "sto_s=2", "--set", "sto_i_max=1", "--set", "mpc_iterations=1"]
FAST = ["--plan-backend", "mujoco", "--exec-backend", "mujoco", "--no-progress", *TINY]


def one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("ocl: error: "), err
    return err


def test_bad_objects_create_nothing(tmp_path: Path, capsys) -> None:
    out = tmp_path / "E1"
    assert run_cli(["experiment", "--scenes", "1", "--objects=-1", "--methods", "ol",
                    "--out", str(out), *FAST]) == 2
    assert "objects (besides the task's own) must be an integer in [1, 20], got -1" in \
        one_line(capsys)
    assert not out.exists()


def test_ray_missing_creates_nothing_and_the_local_run_then_works(
        tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    out = tmp_path / "E2"
    argv = ["experiment", "--scenes", "1", "--methods", "ol", "--out", str(out), *FAST]
    assert run_cli([*argv, "--executor", "ray"]) == 2
    assert "pip install 'ocl[cluster]'" in one_line(capsys)
    assert not out.exists()
    assert run_cli(argv) == 0, capsys.readouterr().err
    assert "experiment: 1 episodes (1 run now" in capsys.readouterr().out


def test_an_existing_folder_is_left_as_it_was(tmp_path: Path, capsys) -> None:
    out = tmp_path / "E3"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert run_cli(["experiment", "--scenes", "1", "--methods", "ol", "--workers", "0",
                    "--out", str(out), *FAST]) == 2
    one_line(capsys)
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


class Unreachable(executors.Executor):
    """A cluster that cannot be reached: it fails when asked to run, after the runner has
    written the scenes and the store."""

    name = "unreachable"

    def run(self, tasks, workers, sink, fn=None) -> None:
        raise ConfigError("the cluster cannot be reached")


def test_a_run_that_fails_before_its_first_episode_leaves_nothing(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(executors.EXECUTORS, "unreachable", Unreachable())
    out = tmp_path / "E4"
    scene = load("default")
    cfg = PlannerConfig(n_c=1, n_w=0, s=1, i_max=0, sto_s=1, sto_i_max=0)
    with pytest.raises(ConfigError, match="cannot be reached"):
        run_experiment(out, scenes=[scene], methods=("ol",), executor="unreachable",
                       config=cfg, plan_backend="mujoco", exec_backend="mujoco")
    assert not out.exists()
    (out / "scenes").mkdir(parents=True)  # a folder of the user's, left as it was
    with pytest.raises(ConfigError, match="cannot be reached"):
        run_experiment(out, scenes=[scene], methods=("ol",), executor="unreachable",
                       config=cfg, plan_backend="mujoco", exec_backend="mujoco")
    assert [p.name for p in out.iterdir()] == ["scenes"]
    assert not list((out / "scenes").iterdir())
    # and the same run on the local executor then starts as a new experiment
    r = run_experiment(out, scenes=[scene], methods=("ol",), config=cfg,
                       plan_backend="mujoco", exec_backend="mujoco")
    assert (r.ran, r.skipped) == (1, 0)


def test_the_workspace_keeps_what_it_found(tmp_path: Path) -> None:
    (tmp_path / "kept.txt").write_text("x")
    with Workspace(tmp_path) as ws:
        ws.lock()
        ws.note(tmp_path / "kept.txt")
        ws.note(tmp_path / "new.txt")
        (tmp_path / "new.txt").write_text("y")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept.txt"]
    with Workspace(tmp_path / "a" / "b") as ws:
        ws.lock()
        ws.keep()
    assert (tmp_path / "a" / "b" / ".lock").is_file()


def test_resume_with_nothing_stored_and_no_scenes_is_refused(tmp_path: Path, capsys) -> None:
    out = tmp_path / "E5"
    assert run_cli(["experiment", "--out", str(out), "--resume", "--no-progress"]) == 2
    assert "nothing to resume (no experiment is stored there)" in one_line(capsys)
    assert not out.exists()


def test_the_cli_executors_are_the_registry() -> None:
    from ocl.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    experiment = sub.choices["experiment"]  # type: ignore[attr-defined]
    action = next(a for a in experiment._actions if a.dest == "executor")
    assert tuple(action.choices) == tuple(executors.EXECUTORS)
