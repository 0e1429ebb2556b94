"""Imports that settle (issue 26): ``ocl scene import-mjcf --settle`` simulates the world's
objects in MuJoCo until they rest and imports them there; without it, overlapping or sunken
objects are an error that names ``--settle``.

``tests/data/mjcf/sponges/sponge_bay.xml`` is a world of the kind published dense shelf
worlds are once their soft sponges are rigid boxes: a stand-in overlaps a can by 4 mm,
another overlaps a third by 8 mm, which sits 7 mm into the floor.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _cli import run_captured as run

from ocl.catalog import load
from ocl.engines import create_backend
from ocl.mjcf.importer import import_mjcf

DATA = Path(__file__).parent / "data" / "mjcf"
SPONGES = DATA / "sponges" / "sponge_bay.xml"
BENCHMARK = DATA / "benchmark" / "shelf_clutter.xml"
TABLE = '<geom name="table" type="box" pos="0.25 0 -0.02" size="0.25 0.4 0.02"/>'
A = '<body name="a" pos="0.2 -0.2 0.05"><freejoint/><geom type="box" size="0.03 0.03 0.05"/></body>'


def world(folder: Path, bodies: str, static: str = TABLE) -> Path:
    path = folder / "w.xml"
    path.write_text(f"<mujoco><worldbody>{static}{A}{bodies}</worldbody></mujoco>")
    return path


def test_without_settle_the_sponge_world_is_refused_naming_settle(tmp_path: Path,
                                                                  capsys) -> None:
    out = tmp_path / "s.yaml"
    code, _, err = run(["scene", "import-mjcf", str(SPONGES), "--out", str(out), "--target",
                        "goal"], capsys)
    assert code == 2 and err.count("\n") == 1 and not out.exists(), err
    assert "body 'sponge_c': does not rest on a static box or plane" in err
    assert err.rstrip().endswith("--settle lets MuJoCo settle the objects into place first")


def test_overlapping_objects_name_settle(tmp_path: Path, capsys) -> None:
    path = world(tmp_path, '<body name="b" pos="0.2 -0.145 0.05"><freejoint/>'
                           '<geom type="box" size="0.03 0.03 0.05"/></body>')
    code, _, err = run(["scene", "import-mjcf", str(path), "--out", str(tmp_path / "s.yaml"),
                        "--target", "a"], capsys)
    assert code == 2 and "objects 'a' and 'b' overlap at their initial poses" in err
    assert "--settle lets MuJoCo settle the objects into place first" in err


def test_with_settle_the_sponge_world_imports_at_rest(tmp_path: Path, capsys) -> None:
    out = tmp_path / "s.yaml"
    code, stdout, err = run(["scene", "import-mjcf", str(SPONGES), "--out", str(out),
                             "--target", "goal", "--settle"], capsys)
    assert code == 0 and err == "", err
    note = next(ln for ln in stdout.splitlines() if "settled in" in ln)
    for name in ("sponge_b", "sponge_c", "can_1", "sponge_a"):
        assert f"'{name}' " in note, note
    assert "3 others less than 1 mm" in note
    scene = load(out)
    c = scene.object("sponge_c")
    assert scene.resting_z(c) == pytest.approx(scene.shelf.surface_z + 0.055)
    # pushed apart: sponge_b and sponge_c no longer overlap (the scene loaded, and their
    # centres are a sponge's width apart, to the soft contact's fraction of a millimetre)
    b = scene.object("sponge_b")
    assert np.hypot(c.pose.x - b.pose.x, c.pose.y - b.pose.y) > 0.11 - 0.001
    with create_backend("mujoco", scene, workers=1) as be:
        be.settle(0.5)
        assert np.abs(be.observe().positions[:, :2] -
                      [[o.pose.x, o.pose.y] for o in scene.objects]).max() < 0.005


def test_settling_a_world_at_rest_moves_little(tmp_path: Path) -> None:
    """The benchmark world's objects stand apart (its arm, left out, reaches among them):
    settling moves none by more than the few millimetres a hovering one drops."""
    plain = import_mjcf(BENCHMARK, target="goal").scene
    result = import_mjcf(BENCHMARK, target="goal", settle=True)
    assert any(n.startswith("settled in ") for n in result.notes), result.notes
    for o in plain.objects:
        p = result.scene.object(o.name).pose
        assert np.hypot(p.x - o.pose.x, p.y - o.pose.y) < 0.003, o.name
        assert abs(p.yaw - o.pose.yaw) < 0.01


@pytest.mark.parametrize(("bodies", "static", "message"), [
    ('<body name="edge" pos="0.52 0.2 0.05"><freejoint/><geom type="cylinder" '
     'size="0.03 0.05"/></body>', TABLE, "fell off their support: 'edge' ("),
    ('<body name="big" pos="0.2 0 0.05"><freejoint/><geom type="box" size="0.05 0.05 0.05" '
     'mass="5"/></body><body name="thin" pos="0.2 0.04 0.1"><freejoint/><geom type="box" '
     'size="0.01 0.01 0.1" mass="0.05"/></body>', TABLE, "toppled: 'thin' (90°)"),
    ('', '<geom name="table" type="box" euler="0 0.2 0" pos="0 0 -0.02" size="1 0.4 0.02" '
     'friction="0 0 0"/><body name="slider" pos="0.2 0.2 0.0505"><freejoint/><geom type="box" '
     'size="0.03 0.03 0.05" friction="0 0 0"/></body>', "still moving after 5 s: 'slider'"),
])
def test_objects_that_do_not_come_to_rest_are_named(bodies: str, static: str, message: str,
                                                    tmp_path: Path, capsys) -> None:
    path = world(tmp_path, bodies, static)
    out = tmp_path / "s.yaml"
    code, _, err = run(["scene", "import-mjcf", str(path), "--out", str(out), "--target", "a",
                        "--settle"], capsys)
    assert code == 2 and err.count("\n") == 1 and not out.exists(), err
    assert "--settle: the objects do not come to rest standing where they were" in err
    assert message in err, err
