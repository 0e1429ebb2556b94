"""The push task: its scene section, goal cost and goal set, candidates, scenes, episodes."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from _cli import run_cli

from ocl.backend import Observation
from ocl.catalog import from_dict, generate, generate_scene, load, to_dict
from ocl.config import PlannerConfig
from ocl.engines import create_backend
from ocl.errors import ConfigError, SceneError
from ocl.execution.executor import run_episode
from ocl.experiment.runner import run_experiment
from ocl.tasks import task_of
from ocl.tasks.push import PushTask, Region

SCENE = load("push_default")
TINY = PlannerConfig(task="push", n_c=2, n_w=1, s=2, i_max=1, sto_s=2, sto_i_max=1,
                     mpc_iterations=1)


def _with(scene, **region) -> PushTask:
    params = dataclasses.replace(scene.task.params,
                                 region=dataclasses.replace(scene.task.params.region, **region))
    return PushTask(scene.replace(task=dataclasses.replace(scene.task, params=params)))


def _at(obs: Observation, k: int, x: float, y: float, yaw: float = 0.0) -> Observation:
    pos, quat = obs.positions.copy(), obs.quaternions.copy()
    pos[k, :2] = (x, y)
    quat[k] = (math.cos(yaw / 2), 0, 0, math.sin(yaw / 2))
    return obs.replace(positions=pos, quaternions=quat)


@pytest.fixture(scope="module")
def rest() -> Observation:
    with create_backend("mujoco", SCENE) as be:
        return be.observe()


def test_goal_set_is_the_region(rest) -> None:
    task = task_of(SCENE)
    (cx, cy), r = task.region.center, task.region.radius
    k = task.index
    assert task.goal_cost(_at(rest, k, cx, cy)) == pytest.approx(0.0)
    edge = _at(rest, k, cx + r, cy)
    assert task.goal_cost(edge) == pytest.approx(task.alpha)  # alpha at the edge
    assert bool(task.in_goal(_at(rest, k, cx + 0.99 * r, cy)))
    assert not bool(task.in_goal(_at(rest, k, cx, cy + 1.01 * r)))
    outside = Observation.stack([rest, _at(rest, k, cx + 2 * r, cy)])
    assert task.failures(outside, False, False) == ("object not in the goal region",)
    inside = Observation.stack([rest, _at(rest, k, cx, cy)])
    assert task.failures(inside, False, False) == ()


def test_a_heading_counts_modulo_a_half_turn_for_a_box(rest) -> None:
    task = _with(SCENE, yaw=0.5, yaw_tolerance=0.2)
    (cx, cy), k = task.region.center, task.index
    assert bool(task.in_goal(_at(rest, k, cx, cy, 0.5)))
    assert bool(task.in_goal(_at(rest, k, cx, cy, 0.5 + math.pi)))  # the same box
    assert not bool(task.in_goal(_at(rest, k, cx, cy, 0.85)))
    assert task.goal_cost(_at(rest, k, cx, cy, 0.7)) == pytest.approx(task.alpha)  # at the edge
    assert "heading 0.50" in task.describe()


def test_disturbance_leaves_the_pushed_object_out(rest) -> None:
    task = task_of(SCENE)
    traj = Observation.stack([rest, rest, _at(rest, task.index, 0.3, 0.1)])[None]
    c = task.evaluate(traj, np.zeros((1, 2), bool), np.zeros(1, bool), np.zeros((1, 2, 3)),
                      np.zeros(3))
    assert c.terms["c_d"].sum() == 0.0  # only the pushed object moved
    other = 1 if task.index != 1 else 2
    moved = traj.positions.copy()
    moved[0, 2, other, 0] += 0.1
    c = task.evaluate(traj.replace(positions=moved), np.zeros((1, 2), bool), np.zeros(1, bool),
                      np.zeros((1, 2, 3)), np.zeros(3))
    assert c.terms["c_d"][0, 1] == pytest.approx(0.01)


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_the_staged_push_gets_a_lone_box_into_the_region(engine) -> None:
    """In free space the first candidate (staging pose, contact, push) is the whole task."""
    alone = SCENE.replace(objects=SCENE.objects[:1])
    task = task_of(alone)
    with create_backend(engine, alone, workers=1) as be:
        be.settle()
        obs = be.observe()
        u = task.candidates(be, obs, alone.task.horizon)
        lo, hi = np.array(alone.robot.velocity_lower), np.array(alone.robot.velocity_upper)
        assert u.shape == (2, alone.task.horizon, 3) and np.all((u >= lo) & (u <= hi))
        for step in u[0]:
            be.step(step)
        assert bool(task.in_goal(be.observe()))


def test_the_push_section_is_validated_in_one_line() -> None:
    good = to_dict(SCENE)
    cases = [
        ({"object": "nothing"}, "task.object: expected the name of an object"),
        ({"region": {"center": [0.3, 0.9], "radius": 0.04}},
         "task.region.center: expected a point on the shelf surface"),
        ({"region": {"center": [0.3, 0.1], "radius": 0.0001}},
         "task.region.radius: expected a number in [0.005"),
        ({"region": {"center": [0.3, 0.1]}}, "task.region.radius: missing required field"),
        ({"object": "cyl_path", "region": {"center": [0.3, 0.1], "radius": 0.04, "yaw": 1}},
         "task.region.yaw: no heading: 'cyl_path' is a cylinder"),
        ({"target": "box"}, "task.target: unknown field of a 'push' task"),
    ]
    for change, message in cases:
        d = {**good, "task": {**good["task"], **change}}
        with pytest.raises(SceneError) as e:
            from_dict(d, source="p.yaml")
        assert message in str(e.value) and "\n" not in str(e.value), str(e.value)
    d = {**good, "task": {k: v for k, v in good["task"].items() if k != "object"}}
    with pytest.raises(SceneError, match="task.object: missing required field of a push"):
        from_dict(d, source="p.yaml")
    with pytest.raises(ConfigError, match="unknown planner parameter 'v_p'.*for task 'push'"):
        PlannerConfig.from_sources(("--set", {"v_p": "1"}), task="push")


def test_generated_push_scenes() -> None:
    g = generate(3, task="push")
    s = g.scene
    assert s.name == "gen-push-medium-0003" and s.task.type == "push"
    assert generate_scene(3, task="push") == s
    task = task_of(s)
    assert not bool(task.in_goal(_rest(s)))  # it does not start in the region
    assert g.check.startswith("straight push ") and ("fails (" in g.check
                                                     or "drifts (fails in" in g.check)
    o = s.object(task.object)
    d = math.dist((o.pose.x, o.pose.y), task.region.center)
    assert 0.18 <= d <= 0.28 and 0.03 <= task.region.radius <= 0.04


def _rest(scene) -> Observation:
    with create_backend("mujoco", scene) as be:
        return be.observe()


def test_cli_generate_and_experiment(tmp_path, capsys) -> None:
    out = tmp_path / "push.yaml"
    assert run_cli(["scene", "generate", "--task", "push", "--seed", "5", "--out",
                    str(out)]) == 0
    assert "gen-push-medium-0005" in capsys.readouterr().out
    assert load(out) == generate_scene(5, task="push").replace(source=str(out))
    assert run_cli(["scene", "generate", "--task", "fly", "--seed", "5", "--out",
                    str(out)]) == 2
    assert "no task type 'fly'" in capsys.readouterr().err
    r = run_experiment(tmp_path / "exp", scenes=1, methods=("ol",), task="push",
                       plan_backend="mujoco", exec_backend="mujoco", config=TINY)
    assert (r.ran, r.errors) == (1, 0)
    assert (tmp_path / "exp" / "scenes" / "gen-push-medium-0000.yaml").is_file()
    with pytest.raises(ConfigError, match="was run with --task push"):
        run_experiment(tmp_path / "exp", resume=True, task="reach")


def test_the_panda_pushes_too() -> None:
    """The push task through the arm's kinematics: a short episode each way runs, and the
    arm heads for the object."""
    panda = load("panda_shelf")
    box = dataclasses.replace(panda.objects[0], name="box", pose=dataclasses.replace(
        panda.objects[0].pose, x=0.3, y=0.05))
    task = dataclasses.replace(SCENE.task, horizon=4, params=dataclasses.replace(
        SCENE.task.params, object="box", region=Region((0.42, 0.15), 0.05)))
    scene = panda.replace(objects=(box,), task=task, planner=())
    for plan, execute in (("mujoco", "pybullet"), ("pybullet", "mujoco")):
        r = run_episode(scene, "ol", plan_backend=plan, exec_backend=execute, seed=0,
                        config=TINY.replace(sto_i_max=0))
        # OL executes its whole plan: 4 steps, or 6 or 7 where those were infeasible
        assert r.actions == len(r.plan_controls) in (4, 6, 7) and r.task["type"] == "push"
        assert len(r.executed_joints[0]) == 7
