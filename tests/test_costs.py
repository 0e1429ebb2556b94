"""Cost terms of the reach task and the planner on hand-built states (no engine)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ocl.backend import Observation
from ocl.catalog import load
from ocl.config import PlannerConfig
from ocl.planning.costs import feasible, robust_objective
from ocl.robots.planar import gripper_point_offset
from ocl.tasks import task_of
from ocl.tasks.base import DesiredState

SCENE = load("default")
CFG = PlannerConfig()
TASK = task_of(SCENE, CFG)
K = len(SCENE.objects)
TARGET = SCENE.index(SCENE.task.target)


def rest_obs(n_steps: int = 3, batch: int = 1) -> Observation:
    pos = np.array([[o.pose.x, o.pose.y, SCENE.resting_z(o)] for o in SCENE.objects])
    quat = np.tile([1.0, 0, 0, 0], (K, 1))
    joints = np.array(SCENE.robot.initial)
    one = Observation(joints, np.zeros(3), pos, quat, np.zeros((K, 3)), np.zeros((K, 3)))
    return Observation(*(np.broadcast_to(getattr(one, f), (batch, n_steps + 1,
                                                            *getattr(one, f).shape)).copy()
                         for f in one.FIELDS))


def at_pregrasp(obs: Observation) -> Observation:
    o = obs.positions[..., TARGET, :]
    joints = obs.joints.copy()
    joints[..., 0] = o[..., 0] - gripper_point_offset(SCENE.robot.gripper)
    joints[..., 1] = o[..., 1]
    joints[..., 2] = 0.0
    return obs.replace(joints=joints)


def costs_of(obs, contact=None, controls=None):
    b, n1 = obs.joints.shape[:2]
    contact = np.zeros((b, n1 - 1), bool) if contact is None else contact
    controls = np.zeros((b, n1 - 1, 3)) if controls is None else controls
    return TASK.evaluate(obs, contact, np.zeros(b, bool), controls, np.zeros(3))


def feasible_(c, controls, lo, hi):
    return feasible(c, controls, lo, hi, TASK.alpha, CFG.beta)


def test_goal_cost_is_zero_at_the_pregrasp_pose() -> None:
    obs = at_pregrasp(rest_obs())
    assert TASK.goal_cost(obs[0, -1]) == pytest.approx(0.0, abs=1e-9)


def test_goal_cost_units_are_cm_and_degrees() -> None:
    obs = at_pregrasp(rest_obs())[0, -1]
    j = obs.joints.copy()
    j[0] -= 0.03  # 3 cm short, still facing the target
    assert TASK.goal_cost(obs.replace(joints=j)) == pytest.approx(9.0)
    j = obs.joints.copy()
    j[2] = math.radians(10)  # turned 10 degrees in place: G moves, phi ~ 10 deg
    c = TASK.goal_cost(obs.replace(joints=j))
    off = gripper_point_offset(SCENE.robot.gripper) * 100
    r2 = (off * (1 - math.cos(math.radians(10)))) ** 2 + (off * math.sin(math.radians(10))) ** 2
    assert c == pytest.approx(r2 + 0.019 * 100, rel=1e-6)


def test_collision_costs_exactly_v_c() -> None:
    obs = at_pregrasp(rest_obs())
    contact = np.zeros((1, 3), bool)
    base = costs_of(obs, contact).J[0]
    contact[0, 1] = True
    hit = costs_of(obs, contact)
    assert hit.J[0] - base == pytest.approx(CFG.v_c)
    assert hit.terms["c_c"].tolist() == [[0, 1, 0]]


def test_toppled_object_costs_v_y_per_step() -> None:
    obs = at_pregrasp(rest_obs())
    base = costs_of(obs).J[0]
    quat = obs.quaternions.copy()
    quat[0, 3:, 2] = [math.cos(0.6), math.sin(0.6), 0, 0]  # tilted 69 degrees at the last step
    toppled = costs_of(obs.replace(quaternions=quat))
    assert toppled.J[0] - base == pytest.approx(CFG.v_y)
    assert toppled.terms["c_y"].tolist() == [[0, 0, 1]]


def tilted(obs: Observation, degrees: float, step: int = 3, k: int = 2) -> Observation:
    quat = obs.quaternions.copy()
    half = math.radians(degrees) / 2
    quat[..., step:, k, :] = [math.cos(half), math.sin(half), 0, 0]
    return obs.replace(quaternions=quat)


@pytest.mark.parametrize("margin, counted", [(1.0, False), (0.5, True)])
def test_topple_margin_counts_a_tilt_below_the_task_angle(margin: float, counted: bool) -> None:
    # 30 degrees: not toppled for the task (45), toppled for a planner with margin 0.5 (22.5).
    obs = tilted(at_pregrasp(rest_obs()), 30.0)
    task = task_of(SCENE, CFG.replace(topple_margin=margin))
    b = obs.joints.shape[0]
    c = task.evaluate(obs, np.zeros((b, 3), bool), np.zeros(b, bool), np.zeros((b, 3, 3)),
                      np.zeros(3))
    assert c.terms["c_y"][0].tolist() == ([0, 0, 1] if counted else [0, 0, 0])
    assert bool(task.upset(obs[0])) is counted


def test_upset_is_per_rollout() -> None:
    obs = at_pregrasp(rest_obs(batch=3))
    quat = obs.quaternions.copy()
    quat[1, 2:, 4, :] = [math.cos(0.5), math.sin(0.5), 0, 0]  # rollout 1: 57 degrees
    pos = obs.positions.copy()
    pos[2, 3, 1, 2] = -0.5  # rollout 2: dropped at the end
    got = TASK.upset(obs.replace(quaternions=quat, positions=pos))
    assert got.tolist() == [False, True, True]


def test_dropped_object_counts_as_toppling() -> None:
    obs = at_pregrasp(rest_obs())
    pos = obs.positions.copy()
    pos[0, 2:, 3, 2] = -0.5
    c = costs_of(obs.replace(positions=pos))
    assert c.terms["c_y"][0].tolist() == [0, 1, 1]


def test_disturbance_and_acceleration() -> None:
    obs = at_pregrasp(rest_obs())
    pos = obs.positions.copy()
    pos[0, 2:, 1, 0] += 0.1  # one object moved 10 cm during step 1
    controls = np.zeros((1, 3, 3))
    controls[0, 1] = [0.3, 0.0, 0.0]
    c = costs_of(obs.replace(positions=pos), controls=controls)
    assert c.terms["c_d"][0] == pytest.approx([0.0, 0.01, 0.0])
    assert c.terms["c_a"][0] == pytest.approx([0.0, 0.09, 0.09])
    expected = CFG.v_d * 0.01 + CFG.v_a * 0.18 + CFG.v_f * c.terminal[0]
    assert c.J[0] == pytest.approx(expected)


def test_blown_up_rollout_is_infinitely_expensive_and_infeasible() -> None:
    obs = at_pregrasp(rest_obs(batch=2))
    c = TASK.evaluate(obs, np.zeros((2, 3), bool), np.array([False, True]),
                      np.zeros((2, 3, 3)), np.zeros(3))
    assert np.isfinite(c.J[0]) and np.isinf(c.J[1])
    ok = feasible_(c, np.zeros((2, 3, 3)), -np.ones(3), np.ones(3))
    assert ok.tolist() == [True, False]


def test_feasibility_rules() -> None:
    obs = at_pregrasp(rest_obs())
    c = costs_of(obs)
    lo, hi = -np.ones(3), np.ones(3)
    assert feasible_(c, np.zeros((1, 3, 3)), lo, hi)[0]
    assert not feasible_(c, np.full((1, 3, 3), 1.5), lo, hi)[0]  # out of bounds
    contact = np.zeros((1, 3), bool)
    contact[0, 0] = True
    assert not feasible_(costs_of(obs, contact), np.zeros((1, 3, 3)), lo, hi)[0]
    far = obs.joints.copy()
    far[..., 0] -= 0.05  # 5 cm short: L_N = 25 > alpha
    assert not feasible_(costs_of(obs.replace(joints=far)), np.zeros((1, 3, 3)), lo, hi)[0]


def test_desired_state_cost_zero_at_the_desired_state() -> None:
    obs = rest_obs()[0, -1]
    d = DesiredState.of(obs)
    assert TASK.state_cost(obs, d) == pytest.approx(0.0)
    moved = obs.positions.copy()
    moved[2, 1] += 0.02
    assert TASK.state_cost(obs.replace(positions=moved), d) == pytest.approx(4.0)


def test_the_goal_level_is_the_scene_task_s() -> None:
    """``task.goal_alpha`` decides feasibility and success (it was parsed and ignored)."""
    import dataclasses

    obs = at_pregrasp(rest_obs())
    j = obs.joints.copy()
    j[..., 0] -= 0.04  # 4 cm short: L_N = 16
    short = obs.replace(joints=j)
    lo, hi = -np.ones(3), np.ones(3)
    loose = SCENE.replace(task=dataclasses.replace(
        SCENE.task, params=dataclasses.replace(SCENE.task.params, goal_alpha=20.0)))
    task = task_of(loose, CFG)
    c = task.evaluate(short, np.zeros((1, 3), bool), np.zeros(1, bool), np.zeros((1, 3, 3)),
                      np.zeros(3))
    assert task.alpha == 20.0 and bool(task.in_goal(short[0, -1]))
    assert feasible(c, np.zeros((1, 3, 3)), lo, hi, task.alpha, CFG.beta)[0]
    assert not feasible_(costs_of(short), np.zeros((1, 3, 3)), lo, hi)[0]
    assert "target not in the pre-grasp region" not in task.failures(short[0], False, False)
    assert "target not in the pre-grasp region" in TASK.failures(short[0], False, False)


def test_robust_objective() -> None:
    assert robust_objective(np.array([10.0]), np.array([1.5]), np.array([2.0]),
                            CFG.robust)[0] == pytest.approx(2 * 2.25 + 0.5 * 4 + 10)
