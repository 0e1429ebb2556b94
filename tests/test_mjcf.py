"""Scenes from and to MuJoCo MJCF worlds: the export is the backend's world, export then
import gives the scene back, the test benchmark world imports for both robots and runs in
both engines, and every bad world is one line, exit 2, nothing written.

The worlds are written for these tests: ``tests/data/mjcf/benchmark/`` (a seven-joint arm in
front of a bookshelf with twenty objects, in the style of published shelf benchmarks) and
small ones written inline.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh  # the 'meshes' extra, which the 'test' extra brings

from ocl import catalog
from ocl import scene as S
from ocl.cli import main
from ocl.engines import create_backend
from ocl.errors import SceneError
from ocl.mjcf.export import export_mjcf
from ocl.mjcf.importer import import_mjcf, import_mjcf_file

DATA = Path(__file__).parent / "data" / "mjcf"
BENCHMARK = DATA / "benchmark" / "shelf_clutter.xml"


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        code = main(argv)
    except SystemExit as e:  # argparse's own exits
        code = int(e.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


def _world(folder: Path, objects: str, *, static: str | None = None, top: str = "",
           tail: str = "", name: str = "world.xml") -> Path:
    """A small world: a 0.5 x 0.8 m table whose top is at z = 0 (or ``static``), and
    ``objects`` (MJCF bodies) on it."""
    table = ('<geom name="table" type="box" pos="0.25 0 -0.02" size="0.25 0.4 0.02"/>'
             if static is None else static)
    path = folder / name
    path.write_text(f'<mujoco model="t">{top}<worldbody>{table}{objects}</worldbody>{tail}'
                    f'</mujoco>\n')
    return path


BOX = ('<body name="{n}" pos="{x} {y} 0.05"><freejoint/>'
       '<geom type="box" size="0.03 0.03 0.05"/></body>')


# ---------------------------------------------------------------------------- the export


def _models(name: str, tmp_path: Path) -> tuple[S.Scene, mujoco.MjModel, object]:
    scene = catalog.load(name)
    path = export_mjcf(scene, tmp_path / f"{name}.xml")
    return scene, mujoco.MjModel.from_xml_path(str(path)), create_backend("mujoco", scene,
                                                                          workers=1)


@pytest.mark.parametrize("name", ["default", "panda_shelf", "push_default", "kuka_shelf"])
def test_the_exported_world_is_the_backends(name: str, tmp_path: Path) -> None:
    """Field by field the compiled world the backend builds (but for the start put in the
    joints' ref and the servos' bias), and the same motion until the first contact."""
    scene, m, be = _models(name, tmp_path)
    b = be._model  # the backend's own compiled world
    assert (m.nbody, m.ngeom, m.njnt, m.nu, m.neq) == (b.nbody, b.ngeom, b.njnt, b.nu, b.neq)
    for f in ("body_mass", "body_inertia", "body_ipos", "body_iquat", "geom_size",
              "geom_friction", "geom_priority", "geom_contype", "geom_conaffinity",
              "geom_condim", "geom_solref", "jnt_type", "jnt_axis", "jnt_range",
              "dof_damping", "actuator_gainprm", "actuator_dyntype", "jnt_actfrcrange",
              "body_gravcomp", "jnt_actgravcomp"):
        assert np.allclose(getattr(m, f), getattr(b, f), rtol=0, atol=1e-12), f
    for f in ("timestep", "cone", "integrator", "disableflags"):
        assert getattr(m.opt, f) == getattr(b.opt, f), f
    n = scene.robot.n_joints
    # the deliberate differences: servo bias kp * initial, joint ref = initial
    assert np.allclose(m.actuator_biasprm[:n, 0], m.actuator_gainprm[:n, 0]
                       * np.asarray(scene.robot.initial))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    obs = be.observe()
    assert np.array_equal(d.qpos[:n], obs.joints)
    bodies = [m.body(o.name).id for o in scene.objects]
    adr = [m.jnt_qposadr[m.body_jntadr[i]] for i in bodies]
    # free motion, away from the shelf (the planar gripper backs off, the arm swings slowly)
    u = np.zeros(n)
    u[0] = -0.2
    for _ in range(3):
        be.step(u)
        for _ in range(scene.task.substeps):
            d.ctrl[:n] = u
            d.ctrl[n:2 * n] = u
            mujoco.mj_step(m, d)
        obs = be.observe()
        assert np.allclose(d.qpos[:n], obs.joints, rtol=0, atol=1e-6)
        assert np.allclose([d.qpos[a:a + 3] for a in adr], obs.positions, rtol=0, atol=1e-12)
    be.close()


# ------------------------------------------------------------------------- round trips


def _numbers(scene: S.Scene) -> dict[str, float]:
    """Every pose, size, mass and friction of a scene by name, for comparisons."""
    out: dict[str, float] = {}
    for o in scene.objects:
        s = o.shape
        sizes = (s.half_extents if isinstance(s, S.Box) else (s.radius, s.half_height)
                 if isinstance(s, S.Cylinder) else (s.half_height, s.footprint_radius,
                                                    *s.mass_properties.inertia,
                                                    *s.mass_properties.frame))
        for k, v in enumerate((o.pose.x, o.pose.y, o.pose.yaw, o.mass, o.friction, *sizes)):
            out[f"{o.name}.{k}"] = float(v)
    for k, v in enumerate(dataclasses.astuple(scene.shelf)[:8]):
        out[f"shelf.{k}"] = float(v)
    for b in scene.obstacles:
        for k, v in enumerate((*b.pos, *b.half_extents, b.yaw)):
            out[f"{b.name}.{k}"] = float(v)
    return out


@pytest.mark.parametrize("which", ["default", "panda_shelf", "push_default", "kuka_shelf",
                                   "generated"])
def test_export_then_import_gives_the_scene_back(which: str, tmp_path: Path) -> None:
    if which == "generated":
        from ocl.catalog import generate_scene

        scene = generate_scene(3)
    else:
        scene = catalog.load(which)
    world = export_mjcf(scene, tmp_path / "world.xml")
    back = import_mjcf_file(world, tmp_path / "back.yaml").scene  # no --target: recorded
    assert back.replace(name=scene.name, source=None) == scene.replace(source=None)
    a, b = _numbers(scene), _numbers(back)
    assert a.keys() == b.keys()
    assert max(abs(a[k] - b[k]) for k in a) == 0.0


@pytest.fixture(scope="module")
def mesh_scene(tmp_path_factory: pytest.TempPathFactory) -> S.Scene:
    """The default scene with two imported meshes: a ring (V-HACD parts) and a turned box."""
    from ocl.meshes.geometry import Decomposition, DecompositionCache
    from ocl.meshes.importer import MeshImport, import_into

    folder = tmp_path_factory.mktemp("meshes")
    ring = folder / "ring.stl"
    trimesh.creation.annulus(r_min=0.02, r_max=0.033, height=0.03, sections=24).export(ring)
    box = trimesh.creation.box(extents=(0.06, 0.03, 0.04))
    box.apply_transform(trimesh.transformations.rotation_matrix(0.5, (0, 0, 1)))
    box.export(folder / "tbox.stl")
    scene, _ = import_into(catalog.load("default"), [MeshImport(ring),
                                               MeshImport(folder / "tbox.stl", mass=0.4)],
                           folder / "scene" / "meshes.yaml",
                           decomposition=Decomposition(resolution=10_000, max_parts=4),
                           cache=DecompositionCache(folder / "cache"))
    return scene


def test_round_trip_of_a_scene_with_imported_meshes(mesh_scene: S.Scene, tmp_path: Path) -> None:
    world = export_mjcf(mesh_scene, tmp_path / "x" / "world.xml")
    assert (tmp_path / "x" / "meshes" / "ring" / "visual.obj").is_file()  # copied beside it
    assert "meshes/ring/part_0.obj" in world.read_text()  # relative paths
    back = import_mjcf_file(world, tmp_path / "y" / "back.yaml").scene
    a, b = _numbers(mesh_scene), _numbers(back)
    assert a.keys() == b.keys()
    assert max(abs(a[k] - b[k]) for k in a) <= 1e-9
    for o, p in zip(mesh_scene.objects, back.objects, strict=True):
        if not isinstance(o.shape, S.Mesh):
            assert o == p
            continue
        assert isinstance(p.shape, S.Mesh) and p.shape.simulable
        assert Path(p.shape.file).is_relative_to((tmp_path / "y" / "meshes").absolute())
        assert p.shape.mass_properties.volume == pytest.approx(
            o.shape.mass_properties.volume, rel=1e-12)
        for part_a, part_b in zip(o.shape.parts, p.shape.parts, strict=True):
            va = np.unique(trimesh.load(part_a, process=False).vertices, axis=0)
            vb = np.unique(trimesh.load(part_b, process=False).vertices, axis=0)
            assert va.shape == vb.shape  # the same convex parts, to round-off
            assert np.abs(va - vb).max() <= 1e-15


def test_an_exported_mesh_world_simulates(mesh_scene: S.Scene, tmp_path: Path) -> None:
    world = export_mjcf(mesh_scene, tmp_path / "world.xml")
    m = mujoco.MjModel.from_xml_path(str(world))
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_NATIVECCD  # the backend's pipeline
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    start = d.xpos.copy()
    for _ in range(400):  # 2 s at rest
        mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos))
    moved = np.linalg.norm(d.xpos - start, axis=1)
    assert moved.max() < 2e-3, moved.max()


def test_a_fixed_object_comes_back_fixed(tmp_path: Path) -> None:
    scene = catalog.load("default")
    objects = list(scene.objects)
    objects[1] = dataclasses.replace(objects[1], movable=False)
    scene = scene.replace(objects=tuple(objects))
    world = export_mjcf(scene, tmp_path / "world.xml")
    assert 'name="free_box_front"' not in world.read_text()  # no free joint: static
    back = import_mjcf(world, name=scene.name).scene
    assert back == scene.replace(source=None)


def test_the_recorded_target_and_an_override(tmp_path: Path) -> None:
    world = export_mjcf(catalog.load("default"), tmp_path / "world.xml")
    assert import_mjcf(world).scene.task.target == "target"
    assert import_mjcf(world, target="box_front").scene.task.target == "box_front"
    # another robot type: the world's recorded planar gripper is replaced
    panda = import_mjcf(world, robot="panda").scene
    assert panda.robot.type == "panda"
    assert panda.task.horizon == catalog.load("panda_shelf").task.horizon


# ------------------------------------------------------------------- the benchmark world


@pytest.fixture(scope="module")
def benchmark(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[S.Scene, str]]:
    """The benchmark world imported with each robot through the CLI: scene and stdout."""
    folder = tmp_path_factory.mktemp("benchmark")
    out: dict[str, tuple[S.Scene, str]] = {}
    for robot in ("planar_gripper", "panda", "kuka_iiwa"):
        import contextlib
        import io

        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            code = main(["scene", "import-mjcf", str(BENCHMARK), "--out",
                         str(folder / f"{robot}.yaml"), "--target", "goal", "--robot", robot])
        assert code == 0
        out[robot] = (catalog.load(folder / f"{robot}.yaml"), buf.getvalue())
    return out


def test_the_benchmark_world_maps_onto_a_scene(benchmark) -> None:
    scene, printed = benchmark["planar_gripper"]
    assert len(scene.objects) == 20 and scene.task.target == "goal"
    sh = scene.shelf  # the bottom board: its top at 0.45, its extent the shelf's
    assert (sh.x_min, sh.depth, sh.y_center, sh.width, sh.surface_z, sh.thickness) == \
        (0.35, 0.4, 0.0, 0.8, 0.45, 0.04)
    assert sh.walls == ()  # the panels run from the floor: obstacles, exact boxes
    assert {b.name for b in scene.obstacles} == {"middle_board", "top_board", "side_left",
                                                 "side_right", "back_panel"}
    back = next(b for b in scene.obstacles if b.name == "back_panel")
    assert back.pos == (0.76, 0.0, 0.45) and back.half_extents == (0.01, 0.43, 0.45)
    o = {x.name: x for x in scene.objects}
    # orientations: degrees (compiler angle), euler, axis-angle, quaternion, a frame
    assert o["crate_1"].pose.yaw == pytest.approx(math.radians(30), abs=1e-11)
    assert o["box_wide"].pose.yaw == pytest.approx(math.radians(-45), abs=1e-11)
    assert o["crate_2"].pose.yaw == pytest.approx(math.radians(30), abs=1e-6)
    assert o["crate_6"].pose.yaw == pytest.approx(math.radians(200), abs=1e-11)
    assert (o["crate_7"].pose.x, o["crate_7"].pose.y) == pytest.approx((0.62, 0.15), abs=1e-12)
    assert o["crate_7"].pose.yaw == pytest.approx(math.radians(105), abs=1e-11)
    lying = o["crate_3"]  # turned 90° about x: it stands on its 6 x 10 cm face
    assert lying.shape.half_extents[2] == 0.04
    assert sorted(lying.shape.half_extents[:2]) == [0.03, 0.05]
    assert math.cos(2 * lying.pose.yaw) == pytest.approx(-1.0, abs=1e-12)  # a quarter turn
    # masses: given, or MuJoCo's from density
    assert o["box_wide"].mass == 0.3
    assert o["box_flat"].mass == pytest.approx(1200 * 0.09 * 0.09 * 0.04, rel=1e-12)
    assert o["can_1"].mass == pytest.approx(500 * math.pi * 0.03**2 * 0.12, rel=1e-12)
    assert o["can_7"].mass == 0.5  # an explicit inertial
    # friction as MuJoCo combines it with the board's 0.8: cans have priority, crates not
    assert o["can_1"].friction == 0.4 and o["crate_1"].friction == 0.8
    # colours: a material's, a drawn (non-colliding) geom's, a geom's own
    assert o["crate_1"].color == (0.76, 0.6, 0.42, 1.0)
    assert o["crate_2"].color == (1.0, 0.85, 0.1, 1.0)
    assert o["goal"].color == (0.1, 0.75, 0.2, 1.0)
    # touching objects are kept where they are: can_2 is 0.5 mm into can_1
    d = math.hypot(o["can_1"].pose.x - o["can_2"].pose.x, o["can_1"].pose.y - o["can_2"].pose.y)
    assert d == pytest.approx(0.0595, abs=1e-12)
    # randomised worlds draw around the world's own values (0.17-0.5 kg, friction 0.4-0.8),
    # spread as the default scene's Table I bounds spread its 0.65 kg and 0.3
    assert scene.uncertainty.mass == (0.13, 0.615)
    assert scene.uncertainty.friction == (0.267, 1.07)
    assert "1 object started up to 2 mm above or below the surface" in printed
    assert "left out the world's robot (11 bodies from 'link0', its base at -0.1,0,0.3,0 " \
        in printed
    assert "'floor', 'pedestal'" in printed and "timestep 0.002 s is not kept" in printed
    assert "damping" not in printed  # free joints without damping: nothing to say


def test_the_benchmark_robot_starts_in_front_of_the_open_side(benchmark) -> None:
    from ocl.robots import robot_model

    planar, _ = benchmark["planar_gripper"]
    panda, printed = benchmark["panda"]
    assert planar.robot.type == "planar_gripper" and panda.robot.type == "panda"
    assert planar.robot.initial[0] <= planar.shelf.x_min - 0.06 and planar.robot.initial[1] == 0
    assert panda.robot.base[2] == pytest.approx(panda.shelf.surface_z - 0.5, abs=1e-12)
    assert panda.robot.base[0] <= panda.shelf.x_min - 0.5
    assert panda.robot.initial == catalog.load("panda_shelf").robot.initial
    kuka, _ = benchmark["kuka_iiwa"]  # where its type puts it: 0.35 m before, 0.75 m below
    assert kuka.robot.base[2] == pytest.approx(kuka.shelf.surface_z - 0.75, abs=1e-12)
    assert kuka.robot.base[0] <= kuka.shelf.x_min - 0.35
    for scene, shipped in ((panda, "panda_shelf"), (planar, "default"), (kuka, "kuka_shelf")):
        # the shipped scene's task settings, the imported world's target
        own = catalog.load(shipped).task
        assert scene.task == dataclasses.replace(own, params=dataclasses.replace(
            own.params, target=scene.task.target)) and scene.task.target == "goal"
    for scene in (planar, panda, kuka):
        assert robot_model(scene).start_overlaps() == []  # the executor's start check


@pytest.mark.parametrize("robot", ["planar_gripper", "panda", "kuka_iiwa"])
@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_the_imported_benchmark_runs_in_both_engines(benchmark, robot: str,
                                                     engine: str) -> None:
    """Stepped briefly at rest: no object jumps, touching objects included."""
    scene, _ = benchmark[robot]
    with create_backend(engine, scene, workers=1) as be:
        start = be.observe()
        for _ in range(3):
            be.step(np.zeros(scene.robot.n_joints))
        after = be.observe()
    assert after.is_finite()
    assert np.abs(after.positions - start.positions).max() < 5e-3


@pytest.mark.parametrize("robot", ["planar_gripper", "panda", "kuka_iiwa"])
def test_an_imported_world_exports_and_comes_back(benchmark, robot: str,
                                                  tmp_path: Path) -> None:
    """The imported benchmark (obstacles, no walls, a Panda at another base) exported,
    simulated in MuJoCo and imported again: the same scene."""
    scene, _ = benchmark[robot]
    world = export_mjcf(scene, tmp_path / "again.xml")
    m = mujoco.MjModel.from_xml_path(str(world))
    d = mujoco.MjData(m)
    for _ in range(200):
        mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos))
    back = import_mjcf_file(world, tmp_path / "again.yaml").scene
    assert back.replace(name=scene.name, source=None) == scene.replace(source=None)


def test_scene_show_draws_an_imported_world(benchmark, tmp_path: Path, capsys) -> None:
    scene, _ = benchmark["panda"]
    png = tmp_path / "bench.png"
    code, out, _ = _run(["scene", "show", str(scene.source), "--out", str(png)], capsys)
    assert code == 0 and "goal" in out and png.read_bytes()[:4] == b"\x89PNG"


def test_base_and_initial_override_the_default_start(tmp_path: Path, capsys) -> None:
    out = tmp_path / "s.yaml"
    code, _, _ = _run(["scene", "import-mjcf", str(BENCHMARK), "--out", str(out), "--target",
                       "goal", "--initial", "0.2,0.1,0.3"], capsys)
    assert code == 0 and catalog.load(out).robot.initial == (0.2, 0.1, 0.3)
    code, _, _ = _run(["scene", "import-mjcf", str(BENCHMARK), "--out", str(out), "--target",
                       "goal", "--robot", "panda", "--base=-0.3,0.1,0,0.2"], capsys)
    assert code == 0 and catalog.load(out).robot.base == (-0.3, 0.1, 0.0, 0.2)


# ------------------------------------------------------------------- small, odd worlds


def test_a_shelf_open_to_the_side_is_turned_to_face_the_robot(tmp_path: Path) -> None:
    """The shelf is open towards -y, where the world's robot stands: the world is turned
    by -90° about z, and a box exactly where OCL's back wall goes is the shelf's wall."""
    world = _world(tmp_path, static=(
        '<geom name="board" type="box" pos="0 0.5 -0.02" size="0.4 0.25 0.02"/>'
        '<geom name="back" type="box" pos="0 0.76 0.075" size="0.42 0.01 0.075"/>'
        '<body name="arm" pos="0 -0.2 0.1"><joint type="hinge"/>'
        '<geom type="capsule" fromto="0 0 0 0 0.2 0" size="0.02"/></body>'),
        objects='<body name="a" pos="0.1 0.4 0.05"><freejoint/>'
                '<geom type="box" size="0.03 0.02 0.05"/></body>')
    result = import_mjcf(world, target="a")
    sh, a = result.scene.shelf, result.scene.object("a")
    assert (sh.x_min, sh.depth, sh.y_center, sh.width) == (0.25, 0.5, 0.0, 0.8)
    assert sh.walls == ("back",) and (sh.wall_height, sh.wall_thickness) == (0.15, 0.02)
    assert result.scene.obstacles == ()
    assert (a.pose.x, a.pose.y) == (0.4, -0.1) and a.pose.yaw == pytest.approx(-math.pi / 2)
    assert any("turned the world by -90° about z" in n for n in result.notes)


def test_a_robot_mounted_on_the_table_leaves_the_table_behind(tmp_path: Path) -> None:
    """The arm's base hangs from the table body: the base and the arm go, the table stays."""
    world = _world(tmp_path, static=(
        '<body name="table"><geom name="top" type="box" pos="0.25 0 -0.02" size="0.25 0.4 0.02"/>'
        '<body name="base" pos="-0.2 0 0"><geom type="cylinder" size="0.06 0.05"/>'
        '<body name="link1" pos="0 0 0.1"><joint type="hinge" axis="0 0 1"/>'
        '<geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.03"/></body></body></body>'),
        objects=BOX.format(n="a", x=0.2, y=0.1))
    result = import_mjcf(world, target="a")
    assert (result.scene.shelf.x_min, result.scene.shelf.surface_z) == (0.0, 0.0)
    assert result.scene.obstacles == ()  # the base's cylinder went with the arm
    assert any("left out the world's robot (2 bodies from 'base', its base at -0.2,0,0,0"
               in n for n in result.notes), result.notes


