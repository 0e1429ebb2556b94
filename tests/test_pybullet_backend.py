"""The PyBullet backend: conventions, physics against analytic values, exact replay,
batched rollouts in worker processes against the sequential reference, events, cleanup.

Tolerances, each with its reason:
- positions of resting bodies: 1e-4 m (Bullet's contacts settle ~1e-5 m into the surface);
- replay and batched rollouts: exact (0), because every state load rebuilds the world;
- free fall: 1% of 0.5 g t² (semi-implicit Euler overshoots by 1/n after n steps);
- rest: 1 mm over 2 s; velocity tracking: 2 mm over 1 s; sliding: 5% of v²/(2 μ g).
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from ocl.backends.pybullet import PyBulletBackend, full_state_of

from ocl.backend import Observation, PhysicsBackend, RolloutBatch, WorldParams
from ocl.catalog import from_dict, load
from ocl.errors import BackendError, SceneError
from ocl.scene import Mesh, Scene

G = 9.81
N_OBJ = 13  # state entries per object


def tiny(objects: list[dict] | None = None, initial: tuple[float, float, float] = (-0.12, 0, 0)
         ) -> Scene:
    """A 0.4 x 0.6 m shelf with walls and, by default, one box ahead of the gripper."""
    objects = objects or [{"name": "box", "shape": "box", "half_extents": [0.03, 0.03, 0.04],
                           "pose": [0.15, 0.0, 0.0], "mass": 0.6, "friction": 0.3}]
    return from_dict({
        "name": "tiny", "robot": {"initial": list(initial)},
        "static": {"shelf": {"x_min": 0.0, "depth": 0.4, "width": 0.6}},
        "objects": objects, "target": objects[0]["name"],
        "task": {"timestep": 0.005, "dt": 0.2, "horizon": 5},
    })


def two_objects() -> Scene:
    """A box turned by yaw 0.5 and an upright cylinder, both away from the gripper."""
    return tiny([
        {"name": "box", "shape": "box", "half_extents": [0.03, 0.04, 0.05],
         "pose": [0.25, -0.15, 0.5], "mass": 0.6, "friction": 0.3},
        {"name": "cyl", "shape": "cylinder", "radius": 0.03, "half_height": 0.06,
         "pose": [0.25, 0.15, 0.0], "mass": 0.5, "friction": 0.3},
    ])


def roll(be: PhysicsBackend, controls: np.ndarray) -> np.ndarray:
    """(len(controls) + 1, n_state) states along a rollout from the live world."""
    out = [be.get_state()]
    for u in controls:
        be.step(u)
        out.append(be.get_state())
    return np.array(out)


def obj(state: np.ndarray, k: int) -> np.ndarray:
    return state[..., 9 + N_OBJ * k:9 + N_OBJ * (k + 1)]


@pytest.fixture(scope="module")
def default_scene() -> Scene:
    return load("default")


# ---------------------------------------------------------------------------- conventions


def test_engine_version_and_name() -> None:
    assert PyBulletBackend.name == "pybullet"
    assert PyBulletBackend.engine_version().startswith("PyBullet 3.")


def test_importing_the_module_does_not_start_the_engine() -> None:
    code = "import sys, ocl.backends.pybullet; print('pybullet' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_observation_shapes_and_conventions(default_scene: Scene) -> None:
    k = len(default_scene.objects)
    with PyBulletBackend(default_scene) as be:
        obs = be.observe()
        assert obs.joints.shape == obs.joint_velocities.shape == (3,)
        assert obs.positions.shape == obs.linear_velocities.shape == (k, 3)
        assert obs.angular_velocities.shape == (k, 3)
        assert obs.quaternions.shape == (k, 4)
        np.testing.assert_allclose(np.linalg.norm(obs.quaternions, axis=1), 1.0, atol=1e-12)
        np.testing.assert_array_equal(obs.joints, default_scene.robot.initial)
        assert bool(obs.is_finite())
        for i, o in enumerate(default_scene.objects):  # wxyz of a turn about z by yaw
            np.testing.assert_allclose(
                obs.quaternions[i], [math.cos(o.pose.yaw / 2), 0, 0, math.sin(o.pose.yaw / 2)],
                atol=1e-12)


def test_yaw_half_radian_box_quaternion_and_resting_position() -> None:
    scene = two_objects()
    with PyBulletBackend(scene) as be:
        np.testing.assert_allclose(be.observe().quaternions[0],
                                   [math.cos(0.25), 0, 0, math.sin(0.25)], atol=1e-12)
        for _ in range(2):  # let contacts settle for 0.4 s
            be.step([0, 0, 0])
        obs = be.observe()
        np.testing.assert_allclose(obs.quaternions[0], [math.cos(0.25), 0, 0, math.sin(0.25)],
                                   atol=1e-4)
        # body frame = geometric centre, resting on the surface (z = 0)
        np.testing.assert_allclose(obs.positions[0], [0.25, -0.15, 0.05], atol=1e-4)
        np.testing.assert_allclose(obs.positions[1], [0.25, 0.15, 0.06], atol=1e-4)


def test_state_layout_and_round_trip(default_scene: Scene) -> None:
    k = len(default_scene.objects)
    with PyBulletBackend(default_scene) as be:
        for _ in range(3):
            be.step([0.5, 0.0, 0.1])  # mid-push: contacts and velocities everywhere
        s = be.get_state()
        obs = be.observe()
        assert s.shape == (9 + N_OBJ * k,)
        np.testing.assert_array_equal(s[0:3], obs.joints)
        np.testing.assert_array_equal(s[3:6], obs.joint_velocities)
        np.testing.assert_array_equal(s[6:9], [0.5, 0.0, 0.1])  # the command in force
        np.testing.assert_array_equal(obj(s, 1)[0:3], obs.positions[1])
        np.testing.assert_array_equal(obj(s, 1)[3:7], obs.quaternions[1])
        np.testing.assert_array_equal(obj(s, 1)[7:10], obs.linear_velocities[1])
        np.testing.assert_array_equal(obj(s, 1)[10:13], obs.angular_velocities[1])
        be.step([0.0, 0.3, -0.5])
        be.set_state(s)
        np.testing.assert_array_equal(be.get_state(), s)
        with pytest.raises(BackendError, match="state must have shape"):
            be.set_state(s[:-1])


# ------------------------------------------------------------------------------- replay


def test_restore_then_replay_is_bit_exact(default_scene: Scene) -> None:
    """From rest and mid-push: replay in the same instance, in a fresh instance, and after a
    change of world and back all give identical states (measured difference: 0)."""
    u = np.array([[0.5, 0.0, 0.0], [0.4, 0.05, 0.3], [0.3, -0.1, -0.5], [0.5, 0.0, 0.2],
                  [0.2, 0.2, 0.0]])
    with PyBulletBackend(default_scene) as be, PyBulletBackend(default_scene) as fresh:
        at_rest = be.get_state()
        roll(be, u[:3])
        mid_push = be.get_state()
        assert np.abs(obj(mid_push, 1)[7:10]).max() > 0.1  # box_front is being pushed
        for s in (at_rest, mid_push):
            be.set_state(s)
            first = roll(be, u)
            be.set_state(s)
            second = roll(be, u)
            fresh.set_state(s)
            third = roll(fresh, u)
            nominal = be.params
            be.set_params(dataclasses.replace(nominal, size_scale=(1.05,) * len(nominal.mass)))
            be.set_params(nominal)
            be.set_state(s)
            fourth = roll(be, u)
            assert np.abs(first[-1] - first[0]).max() > 0.05  # something moved
            np.testing.assert_array_equal(first, second)
            np.testing.assert_array_equal(first, third)
            np.testing.assert_array_equal(first, fourth)


# ------------------------------------------------------------------------------ physics


def test_free_fall_matches_half_g_t_squared() -> None:
    with PyBulletBackend(tiny()) as be:
        s = be.get_state()
        obj(s, 0)[2] = 6.0  # high above the shelf: 1 s of fall ends 1.1 m above it
        be.set_state(s)
        for _ in range(5):
            be.step([0, 0, 0])
        obs = be.observe()
        t = 1.0
        assert abs((6.0 - obs.positions[0, 2]) / (0.5 * G * t**2) - 1) < 0.01
        assert abs(-obs.linear_velocities[0, 2] / (G * t) - 1) < 1e-9  # v = g t exactly


def test_resting_objects_stay_at_rest(default_scene: Scene) -> None:
    with PyBulletBackend(default_scene) as be:
        p0 = be.observe().positions
        for _ in range(10):  # 2 s
            be.step([0, 0, 0])
        assert np.abs(be.observe().positions - p0).max() < 1e-3


def test_gripper_tracks_velocity_in_free_space() -> None:
    scene = tiny([{"name": "box", "shape": "box", "half_extents": [0.03, 0.03, 0.04],
                   "pose": [0.35, 0.25, 0.0]}])
    with PyBulletBackend(scene) as be:
        q0 = be.observe().joints
        for _ in range(5):  # 1 s
            be.step([0.2, 0.0, 0.0])
        dq = be.observe().joints - q0
        assert abs(dq[0] - 0.2) < 2e-3
        assert abs(dq[1]) < 2e-3 and abs(dq[2]) < 2e-3
        for _ in range(5):
            be.step([0.0, -0.1, 0.5])
        dq = be.observe().joints - q0
        np.testing.assert_allclose(dq, [0.2, -0.1, 0.5], atol=2e-3)


def test_pushing_moves_the_box() -> None:
    with PyBulletBackend(tiny()) as be:
        x0 = be.observe().positions[0, 0]
        for _ in range(4):
            be.step([0.4, 0.0, 0.0])
        obs = be.observe()
        assert obs.positions[0, 0] - x0 > 0.05
        assert abs(obs.positions[0, 1]) < 0.01  # pushed straight between the fingers


def slide(be: PyBulletBackend, mu: float, v: float = 0.5) -> float:
    be.set_params(WorldParams((0.6,), (mu,), (1.0,)))
    s = be.get_state()
    obj(s, 0)[8] = v  # along +y, clear of the gripper
    be.set_state(s)
    y0 = be.observe().positions[0, 1]
    for _ in range(3):
        be.step([0, 0, 0])
    assert abs(be.observe().linear_velocities[0, 1]) < 1e-3  # stopped (Bullet creeps ~1e-5)
    return float(be.observe().positions[0, 1] - y0)


def test_higher_friction_shortens_a_slide() -> None:
    scene = tiny([{"name": "box", "shape": "box", "half_extents": [0.03, 0.03, 0.04],
                   "pose": [0.2, -0.15, 0.0]}])
    with PyBulletBackend(scene) as be:
        d_low, d_high = slide(be, 0.2), slide(be, 0.4)
        assert d_high < 0.6 * d_low
        for d, mu in ((d_low, 0.2), (d_high, 0.4)):  # Coulomb: v²/(2 μ g)
            assert abs(d / (0.5**2 / (2 * mu * G)) - 1) < 0.05


def test_world_params_reach_the_engine() -> None:
    """White box: mass, analytic inertia, friction and size as Bullet holds them."""
    scene = two_objects()
    params = WorldParams((0.7, 0.55), (0.25, 0.35), (1.05, 0.95))
    with PyBulletBackend(scene, params) as be:
        w = be._world
        pb, kw = w._pb, w._kw
        box = pb.getDynamicsInfo(w._bodies[0], -1, **kw)
        hx, hy, hz = (0.03 * 1.05, 0.04 * 1.05, 0.05 * 1.05)
        assert box[0] == 0.7 and box[1] == 0.25
        np.testing.assert_allclose(box[2], [0.7 / 3 * (hy**2 + hz**2), 0.7 / 3 * (hx**2 + hz**2),
                                            0.7 / 3 * (hx**2 + hy**2)], rtol=1e-12)
        cyl = pb.getDynamicsInfo(w._bodies[1], -1, **kw)
        r, h = 0.03 * 0.95, 0.06 * 0.95
        np.testing.assert_allclose(cyl[2], [0.55 * (3 * r**2 + (2 * h)**2) / 12] * 2
                                   + [0.55 * r**2 / 2], rtol=1e-12)
        lo, hi = (np.array(a) for a in pb.getAABB(w._bodies[1], **kw))
        np.testing.assert_allclose(hi - lo, [2 * r, 2 * r, 2 * h], atol=1e-9)
        assert pb.getDynamicsInfo(w._static, -1, **kw)[1] == 1.0  # products give mu exactly


def test_size_scale_changes_the_body() -> None:
    scene = two_objects()
    with PyBulletBackend(scene) as be:
        for s in (0.95, 1.05):
            be.set_params(WorldParams((0.6, 0.5), (0.3, 0.3), (s, s)))
            for _ in range(2):  # rests on its scaled collision shape, not the nominal one
                be.step([0, 0, 0])
            z = be.observe().positions[:, 2]
            np.testing.assert_allclose(z, [0.05 * s, 0.06 * s], atol=1e-4)


def test_static_contact_fires_at_the_side_wall_only() -> None:
    scene = tiny([{"name": "box", "shape": "box", "half_extents": [0.03, 0.03, 0.04],
                   "pose": [0.35, -0.25, 0.0]}], initial=(0.1, 0.1, 0.0))
    with PyBulletBackend(scene) as be:
        assert not be.step([0.0, 0.0, 0.0]).static_contact  # hovering over the shelf
        hits = [be.step([0.0, 0.5, 0.0]).static_contact for _ in range(3)]
        assert hits == [False, True, True]  # the palm (half-width 0.07) meets the wall at 0.3
        assert be.observe().joints[1] < 0.3 - 0.07 + 2e-3  # and the wall holds it


# ---------------------------------------------------------------------- observations


def test_set_from_observation_round_trip_and_command() -> None:
    scene = two_objects()
    with PyBulletBackend(scene) as be:
        be.step([0.3, 0.1, 0.2])
        obs = be.observe()
        pos = obs.positions.copy()
        pos[0, :2] += [0.01, -0.01]
        target = obs.replace(positions=pos, joint_velocities=np.array([0.1, 0.0, -0.2]))
        before = be.get_state()
        state = be.state_from_observation(target)
        np.testing.assert_array_equal(be.get_state(), before)  # live world untouched
        be.set_from_observation(target)
        np.testing.assert_array_equal(be.get_state(), state)
        np.testing.assert_array_equal(be.get_state()[6:9], [0.1, 0.0, -0.2])
        back = be.observe()
        for f in Observation.FIELDS:
            np.testing.assert_allclose(getattr(back, f), getattr(target, f), atol=1e-12)
        with pytest.raises(BackendError, match="positions must have shape"):
            full_state_of(scene, target.replace(positions=pos[:1]))


def test_render_and_substep_callback(default_scene: Scene) -> None:
    with PyBulletBackend(default_scene) as be:
        img = be.render(64, 48)
        assert img.shape == (48, 64, 3) and img.dtype == np.uint8
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 10  # shelf, objects, gripper
        seen: list[int] = []
        be.substep_callback = seen.append
        be.step([0.1, 0.0, 0.0])
        assert seen == list(range(default_scene.task.substeps))
        s = be.get_state()
        be.rollout(RolloutBatch((be.params,), np.zeros(1, dtype=int), s[None],
                                np.zeros((1, 2, 3))))
        assert len(seen) == default_scene.task.substeps  # not called during rollouts


# ---------------------------------------------------------------------- batched rollouts


def make_batch(be: PhysicsBackend, scene: Scene, b: int = 8) -> RolloutBatch:
    rng = np.random.default_rng(3)
    worlds = (WorldParams.nominal(scene), WorldParams((0.8,), (0.2,), (1.05,)),
              WorldParams((0.5,), (0.4,), (0.95,)))
    s0 = be.get_state()
    states = np.tile(s0, (b, 1))
    states[1::2, 9:11] += rng.uniform(-0.01, 0.01, (b // 2, 2))  # perturbed box positions
    controls = rng.uniform([0.2, -0.2, -1.0], [0.5, 0.2, 1.0], size=(b, 4, 3))
    return RolloutBatch(worlds, np.arange(b) % 3, states, controls)


def assert_same_result(a, b) -> None:
    for f in Observation.FIELDS:
        np.testing.assert_array_equal(getattr(a.observations, f), getattr(b.observations, f))
    np.testing.assert_array_equal(a.static_contact, b.static_contact)
    np.testing.assert_array_equal(a.blown_up, b.blown_up)
    assert a.physics_steps == b.physics_steps


@pytest.mark.parametrize("workers", [1, 2])
def test_batched_rollout_equals_sequential_reference(workers: int) -> None:
    scene = tiny()
    with PyBulletBackend(scene, workers=workers) as be:
        batch = make_batch(be, scene)
        live = be.get_state()
        fast = be.rollout(batch)
        np.testing.assert_array_equal(be.get_state(), live)  # the live world is left alone
        slow = PhysicsBackend._rollout(be, batch)
        assert_same_result(fast, slow)  # exact: measured difference 0
        assert fast.physics_steps == 8 * 4 * scene.task.substeps
        assert fast.observations.positions.shape == (8, 5, 1, 3)
        assert np.abs(np.diff(fast.observations.positions[:, :, 0, 0], axis=1)).max() > 0.01
        assert_same_result(be.rollout(batch), fast)  # the warm pool gives the same again


def test_blow_up_is_marked_not_raised() -> None:
    scene = tiny()
    with PyBulletBackend(scene, workers=2) as be:
        s0 = be.get_state()
        states = np.tile(s0, (3, 1))
        obj(states[1], 0)[7:10] = [1e4, 0.0, 0.0]  # absurd velocity
        obj(states[2], 0)[0] = np.nan
        controls = np.full((3, 3, 3), [0.3, 0.0, 0.0])
        batch = RolloutBatch((be.params,), np.zeros(3, dtype=int), states, controls)
        res = be.rollout(batch)
        np.testing.assert_array_equal(res.blown_up, [False, True, True])
        sane = be.rollout(RolloutBatch((be.params,), np.zeros(1, dtype=int), states[:1],
                                       controls[:1]))
        np.testing.assert_array_equal(res.observations.positions[0],
                                      sane.observations.positions[0])
        # after the blow-up, row 1 repeats its last sane observation (the initial one)
        pos = res.observations.positions[1]
        np.testing.assert_array_equal(pos[1:], np.broadcast_to(pos[0], pos[1:].shape))
        assert_same_result(res, PhysicsBackend._rollout(be, batch))
        be.set_state(states[2])  # a NaN state is held, never handed to Bullet
        assert not be.step([0.1, 0, 0]).static_contact
        assert not bool(be.observe().is_finite())
        be.set_state(s0)  # and the world is as good as new afterwards
        assert bool(be.observe().is_finite())


def test_close_stops_workers_and_is_idempotent() -> None:
    scene = tiny()
    be = PyBulletBackend(scene, workers=2)
    be.rollout(make_batch(be, scene, b=2))
    assert any(p.name.startswith("ocl-pybullet-worker") for p in
               multiprocessing.active_children())
    be.close()
    assert multiprocessing.active_children() == []
    be.close()
    with pytest.raises(BackendError, match="closed"):
        be.observe()


def test_a_dead_worker_is_an_error_and_the_next_batch_restarts_the_pool() -> None:
    scene = tiny()
    with PyBulletBackend(scene, workers=2) as be:
        batch = make_batch(be, scene, b=4)
        first = be.rollout(batch)
        victim = be._pool._procs[1]
        victim.kill()
        victim.join(5)
        with pytest.raises(BackendError, match="worker 1 exited unexpectedly"):
            be.rollout(batch)
        assert_same_result(be.rollout(batch), first)


ORPHAN = textwrap.dedent("""
    import os, sys
    import numpy as np
    from ocl.backend import RolloutBatch
    from ocl.backends.pybullet import PyBulletBackend
    from ocl.catalog import load
    if __name__ == "__main__":
        be = PyBulletBackend(load("default"), workers=2)
        s = be.get_state()
        be.rollout(RolloutBatch((be.params,), np.zeros(2, dtype=int), np.tile(s, (2, 1)),
                                np.zeros((2, 1, 3))))
        print(" ".join(str(p.pid) for p in be._pool._procs), flush=True)
        os._exit(0)  # dies without closing anything
