"""Robot-independent conformance checks on primitives: state, replay, batches, physics.

A third-party engine author runs ``check_backend(MyBackend)`` (or ``check_backend("name")``)
and gets a :class:`Report` of every check with the value it measured and the tolerance it
was held to. OCL's own test suite runs the same checks, parametrised over every registered
backend (``tests/test_conformance.py``).

Tolerances are data, each with its reason. Where an engine is intentionally less exact than
another (PyBullet cannot restore contact caches bit for bit), the difference is written in
:data:`ENGINE_TOLERANCES` with the measured value, not hidden in a skip.
"""


from __future__ import annotations

import math

import numpy as np

from ocl.backend import Observation, PhysicsBackend, RolloutBatch, draw_world_params
from ocl.conformance._common import (
    Check,
    Factory,
    Tolerance,
    batch_vs_sequential,
    blow_up_check,
    obs_diff,
    replay_mid_push,
    roll,
    tiny_scene,
)
from ocl.geometry import yaw_quaternion
from ocl.scene import Scene
from ocl.tasks.clutter import toppled

G = 9.81

TOLERANCES: dict[str, Tolerance] = {
    "state_round_trip": Tolerance(0.0, "get_state after set_state must return the same array"),
    "replay": Tolerance(0.0, "restore-then-replay must reproduce the trajectory"),
    "batch_matches_sequential": Tolerance(
        0.0, "a parallel rollout must equal the sequential reference built on the primitives"),
    "sleep_replay": Tolerance(0.0, "with bodies at rest sleeping, a state load still "
                                   "determines the replay (every body wakes)"),
    "sleep_batch_matches_sequential": Tolerance(
        0.0, "with bodies at rest sleeping, a parallel rollout still equals the sequential "
             "reference"),
    "free_fall_velocity": Tolerance(
        0.005, "semi-implicit Euler gives v = g t exactly; 0.5% allows the contact solver's "
               "last touch of the released box"),
    "free_fall_position": Tolerance(
        0.01, "drop within 1% of the discrete-time value g h² n(n+1)/2, which exceeds "
              "0.5 g t² by 1/n"),
    "rest": Tolerance(1e-3, "a settled object on the shelf drifts < 1 mm over 2 s"),
    "velocity_tracking": Tolerance(
        2e-3, "the gripper tracks constant joint velocities in free space within 2 mm "
              "(0.002 rad for yaw)"),
    "push_moves_box": Tolerance(0.01, "a box in the gripper's path moves by more than 1 cm"),
    "sliding_distance": Tolerance(
        0.05, "a box sliding from 0.5 m/s stops within 5% of v²/(2 μ g) (elliptic cone / "
              "Coulomb; the 5% covers one contact step of onset and soft contact)"),
    "observation_round_trip": Tolerance(
        1e-6, "set_from_observation then observe returns the observation (velocities "
              "included)"),
}

ENGINE_TOLERANCES: dict[tuple[str, str], Tolerance] = {
    ("pybullet", "rest"): Tolerance(
        1e-3, "PyBullet boxes creep 10-45 µm/s on a flat surface, well inside 1 mm"),
}
"""Engine-specific tolerances, with their reasons. PyBullet replays bit for bit like MuJoCo:
its backend rebuilds the world on every state load, because Bullet's persistent contact
manifolds cannot be restored (measured: reset* calls plus cache clearing drifted 6.6e-3 m
after 3 control steps once another state had been loaded)."""




def _far_box_scene() -> Scene:
    """One box far from the robot's path, for free-space checks."""
    return tiny_scene([{"name": "box", "shape": "box", "half_extents": [0.03, 0.03, 0.04],
                        "pose": [0.35, 0.25, 0.0]}])



def check_state_round_trip(make: Factory) -> tuple[float, str]:
    with make(tiny_scene()) as be:
        be.step([0.3, 0.0, 0.0])
        s = be.get_state()
        be.step([0.0, 0.2, 0.5])
        be.set_state(s)
        return float(np.max(np.abs(be.get_state() - s))), f"state of {s.size} floats"


def check_replay(make: Factory) -> tuple[float, str]:
    """Restore a state mid-push, replay, compare with the first replay from it."""
    with make(tiny_scene()) as be:
        return replay_mid_push(be)[0], "mid-push"


def check_batch_matches_sequential(make: Factory) -> tuple[float, str]:
    with make(tiny_scene(), workers=2) as be:
        diff = batch_vs_sequential(be, 7, 6, [0.1, -0.2, -1.0], [0.5, 0.2, 1.0])
        return diff, "6 rollouts over 3 worlds"


def _sleeping(make: Factory, scene: Scene, **kw: object) -> PhysicsBackend:
    be = make(scene, **kw)
    be.set_sleep(True)
    return be


def check_sleep_replay(make: Factory) -> tuple[float, str]:
    """As :func:`check_replay` with bodies at rest sleeping (:meth:`set_sleep`): a state
    load wakes every body, so the replays still agree (an engine without sleep: the same
    check as ``replay``)."""
    with _sleeping(make, tiny_scene()) as be:
        return replay_mid_push(be)[0], f"mid-push, sleep {'on' if be.sleep else 'unsupported'}"


