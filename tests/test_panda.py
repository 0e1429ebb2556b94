"""The Franka Panda: scene format, both engines, kinematics, tracking, contact, episodes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ocl.backend import Observation
from ocl.catalog import from_dict, load, save, to_dict
from ocl.config import PlannerConfig
from ocl.engines import create_backend
from ocl.errors import ExecutionError, SceneError
from ocl.execution.executor import check_robot_start, run_episode
from ocl.robots import robot_model
from ocl.robots.panda import ARM_JOINTS, GRIPPER_LINK, PandaModel, panda_urdf
from ocl.robots.panda import ROBOT_TYPE as PANDA
from ocl.tasks import task_of, with_subject
from ocl.tasks.base import DesiredState

SCENE = load("panda_shelf")
ENGINES = ("mujoco", "pybullet")


def _free_scene():
    """panda_shelf with one object in the far corner: the arm moves in free space."""
    far = dataclasses.replace(SCENE.objects[0], pose=dataclasses.replace(
        SCENE.objects[0].pose, x=0.38, y=0.3))
    return with_subject(SCENE.replace(objects=(far,)), far.name)


def _at(be, joints: np.ndarray) -> Observation:
    """Put ``be``'s robot at ``joints`` (at rest) and observe."""
    obs = be.observe()
    be.set_from_observation(obs.replace(joints=np.asarray(joints, dtype=float),
                                        joint_velocities=np.zeros(7), gripper_point=None,
                                        gripper_axis=None).at_rest())
    return be.observe()


# ------------------------------------------------------------------------------- the scene


def test_the_scene_loads_with_the_arm_behind_clutter() -> None:
    r = SCENE.robot
    assert r.type == "panda" and r.is_arm and r.joint_names == ARM_JOINTS
    assert r.n_joints == 7 and len(r.velocity_lower) == 7
    assert len(SCENE.objects) >= 7
    # Table I bounds.
    assert SCENE.uncertainty.mass == (0.5, 0.8) and SCENE.uncertainty.friction == (0.2, 0.4)
    # The target is behind another object on the straight line from G to it.
    g0 = robot_model(SCENE).frame_from_joints(np.array(r.initial)).point
    t = SCENE.object(SCENE.task.target)
    blockers = [o for o in SCENE.objects if o.name != t.name and g0[0] < o.pose.x < t.pose.x
                and abs(o.pose.y - t.pose.y) < o.shape.footprint_radius + 0.03]
    assert blockers
    check_robot_start(SCENE)


def test_scene_round_trip(tmp_path) -> None:
    path = save(SCENE, tmp_path / "p.yaml")
    again = load(path)
    assert again == SCENE
    d = to_dict(SCENE)["robot"]
    assert d["base"] == list(SCENE.robot.base) and "gripper" not in d


def test_the_panda_limits_are_the_urdfs() -> None:
    urdf = panda_urdf()
    kind = PANDA
    for i, name in enumerate(ARM_JOINTS):
        j = urdf.joint(name)
        assert (kind.position_lower[i], kind.position_upper[i]) == (j.lower, j.upper)
        assert kind.velocity_limit[i] == j.velocity


@pytest.mark.parametrize("change, message", [
    ({"initial": [0, 0, 0, 0.5, 0, 0, 0]}, "panda_joint4 within its limits"),
    ({"velocity_bounds": {"lower": [-3] * 7, "upper": [3] * 7}},
     "velocity limit of joint panda_joint1"),
    ({"gripper": {"opening": 0.1}}, "not a field of robot type 'panda'"),
    ({"finger_opening": 0.1}, "a gap of at most 0.08"),
    ({"base": [0, 0, 0]}, "a list of 4 numbers"),
])
def test_bad_panda_robot_sections_are_rejected(change, message) -> None:
    d = to_dict(SCENE)
    d["robot"].update(change)
    with pytest.raises(SceneError, match=message):
        from_dict(d, source="bad.yaml")


def test_a_planar_gripper_has_no_base() -> None:
    d = to_dict(load("default"))
    d["robot"]["base"] = [0, 0, 0, 0]
    with pytest.raises(SceneError, match="robot.base: not a field of robot type"):
        from_dict(d, source="bad.yaml")


