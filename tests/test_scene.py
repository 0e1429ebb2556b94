"""Scene model: loading, validation messages, round trips."""

from __future__ import annotations

import contextlib
import copy
import json
import math
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from ocl import catalog
from ocl import scene as S
from ocl.errors import SceneError

DEFAULT = S.resolve("default")


def default_data() -> dict:
    return yaml.safe_load(DEFAULT.read_text())


def test_default_scene_matches_the_paper_setup() -> None:
    sc = catalog.load("default")
    movable = [o for o in sc.objects if o.movable and o.name != sc.task.target]
    assert len(movable) >= 7
    assert {o.shape.kind for o in movable} == {"box", "cylinder"}
    target = sc.object(sc.task.target)
    assert target.shape.kind == "cylinder" and target.color[1] > 0.6  # green
    assert sc.uncertainty.mass == (0.5, 0.8) and sc.uncertainty.friction == (0.2, 0.4)
    assert {b.name for b in sc.static_boxes} >= {
        "shelf_surface",
        "shelf_back",
        "shelf_left",
        "shelf_right",
    }
    # The target is behind another object: something sits between the gripper and it.
    g_y = sc.robot.initial[1]
    blockers = [
        o
        for o in movable
        if o.pose.x < target.pose.x and abs(o.pose.y - g_y) < o.shape.footprint_radius + 0.07
    ]
    assert blockers


@pytest.mark.parametrize("fmt", ["yaml", "json"])
def test_round_trip_loses_nothing(tmp_path: Path, fmt: str) -> None:
    sc = catalog.load("default")
    path = catalog.save(sc, tmp_path / f"copy.{fmt}")
    again = catalog.load(path)
    assert again == sc
    assert catalog.to_dict(again) == catalog.to_dict(sc)


