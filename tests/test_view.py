"""``ocl view``: the 3-D view's geometry (no browser), its sources and errors, the static
export, and the served page in a real headless Chromium (drawn, no console errors, no
outside network, the time slider changes the picture, Ctrl-C exits 130 with one line)."""

from __future__ import annotations

import dataclasses
import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from _browser import (
    Browser,
    canvas_region,
    drawn,
    free_port,
    greens,
    local,
    pixels,
    shelf_browns,
)
from _cli import run_cli

from ocl import catalog as scenes
from ocl.cli.view import load_source
from ocl.execution.episode import EpisodeReport
from ocl.experiment.store import STORE, EpisodeOutcome, ResultStore
from ocl.geometry import matrix_quaternion
from ocl.robots import robot_model
from ocl.robots.planar import gripper_height
from ocl.view.scene3d import (
    START_OPACITY,
    build_view,
    executed_line,
    plan_lines,
    rgb,
    sample_points,
    yaw_quaternion,
)
from ocl.viz import NON_ROBUST_COLOR, ROBUST_COLOR


@pytest.fixture(scope="module")
def episode_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A stored open-loop episode on the default scene (``ocl --method ol --out DIR``)."""
    out = tmp_path_factory.mktemp("episode")
    assert run_cli(["--method", "ol", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def report(episode_dir: Path) -> EpisodeReport:
    return EpisodeReport.from_json((episode_dir / "report.json").read_text())


# --------------------------------------------------------------------------------- geometry


def test_scene_at_rest_has_every_object_its_geometry_and_the_gripper() -> None:
    scene = scenes.load("default")
    view = build_view(scene)
    assert view.frames == 1 and not any(b.moves for b in view.bodies)
    assert view.body("static/shelf_surface").geometry.kind == "box"
    for o in scene.objects:
        b = view.body(f"objects/{o.name}")
        assert b.geometry.kind == o.shape.kind
        np.testing.assert_allclose(b.positions[0], [o.pose.x, o.pose.y, scene.resting_z(o)])
        np.testing.assert_allclose(b.quaternions[0], yaw_quaternion(o.pose.yaw))
        assert b.color == rgb(o.color)
    palm = view.body("robot/palm")
    x, y, _ = scene.robot.initial
    np.testing.assert_allclose(palm.positions[0], [x, y, gripper_height(scene)])
    assert {"robot/finger_left", "robot/finger_right"} <= {b.name for b in view.bodies}
    assert not view.lines and not view.points
    assert dict(view.info)["episode"].startswith("none")


def test_episode_frames_follow_the_executed_trajectory(report: EpisodeReport) -> None:
    scene = scenes.load("default")
    view = build_view(scene, report)
    pos = np.array(report.executed_positions)
    assert view.frames == report.actions + 1 == len(pos)
    np.testing.assert_allclose(view.times, np.arange(view.frames) * scene.task.dt)
    k = scene.index(scene.task.target)
    target = view.body("objects/target")
    np.testing.assert_allclose(target.positions, pos[:, k])
    start = view.body("start/target")
    assert start.opacity == START_OPACITY and not start.moves
    np.testing.assert_allclose(start.positions[0], pos[0, k])
    # The execution world's drawn object sizes.
    s = report.true_params["size_scale"][k]
    assert target.geometry.radius == pytest.approx(scene.objects[k].shape.radius * s)
    # The gripper is where the executed joints put it, at every step.
    joints = np.array(report.executed_joints)
    palm = view.body("robot/palm")
    np.testing.assert_allclose(palm.positions[:, :2], joints[:, :2])
    np.testing.assert_allclose(palm.quaternions, yaw_quaternion(joints[:, 2]), atol=1e-12)
    g = robot_model(scene).frame_from_joints(joints).point
    np.testing.assert_allclose(view.lines[-1].points, g)
    info = dict(view.info)
    assert info["method"] == "OL" and info["result"] == "SUCCESS"
    assert info["actions"].startswith(f"{report.actions} (")
    assert view.frame_at(0.0) == 0 and view.frame_at(1e9) == view.frames - 1


def test_plan_segments_take_the_png_colours_and_samples_are_drawn(
        report: EpisodeReport) -> None:
    scene = scenes.load("default")
    n = len(report.plan_joints) - 1
    rng = np.random.default_rng(0)
    k = len(scene.objects)
    still = np.array(report.plan_positions[:1] * (n + 1))  # nothing moves...
    samples = np.tile(still, (3, 2, 1, 1, 1))  # (W=3, N_c=2, N+1, K, 3)
    samples[..., 1, :] += rng.normal(0, 0.01, samples[..., 1, :].shape)  # ...but object 1
    r = dataclasses.replace(report, segments=((0, 2, True), (2, n, False)),
                            metric_samples=samples.tolist())
    view = build_view(scene, r)
    robust, mpc = view.lines[0], view.lines[1]
    assert robust.color == rgb(ROBUST_COLOR) and mpc.color == rgb(NON_ROBUST_COLOR)
    assert len(robust.points) == 3 and len(mpc.points) == n - 1
    np.testing.assert_allclose(robust.points[-1], mpc.points[0])
    assert len(view.points) == 3  # one cloud per world
    assert all(len(p.points) == 2 * (n + 1) for p in view.points)  # only the moved object
    assert dict(view.info)["segments"] == f"0-2 open-loop, 2-{n} MPC"
    assert k == np.array(report.executed_positions).shape[1]


def test_plan_lines_and_samples_in_other_colours(report: EpisodeReport) -> None:
    """What the workbench draws a kept run with: the same lines and points, recoloured."""
    scene = scenes.load("default")
    n = len(report.plan_joints) - 1
    a, b = (0.1, 0.2, 0.3), (0.4, 0.5, 0.6)
    lines = plan_lines(scene, report.plan_joints, [(0, 2, True), (2, n, False)],
                       colors=(a, b), width=0.02)
    assert [(line.name, line.color, line.width) for line in lines] == [
        ("plan/segment_0_robust", a, 0.02), ("plan/segment_1_mpc", b, 0.02)]
    assert [line.name for line in plan_lines(scene, report.plan_joints, [])] == ["plan/path"]
    samples = np.tile(np.array(report.plan_positions)[None, None], (2, 2, 1, 1, 1))
    samples[..., 0, :] += np.linspace(0, 0.01, n + 1)[None, None, :, None]
    clouds = sample_points(samples, color=a)
    assert len(clouds) == 2 and all(np.allclose(c.colors, a) for c in clouds)
    np.testing.assert_allclose(executed_line(scene, report.executed_joints).points,
                               robot_model(scene).frame_from_joints(
                                   np.array(report.executed_joints)).point)


def test_panda_links_are_meshes_at_the_urdf_frames() -> None:
    scene = scenes.load("panda_shelf")
    view = build_view(scene)
    model = robot_model(scene)
    frames = model.link_frames(np.array(scene.robot.initial))
    hand = view.body("robot/panda_hand")
    assert hand.geometry.kind == "mesh" and len(hand.geometry.faces) > 10
    np.testing.assert_allclose(hand.positions[0], frames["panda_hand"][:3, 3])
    q = hand.quaternions[0]
    w, x, y, z = q
    rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                    [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                    [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    np.testing.assert_allclose(rot, frames["panda_hand"][:3, :3], atol=1e-9)
    assert view.floor <= frames["panda_link0"][2, 3]


def test_a_kuka_episode_is_drawn_with_its_links_at_every_step(tmp_path: Path) -> None:
    """``ocl --scene kuka_shelf --out DIR`` then ``ocl view DIR --export``: the KUKA's STL
    links, posed by the URDF chain at each executed step, G's path the model's."""
    out = tmp_path / "kuka"
    assert run_cli(["--scene", "kuka_shelf", "--method", "ol", "--set", "s=2", "--set",
                    "i_max=1", "--set", "sto_s=2", "--set", "sto_i_max=1", "--set", "n_c=2",
                    "--set", "n_w=1", "--out", str(out)]) == 0
    scene, r = load_source(str(out))
    assert scene.name == "kuka_shelf" and r is not None
    view = build_view(scene, r)
    model = robot_model(scene)
    joints = np.array(r.executed_joints)
    flange = view.body("robot/lbr_iiwa_link_7")
    assert flange.geometry.kind == "mesh" and flange.moves
    frames = model.link_frames(joints)
    np.testing.assert_allclose(flange.positions, frames["lbr_iiwa_link_7"][:, :3, 3])
    np.testing.assert_allclose(view.lines[-1].points, model.frame_from_joints(joints).point)
    assert {f"robot/lbr_iiwa_link_{i}" for i in range(8)} <= {b.name for b in view.bodies}
    html = tmp_path / "kuka.html"
    assert run_cli(["view", str(out), "--export", str(html)]) == 0
    assert html.stat().st_size > 10_000


def test_matrix_quaternion_inverts_yaw_turns() -> None:
    for yaw in (0.0, 0.3, -2.0, np.pi, 3.0):
        c, s = np.cos(yaw), np.sin(yaw)
        m = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        q = yaw_quaternion(yaw)
        np.testing.assert_allclose(matrix_quaternion(m), q if q[0] >= 0 else -q, atol=1e-12)


@pytest.fixture(scope="module")
def mesh_scene(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import pybullet_data

    out = tmp_path_factory.mktemp("meshes") / "meshscene.yaml"
    pattern = str(Path(pybullet_data.getDataPath()) / "random_urdfs" / "00*" / "*.obj")
    assert run_cli(["scene", "generate", "--seed", "3", "--meshes", pattern, "--objects", "3",
                    "--out", str(out)]) == 0
    return out


def test_imported_meshes_are_drawn_from_their_files(mesh_scene: Path) -> None:
    scene = scenes.load(mesh_scene)
    view = build_view(scene)
    for o in scene.objects:
        g = view.body(f"objects/{o.name}").geometry
        assert g.kind == "mesh" and len(g.faces) > 0
        # The drawn mesh is the object's: its lowest point rests on the shelf, and it fits
        # in the footprint disc the importer wrote.
        assert g.vertices[:, 2].min() == pytest.approx(-o.shape.half_height, abs=2e-3)
        r = np.hypot(g.vertices[:, 0], g.vertices[:, 1]).max()
        assert r == pytest.approx(o.shape.footprint_radius, rel=0.05)


# ----------------------------------------------------------------------------- sources, CLI


def _experiment(tmp: Path, report: EpisodeReport) -> Path:
    folder = tmp / "exp"
    (folder / "scenes").mkdir(parents=True)
    scenes.save(scenes.load("default"), folder / "scenes" / "default.yaml")
    with ResultStore(folder / STORE) as store:
        store.record(EpisodeOutcome("default", "ol", 0, "ok", report.to_json(indent=None),
                                    None, None, 0.0, 1.0, "test"))
        store.record(EpisodeOutcome("default", "cc", 0, "error", None, "boom", None, 0.0, 1.0,
                                    "test"))
    return folder


def test_sources_episode_folder_report_experiment_and_scene(
        tmp_path: Path, episode_dir: Path, report: EpisodeReport) -> None:
    for src in (episode_dir, episode_dir / "report.json"):
        scene, r = load_source(str(src))
        assert scene.name == "default" and r == report
    exp = _experiment(tmp_path, report)
    scene, r = load_source(str(exp), episode="default/ol/0")
    assert scene.name == "default" and r == report
    scene, r = load_source("panda_shelf")
    assert scene.robot.type == "panda" and r is None


@pytest.mark.parametrize("argv, message", [
    (["{exp}"], "choose an episode with --episode SCENE/METHOD/SEED (stored: default/ol/0)"),
    (["{exp}", "--episode", "default/ol"], "expected SCENE/METHOD/SEED"),
    (["{exp}", "--episode", "default/ocl/0"], "no stored episode default/ocl/0"),
    (["{exp}", "--episode", "default/cc/0"], "failed and has no report: boom"),
    (["default", "--episode", "default/ol/0"], "--episode is for experiment folders"),
    (["{tmp}"], "holds neither report.json"),
    (["{renamed}"], "not a shipped scene: give its file with --scene FILE"),
    (["{params}", "--export", "{tmp}/x.html"], "true_params: expected a mapping"),  # fuzzer
])
def test_bad_sources_are_one_line_exit_2(tmp_path: Path, report: EpisodeReport,
                                         capsys: pytest.CaptureFixture[str], argv: list[str],
                                         message: str) -> None:
    exp = _experiment(tmp_path, report)
    renamed = tmp_path / "renamed.json"
    renamed.write_text(json.dumps({**report.to_dict(), "scene": "no_such_scene"}))
    params = tmp_path / "params.json"
    params.write_text(json.dumps({**report.to_dict(), "true_params": True}))
    empty = tmp_path / "empty"
    empty.mkdir()
    argv = [a.format(exp=exp, tmp=empty, renamed=renamed, params=params) for a in argv]
    assert run_cli(["view", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err


def test_without_the_view_extra_one_line_names_the_install(tmp_path: Path) -> None:
    code = ("import sys; sys.modules['viser'] = None\n"
            "from ocl.cli import main\nsys.exit(main(sys.argv[1:]))")
    for argv in (["view", "default"], ["--view", "--method", "ol"]):
        proc = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True,
                              text=True, timeout=120, cwd=tmp_path)
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.count("\n") == 1 and 'pip install "ocl[view]"' in proc.stderr
        assert proc.stdout == ""  # --view checks before running the episode


def test_export_is_one_html_file_with_the_recording_embedded(tmp_path: Path,
                                                             episode_dir: Path) -> None:
    out = tmp_path / "episode.html"
    assert run_cli(["view", str(episode_dir), "--export", str(out)]) == 0
    html = out.read_text()
    assert "__VISER_EMBED_DATA__" in html
    # No script, style or image is fetched from anywhere.
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html)


def test_help_texts_name_the_defaults(capsys: pytest.CaptureFixture[str]) -> None:
    assert run_cli(["view", "--help"]) == 0
    text = capsys.readouterr().out
    assert "127.0.0.1" in text and "8080" in text and "--episode" in text


# ---------------------------------------------------------------------------------- browser


def _settled_shot(browser: Browser, path: Path, timeout: float = 60.0) -> np.ndarray:
    """The canvas region once the scene is drawn and the picture has settled (the client
    fades the scene in as it loads, and pose updates arrive over the websocket): two
    screenshots half a second apart agree, and the scene shows in them (a page still
    waiting for the scene is as still as a finished one; on a loaded machine it can wait
    for seconds). The last screenshot is saved to ``path``; past ``timeout`` the last one
    is returned, for the caller's assertions to say what is missing."""
    deadline = time.monotonic() + timeout
    previous = None
    while True:
        region = canvas_region(pixels(browser.screenshot(path)))
        if (previous is not None and drawn(region)
                and (np.abs(region - previous).sum(axis=-1) > 30).sum() < 50):
            return region
        if time.monotonic() > deadline:
            return region
        previous = region
        browser.wait(0.5)