def test_a_start_inside_an_object_is_refused() -> None:
    model = robot_model(SCENE)
    g0 = model.frame_from_joints(np.array(SCENE.robot.initial)).point
    # Centred between the fingers a box 7 cm wide fits the 7.6 cm gap; 5 cm to the side it
    # sits on the left finger.
    between = dataclasses.replace(SCENE.objects[1], pose=dataclasses.replace(
        SCENE.objects[1].pose, x=float(g0[0]) + 0.01, y=float(g0[1]), yaw=0.0))
    check_robot_start(SCENE.replace(objects=(SCENE.objects[0], between)))
    box = dataclasses.replace(between, pose=dataclasses.replace(between.pose,
                                                                y=float(g0[1]) + 0.05))
    with pytest.raises(ExecutionError, match="overlaps object 'box_front'"):
        check_robot_start(SCENE.replace(objects=(SCENE.objects[0], box)))


# ------------------------------------------------------------------------------- engines


@pytest.mark.parametrize("engine", ENGINES)
def test_both_engines_build_the_arm(engine) -> None:
    with create_backend(engine, SCENE) as be:
        obs = be.observe()
        assert obs.joints.shape == (7,) and obs.positions.shape == (len(SCENE.objects), 3)
        np.testing.assert_allclose(obs.joints, SCENE.robot.initial, atol=1e-12)
        want = robot_model(SCENE).frame_from_joints(obs.joints)
        np.testing.assert_allclose(obs.gripper_point, want.point, atol=1e-6)
        np.testing.assert_allclose(obs.gripper_axis, want.axis, atol=1e-6)
        # G starts above the shelf's front edge at the target's centre height.
        np.testing.assert_allclose(obs.gripper_point, [0.0, 0.0, 0.06], atol=2e-3)
        # The arm holds still under gravity with zero commands.
        be.settle(1.0)
        assert np.max(np.abs(be.observe().joints - obs.joints)) < 1e-3


def test_gripper_frame_agrees_between_engines() -> None:
    scene = _free_scene()
    model: PandaModel = robot_model(scene)  # type: ignore[assignment]
    rng = np.random.default_rng(11)
    with create_backend("mujoco", scene) as mj, create_backend("pybullet", scene) as pb:
        for _ in range(4):
            q = rng.uniform(model.lower, model.upper)
            a, b = _at(mj, q), _at(pb, q)
            np.testing.assert_allclose(a.gripper_point, b.gripper_point, atol=1e-6)
            np.testing.assert_allclose(a.gripper_axis, b.gripper_axis, atol=1e-6)
            assert np.linalg.norm(a.gripper_axis) == pytest.approx(1.0)
            ka, kb = mj.gripper_kinematics(q), pb.gripper_kinematics(q)
            np.testing.assert_allclose(ka.jac_point, kb.jac_point, atol=1e-6)
            np.testing.assert_allclose(ka.rotation, kb.rotation, atol=1e-6)
        frames = model.link_frames(q)
        np.testing.assert_allclose(frames[GRIPPER_LINK][:3, 3], a.gripper_point, atol=1e-9)


def test_free_space_tracking_agrees_between_engines_at_g() -> None:
    """A joint-velocity sequence (not the conformance suite's) driven in both engines: G
    stays within 2 mm of each other and of the integrated command's G."""
    scene = _free_scene()
    model = robot_model(scene)
    rng = np.random.default_rng(2)
    u = np.clip(np.array([0.15, -0.35, 0.1, -0.25, 0.2, -0.1, 0.3])
                + rng.normal(0.0, 0.1, size=(6, 7)), -0.5, 0.5)
    paths, contact = [], []
    for engine in ENGINES:
        with create_backend(engine, scene) as be:
            g = []
            for v in u:
                contact.append(be.step(v).static_contact)
                g.append(be.observe().gripper_point)
            paths.append(np.array(g))
    assert not any(contact)
    ideal = model.frame_from_joints(np.array(scene.robot.initial)
                                    + np.cumsum(u, axis=0) * scene.task.dt).point
    assert np.linalg.norm(paths[0] - paths[1], axis=1).max() < 2e-3
    for p in paths:
        assert np.linalg.norm(p - ideal, axis=1).max() < 2e-3
    assert np.linalg.norm(paths[0][-1] - paths[0][0]) > 0.03  # it really moved


