"""The command line: outputs, files written, one-line errors with exit status 2."""

from __future__ import annotations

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
