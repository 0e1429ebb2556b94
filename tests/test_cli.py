"""The command line: outputs, files written, one-line errors with exit status 2."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import pytest

from ocl.cli import main


def test_backends_lists_both_engines(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["backends", "--json"]) == 0
    versions = json.loads(capsys.readouterr().out)
    assert versions["mujoco"].startswith("MuJoCo ")
    assert versions["pybullet"].startswith("PyBullet ")


def test_scene_show_prints_and_writes_png(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "fig.png"
    assert main(["scene", "show", "default", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "target" in text and "box_front" in text and "N = 5" in text
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_scene_is_one_line_exit_2_nothing_written(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("objects: [{name: a, shape: box, half_extents: [1, 1], pose: [0, 0, 0]}]\n"
                   "target: a\n")
    out = tmp_path / "fig.png"
    proc = subprocess.run([sys.executable, "-m", "ocl.cli", "scene", "show", str(bad), "--out",
                           str(out)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert "objects[0].half_extents: expected a list of 3 numbers" in proc.stderr
    assert not out.exists()


def test_unknown_scene_name(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scene", "show", "nowhere"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ocl: error: nowhere: no such scene file") and "default" in err


def test_unknown_command_exits_2() -> None:
    with pytest.raises(SystemExit) as e:
        main(["frobnicate"])
    assert e.value.code == 2


TINY_SET = ["--set", "n_c=2", "--set", "n_w=1", "--set", "s=2", "--set", "i_max=1",
            "--set", "mpc_iterations=1"]


def _tiny_scene_file(tmp_path: Path, **robot) -> Path:
    from _scenes import reach_scene

    from ocl.catalog import save

    scene = reach_scene()
    if robot:
        scene = scene.replace(robot=dataclasses.replace(scene.robot,
                                                        initial=tuple(robot["initial"])))
    return save(scene, tmp_path / "tiny.yaml")


def test_main_job_writes_report_and_figure(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    scene = _tiny_scene_file(tmp_path, initial=(-0.05, 0.0, 0.0))
    out = tmp_path / "ep"
    assert main(["--scene", str(scene), "--seed", "1", "--out", str(out), *TINY_SET]) == 0
    text = capsys.readouterr().out
    assert "OCL on 'conformance': planned in mujoco, executed in pybullet" in text
    report = json.loads((out / "report.json").read_text())
    assert report["method"] == "ocl" and report["exec_backend"] == "pybullet"
    assert (out / "episode.png").read_bytes()[:4] == b"\x89PNG"


def test_main_job_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scene = _tiny_scene_file(tmp_path, initial=(-0.05, 0.0, 0.0))
    assert main(["--scene", str(scene), "--method", "cc", "--plan-backend", "pybullet",
                 "--json", *TINY_SET]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["method"] == "cc" and report["exec_backend"] == "mujoco"


@pytest.mark.parametrize(("argv", "message"), [
    (["--method", "mpc"], "invalid choice: 'mpc'"),
    (["--plan-backend", "havok"], "unknown physics backend 'havok'"),
    (["--exec-backend", "havok"], "unknown physics backend 'havok'"),
])
def test_main_job_bad_options(argv, message) -> None:
    proc = subprocess.run([sys.executable, "-m", "ocl.cli", *argv], capture_output=True,
                          text=True)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and message in proc.stderr


def test_main_job_bad_scenes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    overlapping = _tiny_scene_file(tmp_path, initial=(0.1, -0.06, 0.0))
    out = tmp_path / "never"
    assert main(["--scene", str(overlapping), "--out", str(out)]) == 2
    assert "the robot cannot start" in capsys.readouterr().err
    assert not out.exists()
    zero = tmp_path / "zero.yaml"
    zero.write_text(overlapping.read_text().replace("horizon: 5", "horizon: 0"))
    assert main(["--scene", str(zero)]) == 2
    assert "task.horizon: expected an integer in [1, 1000], got 0" in capsys.readouterr().err