def test_served_view_draws_the_episode_and_the_slider_moves_it(
        tmp_path: Path, episode_dir: Path, report: EpisodeReport, chromium: str) -> None:
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "ocl.cli", "view", str(episode_dir),
                             "--port", str(port)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        m = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        assert m, (line, proc.stderr.read() if proc.poll() is not None else "")
        assert int(m.group(1)) == port
        with Browser(executable=chromium) as browser:
            browser.goto(m.group(0))
            browser.wait_for("!!(document.querySelector('canvas') && "
                             "document.querySelector('[role=slider]'))")
            region = _settled_shot(browser, tmp_path / "start.png")
            img = pixels((tmp_path / "start.png").read_bytes())
            assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200, "blank page"
            assert greens(region) > 30, "the green target is not drawn"
            assert shelf_browns(region) > 2000, "the shelf is not drawn"
            # Move the time slider as a user would: focus its thumb, press End.
            browser.evaluate("document.querySelector('[role=slider]').focus()")
            browser.press("End", 35)
            browser.wait_for(f"document.querySelector('[role=slider]')"
                             f".getAttribute('aria-valuenow') == '{report.actions}'", 10)
            browser.wait_for(f"document.body.innerText.includes("
                             f"'step {report.actions} of {report.actions}')", 10)
            last = _settled_shot(browser, tmp_path / "end.png")
            changed = int((np.abs(last - region).sum(axis=-1) > 60).sum())
            assert changed > 500, "moving the slider did not change the picture"
            assert drawn(last)
            assert browser.console_errors() == []
            outside = [u for u in browser.requested_urls() if not local(u)]
            assert outside == [], outside

    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and err == "ocl: interrupted\n", (proc.returncode, err)


def test_export_plays_from_disk_without_ocl(tmp_path: Path, episode_dir: Path,
                                            chromium: str) -> None:
    html = tmp_path / "episode.html"
    assert run_cli(["view", str(episode_dir), "--export", str(html)]) == 0
    with Browser(executable=chromium) as browser:
        browser.goto(html.as_uri())
        browser.wait_for("!!document.querySelector('canvas')")
        deadline = time.monotonic() + 25  # it plays as it loads: wait until drawn
        while not drawn(exported := canvas_region(pixels(
                browser.screenshot(tmp_path / "export.png")))) and (
                time.monotonic() < deadline):
            browser.wait(0.5)
        assert drawn(exported), "the export does not draw the episode"
        assert browser.console_errors() == []
        assert [u for u in browser.requested_urls() if not local(u)] == []
