"""Robots as plugins: the registry, one description that both engines build, a robot written
outside the package run through ``ocl``, every robot in both generators, the KUKA."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from _cli import TINY_SET, run_cli
from _plugins import ocl_in, plugin_package

from ocl.backend import RolloutBatch, WorldParams
from ocl.catalog import from_dict, generate, load, save, to_dict
from ocl.config import PlannerConfig
from ocl.engines import create_backend
from ocl.errors import SceneError
from ocl.execution.executor import check_robot_start, run_episode
from ocl.robots import available_robots, register_robot, robot_model, robot_type
from ocl.robots.kuka import JOINTS, KukaModel, kuka_urdf

ROOT = Path(__file__).resolve().parent.parent
OCL_ROBOTS = ["planar_gripper", "panda", "kuka_iiwa"]


def readme_robot() -> str:
    """The complete robot module of the README's "Adding a robot"."""
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Adding a robot"):]
    return section.split("```python\n", 1)[1].split("```", 1)[0]


def gantry_scene_dict() -> dict:
    """A tiny reach scene (tests/_scenes.py's shelf) with the README's gantry."""
    return {"name": "gantry", "robot": {"type": "gantry", "initial": [-0.1, 0.0]},
            "static": {"shelf": {"x_min": 0.0, "depth": 0.4, "width": 0.6}},
            "objects": [{"name": "target", "shape": "cylinder", "radius": 0.03,
                         "half_height": 0.05, "pose": [0.25, 0.0, 0.0]},
                        {"name": "box", "shape": "box", "half_extents": [0.03, 0.03, 0.05],
                         "pose": [0.12, -0.06, 0.0]}],
            "task": {"type": "reach", "target": "target", "timestep": 0.005, "dt": 0.2,
                     "horizon": 4}}


@pytest.fixture
def gantry_package(tmp_path: Path) -> Path:
    """The README's module, installed the way an entry point is found."""
    return plugin_package(tmp_path, "gantry", readme_robot(), "ocl.robots",
                          "gantry = gantry:ROBOT_TYPE")


TINY = PlannerConfig(n_c=2, n_w=1, s=2, i_max=1, sto_s=2, sto_i_max=1, mpc_iterations=1)


# ---------------------------------------------------------------------------- the registry


