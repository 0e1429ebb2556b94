"""The backend conformance suite: one set of checks for every physics engine.

A third-party engine author runs ``check_backend(MyBackend)`` (or ``check_backend("name")``)
and gets a :class:`Report` of every check with the value it measured and the tolerance it
was held to. OCL's own test suite runs the same checks, parametrised over every registered
backend (``tests/test_conformance.py``).

Tolerances are data, each with its reason. Where an engine is intentionally less exact than
another (PyBullet cannot restore contact caches bit for bit), the difference is written in
:data:`ENGINE_TOLERANCES` with the measured value, not hidden in a skip.
"""

from __future__ import annotations

import contextlib
import math
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ocl.backend import (
    Observation,
    PhysicsBackend,
    RolloutBatch,
    WorldParams,
    backend_class,
    draw_world_params,
)
from ocl.conformance_mesh import l_block_object
from ocl.events import toppled
from ocl.scene import Scene, from_dict

G = 9.81


@dataclass(frozen=True)
class Tolerance:
    value: float
    reason: str


TOLERANCES: dict[str, Tolerance] = {
    "state_round_trip": Tolerance(0.0, "get_state after set_state must return the same array"),
    "replay": Tolerance(0.0, "restore-then-replay must reproduce the trajectory"),
    "batch_matches_sequential": Tolerance(
        0.0, "a parallel rollout must equal the sequential reference built on the primitives"),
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
    "mesh_replay": Tolerance(
        0.0, "restore-then-replay of a push on a two-part compound mesh reproduces the "
             "trajectory, as for primitives"),
    "mesh_batch_matches_sequential": Tolerance(
        0.0, "parallel rollouts of a compound mesh in randomised worlds (mass, friction, "
             "size scale) equal the sequential reference"),
    "mesh_rest": Tolerance(
        1e-3, "a settled compound mesh (flat bottom, two convex parts) drifts < 1 mm over 2 s"),
    "mesh_resting_height": Tolerance(
        5e-4, "a settled mesh's body frame rests half_height above the shelf within the "
              "soft contact's sink (< 0.1 mm in MuJoCo)"),
    "mesh_principal_frame": Tolerance(
        2e-3, "a mesh whose inertia is not diagonal in its body frame (an L block, principal "
              "axes at 45°) reports its body frame's orientation: at rest it keeps its scene "
              "yaw and stays upright (soft contact and creep turn it < 1e-3 rad in 3 s; a "
              "principal-frame mix-up shows as 0.79 rad)"),
}

ENGINE_TOLERANCES: dict[tuple[str, str], Tolerance] = {
    ("pybullet", "rest"): Tolerance(
        1e-3, "PyBullet boxes creep 10-45 µm/s on a flat surface (ENGINE_NOTES), well inside 1 mm"),
    ("pybullet", "mesh_replay"): Tolerance(
        0.0, "exact like primitives because the backend rebuilds the world from the state on "
             "every load; Bullet's own saveState/restoreState does not replay compounds "
             "(bullet3#4387; measured on the L block: 1e-4 m and 5e-3 rad/s apart after 0.2 s, "
             "a box 2.5e-10)"),
    ("pybullet", "mesh_resting_height"): Tolerance(
        1.2e-3, "Bullet pads every convex hull with its 1 mm collision margin (outside the "
                "hull, unlike boxes), and changeDynamics cannot change a compound's children's "
                "margins: a mesh rests 1.0 mm high (measured on 30 pybullet_data meshes)"),
}
"""Engine-specific tolerances, with their reasons. PyBullet replays bit for bit like MuJoCo:
its backend rebuilds the world on every state load, because Bullet's persistent contact
manifolds cannot be restored (measured: reset* calls plus cache clearing drifted 6.6e-3 m
after 3 control steps once another state had been loaded)."""


def tolerance(backend: str, check: str) -> Tolerance:
    """The tolerance ``check`` holds ``backend`` to (an engine-specific one if written)."""
    return ENGINE_TOLERANCES.get((backend, check), TOLERANCES[check])


@dataclass(frozen=True)
class CheckResult:
    name: str
    passed: bool
    measured: float
    tolerance: float
    detail: str


