"""The ``policy`` method: a controller of the user's (``--policy MODULE:CALLABLE``) in
single episodes and in experiments beside the paper's methods, on worker processes, with
its bad input one line and nothing of a failed controller stored. Needs no Gymnasium."""

from __future__ import annotations

import json
import re
import sqlite3
import textwrap
from pathlib import Path

import numpy as np
import pytest
from _cli import TINY_SET, run_captured

from ocl.catalog import load
from ocl.errors import PolicyError
from ocl.execution.executor import Episode
from ocl.execution.policy import ObservationLayout, check_action, load_policy

CONTROLLERS = textwrap.dedent("""
    import numpy as np

    GOAL = np.array([0.55, 0.0])

    def toward(obs):
        # a proportional controller: the first two joints (the gripper's x, y) to a point
        # in front of the shelf, the yaw held
        q = np.asarray(obs[:3])
        return np.array([2.0 * (GOAL[0] - q[0]), 2.0 * (GOAL[1] - q[1]), 0.0])

    def wrong_shape(obs):
        return [0.1, 0.2]

    def nan(obs):
        return [0.0, float("nan"), 0.0]

    def raises(obs):
        raise RuntimeError("the controller broke")
""")


@pytest.fixture
def controllers(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """``my_controllers.py`` in the current folder (tmp_path), as a user would keep it."""
    (tmp_path / "my_controllers.py").write_text(CONTROLLERS)
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def test_the_observation_layout_names_every_entry() -> None:
    scene = load("default")
    layout = ObservationLayout.of(scene)
    assert layout.size == 2 * 3 + 7 * len(scene.objects)
    low, high = layout.bounds()
    assert low.shape == high.shape == (layout.size,) and np.all(low < high)
    assert layout.object_slice(1) == slice(6 + 7, 6 + 14)
    assert scene.objects[0].name in layout.describe()


def test_actions_are_clipped_and_bad_ones_refused() -> None:
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    np.testing.assert_array_equal(check_action([3, -0.5], lo, hi, "p"), [1.0, -0.5])
    for bad, what in (([1.0], r"shape \(1,\)"), ("ab", "not an array"),
                      ([np.inf, 0], "non-finite")):
        with pytest.raises(PolicyError, match=what):
            check_action(bad, lo, hi, "p")


def test_a_named_controller_must_import_as_a_callable(controllers: Path) -> None:
    assert callable(load_policy("my_controllers:toward"))
    for source, what in (("my_controllers", "MODULE:CALLABLE"),
                         ("no_such_module_x:f", "no module named 'no_such_module_x'"),
                         ("my_controllers:missing", "has no attribute 'missing'"),
                         ("my_controllers:GOAL", "not a callable")):
        with pytest.raises(PolicyError, match=what):
            load_policy(source)


def test_a_policy_episode_moves_the_gripper_toward_its_goal(controllers: Path) -> None:
    report = Episode(load("default"), "policy", seed=0,
                     policy="my_controllers:toward").run()
    q = np.array(report.executed_joints)
    goal = np.array([0.55, 0.0])
    assert np.linalg.norm(q[-1, :2] - goal) < 0.5 * np.linalg.norm(q[0, :2] - goal)
    assert not report.planned and report.plan_joints == [] and report.segments == ()
    assert len(report.rewards) == report.actions > 0 and all(r <= 0 for r in report.rewards)
    assert report.open_loop_actions == 0 and report.policy == "my_controllers:toward"


@pytest.mark.parametrize("name, message", [
    ("wrong_shape", r"policy my_controllers:wrong_shape returned an action of shape \(2,\)"),
    ("nan", "policy my_controllers:nan returned non-finite joint velocities"),
    ("raises", "policy my_controllers:raises raised RuntimeError: the controller broke"),
])
def test_a_bad_controller_is_one_line_in_an_episode(controllers: Path, capsys, name: str,
                                                    message: str) -> None:
    code, out, err = run_captured(["--method", "policy", "--policy", f"my_controllers:{name}",
                                   "--out", str(controllers / "ep")], capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert re.search(message, err), err
    assert not (controllers / "ep" / "report.json").exists()


def test_policy_and_the_method_go_together(controllers: Path, capsys) -> None:
    code, _, err = run_captured(["--method", "ol", "--policy", "my_controllers:toward"],
                                capsys)
    assert code == 2 and "only the method policy runs a controller" in err
    code, _, err = run_captured(["--method", "policy"], capsys)
    assert code == 2 and "--policy MODULE:CALLABLE" in err
    out = controllers / "x"
    for argv, what in ((["--methods", "ol", "--policy", "my_controllers:toward"],
                        "only the method policy"),
                       (["--methods", "ol,policy"], "name it with --policy"),
                       (["--methods", "ol,policy", "--policy", "nosuchmod:f"],
                        "no module named 'nosuchmod'")):
        code, _, err = run_captured(["experiment", "--scenes", "1", "--out", str(out),
                                     "--no-progress", *argv], capsys)
        assert code == 2 and what in err, err
        assert len(err.strip().splitlines()) == 1
        assert not out.exists()


def _stored(out: Path) -> tuple[list[tuple[str, str]], dict]:
    with sqlite3.connect(out / "results.sqlite") as db:
        rows = db.execute("SELECT method, status FROM episodes").fetchall()
        meta = dict(db.execute("SELECT key, value FROM meta").fetchall())
    return sorted(rows), {k: json.loads(v) for k, v in meta.items()}


def test_an_experiment_holds_a_controller_up_against_ol(controllers: Path, capsys) -> None:
    out = controllers / "exp"
    code, _, err = run_captured(["experiment", "--scenes", "2", "--methods", "ol,policy",
                                 "--policy", "my_controllers:toward", "--workers", "2",
                                 "--out", str(out), "--no-progress", *TINY_SET], capsys)
    assert code == 0, err
    rows, meta = _stored(out)
    assert rows == [("ol", "ok")] * 2 + [("policy", "ok")] * 2
    assert meta["policy"] == "my_controllers:toward"
    code, _, err = run_captured(["report", str(out)], capsys)
    assert code == 0, err
    summary = (out / "summary.md").read_text()
    policy_row = next(ln for ln in summary.splitlines() if ln.startswith("| POLICY |"))
    cells = [c.strip() for c in policy_row.strip("|").split("|")]
    assert cells[1] == "2" and cells[2] == "0"  # two episodes, no errors
    assert cells[5] == "–"  # first plan feasible: it makes none
    assert any(ln.startswith("| OL |") for ln in summary.splitlines())
    # A resume keeps the controller, and refuses another.
    code, _, err = run_captured(["experiment", "--resume", "--out", str(out),
                                 "--policy", "my_controllers:nan", "--no-progress"], capsys)
    assert code == 2 and "was run with --policy my_controllers:toward" in err
    code, printed, err = run_captured(["experiment", "--resume", "--out", str(out),
                                       "--no-progress"], capsys)
    assert code == 0 and "0 run now, 4 already stored" in printed, err


def test_a_controller_that_fails_in_a_worker_stops_the_run(controllers: Path,
                                                           capsys) -> None:
    out = controllers / "bad"
    code, _, err = run_captured(["experiment", "--scenes", "1", "--methods", "policy",
                                 "--policy", "my_controllers:wrong_shape", "--workers", "2",
                                 "--out", str(out), "--no-progress"], capsys)
    assert code == 2
    assert err.strip().endswith("expected (3,), the robot's joint velocities"), err
    assert len(err.strip().splitlines()) == 1
    assert not (out / "results.sqlite").exists() or all(
        status == "ok" for _, status in _stored(out)[0])
