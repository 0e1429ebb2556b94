"""A small URDF reader and numpy forward kinematics: the description both engines build.

A robot type describes its body in URDF (a file, or text generated from its scene fields;
:mod:`ocl.robots.description`). Both backends build the robot from the *same* cleaned text
(:meth:`Urdf.text`): MuJoCo with its own URDF parser, PyBullet with ``createMultiBody`` from
this module's parse of it. The core reads the same parse for joint limits, link names,
collision shapes (footprints, the 3-D view) and a forward-kinematics reference
(:meth:`Urdf.link_frames`) used before any engine exists (start checks, figures) and as an
oracle for the engines' own kinematics in the tests.

Cleaning (why each change):

- ``package://`` and relative mesh paths become absolute paths: MuJoCo's URDF parser and
  PyBullet resolve them differently, an absolute path means the same file to both;
- ``<contact>`` blocks are dropped: PyBullet reads them (soft contact stiffness, spinning
  friction on the Panda's fingers) and MuJoCo ignores them, so keeping them would make the
  engines' fingers differ;
- ``<visual>`` blocks are dropped: the collision shapes are the body; visual meshes would
  make every PyBullet world load several times slower and MuJoCo discards them anyway;
- a link with zero mass gets zero inertia: the Panda URDF gives its massless frame links
  (``panda_link8``, ``panda_grasptarget``) an inertia of 0.1 kg m², which MuJoCo would add to
  the wrist and PyBullet treats differently.

What is read: links with an optional inertial and collision shapes (box, cylinder, sphere,
mesh, each with its origin; a link may have several), revolute, continuous, prismatic and
fixed joints with origin, axis, limits (a revolute or prismatic joint without ``lower`` /
``upper`` is unlimited, as MuJoCo reads it) and ``<dynamics damping friction>``. Joints are
kept in file order unless a child would come before its parent (then in tree order), so
that every joint's parent link is the root or an earlier joint's child.
"""

from __future__ import annotations

import functools
import math
import struct
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ocl.errors import SceneError

SHAPES = ("box", "cylinder", "sphere", "mesh")
"""The collision geometries read (URDF's four)."""


@dataclass(frozen=True)
class Inertial:
    """Mass (kg), COM frame in the link frame (``xyz``, ``rpy``) and the inertia tensor
    ``(ixx, iyy, izz, ixy, ixz, iyz)`` (kg m²) about the COM, in the COM frame."""

    mass: float
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class Collision:
    """One collision shape of a link, placed at ``xyz``/``rpy`` in the link frame.

    ``shape``: ``box`` (``size`` = half extents), ``cylinder`` (``size`` = radius and half
    length, along the shape's z), ``sphere`` (``size`` = radius) or ``mesh`` (``mesh`` the
    absolute file path, ``scale`` its per-axis scale). ``name`` is the URDF's, if any.
    """

    shape: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    size: tuple[float, ...] = ()
    mesh: str = ""
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    name: str = ""


@dataclass(frozen=True)
class Link:
    name: str
    inertial: Inertial
    collisions: tuple[Collision, ...]


@dataclass(frozen=True)
class Joint:
    """A joint: ``type`` in revolute/continuous/prismatic/fixed; ``xyz``/``rpy`` place the
    child link frame in the parent link frame; limits in rad (m), N m (N), rad/s (m/s);
    ``limited``: whether ``[lower, upper]`` binds; ``damping`` (N m s/rad) and ``friction``
    of its ``<dynamics>``; ``mimic``: the joint a ``<mimic>`` tag couples it to."""

    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]
    lower: float
    upper: float
    effort: float
    velocity: float
    limited: bool = False
    damping: float = 0.0
    friction: float = 0.0
    mimic: str = ""

    @property
    def moves(self) -> bool:
        """Whether the joint has a degree of freedom (it is not fixed)."""
        return self.type != "fixed"


def _floats(text: str | None, n: int, default: float = 0.0) -> tuple[float, ...]:
    if text is None:
        return (default,) * n
    vals = tuple(float(v) for v in text.split())
    if len(vals) != n:
        raise ValueError(f"expected {n} numbers, got {text!r}")
    if not all(math.isfinite(v) for v in vals):
        raise ValueError(f"expected finite numbers, got {text!r}")
    return vals


def _xyz(el: ET.Element | None, key: str = "xyz") -> tuple[float, float, float]:
    x, y, z = _floats(el.get(key) if el is not None else None, 3)
    return (x, y, z)


