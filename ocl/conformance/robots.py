"""Robot-dependent conformance checks, parametrised over robot types.

:func:`ocl.conformance.check_backend` runs these for ``robot="planar_gripper"`` (next to the
robot-independent checks: free fall, rest, sliding, randomisation, toppling, meshes) and for
an arm (``robot="panda"``), where they replace the planar gripper's robot checks: state
round trip, replay mid-push, batched rollouts equal the sequential reference, velocity
tracking at the gripper point, observation round trip, the engine's gripper frame against
the robot model's engine-free kinematics, a push moves a box, static-contact events and
blow-up marking. :func:`cross_engine_tracking` compares two engines driving the same
joint-velocity sequence (free space: it says whether the sequence touched the shelf).

Tolerances are data with their reasons (:data:`ROBOT_TOLERANCES`); each robot's tiny scene
and control sequences are in its :class:`RobotCase` (:data:`ROBOT_CASES`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ocl.backend import PhysicsBackend, RolloutBatch, WorldParams, draw_world_params
from ocl.catalog import from_dict, load, to_dict
from ocl.conformance._common import Factory, Tolerance, blow_up_check, obs_diff, roll, tiny_scene
from ocl.engines import backend_class
from ocl.robots import ik, robot_model
from ocl.scene import Scene

ROBOT_TOLERANCES: dict[tuple[str, str], Tolerance] = {
    ("planar_gripper", "gripper_frame"): Tolerance(
        1e-6, "the engines' G and forward axis (MuJoCo: a site; PyBullet: the gripper link's "
              "frame) equal the analytic x, y, yaw kinematics (MuJoCo to 1e-16; PyBullet to "
              "2e-7: its link transforms pass through single-precision quaternions)"),
    ("panda", "gripper_frame"): Tolerance(
        1e-6, "the engines' G and forward axis equal the URDF chain computed in numpy; MuJoCo "
              "agrees to 1e-15, PyBullet to ~1e-8 (it composes the URDF's rpy in single-"
              "precision quaternions)"),
    ("panda", "state_round_trip"): Tolerance(
        0.0, "get_state after set_state must return the same array"),
    ("panda", "replay"): Tolerance(
        0.0, "restore-then-replay of the arm pushing a box reproduces the trajectory"),
    ("panda", "batch_matches_sequential"): Tolerance(
        0.0, "a parallel rollout must equal the sequential reference built on the primitives "
             "(G and axis included)"),
    ("panda", "velocity_tracking"): Tolerance(
        2e-3, "G follows the forward kinematics of the integrated joint-velocity command "
              "within 2 mm in free space (measured: < 0.1 mm in both engines) when "
              "consecutive controls differ by at most ~0.5 rad/s; larger steps saturate the "
              "URDF's 12 N m wrist motors on its 0.1 kg m² links"),
    ("panda", "observation_round_trip"): Tolerance(
        1e-6, "set_from_observation then observe returns the observation (arm joints, "
              "velocities, objects)"),
    ("panda", "push_moves_box"): Tolerance(
        0.01, "a box in front of the hand moves by more than 1 cm when the arm reaches through it"),
}
"""Tolerances of the robot checks, per ``(robot type, check)``, with their reasons."""

CROSS_ENGINE_TRACKING = Tolerance(
    2e-3, "two engines driving the same joint-velocity sequence in free space keep G within "
          "2 mm of each other (measured on the Panda: 0.03 mm for the conformance sequence, "
          "at most 0.6 mm for random 5-step sequences within +-0.5 rad/s that stay in free "
          "space; sequences that touch the shelf part by centimetres — contact models "
          "differ — and steps much beyond 0.5 rad/s saturate the 12 N m wrist motors, "
          "where the engines part by millimetres)")


# ------------------------------------------------------------------------------ robot cases


@dataclass(frozen=True)
class RobotCase:
    """A robot type's tiny scenes and control sequences for the checks.

    ``scene(objects, initial)`` builds a small shelf scene with this robot; ``free`` (T, m)
    is a joint-velocity sequence that stays in free space from the initial joints; ``push``
    is where to put a box the robot reaches through; ``wall`` a point inside a static
    obstacle (for the Panda: under the shelf surface) to drive the gripper into.
    """

    robot: str
    scene: Callable[..., Scene]
    free: np.ndarray
    push: tuple[float, float]
    wall: tuple[float, float, float]
    push_steps: int = 5


def _planar_scene(objects: list[dict[str, Any]] | None = None,
                  initial: Sequence[float] | None = None) -> Scene:
    return tiny_scene(objects, initial=tuple(initial) if initial is not None else
                      (-0.12, 0.0, 0.0))


def _panda_scene(objects: list[dict[str, Any]] | None = None,
                 initial: Sequence[float] | None = None) -> Scene:
    """The shipped ``panda_shelf`` scene's robot and shelf with the given objects."""
    d = to_dict(load("panda_shelf"))
    objects = objects if objects is not None else [
        {"name": "box", "shape": "box", "half_extents": [0.03, 0.03, 0.04],
         "pose": [0.35, 0.28, 0.0], "mass": 0.6, "friction": 0.3}]
    robot = dict(d["robot"])
    if initial is not None:
        robot["initial"] = list(initial)
    return from_dict({"name": "conformance_panda", "robot": robot, "static": d["static"],
                      "objects": objects, "task": {**d["task"], "target": objects[0]["name"]}},
                     source="<conformance scene>")