@dataclass(frozen=True)
class Report:
    backend: str
    results: tuple[CheckResult, ...] = field(default_factory=tuple)
    robot: str = "planar_gripper"

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.results)

    def __str__(self) -> str:
        lines = [f"conformance of backend {self.backend!r} ({self.robot}): "
                 f"{sum(r.passed for r in self.results)}/{len(self.results)} passed"]
        for r in self.results:
            mark = "ok  " if r.passed else "FAIL"
            lines.append(f"  {mark} {r.name:<26} measured {r.measured:.3g} "
                         f"(tolerance {r.tolerance:.3g}) {r.detail}")
        return "\n".join(lines)


# ----------------------------------------------------------------------------- tiny scenes


def tiny_scene(objects: list[dict[str, Any]] | None = None, *, initial=(-0.12, 0.0, 0.0),
               **task: Any) -> Scene:
    """A small shelf (0.4 x 0.6 m, walls) for checks; ``objects`` as in a scene file."""
    objects = objects if objects is not None else [
        {"name": "box", "shape": "box", "half_extents": [0.03, 0.03, 0.04],
         "pose": [0.15, 0.0, 0.0], "mass": 0.6, "friction": 0.3}]
    return from_dict({
        "name": "conformance",
        "robot": {"initial": list(initial)},
        "static": {"shelf": {"x_min": 0.0, "depth": 0.4, "width": 0.6}},
        "objects": objects,
        "target": objects[0]["name"],
        "task": {"timestep": 0.005, "dt": 0.2, "horizon": 5, **task},
    }, source="<conformance scene>")


def _far_box_scene() -> Scene:
    """One box far from the robot's path, for free-space checks."""
    return tiny_scene([{"name": "box", "shape": "box", "half_extents": [0.03, 0.03, 0.04],
                        "pose": [0.35, 0.25, 0.0]}])


# ----------------------------------------------------------------------------------- checks

Factory = Callable[..., PhysicsBackend]
Check = Callable[[Factory], tuple[float, str]]


def _roll(be: PhysicsBackend, controls: np.ndarray) -> list[Observation]:
    out = [be.observe()]
    for u in controls:
        be.step(u)
        out.append(be.observe())
    return out


def _obs_diff(a: Observation, b: Observation) -> float:
    """Largest absolute difference over every field both carry (G and axis included)."""
    fa, fb = a.fields(), b.fields()
    return max(float(np.max(np.abs(fa[f] - fb[f]))) if fa[f].size else 0.0
               for f in fa if f in fb)


def check_state_round_trip(make: Factory) -> tuple[float, str]:
    with make(tiny_scene()) as be:
        be.step([0.3, 0.0, 0.0])
        s = be.get_state()
        be.step([0.0, 0.2, 0.5])
        be.set_state(s)
        return float(np.max(np.abs(be.get_state() - s))), f"state of {s.size} floats"


def replay_mid_push(be: PhysicsBackend) -> tuple[float, list[Observation]]:
    """Push for one step (contacts live), save the state, replay 3 steps from it twice:
    the largest difference between the replays, and the first replay."""
    be.step([0.4, 0.0, 0.0])
    s = be.get_state()
    u = np.array([[0.4, 0.05, 0.2]] * 3)
    be.set_state(s)
    first = _roll(be, u)
    be.set_state(s)
    second = _roll(be, u)
    return max(_obs_diff(a, b) for a, b in zip(first, second, strict=True)), first


def check_replay(make: Factory) -> tuple[float, str]:
    """Restore a state mid-push, replay, compare with the first replay from it."""
    with make(tiny_scene()) as be:
        return replay_mid_push(be)[0], "mid-push"


def batch_vs_sequential(be: PhysicsBackend, seed: int, b: int, lower: list[float],
                        upper: list[float], *, contacts: bool = True) -> float:
    """Largest difference between ``be``'s parallel rollout of ``b`` random control
    sequences over 3 worlds and the sequential reference; inf if their events differ."""
    rng = np.random.default_rng(seed)
    worlds = (WorldParams.nominal(be.scene), *draw_world_params(be.scene, rng, 2))
    s0 = be.get_state()
    controls = rng.uniform(lower, upper, size=(b, 3, len(lower)))
    batch = RolloutBatch(worlds, np.arange(b) % len(worlds), np.tile(s0, (b, 1)), controls)
    fast = be.rollout(batch)
    slow = PhysicsBackend._rollout(be, batch)
    same = np.array_equal(fast.blown_up, slow.blown_up) and (
        not contacts or np.array_equal(fast.static_contact, slow.static_contact))
    return _obs_diff(fast.observations, slow.observations) if same else math.inf


