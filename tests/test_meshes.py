"""Mesh import: processing, the decomposition cache, both engines, bad input, the CLI.

The decomposition cache lives in a per-module temporary folder (CI starts with an empty
one), and the sample of pybullet_data assets is chosen for cheap processing: convex or
already decomposed files, plus one small V-HACD run at a low resolution.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh  # the 'meshes' extra, which the 'test' extra brings: never skipped

from ocl import catalog
from ocl import scene as S
from ocl.config import PlannerConfig
from ocl.engines import create_backend
from ocl.errors import SceneError
from ocl.geometry import tilt
from ocl.meshes.geometry import (
    AUTO_SIZE,
    Decomposition,
    DecompositionCache,
    process_mesh,
)
from ocl.meshes.importer import (
    MeshImport,
    fill_shelf_with_meshes,
    import_into,
    save_scene,
)

BACKENDS = ["mujoco", "pybullet"]
CHEAP = Decomposition(resolution=10_000, max_parts=4)
"""A V-HACD run of a fraction of a second for the test meshes."""


def _data_dir() -> Path:
    import pybullet_data

    return Path(pybullet_data.getDataPath())


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> DecompositionCache:
    return DecompositionCache(tmp_path_factory.mktemp("mesh-cache"))


@pytest.fixture(scope="module")
def base() -> S.Scene:
    """The default shelf with only its target cylinder on it."""
    sc = catalog.load("default")
    return sc.replace(objects=sc.objects[:1])


def _ring(path: Path) -> Path:
    """A non-convex watertight ring (6.6 cm across), so V-HACD must decompose it."""
    trimesh.creation.annulus(r_min=0.02, r_max=0.033, height=0.03, sections=24).export(path)
    return path


def _turned_box(path: Path, yaw: float = 0.5) -> Path:
    """A 6 x 3 x 4 cm box turned about z in the file: its inertia is not diagonal in the
    body frame (the importer keeps the upright file orientation)."""
    box = trimesh.creation.box(extents=(0.06, 0.03, 0.04))
    box.apply_transform(trimesh.transformations.rotation_matrix(yaw, (0, 0, 1)))
    box.apply_translation((0.1, -0.2, 0.5))  # anywhere in the file: the importer re-centres
    box.export(path)
    return path


# ---------------------------------------------------------------------------- processing


def test_processed_mesh_frame_and_mass_properties(tmp_path: Path, cache) -> None:
    m = process_mesh(_turned_box(tmp_path / "box.stl"), cache=cache)
    assert m.decomposition["method"] == "convex" and len(m.parts) == 1
    assert m.transform["scale"] == [1.0, 1.0, 1.0]  # 6 cm across: already metres
    # Body frame: the origin at the centre of mass, resting on its lowest point.
    # (STL stores float32: the file's box is exact to ~1e-8 m.)
    solid = trimesh.Trimesh(m.visual.vertices, m.visual.faces)
    assert np.allclose(solid.center_mass, 0.0, atol=1e-12)
    assert m.half_height == pytest.approx(0.02, abs=1e-7)
    assert m.volume == pytest.approx(0.06 * 0.03 * 0.04, rel=1e-6)
    # Per-kg inertia of a box 6 x 3 x 4 cm, in its own axes, turned by 0.5 rad about z.
    own = np.diag([0.03**2 + 0.04**2, 0.06**2 + 0.04**2, 0.06**2 + 0.03**2]) / 12
    c, s = math.cos(0.5), math.sin(0.5)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    assert np.allclose(m.inertia, rz @ own @ rz.T, rtol=0, atol=1e-9)
    # Principal moments and frame reproduce the tensor; the frame is 0.5 rad about z.
    mp = m.mass_properties()
    w, x, y, z = mp.frame
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    assert np.allclose(r @ np.diag(mp.inertia) @ r.T, m.inertia, atol=1e-15)
    assert 2 * math.atan2(z, w) == pytest.approx(0.5, abs=1e-5)


def test_auto_scale_and_explicit_scale(tmp_path: Path, cache) -> None:
    big = tmp_path / "cube.obj"
    trimesh.creation.box(extents=(1.0, 0.5, 0.5)).export(big)
    m = process_mesh(big, cache=cache)
    assert max(m.extents) == pytest.approx(AUTO_SIZE, rel=1e-9)
    m = process_mesh(big, scale=(0.1, 0.05, 0.02), cache=cache)
    assert m.extents == pytest.approx((0.1, 0.025, 0.01), rel=1e-9)


def test_pre_decomposed_and_repaired_files(cache) -> None:
    d = _data_dir()
    duck = process_mesh(d / "duck_vhacd.obj", cache=cache)
    assert duck.decomposition["method"] == "pre-decomposed" and len(duck.parts) == 5
    jenga = process_mesh(d / "jenga" / "jenga.obj", cache=cache)  # UV seams split its cube
    assert jenga.decomposition["method"] == "convex"
    assert any("merged 16 duplicate vertices" in n for n in jenga.notes)
    assert jenga.mass_source == "mesh"


def test_decomposition_cache_hits_on_the_second_import(tmp_path: Path, monkeypatch) -> None:
    from ocl.meshes import geometry as mesh_geometry

    ring = _ring(tmp_path / "ring.stl")
    cache = DecompositionCache(tmp_path / "cache")
    first = process_mesh(ring, decomposition=CHEAP, cache=cache)
    assert first.decomposition["method"] == "vhacdx" and not first.cache_hit
    assert (cache.hits, cache.misses) == (0, 1)
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 1

    def no_decomposer(*args, **kwargs):
        raise AssertionError("the decomposer ran although the cache holds the result")

    monkeypatch.setattr(mesh_geometry, "_run_vhacd", no_decomposer)
    again = process_mesh(ring, decomposition=CHEAP, cache=DecompositionCache(tmp_path / "cache"))
    assert again.cache_hit and again.decomposition["cache_key"] == first.decomposition["cache_key"]
    assert all(np.array_equal(a.vertices, b.vertices)
               for a, b in zip(first.parts, again.parts, strict=True))
    # A scale or pose is applied after decomposition: the cache still answers.
    scaled = process_mesh(ring, scale=1.2, decomposition=CHEAP, cache=cache)
    assert scaled.cache_hit
    # Other parameters are another key: the decomposer would have to run.
    with pytest.raises(AssertionError, match="the decomposer ran"):
        process_mesh(ring, decomposition=dataclasses.replace(CHEAP, max_parts=3), cache=cache)


# --------------------------------------------------------------------------- both engines


@pytest.fixture(scope="module")
def sample_scene(tmp_path_factory: pytest.TempPathFactory, cache, base) -> S.Scene:
    """A varied sample of pybullet_data assets on one shelf: convex (jenga), V-HACD outputs
    (random_urdfs, duck_vhacd, teddy), an open mesh decomposed here (mug), and a ring."""
    d = _data_dir()
    folder = tmp_path_factory.mktemp("sample")
    files = [d / "jenga" / "jenga.obj", d / "duck_vhacd.obj", d / "teddy2_VHACD_CHs.obj",
             d / "random_urdfs" / "000" / "000.obj", d / "random_urdfs" / "542" / "542.obj",
             d / "objects" / "mug.obj", _ring(folder / "ring.stl")]
    scene, imported = import_into(base, [MeshImport(f) for f in files], folder / "sample.yaml",
                                  decomposition=CHEAP, cache=cache)
    assert len(imported) == len(files)
    return scene


@pytest.mark.parametrize("backend", BACKENDS)
def test_imported_meshes_rest_on_the_shelf(sample_scene: S.Scene, backend: str) -> None:
    """Drift < 2 mm over 2 s after settling, upright, at their resting height."""
    with create_backend(backend, sample_scene, workers=1) as be:
        be.settle(1.0)
        before = be.observe()
        for _ in range(10):
            be.step([0.0, 0.0, 0.0])
        after = be.observe()
    drift = np.linalg.norm(after.positions - before.positions, axis=1)
    assert drift.max() < 2e-3, dict(zip(sample_scene.object_names, drift.round(5), strict=True))
    assert np.degrees(tilt(after.quaternions)).max() < 5.0
    want = np.array([sample_scene.resting_z(o) for o in sample_scene.objects])
    # PyBullet pads convex hulls by its 1 mm collision margin (ocl.conformance says so).
    assert np.abs(after.positions[:, 2] - want).max() < 1.5e-3


def _world_inertia_mujoco(be, name: str) -> tuple[float, np.ndarray, np.ndarray]:
    m, d = be._model, be._data
    bid = m.body(f"obj_{name}").id
    r = d.ximat[bid].reshape(3, 3)  # the inertial (principal) frame in the world
    return float(m.body_mass[bid]), r @ np.diag(m.body_inertia[bid]) @ r.T, d.xipos[bid].copy()


def _world_inertia_pybullet(be, k: int) -> tuple[float, np.ndarray, np.ndarray]:
    w = be._world
    pb, kw, body = w._pb, w._kw, w._bodies[k]
    info = pb.getDynamicsInfo(body, -1, **kw)
    mass, diag, local_pos, local_orn = info[0], info[2], info[3], info[4]
    # No inertial offset: the Bullet body's frame is the principal frame (maximal-coordinate
    # bodies report their inertial orientation as all zeros).
    assert np.allclose(local_pos, 0.0) and np.allclose(local_orn[:3], 0.0)
    pos, orn = pb.getBasePositionAndOrientation(body, **kw)
    r = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
    return float(mass), r @ np.diag(diag) @ r.T, np.array(pos)


def test_mass_com_and_inertia_agree_between_engines_and_trimesh(tmp_path: Path, cache,
                                                                 base) -> None:
    yaw = 0.3
    scene, (imp,) = import_into(base, [MeshImport(_turned_box(tmp_path / "box.stl"), mass=0.7,
                                                  pose=S.Pose2D(0.3, -0.2, yaw))],
                                tmp_path / "out" / "box.yaml", cache=cache)
    shape = scene.objects[1].shape
    # trimesh's own numbers for the written mesh, 0.7 kg, turned by the scene's yaw.
    solid = trimesh.load_mesh(shape.file)
    c, s = math.cos(yaw), math.sin(yaw)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    want = rz @ (solid.moment_inertia * 0.7 / solid.volume) @ rz.T
    want_com = np.array([0.3, -0.2, scene.resting_z(scene.objects[1])]) + rz @ solid.center_mass
    with create_backend("mujoco", scene, workers=1) as mj, \
            create_backend("pybullet", scene, workers=1) as pyb:
        got = {"mujoco": _world_inertia_mujoco(mj, imp.object.name),
               "pybullet": _world_inertia_pybullet(pyb, 1)}
        quats = {"mujoco": mj.observe().quaternions[1], "pybullet": pyb.observe().quaternions[1]}
    for name, (mass, inertia, com) in got.items():
        assert mass == pytest.approx(0.7, rel=1e-12), name
        assert np.allclose(inertia, want, rtol=0, atol=1e-12 * 0.7), name
        assert np.allclose(com, want_com, atol=1e-9), name
        # Both report the body frame (not Bullet's principal frame): the scene's yaw.
        assert np.allclose(quats[name], [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)],
                           atol=1e-9), name


def test_world_size_scale_scales_meshes_in_both_engines(sample_scene: S.Scene) -> None:
    from ocl.backend import WorldParams

    nominal = WorldParams.nominal(sample_scene)
    k = 1  # jenga
    bigger = dataclasses.replace(nominal, size_scale=tuple(
        1.05 if i == k else 1.0 for i in range(len(sample_scene.objects))))
    want = sample_scene.resting_z(sample_scene.objects[k], 1.05)
    for backend in BACKENDS:
        with create_backend(backend, sample_scene, bigger, workers=1) as be:
            assert be.observe().positions[k, 2] == pytest.approx(want, abs=1e-12)
            be.settle(0.4)
            margin = 1.5e-3 if backend == "pybullet" else 5e-4
            assert abs(be.observe().positions[k, 2] - want) < margin, backend


# ------------------------------------------------------------------------------ the scene


def test_scene_round_trip_with_mesh_objects(sample_scene: S.Scene, tmp_path: Path) -> None:
    path = Path(sample_scene.source)
    again = catalog.load(path)
    assert again == sample_scene
    assert catalog.to_dict(again) == catalog.to_dict(sample_scene)
    data = catalog.to_dict(again, base_dir=path.parent)
    mesh = next(o for o in data["objects"] if o["shape"] == "mesh")
    assert mesh["file"].startswith("meshes/") and all(p.startswith("meshes/")
                                                     for p in mesh["parts"])
    # The folder is self-contained: moved elsewhere it loads the same scene.
    moved = tmp_path / "moved"
    shutil.copytree(path.parent, moved)
    other = catalog.load(moved / path.name)
    assert [o.shape.kind for o in other.objects] == [o.shape.kind for o in sample_scene.objects]
    assert all(Path(o.shape.file).is_relative_to(moved) for o in other.objects
               if o.shape.kind == "mesh")
    assert [dataclasses.replace(o, shape=None) for o in other.objects] == \
        [dataclasses.replace(o, shape=None) for o in sample_scene.objects]
    info = json.loads((path.parent / "meshes" / "jenga" / "mesh.json").read_text())
    assert info["mass_properties"]["per_kg"] and info["decomposition"]["method"] == "convex"


def test_bad_mass_properties_in_a_scene_file(sample_scene: S.Scene, tmp_path: Path) -> None:
    data = catalog.to_dict(sample_scene)
    k = 1
    bad = json.loads(json.dumps(data))
    bad["objects"][k]["mass_properties"]["inertia"] = [1e-4, 1e-4, 3e-4]
    with pytest.raises(SceneError, match=r"objects\[1\].mass_properties.inertia: expected "
                                         r"principal moments of a rigid body"):
        catalog.from_dict(bad)
    bad = json.loads(json.dumps(data))
    bad["objects"][k]["parts"][0] = str(tmp_path / "gone.obj")
    with pytest.raises(SceneError, match=r"objects\[1\].parts\[0\]: mesh file .* not found"):
        catalog.from_dict(bad)


def test_save_scene_copies_meshes_and_never_overwrites(sample_scene: S.Scene,
                                                       tmp_path: Path) -> None:
    out = save_scene(sample_scene, tmp_path / "copy" / "s.yaml")
    again = catalog.load(out)
    assert all(Path(o.shape.file).is_relative_to(tmp_path / "copy" / "meshes")
               for o in again.objects if o.shape.kind == "mesh")
    # A folder of the same name with other content is kept; the copy goes beside it.
    (tmp_path / "other" / "meshes" / "jenga").mkdir(parents=True)
    (tmp_path / "other" / "meshes" / "jenga" / "keep.txt").write_text("mine")
    third = catalog.load(save_scene(sample_scene, tmp_path / "other" / "s.yaml"))
    jenga = third.object("jenga").shape
    assert Path(jenga.file).parent.name == "jenga-2"
    assert (tmp_path / "other" / "meshes" / "jenga" / "keep.txt").read_text() == "mine"


def test_fill_shelf_with_meshes_is_a_function_of_the_seed(tmp_path: Path, cache, base) -> None:
    d = _data_dir()
    files = [d / "random_urdfs" / f"{i:03d}" / f"{i:03d}.obj" for i in (0, 2, 3, 5)]
    a = fill_shelf_with_meshes(base, files, 3, tmp_path / "a", count=3, cache=cache)
    b = fill_shelf_with_meshes(base, files, 3, tmp_path / "b", count=3, cache=cache)
    assert len(a.objects) == 3 and a.task.target in a.object_names
    assert [(o.name, o.pose) for o in a.objects] == [(o.name, o.pose) for o in b.objects]
    assert max(a.objects, key=lambda o: o.pose.x).name == a.task.target
    path = catalog.save(a, tmp_path / "a" / "a.yaml")
    assert catalog.load(path) == a.replace(source=str(path))


# ------------------------------------------------------------------------------ bad input


def _run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    """``ocl`` with the ``scene import`` command (added here until ocl/cli/ registers it)."""
    from ocl import cli
    from ocl.cli.scene_import import add_commands

    parser = cli.build_parser()
    scene_sub = parser._subparsers._group_actions[0].choices["scene"]._subparsers \
        ._group_actions[0]
    if "import" not in scene_sub.choices:
        add_commands(scene_sub)
    original = cli.build_parser
    cli.build_parser = lambda: parser
    try:
        code = cli.main(argv)
    finally:
        cli.build_parser = original
    out = capsys.readouterr()
    return code, out.out, out.err


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


BAD_INPUTS = {
    "missing": (lambda d: d / "nope.obj", [], r"nope.obj: mesh file not found"),
    "folder": (lambda d: (d / "adir.obj").mkdir() or d / "adir.obj", [], r"not a file"),
    "format": (lambda d: _write(d / "mesh.xyz", "1 2 3\n"), [],
               r"unsupported mesh format '.xyz'; supported: .obj, .stl"),
    "unreadable": (lambda d: _write(d / "junk.glb", "this is no glTF"), [],
                   r"junk.glb: cannot read this GLB file"),
    "empty": (lambda d: _write(d / "empty.obj", "# nothing\n"), [],
              r"empty.obj: the file holds no triangles \(empty geometry\)"),
    "non-finite": (lambda d: _write(d / "nan.obj", "v 0 0 0\nv 1 0 0\nv 0 nan 0\nv 0 0 1\n"
                                    "f 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"), [],
                   r"nan.obj: the mesh has non-finite vertex coordinates"),
    "zero volume": (lambda d: _write(d / "flat.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                                     "f 1 2 3\nf 1 3 4\n"), [],
                    r"flat.obj: the mesh has zero volume"),
    "absurd scale": (lambda d: _turned_box(d / "box.stl"), ["--scale", "100"],
                     r"box.stl: at scale 100 the object is .* larger than the shelf"),
    "tiny scale": (lambda d: _turned_box(d / "box.stl"), ["--scale", "0.01"],
                   r"box.stl: at scale 0.01 the object is .* smaller than 5 mm"),
}


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_input_is_one_line_exit_2_nothing_written(case: str, tmp_path: Path, capsys) -> None:
    import re

    make, extra, message = BAD_INPUTS[case]
    mesh = make(tmp_path)
    out = tmp_path / "out" / "new.yaml"
    code, stdout, stderr = _run_cli(["scene", "import", str(mesh), "--into", "default", "--out",
                                     str(out), "--cache", str(tmp_path / "cache"), *extra],
                                    capsys)
    assert code == 2
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ocl: error: "), stderr
    assert re.search(message, lines[0]), lines[0]
    assert not (tmp_path / "out").exists()


def test_cli_import_places_the_target_and_a_second_import_hits_the_cache(
        tmp_path: Path, capsys) -> None:
    ring = _ring(tmp_path / "ring.stl")
    args = ["scene", "import", str(ring), "--into", "default", "--target", "--max-parts", "4",
            "--cache", str(tmp_path / "cache"), "--mass", "0.5", "--friction", "0.35"]
    code, stdout, _ = _run_cli([*args, "--out", str(tmp_path / "a" / "a.yaml")], capsys)
    assert code == 0 and "parts by V-HACD" in stdout and "*target*" in stdout
    code, stdout, _ = _run_cli([*args, "--out", str(tmp_path / "b" / "b.yaml")], capsys)
    assert code == 0 and "(cache hit)" in stdout
    scene = catalog.load(tmp_path / "b" / "b.yaml")
    ring_obj = scene.object(scene.task.target)
    assert ring_obj.name == "ring" and ring_obj.mass == 0.5 and ring_obj.friction == 0.35
    others = [o for o in scene.objects if o.name != "ring"]
    assert not any(S.footprints_overlap(ring_obj, o) for o in others)
    code, _, stderr = _run_cli(["scene", "import", str(ring), str(ring), "--into", "default",
                                "--target", "--out", str(tmp_path / "c.yaml")], capsys)
    assert code == 2 and "--target needs exactly one mesh, got 2" in stderr
    code, _, stderr = _run_cli(["scene", "import", str(ring), "--into", "default", "--pose",
                                "0.22,-0.05,0", "--out", str(tmp_path / "d.yaml")], capsys)
    assert code == 2 and "is not free" in stderr and not (tmp_path / "d.yaml").exists()


# ------------------------------------------------------------------------------- episodes


@pytest.mark.parametrize("plan", BACKENDS)
def test_episode_on_an_imported_scene_runs_end_to_end(plan: str, tmp_path: Path, cache,
                                                      base) -> None:
    from ocl.execution.executor import Episode

    d = _data_dir()
    full = catalog.load("default")
    scene, _ = import_into(full, [MeshImport(d / "duck_vhacd.obj")], tmp_path / "duck.yaml",
                           target=True, cache=cache)
    config = PlannerConfig(n_c=2, n_w=1, s=2, i_max=1, sto_s=2, sto_i_max=1, mpc_iterations=1)
    report = Episode(scene, "ocl", plan_backend=plan, seed=0, config=config, workers=1).run()
    assert report.actions >= 1
    assert report.to_dict()["scene"] == scene.name


def test_a_centre_of_mass_off_the_body_origin_is_handled_in_both_engines(tmp_path: Path) -> None:
    """Hand-written scenes may put the body origin elsewhere (imported ones never do): both
    engines report the body origin's pose and velocity, in free flight too."""
    from ocl.conformance import tiny_scene
    from ocl.conformance.mesh import l_block_object
    from ocl.meshes.geometry import Part, write_obj

    obj = l_block_object(tmp_path, pose=(0.2, 0.0, 0.4))
    c = np.array([0.012, -0.007, 0.0])  # the centre of mass, seen from the body origin
    for f in obj["parts"]:
        mesh = trimesh.load_mesh(f, process=False)
        write_obj(Path(f), Part(np.asarray(mesh.vertices) + c, np.asarray(mesh.faces)))
    obj["mass_properties"]["com"] = c.tolist()
    scene = tiny_scene([obj])
    out = {}
    for backend in BACKENDS:
        with create_backend(backend, scene, workers=1) as be:
            o = be.observe()
            assert np.allclose(o.positions[0], [0.2, 0.0, scene.resting_z(scene.objects[0])],
                               atol=1e-12), backend
            flying = o.replace(positions=o.positions + [0.0, 0.0, 0.3],
                               linear_velocities=np.array([[0.1, -0.2, 0.5]]),
                               angular_velocities=np.array([[0.5, -1.0, 4.0]]))
            be.set_from_observation(flying)
            back = be.observe()
            for f in ("positions", "quaternions", "linear_velocities", "angular_velocities"):
                assert np.allclose(getattr(back, f), getattr(flying, f), atol=1e-9), (backend, f)
            be.step([0.0, 0.0, 0.0])
            out[backend] = be.observe()
    # Torque-free tumbling under gravity: the engines integrate alike for 0.2 s.
    assert np.allclose(out["mujoco"].positions, out["pybullet"].positions, atol=1e-3)
    assert np.allclose(out["mujoco"].angular_velocities, out["pybullet"].angular_velocities,
                       atol=2e-2)


@pytest.mark.parametrize("suffix", [".obj", ".stl", ".ply", ".glb", ".dae", ".off"])
def test_every_supported_format_imports(suffix: str, tmp_path: Path, cache) -> None:
    path = _turned_box(tmp_path / f"box{suffix}", yaw=0.0)
    m = process_mesh(path, cache=cache)
    assert m.decomposition["method"] == "convex"
    assert sorted(m.extents) == pytest.approx([0.03, 0.04, 0.06], abs=1e-6)
