"""Confusing command lines and scene fields (issue 27): each works, or is one line that says
what to do."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from _cli import run_captured as run

from ocl.catalog import load
from ocl.cli import build_parser, join_negative_values
from ocl.mjcf.export import export_mjcf
from ocl.scene import shipped_scenes_dir

WORLD = ('<mujoco><worldbody><geom name="table" type="box" pos="0.25 0 -0.02" '
         'size="0.25 0.4 0.02"/><body name="a" pos="0.2 0 0.05"><freejoint/>'
         '<geom type="box" size="0.03 0.03 0.05"/></body></worldbody></mujoco>')


@pytest.mark.parametrize("option", ["--initial", "--init", "--initial="])
def test_values_that_start_with_a_minus(option: str, tmp_path: Path, capsys) -> None:
    world = tmp_path / "w.xml"
    world.write_text(WORLD)
    value = ["-0.2,0.1,0"] if not option.endswith("=") else []
    word = option + ("-0.2,0.1,0" if option.endswith("=") else "")
    code, out, err = run(["scene", "import-mjcf", str(world), "--out", str(tmp_path / "s.yaml"),
                          "--target", "a", word, *value], capsys)
    assert code == 0, err
    assert load(tmp_path / "s.yaml").robot.initial == (-0.2, 0.1, 0.0)


def test_only_options_that_take_a_value_are_joined() -> None:
    parser = build_parser()
    assert join_negative_values(["--base", "-0.5,0,0,0"], parser) == ["--base=-0.5,0,0,0"]
    assert join_negative_values(["--seed", "-1"], parser) == ["--seed=-1"]
    assert join_negative_values(["--json", "-1"], parser) == ["--json", "-1"]
    assert join_negative_values(["--set", "-x"], parser) == ["--set", "-x"]
    assert join_negative_values(["--", "--base", "-1"], parser) == ["--", "--base", "-1"]


def test_a_set_without_a_value(capsys) -> None:
    code, _, err = run(["plan", "--set", "n_c="], capsys)
    assert code == 2 and err.count("\n") == 1
    assert "--set 'n_c=': no value after '='; expected NAME=VALUE (leave out --set n_c" in err


@pytest.mark.parametrize("argv", [["--scene", "{w}"], ["scene", "show", "{w}"],
                                  ["experiment", "--scenes", "{w}", "--out", "{d}/E"]])
def test_an_mjcf_world_given_as_a_scene_points_to_the_import(argv, tmp_path: Path,
                                                             capsys) -> None:
    world = export_mjcf(load("default"), tmp_path / "world.xml")
    code, _, err = run([a.format(w=world, d=tmp_path) for a in argv], capsys)
    assert code == 2 and err.count("\n") == 1, err
    assert f"{world}: an MJCF world, not a scene file: make a scene of it with `ocl scene " \
           f"import-mjcf {world} --out SCENE.yaml --target BODY`" in err
    assert not (tmp_path / "E").exists()


def _push(tmp_path: Path, **region) -> Path:
    data = yaml.safe_load((shipped_scenes_dir() / "push_default.yaml").read_text())
    data["task"]["region"] = region
    path = tmp_path / "push.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(("region", "message"), [
    ({"center": [0.36, 0.2], "radius": 0.045, "yaw_tolerance": 0.2},
     "task.region.yaw_tolerance: given without region.yaw, the heading it bounds"),
    ({"center": [0.5, 0.4], "radius": 0.045},
     "task.region: a disc inside the shelf's walls: centred at (0.5, 0.4) with radius 0.045 m "
     "it reaches past the back wall by 45 mm and the left wall by 45 mm"),
    ({"center": [0.2, -0.39], "radius": 0.03}, "reaches past the right wall by 20 mm"),
])
def test_push_regions_that_cannot_be_meant(region, message, tmp_path: Path, capsys) -> None:
    code, _, err = run(["scene", "show", str(_push(tmp_path, **region)), "--out",
                        str(tmp_path / "x.png")], capsys)
    assert code == 2 and err.count("\n") == 1 and message in err, err


def test_a_push_region_by_the_open_front_and_with_its_yaw(tmp_path: Path, capsys) -> None:
    for region in ({"center": [0.02, 0.0], "radius": 0.04},
                   {"center": [0.36, 0.2], "radius": 0.045, "yaw": 0.3, "yaw_tolerance": 0.2}):
        code, _, err = run(["scene", "show", str(_push(tmp_path, **region)), "--out",
                            str(tmp_path / "x.png")], capsys)
        assert code == 0, err


@pytest.mark.parametrize("how", ["--config", "--set"])
def test_a_preset_that_is_not_a_name(how: str, tmp_path: Path, capsys) -> None:
    """(found by the fuzzer: a list as a config file's preset was a TypeError; --set's
    value is text, and was refused already)"""
    if how == "--config":
        path = tmp_path / "p.json"
        path.write_text('{"planner": {"preset": [[[[]]]]}}')
        argv = ["plan", "--config", str(path)]
    else:
        argv = ["plan", "--set", "preset=[1]"]
    code, _, err = run(argv, capsys)
    assert code == 2 and err.count("\n") == 1
    assert "planner parameter preset: expected one of default, paper, got " in err, err