def rpy_matrix(rpy: tuple[float, float, float]) -> np.ndarray:
    """(3, 3) rotation of URDF roll-pitch-yaw angles: ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                              math.cos(y), math.sin(y))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _transform(xyz: tuple[float, ...], rpy: tuple[float, float, float]) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rpy_matrix(rpy)
    t[:3, 3] = xyz
    return t


def _axis_rotation(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(..., 4, 4) rotations by ``angle`` (...,) about the unit ``axis`` (3,) (Rodrigues)."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    out = np.zeros((*np.shape(angle), 4, 4))
    out[..., :3, :3] = np.eye(3) + s * k + (1 - c) * (k @ k)
    out[..., 3, 3] = 1.0
    return out


@dataclass(frozen=True, eq=False)
class Urdf:
    """A parsed URDF: links in file order, joints in tree order, the root link, the cleaned
    text. ``path``: the file it was read from, or the folder relative mesh paths were
    resolved in (for text)."""

    name: str
    path: Path
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    root: str
    cleaned: str

    def text(self) -> str:
        """The cleaned URDF (see the module docstring) that both engines load."""
        return self.cleaned

    def link(self, name: str) -> Link:
        for link in self.links:
            if link.name == name:
                return link
        raise SceneError(f"{self.path}: no link {name!r}; links: "
                         f"{', '.join(k.name for k in self.links)}")

    def joint(self, name: str) -> Joint:
        for j in self.joints:
            if j.name == name:
                return j
        raise SceneError(f"{self.path}: no joint {name!r}; joints: "
                         f"{', '.join(j.name for j in self.joints)}")

    def link_frames(self, values: dict[str, np.ndarray], base: np.ndarray | None = None
                    ) -> dict[str, np.ndarray]:
        """World frames (..., 4, 4) of every link at the given joint ``values``
        (``{joint name: (...,)}``; joints left out sit at 0), the root at ``base`` (4, 4).

        A plain chain of homogeneous transforms, vectorised over the leading axes: the
        reference the engines' kinematics are tested against.
        """
        shape = np.shape(next(iter(values.values()))) if values else ()
        root = np.eye(4) if base is None else np.asarray(base, dtype=float)
        frames = {self.root: np.broadcast_to(root, (*shape, 4, 4))}
        for j in self.joints:  # parents come before children (tree order)
            parent = frames[j.parent]
            t = parent @ _transform(j.xyz, j.rpy)
            q = np.broadcast_to(np.asarray(values.get(j.name, 0.0), dtype=float), shape)
            if j.type in ("revolute", "continuous"):
                t = t @ _axis_rotation(np.asarray(j.axis), q)
            elif j.type == "prismatic":
                slide = np.zeros((*shape, 4, 4))
                slide[..., :, :] = np.eye(4)
                slide[..., :3, 3] = q[..., None] * np.asarray(j.axis)
                t = t @ slide
            frames[j.child] = t
        return frames


def _mesh_path(name: str, folder: Path) -> str:
    return str((folder / name.removeprefix("package://")).resolve())


def _clean(root: ET.Element, folder: Path) -> str:
    for link in root.iter("link"):
        for tag in ("visual", "contact"):
            for el in link.findall(tag):
                link.remove(el)
        inertial = link.find("inertial")
        if inertial is not None:
            mass = inertial.find("mass")
            inertia = inertial.find("inertia")
            if mass is not None and float(mass.get("value", "0")) == 0.0 and inertia is not None:
                for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"):
                    inertia.set(k, "0")
    for mesh in root.iter("mesh"):
        mesh.set("filename", _mesh_path(mesh.get("filename", ""), folder))
    return ET.tostring(root, encoding="unicode")


def _inertial(el: ET.Element) -> Inertial:
    ine = el.find("inertial")
    if ine is None:
        return Inertial(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0,) * 6)
    o, m, i = ine.find("origin"), ine.find("mass"), ine.find("inertia")
    mass = float(m.get("value", "0")) if m is not None else 0.0
    if not math.isfinite(mass) or mass < 0:
        raise ValueError(f"link {el.get('name')!r}: mass {mass} is not a mass")
    inertia = tuple(float(i.get(k, "0")) if i is not None else 0.0
                    for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"))
    if mass == 0.0:
        inertia = (0.0,) * 6
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    return Inertial(mass, _xyz(o), _xyz(o, "rpy"), (ixx, iyy, izz, ixy, ixz, iyz))


def _collision(c: ET.Element, link: str, folder: Path) -> Collision:
    geometry = c.find("geometry")
    shapes = [g for g in (geometry if geometry is not None else []) if g.tag in SHAPES]
    if len(shapes) != 1:
        raise ValueError(f"link {link!r}: a collision needs one of {', '.join(SHAPES)}")
    g, o = shapes[0], c.find("origin")
    xyz, rpy, name = _xyz(o), _xyz(o, "rpy"), c.get("name", "")
    if g.tag == "box":
        sx, sy, sz = _floats(g.get("size"), 3)
        return Collision("box", xyz, rpy, (sx / 2, sy / 2, sz / 2), name=name)
    if g.tag == "cylinder":
        r, length = _floats(g.get("radius"), 1)[0], _floats(g.get("length"), 1)[0]
        return Collision("cylinder", xyz, rpy, (r, length / 2), name=name)
    if g.tag == "sphere":
        return Collision("sphere", xyz, rpy, _floats(g.get("radius"), 1), name=name)
    sx, sy, sz = _floats(g.get("scale"), 3, 1.0)
    return Collision("mesh", xyz, rpy, mesh=_mesh_path(g.get("filename", ""), folder),
                     scale=(sx, sy, sz), name=name)


def _joint(el: ET.Element) -> Joint:
    o, a, lim, dyn = el.find("origin"), el.find("axis"), el.find("limit"), el.find("dynamics")
    jtype = el.get("type", "fixed")
    if jtype not in ("revolute", "continuous", "prismatic", "fixed"):
        raise ValueError(f"joint {el.get('name')!r}: type {jtype!r} is not one of revolute, "
                         f"continuous, prismatic, fixed")
    parent, child, mimic = el.find("parent"), el.find("child"), el.find("mimic")
    if parent is None or child is None:
        raise ValueError(f"joint {el.get('name')!r} needs a parent and a child link")
    axis = _floats(a.get("xyz") if a is not None else None, 3, 0.0) if jtype != "fixed" \
        else (0.0, 0.0, 0.0)
    if jtype != "fixed":
        if a is None:
            axis = (1.0, 0.0, 0.0)  # URDF's default axis
        n = math.sqrt(sum(v * v for v in axis))
        if n == 0.0:
            raise ValueError(f"joint {el.get('name')!r}: zero axis")
    limited = jtype in ("revolute", "prismatic") and lim is not None and (
        "lower" in lim.attrib or "upper" in lim.attrib)
    value = (lambda k: float(lim.get(k, "0")) if lim is not None else 0.0)  # noqa: E731
    return Joint(el.get("name", ""), jtype, parent.get("link", ""), child.get("link", ""),
                 _xyz(o), _xyz(o, "rpy"), (axis[0], axis[1], axis[2]), value("lower"),
                 value("upper"), value("effort"), value("velocity"), limited,
                 float(dyn.get("damping", "0")) if dyn is not None else 0.0,
                 float(dyn.get("friction", "0")) if dyn is not None else 0.0,
                 mimic.get("joint", "") if mimic is not None else "")


def _tree_order(joints: list[Joint], root: str) -> tuple[Joint, ...]:
    """``joints`` in file order where that is a tree order, else in the first tree order
    that keeps file order among the joints it can place (every parent placed first)."""
    placed, out, todo = {root}, [], list(joints)
    while todo:
        ready = [j for j in todo if j.parent in placed]
        if not ready:
            raise ValueError(f"joints {[j.name for j in todo]} hang from no link of the tree")
        j = ready[0]
        out.append(j)
        placed.add(j.child)
        todo.remove(j)
    return tuple(out)


def _parse(root: ET.Element, folder: Path, where: Path) -> Urdf:
    if root.tag != "robot":
        raise SceneError(f"{where}: not a URDF (its top element is <{root.tag}>, not <robot>)")
    try:
        links = [Link(el.get("name", ""), _inertial(el),
                      tuple(_collision(c, el.get("name", ""), folder)
                            for c in el.findall("collision")))
                 for el in root.findall("link")]
        joints = [_joint(el) for el in root.findall("joint")]
        names = [k.name for k in links]
        if len(set(names)) != len(names):
            raise ValueError("two links have the same name")
        if len({j.name for j in joints}) != len(joints):
            raise ValueError("two joints have the same name")
        for j in joints:
            for end in (j.parent, j.child):
                if end not in names:
                    raise ValueError(f"joint {j.name!r} refers to no link {end!r}")
        children = [j.child for j in joints]
        if len(set(children)) != len(children):
            raise ValueError("a link is the child of two joints")
        roots = [k for k in names if k not in children]
        if len(roots) != 1:
            raise SceneError(f"{where}: a URDF needs exactly one root link, found {roots}")
        ordered = _tree_order(joints, roots[0])
    except (ValueError, AttributeError) as e:
        raise SceneError(f"{where}: malformed URDF ({e})") from None
    return Urdf(root.get("name", where.stem), where, tuple(links), ordered, roots[0],
                _clean(root, folder))


@functools.cache
def load_urdf(path: str | Path) -> Urdf:
    """Parse and clean a URDF file (cached per path: the file is read once a process)."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as e:
        raise SceneError(f"{path}: cannot read the robot's URDF ({e})") from None
    return _parse(root, path.parent, path)