def check_batch_matches_sequential(make: Factory) -> tuple[float, str]:
    with make(tiny_scene(), workers=2) as be:
        diff = batch_vs_sequential(be, 7, 6, [0.1, -0.2, -1.0], [0.5, 0.2, 1.0])
        return diff, "6 rollouts over 3 worlds"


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
        _roll(be, u)
        expected = q0 + u.sum(axis=0) * be.scene.task.dt
        err = np.abs(be.observe().joints - expected)
        return float(err.max()), f"joint errors {np.round(err, 5).tolist()}"


def check_push_moves_box(make: Factory) -> tuple[float, str]:
    with make(tiny_scene()) as be:
        p0 = be.observe().positions[0]
        _roll(be, np.array([[0.4, 0.0, 0.0]] * 4))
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
        quat[0] = [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
        want = Observation(np.array([-0.1, 0.05, 0.3]), np.array([0.1, 0.0, -0.2]), pos, quat,
                           lin, ang)
        be.set_from_observation(want)
        return _obs_diff(be.observe(), want), "pose, velocities and joints"


# ---------------------------------------------------------------------------- mesh checks


@contextlib.contextmanager
def _mesh_scene(yaw: float = 0.0) -> Iterator[Scene]:
    """A tiny scene with the L block (a two-part compound mesh whose inertia is not diagonal
    in its body frame, :mod:`ocl.conformance_mesh`) in front of the gripper, and a box."""
    with tempfile.TemporaryDirectory(prefix="ocl-conformance-") as folder:
        yield tiny_scene([
            l_block_object(folder, pose=(0.15, 0.0, yaw), mass=0.6, friction=0.3),
            {"name": "box", "shape": "box", "half_extents": [0.03, 0.03, 0.04],
             "pose": [0.3, -0.15, 0.0]}])


def check_mesh_replay(make: Factory) -> tuple[float, str]:
    """As :func:`check_replay`, with the gripper pushing the compound mesh."""
    with _mesh_scene() as scene, make(scene) as be:
        diff, first = replay_mid_push(be)
        moved = float(np.linalg.norm(first[-1].positions[0] - first[0].positions[0]))
        return diff, f"mid-push, the block moved {moved:.3f} m"


def check_mesh_batch_matches_sequential(make: Factory) -> tuple[float, str]:
    with _mesh_scene() as scene, make(scene, workers=2) as be:
        diff = batch_vs_sequential(be, 11, 4, [0.2, -0.1, -0.5], [0.5, 0.1, 0.5],
                                   contacts=False)
        return diff, "4 pushes of the block over 3 worlds (sizes scaled)"


def _settled_mesh(make: Factory, yaw: float = 0.0) -> tuple[Scene, Observation, Observation]:
    """The mesh scene's observations after 1 s of settling and 2 s more."""
    with _mesh_scene(yaw) as scene, make(scene) as be:
        for _ in range(5):
            be.step([0, 0, 0])
        settled = be.observe()
        for _ in range(10):
            be.step([0, 0, 0])
        return scene, settled, be.observe()


def check_mesh_rest(make: Factory) -> tuple[float, str]:
    _, a, b = _settled_mesh(make)
    return float(np.linalg.norm(b.positions[0] - a.positions[0])), "2 s, L block"


def check_mesh_resting_height(make: Factory) -> tuple[float, str]:
    scene, a, _ = _settled_mesh(make)
    want = scene.resting_z(scene.objects[0])
    z = float(a.positions[0, 2])
    return abs(z - want), f"body frame at z = {z:.5f} m, half_height says {want:.5f} m"


def check_mesh_principal_frame(make: Factory) -> tuple[float, str]:
    yaw = 0.3
    _, _, b = _settled_mesh(make, yaw)
    q = b.quaternions[0]
    got = math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2))
    tilt = 2 * math.asin(min(1.0, math.hypot(q[1], q[2])))
    err = max(abs(got - yaw), tilt)
    return err, f"yaw {got:.6f} rad (scene {yaw}), tilt {tilt:.2e} rad after 3 s"