""")


def _running(pid: int) -> bool:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    return "\nState:\tZ" not in status  # a zombie has exited


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc")
def test_workers_exit_when_their_parent_dies(tmp_path: Path) -> None:
    script = tmp_path / "orphan.py"
    script.write_text(ORPHAN)
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         check=True, timeout=120)
    pids = [int(p) for p in out.stdout.split()]
    assert len(pids) == 2
    deadline = time.monotonic() + 10
    while any(_running(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_running(p) for p in pids)


# -------------------------------------------------------------------------------- errors


def test_unsupported_robot_and_mesh_are_clear_errors(tmp_path: Path) -> None:
    scene = tiny()
    arm = scene.replace(robot=dataclasses.replace(scene.robot, type="franka_panda"))
    # Every engine builds every registered robot type; an unknown one is a scene error.
    with pytest.raises(SceneError, match="no robot type 'franka_panda'; registered: "):
        PyBulletBackend(arm)
    mesh = dataclasses.replace(scene.objects[0], shape=Mesh(str(tmp_path / "m.obj"), 1.0,
                                                            0.04, 0.04))
    # A mesh without convex parts and mass properties (not made by ``ocl scene import``).
    with pytest.raises(BackendError, match="has no convex parts or mass properties; make them "
                                           "with 'ocl scene import'"):
        PyBulletBackend(scene.replace(objects=(mesh,)))


def test_engine_errors_become_backend_errors() -> None:
    with PyBulletBackend(tiny()) as be:
        w = be._world
        w._pb.disconnect(**w._kw)  # pull the client away under the backend
        with pytest.raises(BackendError, match="pybullet: stepping the simulation failed"):
            be.step([0.1, 0.0, 0.0])
