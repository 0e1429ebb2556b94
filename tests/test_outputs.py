"""Output paths are checked before any work (issue 27): a file where a folder must be, a
folder where a file must be, a suffix the writer cannot write, each one line and exit 2
with nothing written; folders that do not exist are created, and the command says so."""

from __future__ import annotations

from pathlib import Path

import pytest
from _cli import run_captured as run

from ocl.outputs import FIGURE_SUFFIXES

# Each command, with its output under a path whose folder is a file. Where the command
# reads a scene, it names one that does not exist: the output's error comes first, so it is
# checked before anything is loaded (or simulated).
UNDER_A_FILE = {
    "main job --out": ["--scene", "nowhere", "--method", "ol", "--out", "{f}/ep"],
    "main job --video": ["--scene", "nowhere", "--method", "ol", "--video", "{f}/v.gif"],
    "experiment --out": ["experiment", "--scenes", "nowhere.yaml", "--methods", "ol",
                         "--out", "{f}/E"],
    "scene show --out": ["scene", "show", "nowhere", "--out", "{f}/x.png"],
    "scene generate --out": ["scene", "generate", "--seed", "1", "--out", "{f}/x.yaml"],
    "scene import --out": ["scene", "import", "nowhere.obj", "--into", "nowhere",
                           "--out", "{f}/x.yaml"],
    "scene import-mjcf --out": ["scene", "import-mjcf", "nowhere.xml", "--out", "{f}/x.yaml"],
    "scene export --mjcf": ["scene", "export", "nowhere", "--mjcf", "{f}/w.xml"],
    "view --export": ["view", "nowhere", "--export", "{f}/x.html"],
    "bench search --out": ["bench", "search", "--scenes", "nowhere.yaml", "--out", "{f}/b"],
}


@pytest.mark.parametrize("case", sorted(UNDER_A_FILE))
def test_an_output_under_a_file_is_refused_first(case: str, tmp_path: Path, capsys) -> None:
    f = tmp_path / "afile"
    f.write_text("not a folder")
    argv = [a.format(f=f) for a in UNDER_A_FILE[case]]
    code, _, err = run(argv, capsys)
    assert code == 2 and err.count("\n") == 1, err
    assert f"{f} is a file, not a folder" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


@pytest.mark.parametrize(("argv", "message"), [
    (["--scene", "nowhere", "--method", "ol", "--out", "{f}"],
     "--out {f}: is a file; expected a folder (to hold report.json, episode.png)"),
    (["experiment", "--scenes", "1", "--methods", "ol", "--out", "{f}"],
     "--out {f}: is a file; expected a folder"),
    (["scene", "show", "default", "--out", "{d}"], "--out {d}: is a folder; expected a figure"),
    (["scene", "show", "default", "--out", "{d}/x.txt"],
     "--out {d}/x.txt: expected a figure file ending in .png, .pdf, .svg"),
    (["scene", "generate", "--seed", "1", "--out", "{d}/x.txt"],
     "expected a scene file ending in .yaml, .yml, .json"),
    (["scene", "export", "default", "--mjcf", "{d}/w.txt"],
     "--mjcf {d}/w.txt: expected an MJCF file ending in .xml"),
    (["view", "default", "--export", "{d}/x.txt"], "expected an HTML file ending in .html"),
    (["--scene", "nowhere", "--video", "{d}/v.avi"],
     "--video {d}/v.avi: expected a video file ending in .gif, .mp4"),
    (["scene", "import-mjcf", "nowhere.xml", "--out", "{d}/s.yaml"],
     "{d}/meshes is a file, where the meshes/ folder beside it is written"),
    (["report", "{f}"], "{f}: no such experiment folder"),
])
def test_a_wrong_kind_of_output_path(argv, message, tmp_path: Path, capsys) -> None:
    f, d = tmp_path / "afile", tmp_path / "folder"
    f.write_text("x")
    d.mkdir()
    (d / "meshes").write_text("a file where the meshes folder would go")
    code, _, err = run([a.format(f=f, d=d) for a in argv], capsys)
    assert code == 2 and err.count("\n") == 1 and message.format(f=f, d=d) in err, err
    assert sorted(p.name for p in d.iterdir()) == ["meshes"]


def test_missing_folders_are_created_and_named(tmp_path: Path, capsys) -> None:
    out = tmp_path / "new" / "deeper" / "x.png"
    code, stdout, err = run(["scene", "show", "default", "--out", str(out)], capsys)
    assert code == 0 and err == ""
    assert out.is_file() and f"(created folder {tmp_path / 'new'} and below)" in stdout
    code, stdout, _ = run(["scene", "show", "default", "--out", str(out)], capsys)
    assert code == 0 and "created" not in stdout


def test_every_figure_suffix_is_one_matplotlib_writes() -> None:
    from matplotlib.figure import Figure

    supported = Figure().canvas.get_supported_filetypes()
    assert all(s.lstrip(".") in supported for s in FIGURE_SUFFIXES)


@pytest.mark.parametrize("argv", [
    ["scene", "show", "{long}"], ["--scene", "{long}.yaml"],
    ["scene", "import-mjcf", "{long}.xml", "--out", "{d}/s.yaml"],
    ["experiment", "--scenes", "{long}.yaml", "--out", "{d}/E"],
    ["plan", "--config", "{long}.yaml"], ["view", "{long}"],
    ["scene", "show", "default", "--out", "{d}/{long}.png"],
    ["scene", "show", "default", "--out", "{d}/a\x00b.png"],
    ["plan", "--config", "a\x00b.yaml"],
])
def test_a_path_no_file_system_can_hold(argv, tmp_path: Path, capsys) -> None:
    """A name over 255 bytes or a NUL byte: one line, not OSError or ValueError from
    wherever the path is first opened."""
    words = [a.format(long="n" * 300, d=tmp_path) for a in argv]
    code, _, err = run(words, capsys)
    assert code == 2 and err.count("\n") == 1, err
    assert ("a file or folder name has at most 255" in err
            or "a path cannot hold a NUL byte" in err), err
    assert list(tmp_path.iterdir()) == []
