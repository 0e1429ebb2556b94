"""Tasks as plugins: the registry, the scene section, a task written outside the package run
through ``ocl``, ``ocl experiment`` and ``ocl view``, and the work estimate that counts
with the planner's own batch sizes."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from _cli import TINY_SET, run_cli
from _plugins import ocl_in, plugin_package
from _scenes import reach_scene

from ocl import viz
from ocl.catalog import from_dict, load, to_dict
from ocl.config import PlannerConfig
from ocl.engines import create_backend
from ocl.errors import SceneError
from ocl.execution.methods import METHOD_OBJECTS
from ocl.planning.planner import Planner
from ocl.tasks import available_tasks, register_task, task_of, task_type

ROOT = Path(__file__).resolve().parent.parent


def readme_task() -> str:
    """The complete task module of the README's "Adding a task"."""
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Adding a task"):]
    return section.split("```python\n", 1)[1].split("```", 1)[0]


def touch_scene_dict() -> dict:
    d = to_dict(reach_scene())
    d.pop("target", None)
    d["name"] = "touch"
    d["task"] = {"type": "touch", "point": [0.2, 0.12], "timestep": 0.005, "dt": 0.2,
                 "horizon": 3}
    return d


@pytest.fixture
def touch_package(tmp_path: Path) -> Path:
    """The README's module, installed the way an entry point is found."""
    return plugin_package(tmp_path, "touch", readme_task(), "ocl.tasks",
                          "touch = touch:TASK_TYPE")




def test_a_task_from_another_package_runs_through_ocl_experiment_and_view(
        tmp_path: Path, touch_package: Path) -> None:
    out = ocl_in(["tasks"], touch_package, tmp_path)
    assert out.returncode == 0
    row = next(line for line in out.stdout.splitlines() if line.startswith("touch"))
    assert " touch " in row and "touch a point on the shelf with G" in row
    scene = tmp_path / "touch.yaml"
    scene.write_text(json.dumps(touch_scene_dict()))

    out = ocl_in(["--scene", str(scene), "--method", "ocl", "--json", *TINY_SET],
               touch_package, tmp_path)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["task"]["type"] == "touch" and report["actions"] >= 3
    # The method went for the task's goal: G ended nearer the point than it started.
    g = np.array(report["executed_joints"])[:, :2]
    assert np.linalg.norm(g[-1] - [0.2 - 0.065, 0.12]) < np.linalg.norm(g[0] - [0.2, 0.12])

    out = ocl_in(["experiment", "--scenes", str(scene), "--methods", "ol,cc", "--out",
                str(tmp_path / "exp"), "--workers", "2", "--no-progress", *TINY_SET],
               touch_package, tmp_path)
    assert out.returncode == 0, out.stderr
    assert "2 episodes (2 run now, 0 already stored, 0 errors now)" in out.stdout

    html = tmp_path / "view.html"
    out = ocl_in(["view", str(tmp_path / "exp"), "--episode", "touch/cc/0", "--export",
                str(html)], touch_package, tmp_path)
    assert out.returncode == 0, out.stderr
    assert html.stat().st_size > 10_000


def test_a_task_registered_at_run_time_reaches_worker_processes(tmp_path: Path,
                                                                 touch_package: Path) -> None:
    sys.path.insert(0, str(touch_package))
    try:
        register_task("touch_rt", "touch:TASK_TYPE")
        assert "touch_rt" in available_tasks()
        d = touch_scene_dict()
        d["task"]["type"] = "touch_rt"
        path = tmp_path / "s.yaml"
        path.write_text(json.dumps(d))
        assert run_cli(["plan", "--scene", str(path), "--method", "ol", "--json",
                        *TINY_SET]) == 0
        from ocl.experiment.runner import run_experiment

        scene = load(path)
        cfg = PlannerConfig(task="touch_rt", n_c=2, n_w=1, s=2, i_max=1, sto_s=2, sto_i_max=1,
                            mpc_iterations=1)
        r = run_experiment(tmp_path / "exp", scenes=[scene], methods=("ol", "cp"),
                           workers=2, plan_backend="mujoco", exec_backend="mujoco",
                           config=cfg, task="touch_rt")
        assert (r.ran, r.errors) == (2, 0)
    finally:
        sys.path.remove(str(touch_package))