def test_the_registry_lists_ocls_robots_and_refuses_unknown_ones(capsys) -> None:
    assert available_robots()[:3] == OCL_ROBOTS
    assert run_cli(["robots", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["name"]: r["module"] for r in rows}["kuka_iiwa"] == "ocl.robots.kuka"
    assert {r["name"]: r["joints"] for r in rows} == {"planar_gripper": 3, "panda": 7,
                                                       "kuka_iiwa": 7}
    assert run_cli(["robots"]) == 0
    assert "kuka_iiwa" in capsys.readouterr().out
    with pytest.raises(SceneError, match="no robot type 'ur5'; registered: planar_gripper, "
                                         "panda, kuka_iiwa"):
        robot_type("ur5")
    with pytest.raises(SceneError, match="must be an identifier"):
        register_robot("a robot", "x:ROBOT_TYPE")
    d = to_dict(load("default"))
    d["robot"]["type"] = "ur5"
    with pytest.raises(SceneError, match="robot.type: expected one of 'planar_gripper', "
                                         "'panda', 'kuka_iiwa'"):
        from_dict(d, source="s.yaml")


def test_a_robot_registered_at_run_time_must_be_one(tmp_path: Path) -> None:
    register_robot("nothing_here", "no_such_module:ROBOT_TYPE")
    try:
        with pytest.raises(SceneError, match="is registered .* but cannot be loaded"):
            robot_type("nothing_here")
        assert "nothing_here" in available_robots()  # listed, and the rest still parse
        assert load("default").robot.type == "planar_gripper"
    finally:
        from ocl import robots

        robots._registered.pop("nothing_here")


# ------------------------------------------------------------ a robot outside the package


def test_a_robot_from_another_package_runs_throughocl_in(tmp_path: Path,
                                                        gantry_package: Path) -> None:
    out = ocl_in(["robots"], gantry_package, tmp_path)
    assert out.returncode == 0, out.stderr
    row = next(line for line in out.stdout.splitlines() if line.startswith("gantry"))
    assert "2 joints" in row and "a paddle on an x-y gantry" in row
    scene = tmp_path / "gantry.yaml"
    scene.write_text(json.dumps(gantry_scene_dict()))

    out = ocl_in(["plan", "--scene", str(scene), "--backend", "pybullet", "--method", "ol",
                "--json", *TINY_SET], gantry_package, tmp_path)
    assert out.returncode == 0, out.stderr
    assert len(json.loads(out.stdout)["controls"][0]) == 2
    out = ocl_in(["--scene", str(scene), "--method", "ocl", "--json", *TINY_SET],
               gantry_package, tmp_path)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert (report["plan_backend"], report["exec_backend"]) == ("mujoco", "pybullet")
    # The method went for the target: the paddle ended nearer it than it started.
    q = np.array(report["executed_joints"])
    assert np.linalg.norm(q[-1] + [0.05, 0] - [0.25, 0]) < np.linalg.norm(q[0] + [0.05, 0]
                                                                           - [0.25, 0])

    out = ocl_in(["scene", "generate", "--seed", "1", "--task", "push", "--objects", "3",
                "--robot", "gantry", "--out", str(tmp_path / "gen.yaml")], gantry_package,
               tmp_path)
    assert out.returncode == 0, out.stderr
    assert "gen-push-medium-0001-k3-gantry" in out.stdout
    world = tmp_path / "gantry.xml"
    out = ocl_in(["scene", "export", str(scene), "--mjcf", str(world)], gantry_package, tmp_path)
    assert out.returncode == 0, out.stderr
    m = mujoco.MjModel.from_xml_path(str(world))
    assert m.nu == 4 and m.joint(0).name == "robot/x"


def test_a_robot_registered_at_run_time_reaches_worker_processes(
        tmp_path: Path, gantry_package: Path) -> None:
    """PyBullet's rollout workers and the experiment's episode workers replay the
    registration (the scene's robot type is found by name there)."""
    from ocl import robots

    sys.path.insert(0, str(gantry_package))
    try:
        register_robot("gantry", "gantry:ROBOT_TYPE")
        scene = from_dict(gantry_scene_dict(), source="gantry.yaml")
        with create_backend("pybullet", scene, workers=2) as be:
            s0 = be.get_state()
            batch = RolloutBatch((WorldParams.nominal(scene),), np.zeros(4, dtype=int),
                                 np.tile(s0, (4, 1)), np.full((4, 2, 2), 0.2))
            assert be.rollout(batch).observations.joints.shape == (4, 3, 2)
        from ocl.experiment.runner import run_experiment

        r = run_experiment(tmp_path / "exp", scenes=[scene], methods=("ol", "cc"), workers=2,
                           plan_backend="mujoco", exec_backend="pybullet",
                           config=TINY.replace(task="reach"))
        assert (r.ran, r.errors) == (2, 0)
    finally:
        sys.path.remove(str(gantry_package))
        robots._registered.pop("gantry", None)
        robots._loaded.pop("gantry", None)


# --------------------------------------------------------------- every robot, every place


@pytest.mark.parametrize("task", ["reach", "push"])
@pytest.mark.parametrize("robot", OCL_ROBOTS)
def test_both_generators_accept_every_robot(robot: str, task: str, tmp_path: Path) -> None:
    g = generate(2, task=task, objects=3, difficulty="easy", robot=robot)
    scene = g.scene
    assert scene.robot.type == robot and scene.task.type == task
    own = robot == "planar_gripper"  # the generators' shipped bases hold the planar gripper
    assert scene.name.endswith(f"-{robot}") != own
    if not own:  # the robot's own scene's start and timing, on the generator's shelf
        home = load(robot_type(robot).scene)
        assert scene.robot.initial == home.robot.initial
        assert scene.task.horizon == home.task.horizon
    check_robot_start(scene)
    assert load(save(scene, tmp_path / "g.yaml")) == scene.replace(source=str(tmp_path /
                                                                             "g.yaml"))


def test_the_cli_generates_for_a_robot(tmp_path: Path, capsys) -> None:
    out = tmp_path / "k.yaml"
    assert run_cli(["scene", "generate", "--seed", "4", "--robot", "kuka_iiwa", "--objects",
                    "3", "--out", str(out)]) == 0
    assert load(out).robot.type == "kuka_iiwa" and "-kuka_iiwa" in capsys.readouterr().out
    assert run_cli(["scene", "generate", "--seed", "4", "--robot", "ur5", "--out",
                    str(out)]) == 2
    assert "no robot type 'ur5'" in capsys.readouterr().err


# -------------------------------------------------------------------- the one description


def test_the_planar_gripper_from_its_urdf_is_the_hand_built_chain() -> None:
    """The MuJoCo model of the planar gripper built from its generated URDF against the
    chain the backend used to build by hand (MjSpec bodies, joints, geoms, servos): every
    compiled array equal, but the x carriage's centre of mass, which the hand-built spec
    left unset (MuJoCo then puts it at the body's offset, 3.4 cm up, while PyBullet's was
    at the carriage's frame; a sliding carriage's mass is the same wherever it sits, and
    the golden reports are bit-identical)."""
    from ocl.backends.mujoco import MuJoCoBackend

    from ocl.robots.planar import (
        CARRIAGE_INERTIA,
        CARRIAGE_MASS,
        SLIDE_KP,
        SLIDE_KV,
        YAW_KP,
        YAW_KV,
        gripper_boxes,
        gripper_height,
        gripper_mass_properties,
        gripper_point_offset,
    )

    scene = load("default")
    with MuJoCoBackend(scene, workers=1) as be:
        built = be._model
    g = scene.robot.gripper
    mass, com, inertia = gripper_mass_properties(g)
    spec = mujoco.MjSpec()
    parent = spec.worldbody
    for k, (axis, kind, limit) in enumerate((([1, 0, 0], mujoco.mjtJoint.mjJNT_SLIDE, 200.0),
                                             ([0, 1, 0], mujoco.mjtJoint.mjJNT_SLIDE, 200.0),
                                             ([0, 0, 1], mujoco.mjtJoint.mjJNT_HINGE, 50.0))):
        body = parent.add_body()
        body.explicitinertial = True
        if k == 0:
            body.pos = [0, 0, gripper_height(scene)]
        if k == 2:
            body.add_site(pos=[gripper_point_offset(g), 0, 0],
                          quat=[np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0])
            body.mass, body.ipos, body.inertia = mass, list(com), list(inertia)
            for b in gripper_boxes(g):
                body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(b.pos),
                              size=list(b.half_extents), friction=[1.0, 0.005, 0.0001],
                              rgba=[0.3, 0.3, 0.35, 1])
        else:
            body.mass, body.inertia = CARRIAGE_MASS, list(CARRIAGE_INERTIA)
        j = body.add_joint(name=f"j{k}", type=kind, axis=axis)
        j.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.actfrcrange = [-limit, limit]
        parent = body
    gains = ((SLIDE_KP, SLIDE_KV), (SLIDE_KP, SLIDE_KV), (YAW_KP, YAW_KV))
    for k, (kp, _) in enumerate(gains):
        spec.add_actuator(target=f"j{k}", trntype=mujoco.mjtTrn.mjTRN_JOINT
                          ).set_to_intvelocity(kp=kp)
    for k, (_, kv) in enumerate(gains):
        spec.add_actuator(target=f"j{k}", trntype=mujoco.mjtTrn.mjTRN_JOINT
                          ).set_to_velocity(kv=kv)
    hand = spec.compile()
    bodies, geoms = slice(2, 5), (built.geom_bodyid >= 2) & (built.geom_bodyid <= 4)
    for f in ("body_mass", "body_inertia", "body_iquat", "body_pos", "body_quat"):
        assert np.array_equal(getattr(hand, f)[1:4], getattr(built, f)[bodies]), f
    for f in ("jnt_type", "jnt_axis", "jnt_limited", "jnt_actfrcrange", "dof_armature",
              "dof_damping"):
        assert np.array_equal(getattr(hand, f), getattr(built, f)[:3]), f
    for f in ("site_pos", "site_quat"):
        assert np.array_equal(getattr(hand, f), getattr(built, f)), f
    for f in ("geom_size", "geom_pos", "geom_quat", "geom_friction", "geom_rgba",
              "geom_contype", "geom_conaffinity", "geom_condim"):
        assert np.array_equal(getattr(hand, f), getattr(built, f)[geoms]), f
    for f in ("actuator_gainprm", "actuator_biasprm", "actuator_dyntype", "actuator_biastype",
              "actuator_trnid"):
        assert np.array_equal(getattr(hand, f), getattr(built, f)[:6]), f
    assert np.array_equal(hand.body_ipos[2:4], built.body_ipos[3:5])  # but the x carriage's
    assert hand.body_ipos[1][2] == gripper_height(scene) and not built.body_ipos[2].any()


