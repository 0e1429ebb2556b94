"""Malformed MJCF worlds, second round (issue 27): a hand-edited OCL export's record, worlds
in other encodings, and MuJoCo's own warnings. Each ends as one line on stderr, exit 2,
nothing written (or, where nothing is wrong for OCL, exit 0 with nothing on stderr), and
MuJoCo never leaves its log file where the user stands."""

from __future__ import annotations

import html
import json
import re
from pathlib import Path

import pytest
from _cli import run_captured as run

from ocl.catalog import load
from ocl.cli import main
from ocl.mjcf.export import TEXT_SCENE, export_mjcf

TABLE = '<geom name="table" type="box" pos="0.25 0 -0.02" size="0.25 0.4 0.02"{table}/>'
BODY = ('<body name="{name}" pos="{x} {y} 0.05"{body}><freejoint/>'
        '<geom type="box" size="0.03 0.03 0.05"{geom}/></body>')


def world_text(*, table: str = "", body: str = "", geom: str = "", name: str = "a",
               top: str = "", declaration: str = "") -> str:
    """A table whose top is at z = 0, box ``name`` on it and a box 'b' beside it."""
    return (f"{declaration}<mujoco model=\"t\">{top}<worldbody>{TABLE.format(table=table)}"
            f"{BODY.format(name=name, x=0.2, y=0, body=body, geom=geom)}"
            f"{BODY.format(name='b', x=0.3, y=0.2, body='', geom='')}</worldbody></mujoco>\n")


def refused(world: Path, capsys, *, target: str | None = "a") -> str:
    """Import ``world``: exit 2, one line naming the file, nothing written; the line."""
    out = world.parent / "out" / "s.yaml"
    argv = ["scene", "import-mjcf", str(world), "--out", str(out)]
    code, _, err = run([*argv, "--target", target] if target else argv, capsys)
    assert code == 2 and err.count("\n") == 1 and err.startswith("ocl: error: "), err
    assert str(world) in err and "Traceback" not in err
    assert not out.parent.exists()
    return err


# --------------------------------------------------------------- the record of an export


@pytest.fixture()
def exported(tmp_path: Path) -> tuple[Path, dict]:
    path = export_mjcf(load("default"), tmp_path / "w.xml")
    text = path.read_text()
    found = re.search(f'<text name="{TEXT_SCENE}" data="([^"]*)"', text)
    assert found is not None
    return path, json.loads(html.unescape(found.group(1)))


def with_record(path: Path, record: str) -> Path:
    text = path.read_text()
    text = re.sub(f'(<text name="{TEXT_SCENE}" data=")[^"]*"',
                  lambda m: m.group(1) + html.escape(record, quote=True) + '"', text)
    out = path.with_name("edited.xml")
    out.write_text(text)
    return out


@pytest.mark.parametrize(("change", "message"), [
    ({"task": ["reach"]}, "custom text 'ocl_scene': task: expected a mapping, got [\"reach\"]"),
    ({"robot": [1, 2]}, "custom text 'ocl_scene': robot: expected a mapping, got [1, 2]"),
    ({"robot": {"type": ["panda"]}},
     "custom text 'ocl_scene': robot.type: expected a robot type's name, got [\"panda\"]"),
    ({"task": {"type": "juggle"}},
     "custom text 'ocl_scene': task.type: expected a registered task type (reach, push"),
    ({"fixed": [1]}, "fixed: expected a list of object names, got [1]"),
    ({"uncertainty": "wide"}, "uncertainty: expected a mapping, got \"wide\""),
    ({"name": 7}, "name: expected a name, got 7"),
])
def test_a_malformed_record_names_its_field(exported, change, message, capsys) -> None:
    path, record = exported
    err = refused(with_record(path, json.dumps({**record, **change})), capsys, target=None)
    assert message in err, err


def test_a_record_nested_too_deeply(exported, capsys) -> None:
    path, _ = exported
    err = refused(with_record(path, "[" * 3000 + "]" * 3000), capsys, target=None)
    assert "custom text 'ocl_scene' is nested too deeply" in err


