"""The URDF reader and mesh-vertex readers, by property: random robots read back as written,
their forward kinematics is MuJoCo's own URDF reading's, random meshes read back their
vertices; and the reader's one-line errors."""

from __future__ import annotations

import struct
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ocl.errors import SceneError
from ocl.robots.urdf import mesh_vertices, parse_urdf

finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
positive = st.floats(0.01, 0.5, allow_nan=False, allow_infinity=False)
angle = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")


def _n(v: float) -> str:
    return repr(float(v))


@st.composite
def robots(draw: st.DrawFn) -> dict:
    """A random tree of links with primitive collision shapes and joints of every type."""
    n = draw(st.integers(1, 5))
    links = []
    for i in range(n + 1):
        shapes = []
        for _ in range(draw(st.integers(0, 2))):
            kind = draw(st.sampled_from(("box", "cylinder", "sphere")))
            size = draw(st.tuples(positive, positive, positive))
            shapes.append((kind, size, draw(st.tuples(finite, finite, finite)),
                           draw(st.tuples(angle, angle, angle))))
        a, b, c = draw(st.tuples(positive, positive, positive))  # a real body's moments
        links.append({"name": f"l{i}", "mass": draw(positive),
                      "com": draw(st.tuples(finite, finite, finite)),
                      "inertia": (a + b, b + c, a + c), "shapes": shapes})
    joints = []
    for i in range(1, n + 1):
        axis = np.array(draw(st.tuples(finite, finite, finite)))
        if np.linalg.norm(axis) < 0.1:
            axis = np.array([0.0, 0.0, 1.0])
        axis = axis / np.linalg.norm(axis)
        joints.append({"name": f"j{i}", "type": draw(st.sampled_from(JOINT_TYPES)),
                       "parent": f"l{draw(st.integers(0, i - 1))}", "child": f"l{i}",
                       "xyz": draw(st.tuples(finite, finite, finite)),
                       "rpy": draw(st.tuples(angle, angle, angle)), "axis": tuple(axis),
                       "limits": draw(st.one_of(st.none(), st.tuples(
                           st.floats(-2.0, -0.1), st.floats(0.1, 2.0)))),
                       "damping": draw(st.floats(0.0, 2.0))})
    return {"links": links, "joints": draw(st.permutations(joints))}


def _urdf(robot: dict) -> str:
    def triple(v: tuple[float, ...]) -> str:
        return " ".join(_n(x) for x in v)

    out = ['<robot name="random">']
    for k in robot["links"]:
        ixx, iyy, izz = k["inertia"]
        geoms = ""
        for kind, size, xyz, rpy in k["shapes"]:
            g = {"box": f'<box size="{triple(size)}"/>',
                 "cylinder": f'<cylinder radius="{_n(size[0])}" length="{_n(size[1])}"/>',
                 "sphere": f'<sphere radius="{_n(size[0])}"/>'}[kind]
            geoms += (f'<collision><origin xyz="{triple(xyz)}" rpy="{triple(rpy)}"/>'
                      f'<geometry>{g}</geometry></collision>')
        out.append(f'<link name="{k["name"]}"><inertial><origin xyz="{triple(k["com"])}"/>'
                   f'<mass value="{_n(k["mass"])}"/><inertia ixx="{_n(ixx)}" iyy="{_n(iyy)}" '
                   f'izz="{_n(izz)}" ixy="0" ixz="0" iyz="0"/></inertial>{geoms}</link>')
    for j in robot["joints"]:
        limit = ""
        if j["limits"] is not None:
            limit = (f'<limit lower="{_n(j["limits"][0])}" upper="{_n(j["limits"][1])}" '
                     f'effort="10" velocity="1"/>')
        out.append(f'<joint name="{j["name"]}" type="{j["type"]}"><parent link="{j["parent"]}"/>'
                   f'<child link="{j["child"]}"/><origin xyz="{triple(j["xyz"])}" '
                   f'rpy="{triple(j["rpy"])}"/><axis xyz="{triple(j["axis"])}"/>{limit}'
                   f'<dynamics damping="{_n(j["damping"])}"/></joint>')
    return "".join(out) + "</robot>"


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(robots())
def test_a_random_robot_reads_back_as_written(robot: dict) -> None:
    u = parse_urdf(_urdf(robot))
    assert u.root == "l0" and [k.name for k in u.links] == [k["name"] for k in robot["links"]]
    placed = {u.root}
    for j in u.joints:  # tree order: every parent before its children
        assert j.parent in placed
        placed.add(j.child)
    by_name = {j["name"]: j for j in robot["joints"]}
    for j in u.joints:
        want = by_name[j.name]
        assert (j.type, j.parent, j.child, j.xyz, j.rpy) == (
            want["type"], want["parent"], want["child"], want["xyz"], want["rpy"])
        assert j.damping == want["damping"]
        assert j.limited == (want["limits"] is not None and j.type in ("revolute",
                                                                       "prismatic"))
        if j.type != "fixed":
            assert j.axis == want["axis"]
    for link, want in zip(u.links, robot["links"], strict=True):
        assert link.inertial.mass == want["mass"] and link.inertial.xyz == want["com"]
        assert link.inertial.inertia[:3] == want["inertia"]
        for c, (kind, size, xyz, rpy) in zip(link.collisions, want["shapes"], strict=True):
            assert (c.shape, c.xyz, c.rpy) == (kind, xyz, rpy)
            half = {"box": tuple(v / 2 for v in size), "cylinder": (size[0], size[1] / 2),
                    "sphere": (size[0],)}[kind]
            assert c.size == half


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(robots(), st.integers(0, 2**31 - 1))
def test_forward_kinematics_is_mujocos_reading_of_the_same_urdf(robot: dict,
                                                                 seed: int) -> None:
    """Every link frame of the numpy chain at random joint values against the body frames
    MuJoCo's own URDF parser and kinematics give (the engines are built from this file)."""
    text = _urdf(robot)
    u = parse_urdf(text)
    spec = mujoco.MjSpec.from_string(u.text())
    spec.compiler.fusestatic = False
    m = spec.compile()
    d = mujoco.MjData(m)
    rng = np.random.default_rng(seed)
    values = {j.name: float(rng.uniform(-1.5, 1.5)) for j in u.joints if j.moves}
    for name, v in values.items():
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = v
    mujoco.mj_kinematics(m, d)
    frames = u.link_frames({k: np.asarray(v) for k, v in values.items()})
    for link in u.links:
        t = frames[link.name]
        b = m.body(link.name).id
        np.testing.assert_allclose(d.xpos[b], t[:3, 3], atol=1e-9)
        np.testing.assert_allclose(d.xmat[b].reshape(3, 3), t[:3, :3], atol=1e-9)