APPROX = (
    '<body name="ball" pos="0.1 0.2 0.03"><freejoint/><geom type="sphere" size="0.03"/></body>'
    '<body name="pill" pos="0.1 -0.2 0.05"><freejoint/>'
    '<geom type="capsule" size="0.02 0.03"/></body>'
    '<body name="leaner" pos="0.3 0.2 0.05724" euler="20 0 0"><freejoint/>'
    '<geom type="box" size="0.03 0.03 0.05"/></body>'
    '<body name="a" pos="0.3 -0.1 0.05"><freejoint/><geom type="box" size="0.03 0.03 0.05"/>'
    '<site name="sa"/></body>'
    '<body name="b" pos="0.4 -0.1 0.05"><freejoint/><geom type="box" size="0.03 0.03 0.05"/>'
    '<site name="sb"/></body>'
    '<geom name="knob" type="sphere" pos="0.45 0.3 0.2" size="0.02"/>')
TENDON = ('<tendon><spatial name="string" limited="true" range="0 0.2">'
          '<site site="sa"/><site site="sb"/></spatial></tendon>')


def test_what_ocl_cannot_represent_is_refused_or_approximated(tmp_path: Path, capsys) -> None:
    world = _world(tmp_path, APPROX, tail=TENDON)
    out = tmp_path / "s.yaml"
    code, stdout, err = _run(["scene", "import-mjcf", str(world), "--out", str(out),
                              "--target", "a"], capsys)
    assert code == 2 and not out.exists() and err.count("\n") == 1
    assert re.search(r"world.xml: tendon 'string': .*--approximate", err)
    code, stdout, err = _run(["scene", "import-mjcf", str(world), "--out", str(out),
                              "--target", "a", "--approximate"], capsys)
    assert code == 0, err
    approximated = [ln for ln in stdout.splitlines() if "approximated" in ln]
    assert len(approximated) == 5, stdout  # the tendon, three bodies, the static knob
    assert any("tendon 'string'" in ln and "left out" in ln for ln in approximated)
    scene = catalog.load(out)
    ball, pill, leaner = (scene.object(n) for n in ("ball", "pill", "leaner"))
    assert (ball.shape.radius, ball.shape.half_height) == (0.03, 0.03)  # its bounding cylinder
    assert (pill.shape.radius, pill.shape.half_height) == (0.02, 0.05)
    tilt = math.radians(20)  # the tilted box: its bounding box in its own yaw frame
    assert leaner.shape.half_extents == pytest.approx(
        (0.03, 0.03 * math.cos(tilt) + 0.05 * math.sin(tilt),
         0.03 * math.sin(tilt) + 0.05 * math.cos(tilt)), abs=1e-9)
    knob = next(b for b in scene.obstacles if b.name == "knob")
    assert knob.half_extents == (0.02, 0.02, 0.02)