def test_the_registry_lists_the_built_in_tasks_and_refuses_unknown_ones(capsys) -> None:
    assert available_tasks()[:2] == ["reach", "push"]
    assert run_cli(["tasks", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["name"]: r["module"] for r in rows}["push"] == "ocl.tasks.push"
    d = to_dict(load("default"))
    d["task"]["type"] = "fetch"
    with pytest.raises(SceneError) as e:
        from_dict(d, source="s.yaml")
    assert "s.yaml: task.type: expected a registered task type (reach, push" in str(e.value)
    with pytest.raises(SceneError, match="no task type 'fetch'; registered: reach, push"):
        task_type("fetch")


def test_old_scene_files_are_reach_scenes_and_the_target_may_move_into_the_task() -> None:
    d = to_dict(load("default"))
    target = d["task"].pop("target")
    d["task"].pop("type")
    old = from_dict({**d, "target": target}, source="old.yaml")
    assert old.task.type == "reach" and old.task.target == target
    assert old == from_dict(to_dict(load("default")), source="new.yaml")
    with pytest.raises(SceneError, match="target: expected the task's target"):
        from_dict({**d, "target": "box_front", "task": {**d["task"], "target": target}},
                  source="x")
    push = to_dict(load("push_default"))
    with pytest.raises(SceneError, match=r"x: target: unknown field; valid fields here: name"):
        from_dict({**push, "target": "box"}, source="x")
    with pytest.raises(SceneError, match="task.target: missing required field"):
        from_dict(d, source="x")


# ------------------------------------------------------------------- the physics estimate


@pytest.mark.parametrize("changes", [
    {},                                            # the default search: detours, STO stage
    {"sto_stage": False},
    {"detours": 0, "world_nominal": "shared"},
    {"preset": "paper"},
])
@pytest.mark.parametrize("method", ["ol", "rol", "cp"])
def test_a_plan_that_runs_every_iteration_simulates_the_estimated_steps(changes,
                                                                        method) -> None:
    """The estimate counts with the planner's own batch sizes: with the stop rules off
    (nothing is robust below a threshold of 1e-9, no goal is met within a margin of 1e-9)
    a plan simulates exactly what it says. (The portfolio and the longer horizons, which run
    only while a plan is infeasible, are off here: the estimate counts them in full, and
    tests/test_optimizers.py and tests/test_search.py hold infeasible plans to it.)"""
    base = PlannerConfig.from_preset(changes.pop("preset", "default"))
    cfg = base.replace(n_c=2, n_w=1, s=2, i_max=2, sto_s=3, sto_i_max=2, threshold=1e-9,
                       goal_margin=1e-9, seed=4, racing=False, portfolio="none",
                       extend_horizon=1.0, **changes)
    scene = reach_scene()
    from ocl.execution.budget import plan_steps

    with create_backend("mujoco", scene) as be:
        be.settle()
        plan = Planner(be, cfg, METHOD_OBJECTS[method].planner).plan(be.observe())
    assert plan.physics_steps == plan_steps(scene, cfg, method)


def test_methods_carry_their_planner_and_execution() -> None:
    assert {m: o.planner for m, o in METHOD_OBJECTS.items()} == {
        "ol": "sto", "rol": "robust", "cp": "cp", "cc": "sto", "ocl": "robust"}
    scene = reach_scene()
    cfg = PlannerConfig.for_scene(scene)
    steps = {m: o.work(scene, cfg) for m, o in METHOD_OBJECTS.items()}
    assert steps["ol"] < steps["cp"] < steps["rol"] < steps["ocl"] and steps["ol"] < steps["cc"]
    assert task_of(scene).n_candidates == 1 and task_of(load("push_default")).n_candidates == 2


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
@pytest.mark.parametrize("method", ["rol", "cp"])
def test_racing_takes_the_same_plans_for_less_physics(engine, method) -> None:
    """Racing stops with a sample once a lower bound of its J_R shows it cannot be accepted:
    the search accepts exactly the same samples, so the plan is the same, and it rolls out
    fewer (within the estimate, which counts every rollout)."""
    from ocl.execution.budget import plan_steps

    scene = reach_scene()
    cfg = PlannerConfig.for_scene(scene).replace(n_c=3, n_w=2, i_max=6, seed=5)
    with create_backend(engine, scene) as be:
        be.settle()
        obs = be.observe()
        full, raced = (Planner(be, cfg.replace(racing=r), METHOD_OBJECTS[method].planner)
                       .plan(obs) for r in (False, True))
    np.testing.assert_array_equal(raced.controls, full.controls)
    assert (raced.J_R, raced.E_e, raced.E_m, raced.feasible) == \
        (full.J_R, full.E_e, full.E_m, full.feasible)
    assert [s.accepted for s in raced.iterations] == [s.accepted for s in full.iterations]
    assert raced.physics_steps <= full.physics_steps <= plan_steps(scene, cfg, method)


def test_racing_saves_most_of_a_robust_plan_s_physics() -> None:
    scene = load("default")
    cfg = PlannerConfig.for_scene(scene).replace(i_max=4)
    with create_backend("mujoco", scene) as be:
        be.settle()
        full, raced = (Planner(be, cfg.replace(racing=r), "robust").plan(be.observe())
                       for r in (False, True))
    np.testing.assert_array_equal(raced.controls, full.controls)
    assert raced.physics_steps < 0.5 * full.physics_steps


def test_figures_draw_the_push_region_and_name_it_in_the_legend() -> None:
    scene = load("push_default")
    fig, ax = plt.subplots()
    viz.draw_markers(ax, scene)
    (region,) = task_of(scene).markers()
    patches = [p for p in ax.patches if p.get_label() == "goal region"]
    assert len(patches) == 1
    assert np.allclose(patches[0].center, region.center[:2])
    assert patches[0].radius == region.radius
    plt.close(fig)