ROBOT_CASES: dict[str, RobotCase] = {
    "planar_gripper": RobotCase(
        "planar_gripper", _planar_scene,
        np.array([[0.2, 0.1, 0.8], [0.2, -0.1, -0.4], [0.1, 0.0, 0.0]]),
        (0.15, 0.0), (0.2, 0.32, 0.0)),
    "panda": RobotCase(
        "panda", _panda_scene,
        # Lifts the hand back out of the shelf and swings it about: G moves 7-10 cm, no joint
        # faster than 0.4 rad/s, consecutive controls at most 0.5 rad/s apart.
        np.array([[0.2, -0.4, 0.2, -0.3, 0.3, -0.2, 0.4],
                  [0.3, -0.3, 0.0, -0.4, 0.4, -0.3, 0.3],
                  [-0.1, -0.2, -0.3, 0.1, -0.1, 0.2, -0.1],
                  [-0.3, 0.1, -0.2, 0.3, -0.4, 0.2, -0.3],
                  [0.1, 0.2, 0.2, 0.1, 0.1, -0.2, 0.2]]),
        (0.1, 0.0), (0.1, 0.0, -0.08)),
}


def robot_case(robot: str) -> RobotCase:
    if robot not in ROBOT_CASES:
        raise KeyError(f"no conformance case for robot type {robot!r}; known: "
                       f"{', '.join(ROBOT_CASES)}")
    return ROBOT_CASES[robot]


# ----------------------------------------------------------------------------------- checks



def _reach(be: PhysicsBackend, point: np.ndarray, steps: int) -> np.ndarray:
    """(steps, m) constant joint velocities that bring G to ``point`` (an arm's
    inverse kinematics on ``be``), within the velocity bounds."""
    scene = be.scene
    model: Any = robot_model(scene)
    obs = be.observe()
    here = be.gripper_kinematics(obs.joints)
    rot = model.approach_rotation(here.point, point, here.rotation)
    goal = ik.solve(be.gripper_kinematics, obs.joints, point, rot, model.lower,
                    model.upper).joints
    u = (goal - obs.joints) / (steps * scene.task.dt)
    u = np.clip(u, scene.robot.velocity_lower, scene.robot.velocity_upper)
    return np.tile(u, (steps, 1))


def _push_scene(case: RobotCase) -> Scene:
    x, y = case.push
    # 10 cm wide across the approach: wider than the Panda's 7.6 cm finger gap, so the
    # fingers meet it rather than passing around it.
    return case.scene([{"name": "box", "shape": "box", "half_extents": [0.03, 0.05, 0.04],
                        "pose": [x, y, 0.0], "mass": 0.6, "friction": 0.3}])


def _box_point(scene: Scene) -> np.ndarray:
    """A point 8 cm beyond the box's centre along x: reaching for it pushes the box."""
    o = scene.objects[0]
    return np.array([o.pose.x + 0.08, o.pose.y, scene.resting_z(o)])