def test_a_world_with_mesh_geoms_and_a_meshdir(tmp_path: Path) -> None:
    """A ring mesh object (MuJoCo collides its hull: one convex part) with a drawn copy,
    on a board that is a box-shaped mesh, meshes found through ``meshdir``."""
    (tmp_path / "assets").mkdir()
    trimesh.creation.annulus(r_min=0.02, r_max=0.033, height=0.03, sections=24).export(
        tmp_path / "assets" / "ring.obj")
    corners = " ".join(f"{x} {y} {z}" for x in (0, 0.5) for y in (-0.4, 0.4) for z in (-0.04, 0))
    world = _world(tmp_path, static='<geom name="board" type="mesh" mesh="board"/>',
                   top=('<compiler meshdir="assets"/><asset><mesh name="ring" file="ring.obj"/>'
                        f'<mesh name="board" vertex="{corners}"/></asset>'),
                   objects=('<body name="ring" pos="0.25 0.1 0.015"><freejoint/>'
                            '<geom type="mesh" mesh="ring" density="800"/>'
                            '<geom type="mesh" mesh="ring" contype="0" conaffinity="0" '
                            'group="1" mass="0"/></body>'
                            '<body name="a" pos="0.3 -0.2 0.05"><freejoint/>'
                            '<geom type="box" size="0.03 0.03 0.05"/></body>'))
    out = tmp_path / "scene" / "ring.yaml"
    scene = import_mjcf_file(world, out, target="a").scene
    m = mujoco.MjModel.from_xml_path(str(world))
    ring = scene.object("ring")
    assert isinstance(ring.shape, S.Mesh) and len(ring.shape.parts) == 1
    assert Path(ring.shape.parts[0]).is_relative_to((tmp_path / "scene" / "meshes").absolute())
    assert ring.mass == pytest.approx(float(m.body("ring").mass[0]), rel=1e-11)
    assert ring.shape.half_height == pytest.approx(0.015, abs=1e-7)
    assert ring.shape.footprint_radius == pytest.approx(0.033, abs=1e-6)
    assert (ring.pose.x, ring.pose.y) == pytest.approx((0.25, 0.1), abs=1e-9)
    assert (scene.shelf.x_min, scene.shelf.depth, scene.shelf.surface_z) == (0.0, 0.5, 0.0)
    with create_backend("mujoco", scene, workers=1) as be:
        be.step([0.0, 0.0, 0.0])
        assert np.abs(be.observe().positions[0, :2] - (0.25, 0.1)).max() < 1e-3


