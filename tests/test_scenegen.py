"""Generated reaching scenes: reproducible from the seed, no overlaps, resting, and blocked;
and the same scenes as before tasks became a seam (files recorded by the old generator)."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from _cli import run_cli

from ocl.catalog import generate, generate_scene, load
from ocl.engines import create_backend
from ocl.errors import SceneError
from ocl.geometry import tilt
from ocl.planning.uncertainty import robot_footprint_objects
from ocl.scene import Shelf, footprints_overlap
from ocl.tasks import task_of
from ocl.tasks.layout import DIFFICULTIES

CASES = [(seed, level) for level in DIFFICULTIES for seed in (0, 1, 2)]


@pytest.fixture(scope="module")
def scenes():
    return {case: generate_scene(case[0], difficulty=case[1]) for case in CASES}


def test_same_seed_same_scene_and_files_round_trip(tmp_path) -> None:
    a, b = generate_scene(7), generate_scene(7)
    assert a == b and a.name == "gen-medium-0007"
    assert generate_scene(8) != a
    path = tmp_path / "gen.yaml"
    from ocl.catalog import save

    save(a, path)
    assert load(path) == a
    assert generate_scene(7, objects=4).name == "gen-medium-0007-k4"


@pytest.mark.parametrize("case", CASES)
def test_no_overlaps_and_clear_of_the_gripper(scenes, case) -> None:
    scene = scenes[case]
    sh = scene.shelf
    for o in scene.objects:
        r = o.shape.footprint_radius
        assert sh.x_min + r <= o.pose.x <= sh.x_max - r and sh.y_min + r <= o.pose.y <= sh.y_max - r
    for a, b in itertools.combinations(scene.objects, 2):
        assert not footprints_overlap(a, b, margin=0.004), (a.name, b.name)
    for part in robot_footprint_objects(scene, np.array(scene.robot.initial)):
        assert not any(footprints_overlap(part, o, margin=0.01) for o in scene.objects)


@pytest.mark.parametrize("case", CASES)
def test_target_is_blocked_and_objects_rest(scenes, case) -> None:
    """The definition, written out again: settle, then drive the straight-line candidate;
    some object other than the target must move more than 5 mm. Before that, settling must
    leave every object upright where it was placed."""
    scene = scenes[case]
    with create_backend("mujoco", scene, workers=1) as world:
        world.settle(1.0)
        obs = world.observe()
        placed = np.array([[o.pose.x, o.pose.y] for o in scene.objects])
        assert np.abs(obs.positions[:, :2] - placed).max() < 0.003
        assert tilt(obs.quaternions).max() < np.radians(2)
        moved = np.zeros(len(scene.objects))
        for u in task_of(scene).candidates(world, obs, scene.task.horizon)[0]:
            world.step(u)
            now = world.observe().positions
            moved = np.maximum(moved, np.linalg.norm(now - obs.positions, axis=1))
    others = [k for k, n in enumerate(scene.object_names) if n != scene.task.target]
    assert moved[others].max() > 0.005


def test_difficulty_sets_counts_and_blockers(scenes) -> None:
    for (seed, level), scene in scenes.items():
        d = DIFFICULTIES[level]
        assert len(scene.objects) == d.objects + 1
        blockers = [n for n in scene.object_names if n.startswith("blocker_")]
        assert d.blockers[0] <= len(blockers) <= d.blockers[1], (seed, level, blockers)
        target = scene.object(scene.task.target)
        assert target.shape.kind == "cylinder" and target.color[:3] == (0.1, 0.75, 0.2)
        assert target.pose.x >= scene.shelf.x_min + scene.shelf.depth / 2  # back half
    g = generate(3, difficulty="easy")
    assert g.attempts >= 1 and max(g.displacements.values()) > 0.005


def test_bad_values_raise_one_clear_error() -> None:
    with pytest.raises(SceneError, match="unknown difficulty 'extreme'; valid: easy"):
        generate_scene(0, difficulty="extreme")
    with pytest.raises(SceneError, match="seed must be an integer >= 0, got -1"):
        generate_scene(-1)
    with pytest.raises(SceneError, match=r"objects .* in \[1, 20\], got 0"):
        generate_scene(0, objects=0)
    small = load("default").replace(shelf=Shelf(depth=0.16, width=0.24))
    with pytest.raises(SceneError, match="no blocked medium scene with 8 objects from seed 0"):
        generate_scene(0, base=small)


def test_cli_scene_generate(tmp_path, capsys) -> None:
    out = tmp_path / "s" / "gen.yaml"
    assert run_cli(["scene", "generate", "--seed", "5", "--difficulty", "hard",
                  "--out", str(out)]) == 0
    assert load(out) == generate_scene(5, difficulty="hard")
    assert "gen-hard-0005" in capsys.readouterr().out
    for bad, msg in ((["--seed", "-2"], "seed must be an integer >= 0"),
                     (["--seed", "1", "--objects", "99"], "objects (besides the task's own)"),
                     (["--seed", "x"], "invalid int value"),
                     (["--seed", "1", "--difficulty", "nope"], "invalid choice")):
        assert run_cli(["scene", "generate", *bad, "--out", str(tmp_path / "bad.yaml")]) == 2
        err = capsys.readouterr().err
        assert msg in err and len(err.strip().splitlines()) == 1, err
    assert run_cli(["scene", "generate", "--seed", "1", "--out", str(tmp_path / "x.txt")]) == 2
    assert "expected a scene file ending in .yaml, .yml, .json" in capsys.readouterr().err


GENERATED = Path(__file__).resolve().parent / "golden" / "scenes"


@pytest.mark.parametrize("name", sorted(p.name for p in GENERATED.glob("*.yaml")))
def test_the_generator_makes_the_scenes_it_made_before_tasks_were_a_seam(scenes, name) -> None:
    """Files written by ``ocl scene generate`` before the generator moved into the reach
    task (their top-level ``target``, the old format) load as the same scenes the reach
    task's generator makes now."""
    old = load(GENERATED / name)
    seed, level = int(name.split("_")[-1][:-5]), name.split("_")[1]
    objects = 3 if name == "gen_easy_4.yaml" else None
    assert "\ntarget: " in (GENERATED / name).read_text()  # the old, top-level form
    new = scenes.get((seed, level)) if objects is None else None
    if new is None:
        new = generate_scene(seed, difficulty=level, objects=objects)
    assert new == old.replace(source=None)