def check_gripper_frame(make: Factory, case: RobotCase) -> tuple[float, str]:
    """The observation's G and axis against :meth:`RobotModel.frame_from_joints` at random
    joint values within the robot's joint limits (or near the start for the planar one)."""
    scene = case.scene()
    model = robot_model(scene)
    rng = np.random.default_rng(3)
    worst = 0.0
    with make(scene) as be:
        obs = be.observe()
        q0 = np.asarray(obs.joints)
        q: np.ndarray
        for _ in range(5):
            if scene.robot.is_arm:
                q = np.asarray(rng.uniform(model.lower, model.upper))  # type: ignore[attr-defined]
            else:
                q = q0 + rng.uniform([-0.05, -0.05, -math.pi], [0.05, 0.05, math.pi])
            be.set_from_observation(obs.replace(joints=q, gripper_point=None,
                                                gripper_axis=None))
            got = be.observe()
            want = model.frame_from_joints(got.joints)
            worst = max(worst, float(np.max(np.abs(got.gripper_point - want.point))),
                        float(np.max(np.abs(got.gripper_axis - want.axis))))
    return worst, "5 random joint configurations"


def check_robot_state_round_trip(make: Factory, case: RobotCase) -> tuple[float, str]:
    with make(case.scene()) as be:
        be.step(case.free[0])
        s = be.get_state()
        be.step(case.free[1])
        be.set_state(s)
        return float(np.max(np.abs(be.get_state() - s))), f"state of {s.size} floats"


def check_robot_replay(make: Factory, case: RobotCase) -> tuple[float, str]:
    scene = _push_scene(case)
    with make(scene) as be:
        u = _reach(be, _box_point(scene), case.push_steps)
        be.step(u[0])
        be.step(u[1])  # the hand reaches the box: contacts are live
        s = be.get_state()
        be.set_state(s)
        first = roll(be, u[2:])
        be.set_state(s)
        second = roll(be, u[2:])
        moved = float(np.linalg.norm(first[-1].positions[0] - first[0].positions[0]))
        return (max(obs_diff(a, b) for a, b in zip(first, second, strict=True)),
                f"mid-push, the box moved {moved:.3f} m")


def check_robot_batch_matches_sequential(make: Factory, case: RobotCase) -> tuple[float, str]:
    scene = _push_scene(case)
    with make(scene, workers=2) as be:
        rng = np.random.default_rng(7)
        worlds = (WorldParams.nominal(scene), *draw_world_params(scene, rng, 2))
        b = 4
        s0 = be.get_state()
        base = _reach(be, _box_point(scene), 3)
        controls = np.clip(base[None] + rng.normal(0.0, 0.05, size=(b, *base.shape)),
                           scene.robot.velocity_lower, scene.robot.velocity_upper)
        batch = RolloutBatch(worlds, np.arange(b) % len(worlds), np.tile(s0, (b, 1)), controls)
        fast = be.rollout(batch)
        slow = PhysicsBackend._rollout(be, batch)
        diff = obs_diff(fast.observations, slow.observations)
        if not np.array_equal(fast.static_contact, slow.static_contact) or not np.array_equal(
                fast.blown_up, slow.blown_up):
            diff = math.inf
        return diff, f"{b} pushes over {len(worlds)} worlds"


def check_robot_velocity_tracking(make: Factory, case: RobotCase) -> tuple[float, str]:
    """Distance (m) from the observed G to G at the integrated command, after ``free``."""
    scene = case.scene()
    model = robot_model(scene)
    with make(scene) as be:
        q0 = be.observe().joints
        obs = roll(be, case.free)
        q = q0 + np.cumsum(case.free, axis=0) * scene.task.dt
        want = model.frame_from_joints(q).point
        got = np.array([o.gripper_point for o in obs[1:]])
        err = np.linalg.norm(got - want, axis=1)
        return float(err.max()), f"G errors (mm) {np.round(1000 * err, 3).tolist()}"


def check_robot_observation_round_trip(make: Factory, case: RobotCase) -> tuple[float, str]:
    scene = case.scene()
    with make(scene) as be:
        obs = be.observe()
        lin, ang, pos = (obs.linear_velocities.copy(), obs.angular_velocities.copy(),
                         obs.positions.copy())
        lin[0], ang[0] = [0.1, -0.05, 0.0], [0.0, 0.0, 0.7]
        pos[0, :2] += [0.01, -0.02]
        q = np.asarray(obs.joints) + 0.05
        want = obs.replace(joints=q, joint_velocities=case.free[0], positions=pos,
                           linear_velocities=lin, angular_velocities=ang, gripper_point=None,
                           gripper_axis=None)
        be.set_from_observation(want)
        return obs_diff(be.observe(), want), "pose, velocities and joints"


MEASURED: dict[str, Callable[[Factory, RobotCase], tuple[float, str]]] = {
    "state_round_trip": check_robot_state_round_trip,
    "replay": check_robot_replay,
    "batch_matches_sequential": check_robot_batch_matches_sequential,
    "velocity_tracking": check_robot_velocity_tracking,
    "observation_round_trip": check_robot_observation_round_trip,
}
"""Arm versions of the planar gripper's measured robot checks (pass: measured <= tolerance)."""