def check_sleep_batch_matches_sequential(make: Factory) -> tuple[float, str]:
    """With bodies at rest sleeping, 8 pushes into a packed block of 6 boxes: each row of a
    batch equals that row rolled out alone, in a batch of the reverse order, and by the
    sequential reference (an engine that let one row's sleep carry into the next, on a
    shared thread, would fail)."""
    boxes = [{"name": f"b{i}", "shape": "box", "half_extents": [0.025, 0.025, 0.04],
              "pose": [0.10 + 0.0502 * (i % 3), -0.05 + 0.0502 * (i // 3), 0.0],
              "mass": 0.5, "friction": 0.5} for i in range(6)]
    with _sleeping(make, tiny_scene(boxes), workers=2) as be:
        be.settle(0.4)
        s0 = be.get_state()
        rng = np.random.default_rng(1)
        u = rng.uniform([0.0, -0.3, -1.0], [0.6, 0.3, 1.0], size=(8, 3, 3))

        def batch(rows: np.ndarray) -> RolloutBatch:
            return RolloutBatch((be.params,), np.zeros(len(rows), dtype=int),
                                np.tile(s0, (len(rows), 1)), u[rows])

        rows = np.arange(len(u))
        fwd = be.rollout(batch(rows))
        rev = be.rollout(batch(rows[::-1]))
        slow = PhysicsBackend._rollout(be, batch(rows))
        worst = obs_diff(fwd.observations, slow.observations)
        for i in rows:
            one = be.rollout(batch(rows[i:i + 1])).observations[0]
            worst = max(worst, obs_diff(fwd.observations[i], one),
                        obs_diff(rev.observations[len(u) - 1 - i], one))
        return worst, (f"8 pushes into 6 packed boxes, alone, reversed and sequential, "
                       f"sleep {'on' if be.sleep else 'unsupported'}")


def _dropped_box(make: Factory) -> tuple[PhysicsBackend, Observation, float]:
    scene = _far_box_scene()
    be = make(scene)
    obs = be.observe()
    z0 = float(obs.positions[0, 2]) + 1.0
    pos = obs.positions.copy()
    pos[0, 2] = z0
    be.set_from_observation(obs.replace(positions=pos).at_rest())
    return be, be.observe(), z0


def check_free_fall_velocity(make: Factory) -> tuple[float, str]:
    be, _, _ = _dropped_box(make)
    with be:
        be.step([0, 0, 0])
        be.step([0, 0, 0])
        t = 2 * be.scene.task.dt
        vz = float(be.observe().linear_velocities[0, 2])
        return abs(vz + G * t) / (G * t), f"v_z = {vz:.4f} m/s after {t:g} s"


def check_free_fall_position(make: Factory) -> tuple[float, str]:
    be, _, z0 = _dropped_box(make)
    with be:
        be.step([0, 0, 0])
        be.step([0, 0, 0])
        h, n = be.scene.task.timestep, 2 * be.scene.task.substeps
        expected = G * h * h * n * (n + 1) / 2
        drop = z0 - float(be.observe().positions[0, 2])
        return abs(drop - expected) / expected, f"dropped {drop:.4f} m, expected {expected:.4f}"


def check_rest(make: Factory) -> tuple[float, str]:
    scene = tiny_scene([
        {"name": "box", "shape": "box", "half_extents": [0.03, 0.03, 0.04],
         "pose": [0.2, 0.1, 0.3]},
        {"name": "cyl", "shape": "cylinder", "radius": 0.03, "half_height": 0.05,
         "pose": [0.2, -0.1, 0.0]}])
    with make(scene) as be:
        for _ in range(5):  # settle into the soft contact first (1 s)
            be.step([0, 0, 0])
        p0 = be.observe().positions
        for _ in range(10):
            be.step([0, 0, 0])
        return float(np.max(np.linalg.norm(be.observe().positions - p0, axis=1))), "2 s"


def check_velocity_tracking(make: Factory) -> tuple[float, str]:
    with make(_far_box_scene()) as be:
        q0 = be.observe().joints
        u = np.array([[0.2, 0.1, 0.8], [0.2, -0.1, -0.4], [0.1, 0.0, 0.0]])
        roll(be, u)
        expected = q0 + u.sum(axis=0) * be.scene.task.dt
        err = np.abs(be.observe().joints - expected)
        return float(err.max()), f"joint errors {np.round(err, 5).tolist()}"


def check_push_moves_box(make: Factory) -> tuple[float, str]:
    with make(tiny_scene()) as be:
        p0 = be.observe().positions[0]
        roll(be, np.array([[0.4, 0.0, 0.0]] * 4))
        moved = float(be.observe().positions[0, 0] - p0[0])
        return moved, f"box moved {moved:.3f} m along x"


def _slide(make: Factory, mu: float) -> float:
    scene = tiny_scene([{"name": "box", "shape": "box", "half_extents": [0.03, 0.03, 0.03],
                         "pose": [0.1, 0.0, 0.0], "friction": mu}])
    with make(scene) as be:
        be.step([0, 0, 0])  # settle
        obs = be.observe()
        lin = obs.linear_velocities.copy()
        lin[0, 0] = 0.5
        be.set_from_observation(obs.replace(linear_velocities=lin))
        x0 = float(be.observe().positions[0, 0])
        for _ in range(3):
            be.step([0, 0, 0])
        return float(be.observe().positions[0, 0]) - x0


def check_sliding_distance(make: Factory) -> tuple[float, str]:
    d_lo, d_hi = _slide(make, 0.2), _slide(make, 0.4)
    err = max(abs(d - 0.25 / (2 * mu * G)) / (0.25 / (2 * mu * G))
              for d, mu in ((d_lo, 0.2), (d_hi, 0.4)))
    if not d_lo > d_hi:
        err = math.inf  # higher friction must shorten the slide
    return err, f"slid {d_lo:.4f} m at mu=0.2, {d_hi:.4f} m at mu=0.4"


def check_observation_round_trip(make: Factory) -> tuple[float, str]:
    with make(tiny_scene()) as be:
        obs = be.observe()
        lin = obs.linear_velocities.copy()
        ang = obs.angular_velocities.copy()
        lin[0] = [0.1, -0.05, 0.0]
        ang[0] = [0.0, 0.0, 0.7]
        pos = obs.positions.copy()
        pos[0, :2] += [0.01, -0.02]
        yaw = 0.4
        quat = obs.quaternions.copy()
        quat[0] = yaw_quaternion(yaw)
        want = Observation(np.array([-0.1, 0.05, 0.3]), np.array([0.1, 0.0, -0.2]), pos, quat,
                           lin, ang)
        be.set_from_observation(want)
        return obs_diff(be.observe(), want), "pose, velocities and joints"


CHECKS: dict[str, Check] = {
    "state_round_trip": check_state_round_trip,
    "replay": check_replay,
    "batch_matches_sequential": check_batch_matches_sequential,
    "sleep_replay": check_sleep_replay,
    "sleep_batch_matches_sequential": check_sleep_batch_matches_sequential,
    "free_fall_velocity": check_free_fall_velocity,
    "free_fall_position": check_free_fall_position,
    "rest": check_rest,
    "velocity_tracking": check_velocity_tracking,
    "sliding_distance": check_sliding_distance,
    "observation_round_trip": check_observation_round_trip,
}
"""Checks that measure a deviation: pass when ``measured <= tolerance``."""




def boolean_checks(make: Factory) -> dict[str, tuple[bool, str]]:
    """Checks with a yes/no outcome: events, randomisation, the push."""
    out: dict[str, tuple[bool, str]] = {}
    moved, detail = check_push_moves_box(make)
    out["push_moves_box"] = (moved > TOLERANCES["push_moves_box"].value, detail)

    scene = tiny_scene()
    a = draw_world_params(scene, np.random.default_rng(3), 2)
    b = draw_world_params(scene, np.random.default_rng(3), 2)
    with make(scene, a[0]) as w0, make(scene, a[1]) as w1:
        z0 = float(w0.observe().positions[0, 2])
        z1 = float(w1.observe().positions[0, 2])
        want0 = scene.resting_z(scene.objects[0], a[0].size_scale[0])
        same = a == b
        out["randomisation"] = (
            same and a[0] != a[1] and abs(z0 - want0) < 1e-3 and abs(z0 - z1) > 1e-5,
            f"same seed same worlds: {same}; resting z {z0:.4f} vs {z1:.4f} m")

    wall = tiny_scene(initial=(0.2, 0.15, 0.0))  # gripper inside the shelf, near the left wall
    with make(wall) as be:
        hits = [be.step([0.0, 0.5, 0.0]).static_contact for _ in range(3)]
        out["static_contact_event"] = (any(hits), f"contact per step {hits}")
    with make(tiny_scene()) as be:
        hits = [be.step([0.05, 0.0, 0.0]).static_contact for _ in range(2)]
        out["no_false_static_contact"] = (not any(hits), f"contact per step {hits}")

    # A pole released tilted 20° on its edge falls over under gravity: the toppling rule
    # must see it (a pushed pole's fate is a bifurcation the engines disagree on).
    tall = tiny_scene([{"name": "pole", "shape": "box", "half_extents": [0.015, 0.015, 0.1],
                        "pose": [0.25, 0.0, 0.0], "friction": 0.9}])
    with make(tall) as be:
        th = math.radians(20)
        obs = be.observe()
        pos = obs.positions.copy()
        pos[0, 2] = tall.shelf.surface_z + 0.1 * math.cos(th) + 0.015 * math.sin(th) + 1e-3
        quat = np.array([[math.cos(th / 2), 0.0, math.sin(th / 2), 0.0]])
        be.set_from_observation(obs.replace(positions=pos, quaternions=quat))
        for _ in range(5):
            be.step([0.0, 0.0, 0.0])
        top = bool(toppled(be.observe().quaternions, np.array(tall.movable_mask),
                           tall.task.topple_angle)[0])
        out["topple_event"] = (top, "a pole released at 20° tilt falls over")

    with make(tiny_scene()) as be:
        out["blow_up_marked"] = blow_up_check(be)
    return out