def parse_urdf(text: str, folder: str | Path | None = None) -> Urdf:
    """Parse and clean URDF ``text`` (a robot type's generated description); relative mesh
    paths are resolved in ``folder`` (default: the working directory)."""
    base = Path(folder) if folder is not None else Path.cwd()
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise SceneError(f"a robot's URDF text does not parse ({e})") from None
    return _parse(root, base, base / f"<{root.get('name', 'urdf')}>")


def pybullet_data_path() -> Path:
    """The ``pybullet_data`` folder installed with PyBullet (the Panda's and the KUKA's URDF
    and meshes). Only the data package is located; the engine is not imported."""
    import importlib.util

    spec = importlib.util.find_spec("pybullet_data")
    if spec is None or not spec.submodule_search_locations:
        raise SceneError("this robot is read from pybullet_data, which ships with PyBullet: "
                         "pip install pybullet")
    return Path(next(iter(spec.submodule_search_locations)))


# ----------------------------------------------------------------------------- mesh files


def _obj_vertices(data: bytes) -> np.ndarray:
    out = [[float(v) for v in line.split()[1:4]] for line in data.decode("utf-8", "replace")
           .splitlines() if line.startswith("v ")]
    return np.array(out, dtype=float).reshape(-1, 3)


def _stl_vertices(data: bytes) -> np.ndarray:
    if len(data) >= 84:
        (n,) = struct.unpack_from("<I", data, 80)
        if len(data) == 84 + 50 * n:  # binary: normal and three vertices per triangle
            rows = np.frombuffer(data, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)),
                                                       ("a", "<u2")]), count=n, offset=84)
            return rows["v"].reshape(-1, 3).astype(float)
    out = [[float(v) for v in line.split()[1:4]] for line in data.decode("ascii", "replace")
           .splitlines() if line.strip().startswith("vertex ")]
    return np.array(out, dtype=float).reshape(-1, 3)