def boolean_checks(make: Factory, case: RobotCase) -> dict[str, tuple[bool, str]]:
    """Yes/no robot checks of an arm: a push moves a box, static contact fires when the
    gripper is driven into a wall and not in free space, blown-up rollouts are marked."""
    out: dict[str, tuple[bool, str]] = {}
    scene = _push_scene(case)
    with make(scene) as be:
        p0 = be.observe().positions[0]
        roll(be, _reach(be, _box_point(scene), case.push_steps))
        moved = float(np.linalg.norm(be.observe().positions[0] - p0))
        tol = ROBOT_TOLERANCES[(case.robot, "push_moves_box")].value
        out["push_moves_box"] = (moved > tol, f"box moved {moved:.3f} m")
    with make(case.scene()) as be:
        hits = [be.step(u).static_contact for u in _reach(be, np.array(case.wall), 6)]
        out["static_contact_event"] = (any(hits), f"driven into the wall: contact per step "
                                                  f"{hits}")
    with make(case.scene()) as be:
        hits = [be.step(u).static_contact for u in case.free]
        out["no_false_static_contact"] = (not any(hits), f"free-space motion: contact per "
                                                         f"step {hits}")
    with make(case.scene()) as be:
        out["blow_up_marked"] = blow_up_check(be)
    return out


# ------------------------------------------------------------------------- cross-engine


@dataclass(frozen=True, eq=False)
class Tracking:
    """Two engines driving one joint-velocity sequence from the same initial state.

    distance: (T,) m between their gripper points after each control; gripper_points:
    (2, T, 3) per engine; static_contact: (2, T) bool per engine and step (a sequence that
    touches the shelf is not a free-space comparison: contact physics differ by design).
    """

    backends: tuple[str, str]
    distance: np.ndarray
    gripper_points: np.ndarray
    static_contact: np.ndarray

    @property
    def free_space(self) -> bool:
        return not bool(self.static_contact.any())

    @property
    def max_distance(self) -> float:
        return float(self.distance.max())


def cross_engine_tracking(controls: np.ndarray | None = None, *, robot: str = "panda",
                          scene: Scene | None = None,
                          backends: Sequence[str] = ("mujoco", "pybullet")) -> Tracking:
    """Drive ``controls`` (T, m) (default: the robot case's free-space sequence) in two
    engines from the scene's initial state (default: the robot case's tiny scene) and
    compare their gripper points; see :class:`Tracking`."""
    case = robot_case(robot)
    scene = scene if scene is not None else case.scene()
    controls = case.free if controls is None else np.asarray(controls, dtype=float)
    if len(backends) != 2:
        raise ValueError(f"cross_engine_tracking compares two backends, got {list(backends)}")
    paths, contact = [], []
    for name in backends:
        with backend_class(name)(scene) as be:
            hits, points = [], []
            for u in controls:
                hits.append(be.step(u).static_contact)
                points.append(be.observe().gripper_point)
            paths.append(np.array(points))
            contact.append(hits)
    g = np.stack(paths)
    return Tracking((backends[0], backends[1]), np.linalg.norm(g[0] - g[1], axis=-1), g,
                    np.array(contact, dtype=bool))


def run_robot_checks(make: Factory, robot: str, *, arm_checks: bool
                     ) -> list[tuple[str, bool, float, float, str]]:
    """``(name, passed, measured, tolerance, detail)`` of every robot check for ``robot``:
    the gripper frame always, the arm versions of the robot checks when ``arm_checks``."""
    case = robot_case(robot)
    out = []
    measured = {"gripper_frame": check_gripper_frame, **(MEASURED if arm_checks else {})}
    for check, fn in measured.items():
        tol = ROBOT_TOLERANCES[(robot, check)]
        try:
            value, detail = fn(make, case)
            out.append((check, value <= tol.value, value, tol.value, detail))
        except Exception as e:  # a crashing check is a failed check, reported as such
            out.append((check, False, math.inf, tol.value, f"raised {type(e).__name__}: {e}"))
    if arm_checks:
        try:
            for check, (ok, detail) in boolean_checks(make, case).items():
                out.append((check, ok, float(ok), 1.0, detail))
        except Exception as e:
            out.append(("events", False, math.inf, 1.0, f"raised {type(e).__name__}: {e}"))
    return out
