"""The engine-independent parts of the backend contract: registry, world draws, values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ocl.backend import Observation, WorldParams, draw_world_params
from ocl.catalog import load
from ocl.engines import available_backends, backend_class, create_backend
from ocl.errors import BackendError, SceneError
from ocl.geometry import tilt
from ocl.tasks.clutter import dropped, toppled


def test_unknown_backend_lists_available() -> None:
    with pytest.raises(BackendError) as e:
        backend_class("havok")
    msg = str(e.value)
    assert "unknown physics backend 'havok'" in msg
    for name in available_backends():
        assert name in msg
    assert "ocl.backends" in msg


def test_registered_classes_are_backends() -> None:
    for name in available_backends():
        cls = backend_class(name)
        assert cls.name == name
        assert cls.engine_version()


def test_world_draws_are_seeded_and_in_bounds() -> None:
    scene = load("default")
    a = draw_world_params(scene, np.random.default_rng(5), 8)
    b = draw_world_params(scene, np.random.default_rng(5), 8)
    c = draw_world_params(scene, np.random.default_rng(6), 8)
    assert a == b and a != c
    u = scene.uncertainty
    for w in a:
        assert all(u.mass[0] <= m <= u.mass[1] for m in w.mass)
        assert all(u.friction[0] <= f <= u.friction[1] for f in w.friction)
        assert all(u.size_scale[0] <= s <= u.size_scale[1] for s in w.size_scale)
    assert len({w.mass for w in a}) == 8


def test_world_params_validation() -> None:
    scene = load("default")
    nominal = WorldParams.nominal(scene)
    with pytest.raises(SceneError, match="mass has 2 entries"):
        WorldParams((1.0, 1.0), nominal.friction, nominal.size_scale).validate(scene)
    bad = WorldParams(nominal.mass, (-1.0,) * len(scene.objects), nominal.size_scale)
    with pytest.raises(SceneError, match="friction must be positive"):
        create_backend("mujoco", scene, bad)


def _obs(k: int = 2, lead: tuple[int, ...] = ()) -> Observation:
    q = np.zeros((*lead, k, 4))
    q[..., 0] = 1
    return Observation(np.zeros((*lead, 3)), np.zeros((*lead, 3)), np.zeros((*lead, k, 3)), q,
                       np.zeros((*lead, k, 3)), np.zeros((*lead, k, 3)))


def test_observation_finiteness_and_indexing() -> None:
    obs = _obs(lead=(4, 3))
    assert obs.is_finite().all() and obs.batch_shape == (4, 3)
    lin = obs.linear_velocities.copy()
    lin[2, 1, 0, 0] = np.nan
    lin[3, 0, 1, 2] = 1e4
    bad = obs.replace(linear_velocities=lin).is_finite()
    assert bad.sum() == 10 and not bad[2, 1] and not bad[3, 0]
    assert obs[1].batch_shape == (3,)
    again = Observation.from_dict(obs.to_dict())
    assert np.array_equal(again.quaternions, obs.quaternions)


def test_topple_and_drop_rules() -> None:
    scene = load("default")
    k = len(scene.objects)
    quat = np.tile([1.0, 0, 0, 0], (k, 1))
    for i, angle in enumerate([0.0, 0.5, 0.9, math.pi / 2]):
        quat[i] = [math.cos(angle / 2), math.sin(angle / 2), 0, 0]
    movable, task = np.array(scene.movable_mask), scene.task
    assert np.allclose(tilt(quat)[:4], [0, 0.5, 0.9, math.pi / 2])
    assert toppled(quat, movable, task.topple_angle)[:4].tolist() == [False, False, True, True]
    pos = np.array([[o.pose.x, o.pose.y, scene.resting_z(o)] for o in scene.objects])
    assert not dropped(pos, scene.shelf, task.drop_margin, movable).any()
    pos[1, 0] = scene.shelf.x_max + 0.05  # past the back edge
    pos[2, 2] = -0.3                       # fell below the surface
    assert dropped(pos, scene.shelf, task.drop_margin, movable).tolist()[:3] == \
        [False, True, True]


def test_a_third_engine_changes_no_default(tmp_path, monkeypatch) -> None:
    """Registered for real, through an installed distribution's entry point, and named to
    sort first: the defaults stay the stated MuJoCo <-> PyBullet pairing."""
    from ocl.engines import default_exec_backend

    (tmp_path / "aaa_engine.py").write_text(
        "from ocl.backends.mujoco import MuJoCoBackend\n\n\n"
        "class AaaBackend(MuJoCoBackend):\n    name = 'aaa'\n")
    info = tmp_path / "aaa_engine-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: aaa-engine\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[ocl.backends]\naaa = aaa_engine:AaaBackend\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert available_backends()[0] == "aaa" and backend_class("aaa").name == "aaa"
    assert default_exec_backend("mujoco") == "pybullet"
    assert default_exec_backend("pybullet") == "mujoco"
    assert default_exec_backend("aaa") == "mujoco"  # planned in a third: the reference