def mesh_vertices(path: str, scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
                  ) -> np.ndarray:
    """(n, 3) vertex positions of an OBJ (its ``v`` lines) or STL (binary or ASCII) file,
    scaled, for footprints."""
    suffix = Path(path).suffix.lower()
    if suffix not in (".obj", ".stl"):
        raise SceneError(f"{path}: a robot mesh must be OBJ or STL to compute footprints")
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise SceneError(f"{path}: cannot read the robot's mesh ({e.strerror or e})") from None
    v = _obj_vertices(data) if suffix == ".obj" else _stl_vertices(data)
    return v * np.asarray(scale, dtype=float)


def shape_points(c: Collision) -> np.ndarray:
    """(n, 3) points of a collision shape in its link frame whose bounding box is the
    shape's (mesh vertices; a box's corners; a cylinder's rims; a sphere's axis ends)."""
    if c.shape == "mesh":
        local = mesh_vertices(c.mesh, c.scale)
    elif c.shape == "box":
        local = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1)
                          for sz in (-1, 1)]) * np.asarray(c.size)
    elif c.shape == "cylinder":
        r, h = c.size
        a = np.linspace(0.0, 2 * math.pi, 16, endpoint=False)
        rim = np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)
        local = np.concatenate([np.hstack([rim, np.full((16, 1), z)]) for z in (-h, h)])
    else:
        r = c.size[0]
        local = np.array([[sx * r, sy * r, sz * r] for sx in (-1, 1) for sy in (-1, 1)
                          for sz in (-1, 1)])
    return local @ rpy_matrix(c.rpy).T + np.asarray(c.xyz)