def test_the_unedited_export_imports(exported, tmp_path: Path, capsys) -> None:
    path, _ = exported
    code, out, err = run(["scene", "import-mjcf", str(path), "--out",
                          str(tmp_path / "s.yaml")], capsys)
    assert code == 0 and err == "", err


# ------------------------------------------------------------------------------ encodings

LATIN = '<?xml version="1.0" encoding="latin-1"?>\n'


@pytest.mark.parametrize("where", ["body", "geom"])
def test_a_latin1_world_with_a_non_ascii_name_says_to_save_it_as_utf8(
        where: str, tmp_path: Path, capsys) -> None:
    text = world_text(declaration=LATIN, name="caf\xe9" if where == "body" else "a",
                      geom=' name="g\xe9om"' if where == "geom" else "")
    world = tmp_path / "latin.xml"
    world.write_bytes(text.encode("latin-1"))
    err = refused(world, capsys, target="b")
    assert "declares encoding 'latin-1', but MuJoCo reads every MJCF file as UTF-8" in err
    assert "save it as UTF-8" in err


def test_the_same_name_in_utf8_imports(tmp_path: Path, capsys) -> None:
    world = tmp_path / "utf8.xml"
    world.write_bytes(world_text(name="caf\xe9").encode("utf-8"))
    code, out, err = run(["scene", "import-mjcf", str(world), "--out",
                          str(tmp_path / "s.yaml"), "--target", "caf\xe9"], capsys)
    assert code == 0 and err == "", err
    assert load(tmp_path / "s.yaml").object("caf\xe9").name == "caf\xe9"


def test_latin1_bytes_in_an_included_file(tmp_path: Path, capsys) -> None:
    body = BODY.format(name="caf\xe9", x=0.2, y=0, body="", geom="")
    (tmp_path / "part.xml").write_bytes(f"<mujoco><worldbody>{body}</worldbody></mujoco>"
                                        .encode("latin-1"))
    world = tmp_path / "main.xml"
    world.write_text(f'<mujoco><worldbody>{TABLE.format(table="")}'
                     f'{BODY.format(name="a", x=0.3, y=0.2, body="", geom="")}</worldbody>'
                     f'<include file="part.xml"/></mujoco>')
    err = refused(world, capsys)
    assert "(in it or in a file it includes) is not UTF-8" in err


def test_an_unknown_declared_encoding(tmp_path: Path, capsys) -> None:
    world = tmp_path / "w.xml"
    world.write_text(world_text(declaration='<?xml version="1.0" encoding="klingon"?>\n'))
    assert "unknown encoding: klingon" in refused(world, capsys)


# ------------------------------------------------------------------ MuJoCo's own messages


def refused_fd(world: Path, capfd, *, target: str = "a") -> str:
    """As :func:`refused`, with the C-level stderr captured too (where MuJoCo prints), and
    no MUJOCO_LOG.TXT left in the working folder (the test's own)."""
    out = world.parent / "out" / "s.yaml"
    try:
        code = main(["scene", "import-mjcf", str(world), "--out", str(out), "--target", target])
    except SystemExit as e:
        code = int(e.code or 0)
    err = capfd.readouterr().err
    assert code == 2 and err.count("\n") == 1 and err.startswith("ocl: error: "), err
    assert str(world) in err and not out.parent.exists()
    assert not Path("MUJOCO_LOG.TXT").exists()
    return err


@pytest.fixture()
def here(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The test's folder as the working folder: where MuJoCo would write its log file."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize(("change", "message"), [
    ({"geom": ' mass="nan"'}, "a <geom> in body 'a': mass=\"nan\" holds NaN"),
    ({"table": ' friction="nan 0.005 0.0001"'},
     "geom 'table': friction=\"nan 0.005 0.0001\" holds NaN"),
    ({"body": ' quat="nan 0 0 1"'}, "body 'a': quat=\"nan 0 0 1\" holds NaN"),
    ({"body": ' quat="inf 0 0 1"'}, "body 'a': quat is not finite (nan 0 0 0)"),
])
def test_a_nan_anywhere_is_one_error_naming_where(here: Path, change, message, capfd) -> None:
    world = here / "w.xml"
    world.write_text(world_text(**change))
    assert message in refused_fd(world, capfd)