triangles = st.lists(st.tuples(*[st.floats(-10, 10, width=32)] * 9), min_size=1,
                     max_size=20)


@settings(max_examples=40, deadline=None)
@given(tris=triangles)
def test_stl_files_binary_and_ascii_read_back_their_vertices(tris: list, tmp_path_factory
                                                             ) -> None:
    folder = tmp_path_factory.mktemp("stl")
    v = np.array(tris, dtype=np.float32).reshape(-1, 3)
    binary = folder / "b.stl"
    binary.write_bytes(b"\0" * 80 + struct.pack("<I", len(tris)) + b"".join(
        struct.pack("<12fH", 0, 0, 0, *t, 0) for t in tris))
    np.testing.assert_array_equal(mesh_vertices(str(binary)), v.astype(float))
    text = folder / "a.stl"
    facets = "".join("facet normal 0 0 1\n outer loop\n" + "".join(
        f"  vertex {t[3 * i]!r} {t[3 * i + 1]!r} {t[3 * i + 2]!r}\n" for i in range(3))
        + " endloop\nendfacet\n" for t in (tuple(map(float, t)) for t in tris))
    text.write_text(f"solid s\n{facets}endsolid s\n")
    np.testing.assert_array_equal(mesh_vertices(str(text), (2.0, 1.0, 0.5)),
                                  v.astype(float) * [2.0, 1.0, 0.5])
    obj = folder / "m.obj"
    obj.write_text("".join(f"v {a!r} {b!r} {c!r}\n" for a, b, c in v.astype(float).tolist())
                   + "f 1 2 3\n")
    np.testing.assert_array_equal(mesh_vertices(str(obj)), v.astype(float))


@pytest.mark.parametrize("text, message", [
    ("<robot/", "does not parse"),
    ("<mujoco/>", "not a URDF"),
    ('<robot name="r"><link name="a"/><link name="b"/></robot>', "exactly one root link"),
    ('<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="ball">'
     '<parent link="a"/><child link="b"/></joint></robot>', "type 'ball' is not one of"),
    ('<robot name="r"><link name="a"/><joint name="j" type="fixed"><parent link="a"/>'
     '<child link="c"/></joint></robot>', "refers to no link 'c'"),
    ('<robot name="r"><link name="a"><collision><geometry><capsule/></geometry></collision>'
     '</link></robot>', "needs one of box, cylinder, sphere, mesh"),
    ('<robot name="r"><link name="a"><inertial><mass value="nan"/></inertial></link></robot>',
     "is not a mass"),
])
def test_a_bad_urdf_is_one_line(text: str, message: str) -> None:
    with pytest.raises(SceneError, match=message) as e:
        parse_urdf(text)
    assert "\n" not in str(e.value)


def test_a_robot_mesh_of_another_format_is_refused(tmp_path: Path) -> None:
    mesh = tmp_path / "m.dae"
    mesh.write_text("<COLLADA/>")
    with pytest.raises(SceneError, match="must be OBJ or STL"):
        mesh_vertices(str(mesh))