# ------------------------------------------------------------------------------- the KUKA


def test_the_kuka_limits_and_g_are_the_urdfs() -> None:
    urdf = kuka_urdf()
    kind = robot_type("kuka_iiwa")
    assert kind.joint_names == JOINTS
    for i, name in enumerate(JOINTS):
        j = urdf.joint(name)
        assert (kind.position_lower[i], kind.position_upper[i]) == (j.lower, j.upper)
        assert kind.velocity_limit[i] == j.velocity and j.effort == 300
    scene = load("kuka_shelf")
    model: KukaModel = robot_model(scene)  # type: ignore[assignment]
    q = np.array(scene.robot.initial)
    frames = model.link_frames(q)
    flange = frames["lbr_iiwa_link_7"]
    g = model.frame_from_joints(q)
    np.testing.assert_allclose(g.point, flange[:3, 3] + 0.08 * flange[:3, 2], atol=1e-12)
    np.testing.assert_allclose(g.axis, flange[:3, 2], atol=1e-12)
    np.testing.assert_allclose(g.point, [0.0, 0.0, 0.06], atol=1e-3)  # above the front edge
    check_robot_start(scene)


@pytest.mark.parametrize("direction", [("mujoco", "pybullet"), ("pybullet", "mujoco")])
def test_a_tiny_kuka_episode_runs_in_each_direction(direction) -> None:
    import dataclasses

    scene = load("kuka_shelf")
    scene = scene.replace(task=dataclasses.replace(scene.task, horizon=4))
    plan, execute = direction
    r = run_episode(scene, "ocl", plan_backend=plan, exec_backend=execute, seed=1,
                    config=TINY)
    assert (r.plan_backend, r.exec_backend) == direction
    assert 4 <= r.actions <= 8 and len(r.executed_joints[0]) == 7
    g = robot_model(scene).frame_from_joints(np.array(r.executed_joints)).point
    target = scene.object(scene.task.target)
    assert abs(g[-1, 0] - target.pose.x) < abs(g[0, 0] - target.pose.x)