def _write(tmp_path: Path, data, name: str = "bad.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return p


def _mutate(fn) -> dict:
    d = copy.deepcopy(default_data())
    fn(d)
    return d


BAD = [
    (lambda d: d["objects"][1].update(mass=-1),
     "objects[1].mass: expected a number in [0.001, 100] kg"),
    (lambda d: d["objects"][2].update(shape="sphere"), "objects[2].shape: expected one of"),
    (lambda d: d["objects"][0].pop("pose"), "objects[0].pose: missing required field"),
    (lambda d: d["objects"][0].update(colour=[1, 0, 0, 1]), "objects[0].colour: unknown field"),
    (lambda d: d.update(target="ghost"), "target: expected the name of an object"),
    (lambda d: d["uncertainty"].update(mass=[0.8, 0.5]), "uncertainty.mass: expected bounds"),
    (
        lambda d: d["uncertainty"].update(friction=[-0.1, 0.4]),
        "uncertainty.friction[0]: expected a number in [0.001, 5]",
    ),
    (lambda d: d["task"].update(horizon=0), "task.horizon: expected an integer in [1, 1000]"),
    (lambda d: d["task"].update(dt=0.2013), "task.dt: expected a whole multiple"),
    (
        lambda d: d["objects"][1].update(half_extents=[0.1, "a", 0.1]),
        "objects[1].half_extents[1]: expected a finite number",
    ),
    (lambda d: d["objects"][1].update(pose=[0.38, 0.0, 0.0]), "overlap"),
    (lambda d: d["objects"][1].update(pose=[2.0, 0.0, 0.0]), "a position on the shelf"),
    (lambda d: d["robot"].update(type="ur5"), "robot.type: expected one of"),
    (
        lambda d: d["robot"]["velocity_bounds"].update(lower=[0.1, -0.5, -3]),
        "robot.velocity_bounds.lower",
    ),
    (lambda d: d["objects"].append(dict(d["objects"][1])), "unique object names"),
    (lambda d: d.update(spam=1), "spam: unknown field"),
]


@pytest.mark.parametrize(("mutation", "message"), BAD)
def test_bad_scene_names_file_field_and_expectation(tmp_path: Path, mutation, message) -> None:
    path = _write(tmp_path, _mutate(mutation))
    with pytest.raises(SceneError) as e:
        catalog.load(path)
    text = str(e.value)
    assert text.startswith(str(path)), text
    assert message in text, text
    assert "\n" not in text


def test_malformed_yaml_names_line(tmp_path: Path) -> None:
    path = _write(tmp_path, "objects: [\n  {name: a,\n")
    with pytest.raises(SceneError, match=r"malformed YAML at line \d+"):
        catalog.load(path)


def test_malformed_json(tmp_path: Path) -> None:
    path = _write(tmp_path, '{"objects": [', "bad.json")
    with pytest.raises(SceneError, match="malformed JSON"):
        catalog.load(path)


def test_missing_file_and_unknown_name(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match="scene file not found"):
        catalog.load(tmp_path / "none.yaml")
    with pytest.raises(SceneError, match="shipped: .*default"):
        catalog.load("no_such_scene")


def test_missing_mesh_file(tmp_path: Path) -> None:
    d = _mutate(lambda d: d["objects"][1].update(shape="mesh", file="nope.obj"))
    d["objects"][1].pop("half_extents")
    with pytest.raises(SceneError, match=r"objects\[1\].file: mesh file 'nope.obj' not found"):
        catalog.load(_write(tmp_path, d))


def test_resting_height_and_shelf_boxes() -> None:
    sc = catalog.load("default")
    box = sc.object("box_front")
    assert sc.resting_z(box) == pytest.approx(sc.shelf.surface_z + 0.06)
    surface = sc.static_boxes[0]
    assert surface.pos[2] + surface.half_extents[2] == pytest.approx(sc.shelf.surface_z)


def test_overlap_geometry() -> None:
    box = S.SceneObject("a", S.Box((0.05, 0.01, 0.05)), S.Pose2D(0, 0, 0))
    far = S.SceneObject("b", S.Cylinder(0.02, 0.05), S.Pose2D(0, 0.04, 0))
    near = S.SceneObject("c", S.Cylinder(0.02, 0.05), S.Pose2D(0, 0.025, 0))
    assert not S.footprints_overlap(box, far)
    assert S.footprints_overlap(box, near)
    turned = S.SceneObject("d", S.Box((0.05, 0.01, 0.05)), S.Pose2D(0, 0, math.pi / 2))
    assert S.footprints_overlap(box, turned)
    beside = S.SceneObject("e", S.Box((0.05, 0.01, 0.05)), S.Pose2D(0.0, 0.021, 0))
    assert not S.footprints_overlap(box, beside)


@pytest.mark.parametrize("second", [
    {"shape": "box", "half_extents": [0.03, 0.03, 0.05]},   # box against box (exact test)
    {"shape": "cylinder", "radius": 0.03, "half_height": 0.05},  # box against a disc
])
def test_objects_may_touch_but_not_overlap(second: dict, tmp_path: Path) -> None:
    """Objects resting against each other load (0.5 mm of penetration, within
    CONTACT_TOLERANCE = 1 mm); a real overlap (5 mm) is refused, naming both."""
    from ocl.scene.footprint import CONTACT_TOLERANCE

    assert CONTACT_TOLERANCE == 0.001

    def scene_with_gap(gap: float) -> dict:
        data = default_data()
        data["objects"] = [
            {"name": "a", "shape": "box", "half_extents": [0.03, 0.03, 0.05],
             "pose": [0.3, 0.0, 0.0]},
            {"name": "b", **second, "pose": [0.3, 0.06 + gap, 0.0]}]
        data["target"] = "a"
        return data

    for gap in (0.0, -0.0005):
        assert len(catalog.from_dict(scene_with_gap(gap)).objects) == 2
    with pytest.raises(SceneError, match=r"objects\[1\]\.pose: objects 'a' and 'b' overlap"):
        catalog.from_dict(scene_with_gap(-0.005))


objects_strategy = st.lists(
    st.tuples(
        st.sampled_from(["box", "cylinder"]),
        st.floats(0.01, 0.05),
        st.floats(0.01, 0.08),
        st.floats(-3.0, 3.0),
        st.floats(0.1, 2.0),
        st.floats(0.05, 1.0),
    ),
    min_size=1,
    max_size=6,
)


@settings(max_examples=60, deadline=None)
@given(objects_strategy)
def test_property_round_trip_of_generated_scenes(objs) -> None:
    """Any valid scene survives to_dict -> JSON -> from_dict unchanged."""
    entries = []
    for i, (kind, r, h, yaw, m, mu) in enumerate(objs):
        e = {
            "name": f"o{i}",
            "shape": kind,
            "pose": [0.08 + 0.15 * i, 0.0, yaw],
            "mass": m,
            "friction": mu,
        }
        e.update({"half_extents": [r, r, h]} if kind == "box" else {"radius": r, "half_height": h})
        entries.append(e)
    data = {
        "objects": entries,
        "target": "o0",
        "static": {"shelf": {"depth": 0.15 * len(entries) + 0.1}},
    }
    sc = catalog.from_dict(data)
    again = catalog.from_dict(json.loads(json.dumps(catalog.to_dict(sc))))
    assert again == sc


@settings(max_examples=80, deadline=None)
@given(
    st.recursive(
        st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=5),
        lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=6), c, max_size=3),
        max_leaves=8,
    )
)
def test_property_garbage_gives_scene_error_only(data) -> None:
    """Arbitrary data never crashes the parser with anything but a SceneError."""
    with contextlib.suppress(SceneError):
        catalog.from_dict(data)
