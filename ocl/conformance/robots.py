"""Robot-dependent conformance checks, for any robot type, from the type's own case.

:func:`ocl.conformance.check_backend` runs the gripper-frame check for the planar gripper
next to the robot-independent checks (free fall, rest, sliding, randomisation, toppling,
meshes, which its tiny scenes carry), and for ``robot=NAME`` the robot checks of that type:
state round trip, replay mid-push, batched rollouts equal the sequential reference, velocity
tracking at the gripper point, observation round trip, the engine's gripper frame against
the robot model's engine-free kinematics, a push moves a box, static-contact events and
blow-up marking. :func:`cross_engine_tracking` compares two engines driving the same
joint-velocity sequence (free space: it says whether the sequence touched the shelf).

Each robot type brings its own tiny scene and control sequences
(:class:`~ocl.robots.base.ConformanceCase`, the type's ``conformance``): nothing here
names a robot. Tolerances are data with their reasons (:data:`ROBOT_TOLERANCES`; a case
may hold its robot to another value, with its own reason).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ocl.backend import PhysicsBackend, RolloutBatch, WorldParams, draw_world_params
from ocl.catalog import from_dict, load, to_dict
from ocl.conformance._common import Factory, Tolerance, blow_up_check, obs_diff, roll
from ocl.engines import backend_class
from ocl.robots import robot_model, robot_type
from ocl.robots.base import ConformanceCase
from ocl.scene import Scene

ROBOT_TOLERANCES: dict[str, Tolerance] = {
    "gripper_frame": Tolerance(
        1e-6, "the engine's G and forward axis equal the robot model's engine-free kinematics "
              "(engines compose link transforms in their own precision: PyBullet's pass "
              "through single-precision quaternions)"),
    "state_round_trip": Tolerance(0.0, "get_state after set_state must return the same array"),
    "replay": Tolerance(
        0.0, "restore-then-replay of the robot pushing a box reproduces the trajectory"),
    "batch_matches_sequential": Tolerance(
        0.0, "a parallel rollout must equal the sequential reference built on the primitives "
             "(G and axis included)"),
    "velocity_tracking": Tolerance(
        2e-3, "G follows the forward kinematics of the integrated joint-velocity command "
              "within 2 mm in free space, for the case's gentle sequence"),
    "observation_round_trip": Tolerance(
        1e-6, "set_from_observation then observe returns the observation (joints, "
              "velocities, objects)"),
    "push_moves_box": Tolerance(
        0.01, "a box in front of the gripper moves by more than 1 cm when the robot reaches "
              "through it"),
}
"""Tolerances of the robot checks, by check, with their reasons."""

CROSS_ENGINE_TRACKING = Tolerance(
    2e-3, "two engines driving the same joint-velocity sequence in free space keep G within "
          "2 mm of each other (measured on the Panda: 0.03 mm for the conformance sequence, "
          "at most 0.6 mm for random 5-step sequences within +-0.5 rad/s that stay in free "
          "space; sequences that touch the shelf part by centimetres — contact models "
          "differ — and steps much beyond 0.5 rad/s saturate the 12 N m wrist motors, "
          "where the engines part by millimetres)")


def robot_tolerance(robot: str, check: str) -> Tolerance:
    """The tolerance ``check`` holds robot type ``robot`` to (its case's, if it gives one)."""
    case = robot_type(robot).conformance
    if case is not None and check in case.tolerances:
        return Tolerance(*case.tolerances[check])
    return ROBOT_TOLERANCES[check]


# ------------------------------------------------------------------------------ robot cases


@dataclass(frozen=True)
class RobotCase:
    """A robot type's :class:`~ocl.robots.base.ConformanceCase` with its scenes made:
    :meth:`scene` builds the case's shelf and robot with the given objects (default: one
    box in the back corner, out of the robot's way)."""

    robot: str
    spec: ConformanceCase

    @property
    def free(self) -> np.ndarray:
        return np.array(self.spec.free, dtype=float)

    @property
    def push(self) -> tuple[float, float]:
        return self.spec.push

    @property
    def wall(self) -> tuple[float, float, float]:
        return self.spec.wall

    @property
    def push_steps(self) -> int:
        return self.spec.push_steps

    def scene(self, objects: list[dict[str, Any]] | None = None,
              initial: Sequence[float] | None = None) -> Scene:
        if self.spec.scene is not None:
            d = to_dict(load(self.spec.scene))
            robot, static = dict(d["robot"]), d["static"]
            timing = {k: d["task"][k] for k in ("timestep", "dt", "horizon")}
        else:
            robot = {"type": self.robot}
            if self.spec.initial is not None:
                robot["initial"] = list(self.spec.initial)
            static = {"shelf": {"x_min": 0.0, "depth": 0.4, "width": 0.6}}
            timing = {"timestep": 0.005, "dt": 0.2, "horizon": 5}
        if initial is not None:
            robot["initial"] = list(initial)
        if objects is None:
            shelf = static["shelf"]
            x_max = shelf.get("x_min", 0.0) + shelf["depth"]
            y_max = shelf.get("y_center", 0.0) + shelf["width"] / 2
            objects = [{"name": "box", "shape": "box", "half_extents": [0.03, 0.03, 0.04],
                        "pose": [x_max - 0.07, y_max - 0.07, 0.0], "mass": 0.6,
                        "friction": 0.3}]
        return from_dict({"name": f"conformance_{self.robot}", "robot": robot,
                          "static": static, "objects": objects,
                          "task": {"type": "reach", "target": objects[0]["name"], **timing}},
                         source="<conformance scene>")


def robot_case(robot: str) -> RobotCase:
    """The conformance case of robot type ``robot``; a KeyError if it gives none."""
    spec = robot_type(robot).conformance
    if spec is None:
        raise KeyError(f"robot type {robot!r} gives no conformance case (its RobotType's "
                       f"conformance)")
    return RobotCase(robot, spec)


# ----------------------------------------------------------------------------------- checks


def _reach(be: PhysicsBackend, point: np.ndarray, steps: int) -> np.ndarray:
    """(steps, m) the robot model's approach to ``point`` from where it stands: constant
    joint velocities within the velocity bounds (an arm's inverse kinematics on ``be``)."""
    return robot_model(be.scene).approach_candidate(be, be.observe(), np.asarray(point),
                                                    steps)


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
    joint values within the robot's joint limits (or the case's span around its start)."""
    scene = case.scene()
    model = robot_model(scene)
    kind = robot_type(case.robot)
    rng = np.random.default_rng(3)
    worst = 0.0
    with make(scene) as be:
        obs = be.observe()
        q0 = np.asarray(obs.joints)
        if case.spec.frame_span is not None:
            lo, hi = q0 + case.spec.frame_span[0], q0 + case.spec.frame_span[1]
        elif kind.position_lower is not None and kind.position_upper is not None:
            lo, hi = np.array(kind.position_lower), np.array(kind.position_upper)
        else:
            raise ValueError(f"robot type {case.robot!r} has no joint limits: its case needs "
                             f"a frame_span")
        for _ in range(5):
            q = np.asarray(rng.uniform(lo, hi))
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
"""The measured robot checks (pass: measured <= tolerance)."""


def boolean_checks(make: Factory, case: RobotCase) -> dict[str, tuple[bool, str]]:
    """Yes/no robot checks: a push moves a box, static contact fires when the gripper is
    driven into a wall and not in free space, blown-up rollouts are marked."""
    out: dict[str, tuple[bool, str]] = {}
    scene = _push_scene(case)
    with make(scene) as be:
        p0 = be.observe().positions[0]
        roll(be, _reach(be, _box_point(scene), case.push_steps))
        moved = float(np.linalg.norm(be.observe().positions[0] - p0))
        tol = robot_tolerance(case.robot, "push_moves_box").value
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


def cross_engine_tracking(controls: np.ndarray | None = None, *, robot: str,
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


def run_robot_checks(make: Factory, robot: str, *, every: bool
                     ) -> list[tuple[str, bool, float, float, str]]:
    """``(name, passed, measured, tolerance, detail)`` of the robot checks for ``robot``:
    the gripper frame always, every other robot check when ``every``."""
    case = robot_case(robot)
    out = []
    measured = {"gripper_frame": check_gripper_frame, **(MEASURED if every else {})}
    for check, fn in measured.items():
        tol = robot_tolerance(robot, check)
        try:
            value, detail = fn(make, case)
            out.append((check, value <= tol.value, value, tol.value, detail))
        except Exception as e:  # a crashing check is a failed check, reported as such
            out.append((check, False, math.inf, tol.value, f"raised {type(e).__name__}: {e}"))
    if every:
        try:
            for check, (ok, detail) in boolean_checks(make, case).items():
                out.append((check, ok, float(ok), 1.0, detail))
        except Exception as e:
            out.append(("events", False, math.inf, 1.0, f"raised {type(e).__name__}: {e}"))
    return out
