"""A small URDF reader and numpy forward kinematics, for arms that both engines build.

Both backends build an arm from the *same* cleaned URDF text (:meth:`Urdf.text`), so that
they simulate the same body; the core reads the same file for joint limits, link names and a
forward-kinematics reference (:meth:`Urdf.link_frames`) used before any engine exists (start
checks, figures) and as an oracle for the engines' own kinematics in the tests.

Cleaning (why each change):

- ``package://`` mesh paths become absolute paths: MuJoCo's URDF parser and PyBullet's
  ``loadURDF`` resolve them differently, an absolute path means the same file to both;
- ``<contact>`` blocks are dropped: PyBullet reads them (soft contact stiffness, spinning
  friction on the Panda's fingers) and MuJoCo ignores them, so keeping them would make the
  engines' fingers differ;
- ``<visual>`` blocks are dropped: the collision meshes are the body; visual meshes would
  make every PyBullet world load several times slower and MuJoCo discards them anyway;
- a link with zero mass gets zero inertia: the Panda URDF gives its massless frame links
  (``panda_link8``, ``panda_grasptarget``) an inertia of 0.1 kg m², which MuJoCo would add to
  the wrist and PyBullet treats differently.

Only what OCL's arms use is read: links with an optional inertial and mesh collisions,
revolute/prismatic/fixed joints with origin, axis and limits.
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ocl.errors import SceneError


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
    """A mesh collision shape: an absolute file path and its frame in the link frame."""

    mesh: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]


@dataclass(frozen=True)
class Link:
    name: str
    inertial: Inertial
    collisions: tuple[Collision, ...]


@dataclass(frozen=True)
class Joint:
    """A joint: ``type`` in revolute/prismatic/fixed; ``xyz``/``rpy`` place the child link
    frame in the parent link frame; limits in rad (m), N m (N), rad/s (m/s)."""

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


def _floats(text: str | None, n: int, default: float = 0.0) -> tuple[float, ...]:
    if text is None:
        return (default,) * n
    vals = tuple(float(v) for v in text.split())
    if len(vals) != n:
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return vals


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
    """A parsed URDF: links and joints in file order, the root link, the cleaned text."""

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
        for j in self.joints:  # parents come before children in a well-formed file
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
        name = mesh.get("filename", "")
        if name.startswith("package://"):
            name = name[len("package://"):]
        mesh.set("filename", str((folder / name).resolve()))
    return ET.tostring(root, encoding="unicode")


@functools.cache
def load_urdf(path: str | Path) -> Urdf:
    """Parse and clean a URDF file (cached per path: the file is read once a process)."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as e:
        raise SceneError(f"{path}: cannot read the robot's URDF ({e})") from None
    folder = path.parent
    try:
        links = []
        for el in root.findall("link"):
            ine = el.find("inertial")
            if ine is not None:
                o, m, i = ine.find("origin"), ine.find("mass"), ine.find("inertia")
                inertial = Inertial(
                    float(m.get("value", "0")) if m is not None else 0.0,
                    _floats(o.get("xyz") if o is not None else None, 3),  # type: ignore[arg-type]
                    _floats(o.get("rpy") if o is not None else None, 3),  # type: ignore[arg-type]
                    tuple(float(i.get(k, "0")) if i is not None else 0.0  # type: ignore[arg-type]
                          for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")))
            else:
                inertial = Inertial(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0,) * 6)
            if inertial.mass == 0.0:
                inertial = Inertial(0.0, inertial.xyz, inertial.rpy, (0.0,) * 6)
            cols = []
            for c in el.findall("collision"):
                mesh = c.find("geometry/mesh")
                if mesh is None:
                    continue
                name = mesh.get("filename", "").removeprefix("package://")
                o = c.find("origin")
                cols.append(Collision(str((folder / name).resolve()),
                                      _floats(o.get("xyz") if o is not None else None, 3),  # type: ignore[arg-type]
                                      _floats(o.get("rpy") if o is not None else None, 3)))  # type: ignore[arg-type]
            links.append(Link(el.get("name", ""), inertial, tuple(cols)))
        joints = []
        for el in root.findall("joint"):
            o, a, lim = el.find("origin"), el.find("axis"), el.find("limit")
            jtype = el.get("type", "fixed")
            joints.append(Joint(
                el.get("name", ""), jtype, el.find("parent").get("link", ""),  # type: ignore[union-attr]
                el.find("child").get("link", ""),  # type: ignore[union-attr]
                _floats(o.get("xyz") if o is not None else None, 3),  # type: ignore[arg-type]
                _floats(o.get("rpy") if o is not None else None, 3),  # type: ignore[arg-type]
                _floats(a.get("xyz") if a is not None else None, 3)  # type: ignore[arg-type]
                if jtype != "fixed" else (0.0, 0.0, 0.0),
                float(lim.get("lower", "0")) if lim is not None else 0.0,
                float(lim.get("upper", "0")) if lim is not None else 0.0,
                float(lim.get("effort", "0")) if lim is not None else 0.0,
                float(lim.get("velocity", "0")) if lim is not None else 0.0))
    except (ValueError, AttributeError) as e:
        raise SceneError(f"{path}: malformed URDF ({e})") from None
    children = {j.child for j in joints}
    roots = [k.name for k in links if k.name not in children]
    if len(roots) != 1:
        raise SceneError(f"{path}: a URDF needs exactly one root link, found {roots}")
    return Urdf(root.get("name", path.stem), path, tuple(links), tuple(joints), roots[0],
                _clean(root, folder))


def pybullet_data_path() -> Path:
    """The ``pybullet_data`` folder installed with PyBullet (the Panda's URDF and meshes).

    Only the data package is located; the engine is not imported.
    """
    import importlib.util

    spec = importlib.util.find_spec("pybullet_data")
    if spec is None or not spec.submodule_search_locations:
        raise SceneError("the panda robot is read from pybullet_data/franka_panda/panda.urdf, "
                         "which ships with PyBullet: pip install pybullet")
    return Path(next(iter(spec.submodule_search_locations)))


def mesh_vertices(path: str) -> np.ndarray:
    """(n, 3) vertex positions of an OBJ file (its ``v`` lines), for footprints."""
    out = []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                out.append([float(v) for v in line.split()[1:4]])
    return np.array(out)