def test_a_nan_in_an_included_file(here: Path, capfd) -> None:
    (here / "part.xml").write_text('<mujoco><worldbody><geom name="wall" type="box" '
                                   'pos="0.6 0 0.1" size="0.02 0.4 0.1" friction="1 nan 0"/>'
                                   '</worldbody></mujoco>')
    world = here / "w.xml"
    world.write_text(world_text(top='<include file="part.xml"/>'))
    err = refused_fd(world, capfd)
    assert "geom 'wall': friction=\"1 nan 0\" (in part.xml, included) holds NaN" in err


def test_what_mujoco_warns_while_failing_is_in_the_one_line(here: Path, capfd) -> None:
    world = here / "w.xml"
    world.write_text('<mujoco><include file="."/><worldbody/></mujoco>')
    err = refused_fd(world, capfd)
    assert "Empty file '.'" in err and "(MuJoCo warned: File size over 2GB" in err
    world.write_text(world_text(top='<size memory="1K"/>'))
    assert "stack overflow" in refused_fd(world, capfd)


def test_an_arena_too_small_for_the_worlds_own_contacts_is_a_note(here: Path, capfd) -> None:
    world = here / "w.xml"
    world.write_text(world_text(top='<size memory="1500"/>'))
    assert main(["scene", "import-mjcf", str(world), "--out", str(here / "s.yaml"),
                 "--target", "a"]) == 0
    out, err = capfd.readouterr()
    assert err == "" and "MuJoCo warned while loading the world" in out
    assert "Too many contacts" in out and not Path("MUJOCO_LOG.TXT").exists()


@pytest.mark.parametrize("memory", ["2K", "3K", "6K"])
def test_an_arena_that_overflows_on_the_first_state_is_a_note_or_a_refusal(
        here: Path, capfd, memory: str) -> None:
    """The same small arena is a warning in one MuJoCo release and a fatal stack overflow
    in another (4.0.1 at 2K-6K for this world): a note, or one line naming the file and
    what to give it, never a traceback."""
    world = here / "w.xml"
    world.write_text(world_text(top=f'<size memory="{memory}"/>'))
    out = here / "out" / "s.yaml"
    code = main(["scene", "import-mjcf", str(world), "--out", str(out), "--target", "a"])
    said, err = capfd.readouterr()
    if code == 0:
        assert err == "" and out.exists(), said
    else:
        assert code == 2 and err.count("\n") == 1 and str(world) in err, err
        assert "stack overflow" in err and "<size memory=" in err
        assert not out.parent.exists()


def test_a_rollout_that_blows_up_prints_nothing_and_writes_no_log(here: Path, capfd) -> None:
    import numpy as np

    from ocl.backend import RolloutBatch, WorldParams
    from ocl.engines import create_backend

    scene = load("default")
    with create_backend("mujoco", scene, workers=2) as be:
        states = np.tile(be.get_state(), (4, 1))
        states[:, 1:40] = 1e30
        result = be.rollout(RolloutBatch((WorldParams.nominal(scene),), np.zeros(4, dtype=int),
                                         states, np.full((4, 5, 3), 0.5)))
    assert result.blown_up.all()
    assert capfd.readouterr().err == "" and not Path("MUJOCO_LOG.TXT").exists()


def test_a_python_warning_of_the_bindings_is_a_note_too(here: Path, capfd) -> None:
    """MuJoCo's bindings raise some compiler messages as Python warnings ("Inertia matrix
    is too close to singular"), which Python prints on stderr: here, about the world's own
    robot, which the import leaves out."""
    world = export_mjcf(load("push_default"), here / "w.xml")
    text = world.read_text()
    inertial = re.search(r'<inertial pos="[^"]*" mass="1(\.0)?"', text)  # the gripper link
    assert inertial is not None
    world.write_text(text.replace(inertial.group(0), re.sub(
        r'mass="[^"]*"', 'mass="1e30"', inertial.group(0)), 1))
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "ocl.cli", "scene", "import-mjcf", str(world),
                           "--out", str(here / "s.yaml")], capture_output=True, text=True,
                          cwd=here)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    assert "Inertia matrix is too close to singular" in proc.stdout
    assert not (here / "MUJOCO_LOG.TXT").exists()