BAD = {
    "missing include": ('<mujoco><include file="parts/missing.xml"/><worldbody/></mujoco>',
                        "parts/missing.xml"),
    "empty include": ('<mujoco><include file="parts/empty.xml"/><worldbody/></mujoco>',
                      "MuJoCo cannot load the world"),
    "not XML": ("this is not a world", "not an XML file"),
    "a URDF": ('<robot name="r"><link name="a"/></robot>', "not an MJCF world"),
    "a composite": ('<mujoco><worldbody><body><composite type="box" count="3 3 3" '
                    'spacing="0.1"/></body></worldbody></mujoco>', "composite"),
    "no free bodies": ('<mujoco><worldbody><geom type="box" size="1 1 0.1"/></worldbody>'
                       '</mujoco>', "no free bodies"),
    "no such target": (None, "--target 'goal' names no body"),
    "a static target": ("table-target", "is not a free body"),
    "a stacked object": (BOX.format(n="a", x=0.2, y=0) + '<body name="b" pos="0.2 0 0.15">'
                         '<freejoint/><geom type="box" size="0.03 0.03 0.05"/></body>',
                         "body 'b': rests on body 'a'"),
    "overlapping objects": (BOX.format(n="a", x=0.2, y=0) + BOX.format(n="b", x=0.2, y=0.055),
                            "(body 'b').pose: objects 'a' and 'b' overlap"),
    "a floating object": (BOX.format(n="a", x=0.2, y=0).replace("0.05\">", "0.2\">", 1),
                          "body 'a': does not rest on a static box or plane"),
    "a sphere": ('<body name="ball" pos="0.2 0 0.03"><freejoint/><geom type="sphere" '
                 'size="0.03"/></body>' + BOX.format(n="a", x=0.3, y=0),
                 "body 'ball': a sphere geom"),
    "too heavy": ('<body name="a" pos="0.2 0 0.05"><freejoint/><geom type="box" '
                  'size="0.03 0.03 0.05" density="1e7"/></body>', "(body 'a').mass"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_world_is_one_line_exit_2_nothing_written(case: str, tmp_path: Path,
                                                        capsys) -> None:
    text, expected = BAD[case]
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "empty.xml").write_text("")
    target = "a"
    if text is None or text == "table-target":
        world = _world(tmp_path, BOX.format(n="a", x=0.2, y=0))
        target = "goal" if text is None else "world"
    elif text.startswith("<body"):  # bodies for the small world's table
        world = _world(tmp_path, text)
    else:
        world = tmp_path / "world.xml"
        world.write_text(text)
    out = tmp_path / "out" / "s.yaml"
    code, stdout, err = _run(["scene", "import-mjcf", str(world), "--out", str(out),
                              "--target", target], capsys)
    assert code == 2, stdout
    assert err.count("\n") == 1 and err.startswith("ocl: error: ") and "Traceback" not in err
    assert str(world) in err and expected in err, err
    assert not (tmp_path / "out").exists()


def test_a_hovering_object_is_put_on_the_surface(tmp_path: Path) -> None:
    """Worlds often start objects above their support and let them drop: up to 10 cm."""
    world = _world(tmp_path, BOX.format(n="a", x=0.2, y=0).replace('0.05">', '0.13">', 1))
    result = import_mjcf(world, target="a")
    assert result.scene.resting_z(result.scene.object("a")) == 0.05
    assert "1 object started up to 80 mm above or below the surface: put on it" in result.notes


def test_damped_free_joints_and_tiny_tilts(tmp_path: Path) -> None:
    """As published worlds write them: a free joint with damping (not kept, reported) and a
    quaternion to six digits with a 2e-6 tilt (read as upright, its yaw kept)."""
    world = _world(tmp_path, '<body name="a" pos="0.2 0 0.05" quat="0.865007 -0.000001 '
                             '0.000001 0.501760"><joint type="free" damping="0.5" '
                             'armature="0.1"/><geom type="cylinder" size="0.03 0.05" '
                             'friction="0.3 0.3 0.3"/></body>')
    result = import_mjcf(world, target="a")
    a = result.scene.object("a")
    q = np.array([0.865007, -0.000001, 0.000001, 0.501760])
    assert a.pose.yaw == pytest.approx(2 * math.atan2(q[3], q[0]), abs=1e-11)
    assert a.friction == 1.0  # MuJoCo's default 1 on the table wins over the can's 0.3
    assert any("1 free joint has damping" in n for n in result.notes)
    assert any("got the surface's friction" in n for n in result.notes)


def test_a_missing_world_and_a_bad_export_target(tmp_path: Path, capsys) -> None:
    code, _, err = _run(["scene", "import-mjcf", str(tmp_path / "nope.xml"), "--out",
                         str(tmp_path / "s.yaml")], capsys)
    assert code == 2 and "MJCF world not found" in err
    code, _, err = _run(["scene", "export", "default", "--mjcf", str(tmp_path / "w.txt")], capsys)
    assert code == 2 and "expected an MJCF file ending in .xml" in err
    assert not (tmp_path / "w.txt").exists()
    code, out, _ = _run(["scene", "export", "default", "--mjcf", str(tmp_path / "w.xml")], capsys)
    assert code == 0 and "python -m mujoco.viewer --mjcf" in out
    with pytest.raises(SceneError, match="no target: pass --target BODY"):
        _world(tmp_path, BOX.format(n="a", x=0.2, y=0), name="t.xml")
        import_mjcf(tmp_path / "t.xml")