SIMPLE_CHECKS: dict[str, Check] = {
    "state_round_trip": check_state_round_trip,
    "replay": check_replay,
    "batch_matches_sequential": check_batch_matches_sequential,
    "free_fall_velocity": check_free_fall_velocity,
    "free_fall_position": check_free_fall_position,
    "rest": check_rest,
    "velocity_tracking": check_velocity_tracking,
    "sliding_distance": check_sliding_distance,
    "observation_round_trip": check_observation_round_trip,
    "mesh_replay": check_mesh_replay,
    "mesh_batch_matches_sequential": check_mesh_batch_matches_sequential,
    "mesh_rest": check_mesh_rest,
    "mesh_resting_height": check_mesh_resting_height,
    "mesh_principal_frame": check_mesh_principal_frame,
}
"""Checks that measure a deviation: pass when ``measured <= tolerance``."""


def _boolean_checks(make: Factory) -> dict[str, tuple[bool, str]]:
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
        top = bool(toppled(tall, be.observe().quaternions)[0])
        out["topple_event"] = (top, "a pole released at 20° tilt falls over")

    with make(tiny_scene()) as be:
        out["blow_up_marked"] = blow_up_check(be)
    return out


def blow_up_check(be: PhysicsBackend) -> tuple[bool, str]:
    """Roll out a sane state and one with an absurd object velocity in one batch: only the
    second is marked blown up, and the first is reported untouched."""
    s0 = be.get_state()
    obs = be.observe()
    lin = obs.linear_velocities.copy()
    lin[0] = [1e6, 0, 0]
    bad = be.state_from_observation(obs.replace(linear_velocities=lin))
    batch = RolloutBatch((be.params,), np.zeros(2, dtype=int), np.stack([s0, bad]),
                         np.zeros((2, 2, be.scene.robot.n_joints)))
    res = be.rollout(batch)
    finite = bool(np.all(res.observations[0].is_finite()))
    return (bool(res.blown_up[1]) and not bool(res.blown_up[0]) and finite,
            f"blown_up {res.blown_up.tolist()}, sane rollout untouched: {finite}")


def check_backend(backend: str | type[PhysicsBackend], *, robot: str = "planar_gripper",
                  **kwargs: Any) -> Report:
    """Run every conformance check on ``backend`` (a registered name or a class).

    ``robot`` picks the robot type the robot-dependent checks run with
    (:mod:`ocl.conformance_robots`): the planar gripper runs every check; an arm
    (``"panda"``) runs the arm versions of the robot checks (state round trip, replay,
    batched = sequential, velocity tracking at G, observation round trip, gripper frame,
    push, static contact, blow-up), the robot-independent ones being the planar run's.
    ``kwargs`` are passed to the backend's constructor (e.g. ``workers=2``). Never raises
    for a failing check: read :attr:`Report.passed` and print the report.
    """
    from ocl.conformance_robots import run_robot_checks

    cls = backend_class(backend) if isinstance(backend, str) else backend
    name = cls.name

    def make(scene: Scene, params: WorldParams | None = None, **kw: Any) -> PhysicsBackend:
        return cls(scene, params, **{**kwargs, **kw})

    if robot != "planar_gripper":
        rows = run_robot_checks(make, robot, arm_checks=True)
        return Report(name, tuple(CheckResult(*r) for r in rows), robot)
    results = []
    for check, fn in SIMPLE_CHECKS.items():
        tol = tolerance(name, check)
        try:
            measured, detail = fn(make)
            results.append(CheckResult(check, measured <= tol.value, measured, tol.value,
                                       detail))
        except Exception as e:  # a crashing check is a failed check, reported as such
            results.append(CheckResult(check, False, math.inf, tol.value,
                                       f"raised {type(e).__name__}: {e}"))
    try:
        for check, (ok, detail) in _boolean_checks(make).items():
            results.append(CheckResult(check, ok, float(ok), 1.0, detail))
    except Exception as e:
        results.append(CheckResult("events", False, math.inf, 1.0,
                                   f"raised {type(e).__name__}: {e}"))
    results += [CheckResult(*r) for r in run_robot_checks(make, robot, arm_checks=False)]
    return Report(name, tuple(results), robot)