@pytest.mark.parametrize("engine", ENGINES)
def test_static_contact_fires_when_the_arm_drives_into_a_wall(engine) -> None:
    scene = _free_scene()
    model: PandaModel = robot_model(scene)  # type: ignore[assignment]
    with create_backend(engine, scene) as be:
        obs = be.observe()
        here = be.gripper_kinematics(obs.joints)
        wall = np.array([0.2, scene.shelf.y_max + 0.02, 0.06])  # inside the left wall
        rot = model.approach_rotation(here.point, wall, here.rotation)
        from ocl.robots import ik

        goal = ik.solve(be.gripper_kinematics, obs.joints, wall, rot, model.lower,
                        model.upper).joints
        u = np.clip((goal - obs.joints) / 1.6, -0.5, 0.5)
        hits = [be.step(u).static_contact for _ in range(8)]
        assert any(hits), hits
        assert not hits[0]  # it starts free


@pytest.mark.parametrize("engine", ENGINES)
def test_inverse_kinematics_reaches_the_target(engine) -> None:
    model: PandaModel = robot_model(SCENE)  # type: ignore[assignment]
    with create_backend(engine, SCENE) as be:
        obs = be.observe()
        target = obs.positions[SCENE.index(SCENE.task.target)]
        res = model.approach_joints(be, obs, target)
        assert res.converged and res.position_error < 1e-3
        g = _at(be, res.joints)
        np.testing.assert_allclose(g.gripper_point, target, atol=1e-3)
        assert g.gripper_axis[2] < 0  # pitched down into the shelf
        u = model.approach_candidate(be, obs, target, SCENE.task.horizon)
        assert u.shape == (SCENE.task.horizon, 7)
        assert np.all(np.abs(u) <= 0.5 + 1e-12)


def test_goal_cost_uses_the_engines_gripper_point() -> None:
    task = task_of(SCENE)
    with create_backend("mujoco", SCENE) as be:
        model: PandaModel = robot_model(SCENE)  # type: ignore[assignment]
        obs = be.observe()
        target = obs.positions[SCENE.index(SCENE.task.target)]
        at_goal = _at(be, model.approach_joints(be, obs, target).joints)
        assert task.goal_cost(at_goal) < 0.05  # within ~2 mm and 1 degree
        assert task.goal_cost(obs) > 100  # 28 cm away: > 784 cm²
        # Without the engine's fields the model computes G from the joints: same cost.
        bare = at_goal.replace(gripper_point=None, gripper_axis=None)
        assert task.goal_cost(bare) == pytest.approx(task.goal_cost(at_goal), abs=1e-9)
        d = DesiredState.of(at_goal)
        assert task.state_cost(at_goal, d) == pytest.approx(0.0, abs=1e-9)
        assert task.state_cost(obs, d) > 100


def test_observation_carries_the_gripper_fields_through_its_operations() -> None:
    with create_backend("mujoco", _free_scene()) as be:
        obs = be.observe()
    stacked = Observation.stack([obs, obs])
    assert stacked.gripper_point.shape == (2, 3) and stacked[1].gripper_axis.shape == (3,)
    again = Observation.from_dict(obs.to_dict())
    np.testing.assert_array_equal(again.gripper_point, obs.gripper_point)
    bare = Observation.stack([obs.replace(gripper_point=None), obs])
    assert bare.gripper_point is None and "gripper_point" not in bare.to_dict()


# ------------------------------------------------------------------------------- episodes

TINY = PlannerConfig(n_c=2, n_w=1, s=2, i_max=1, sto_s=2, sto_i_max=1, mpc_iterations=1)


@pytest.mark.parametrize("direction", [("mujoco", "pybullet"), ("pybullet", "mujoco")])
def test_a_tiny_episode_runs_in_each_direction(direction) -> None:
    plan, execute = direction
    scene = SCENE.replace(task=dataclasses.replace(SCENE.task, horizon=4))
    r = run_episode(scene, "ocl", plan_backend=plan, exec_backend=execute, seed=1,
                    config=TINY)
    assert (r.plan_backend, r.exec_backend) == direction
    # the plan's N actions (4, or 6 or 7 where the 4-step plan was infeasible:
    # extend_horizon), then (OCL's recovery) MPC until the goal or CC's budget of 2N
    n = len(r.plan_controls)
    assert n in (4, 6, 7)
    assert n <= r.actions <= 2 * n and len(r.executed_joints) == r.actions + 1
    assert len(r.executed_joints[0]) == 7 and len(r.plan_controls[0]) == 7
    assert r.success == (not r.failures)
    # The arm moved toward the target in the execution world.
    model = robot_model(scene)
    g = model.frame_from_joints(np.array(r.executed_joints)).point
    target = scene.object(scene.task.target)
    assert abs(g[-1, 0] - target.pose.x) < abs(g[0, 0] - target.pose.x)
