"""A compiled MuJoCo world as :mod:`ocl.mjcf.importer` reads it: every geom's kind, size and
world pose, intervals along any direction, and the shapes OCL can give a body's geoms.

Everything here comes from MuJoCo's compiled model and its forward kinematics
(``mj_forward``), so includes, defaults, ``childclass``, the compiler's angle unit and euler
sequence, every alternative orientation and ``meshdir`` are read exactly as MuJoCo reads
them. The world may be turned about z (:attr:`World.turn`) so that the shelf's open side
faces -x; every pose given out is in that turned frame. Orientations are composed as
quaternions, keeping their sign, so that a yaw comes back in OCL's range ``[-2π, 2π]`` exactly
as it was written. ``mujoco`` is imported by :mod:`ocl.mjcf.importer`, which owns the model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ocl.geometry import quat_mul

KINDS = {0: "plane", 1: "hfield", 2: "sphere", 3: "capsule", 4: "ellipsoid", 5: "cylinder",
         6: "box", 7: "mesh", 8: "sdf"}
"""MuJoCo's geom types (``mjtGeom``) by number."""
UPRIGHT_TOLERANCE = 0.01
"""rad: a box or cylinder whose axis is within this of vertical counts as upright (and is
imported exactly upright); published worlds write quaternions to 6 digits."""
BOX_MESH_TOLERANCE = 1e-5
"""Share of its size within which every vertex of a mesh must lie on a corner of its
bounding box for the mesh to count as a box (MuJoCo stores vertices as float32)."""
DIGITS = 12
"""Significant digits of every pose and size read back: removes the round-off of MuJoCo's
compile, of a turn of the world and of the box arithmetic (a shelf's x_min is a centre minus
a half depth), changes a value by at most 5e-13 of itself (values below 1e-12 m or rad are
0), and gives back exactly what an OCL export wrote."""


def clean(v: float) -> float:
    """``v`` to :data:`DIGITS` significant digits, below 1e-12 as 0 (and -0 as 0)."""
    v = float(v)
    return 0.0 if abs(v) < 1e-12 else float(f"{v:.{DIGITS}g}") + 0.0


def count(k: int, noun: str) -> str:
    """``1 object``, ``3 objects``, ``2 bodies`` (for messages)."""
    if int(k) == 1:
        return f"1 {noun}"
    return f"{int(k)} {noun[:-1] + 'ies' if noun.endswith('dy') else noun + 's'}"


def quat_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def twist_yaw(q: np.ndarray) -> float:
    """The turn about z of orientation ``q`` (its swing-twist twist): ``2 atan2(qz, qw)``, in
    ``(-2π, 2π]`` and exact for a pure yaw quaternion."""
    if math.hypot(q[0], q[3]) < 1e-12:  # a half turn about a horizontal axis: no twist
        return 0.0
    return 2 * math.atan2(q[3], q[0])


def rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True, eq=False)
class Geom:
    """One geom: ``kind`` (``box``, ``cylinder``, ``mesh``, ...), MuJoCo's ``size`` (half
    sizes), its frame's world ``pos`` (3,) and ``quat`` (4,), whether it ``collides``
    (contype or conaffinity set); ``mesh_box``: a mesh read as the box it is
    (:meth:`World.boxed`: then size, pos and quat are the box's)."""

    id: int
    name: str
    body: int
    kind: str
    size: np.ndarray
    pos: np.ndarray
    quat: np.ndarray
    collides: bool
    mesh_box: bool = False

    @property
    def rot(self) -> np.ndarray:
        return quat_matrix(self.quat)


@dataclass(eq=False)
class World:
    """A compiled world (``model``, ``data`` after ``mj_forward``), turned by ``turn`` rad
    about z, read from ``path``; ``spec`` is MuJoCo's parsed file (for mesh file names)."""

    path: Any
    model: Any
    data: Any
    spec: Any
    turn: float = 0.0
    geoms: list[Geom] = field(default_factory=list)
    _verts: dict[int, np.ndarray] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    """What MuJoCo warned while loading the world (nothing that changes what is read)."""

    def __post_init__(self) -> None:
        m = self.model
        self._rz = rot_z(self.turn)
        self._qz = np.array([math.cos(self.turn / 2), 0.0, 0.0, math.sin(self.turn / 2)])
        counts: dict[int, int] = {}
        for g in range(m.ngeom):
            b = int(m.geom_bodyid[g])
            k = counts[b] = counts.get(b, -1) + 1
            name = m.geom(g).name or f"{self.body_name(b)}/geom{k}"
            q = quat_mul(self.body_quat(b), m.geom_quat[g])
            pos = self.body_pos(b) + quat_matrix(self.body_quat(b)) @ m.geom_pos[g]
            self.geoms.append(Geom(g, name, b, KINDS.get(int(m.geom_type[g]), "unknown"),
                                   np.array(m.geom_size[g], dtype=float), pos, q,
                                   bool(m.geom_contype[g] or m.geom_conaffinity[g])))

    # -- frames ----------------------------------------------------------------------------

    def body_name(self, b: int) -> str:
        return self.model.body(b).name or ("world" if b == 0 else f"body{b}")

    def body_pos(self, b: int) -> np.ndarray:
        return self._rz @ self.data.xpos[b]

    def body_quat(self, b: int) -> np.ndarray:
        return quat_mul(self._qz, self.data.xquat[b])

    def body_rot(self, b: int) -> np.ndarray:
        return quat_matrix(self.body_quat(b))

    def body_com(self, b: int) -> np.ndarray:
        return self._rz @ self.data.xipos[b]

    def body_inertia_world(self, b: int) -> np.ndarray:
        """(3, 3) inertia tensor of body ``b`` about its centre of mass, world axes."""
        r = self._rz @ self.data.ximat[b].reshape(3, 3)
        return r @ np.diag(self.model.body_inertia[b]) @ r.T

    # -- geometry --------------------------------------------------------------------------

    def boxed(self, g: Geom) -> Geom:
        """``g``, or, for a mesh that is a box (every vertex on a corner of its bounds), that
        box: a static shelf modelled as box meshes is boxes (an object's mesh stays a mesh)."""
        if g.kind != "mesh":
            return g
        fit = self._box_of_mesh(g.id)
        if fit is None:
            return g
        centre, size = fit  # MuJoCo aligns a mesh with its principal axes: a box's own
        return Geom(g.id, g.name, g.body, "box", size, g.pos + g.rot @ centre, g.quat,
                    g.collides, mesh_box=True)

    def _box_of_mesh(self, g: int) -> tuple[np.ndarray, np.ndarray] | None:
        v = self.local_vertices(g)
        lo, hi = v.min(axis=0), v.max(axis=0)
        tol = BOX_MESH_TOLERANCE * float(np.max(hi - lo)) + 1e-12
        on_corner = np.minimum(np.abs(v - lo), np.abs(v - hi)) <= tol
        if len(v) < 8 or not on_corner.all() or np.min(hi - lo) <= tol:
            return None
        return (lo + hi) / 2, (hi - lo) / 2

    def local_vertices(self, g: int) -> np.ndarray:
        """(n, 3) a mesh geom's vertices in its geom frame, as MuJoCo compiled them."""
        if g not in self._verts:
            m = self.model
            mesh = int(m.geom_dataid[g])
            a, n = int(m.mesh_vertadr[mesh]), int(m.mesh_vertnum[mesh])
            self._verts[g] = np.asarray(m.mesh_vert[a:a + n], dtype=float)
        return self._verts[g]

    def local_faces(self, g: int) -> np.ndarray:
        m = self.model
        mesh = int(m.geom_dataid[g])
        a, n = int(m.mesh_faceadr[mesh]), int(m.mesh_facenum[mesh])
        return np.asarray(m.mesh_face[a:a + n], dtype=np.int64)

    def mesh_frame(self, g: int) -> tuple[np.ndarray, np.ndarray]:
        """``(pos, rot)`` of a mesh geom's compiled (centred, principal-axes) frame."""
        m = self.model
        b = int(m.geom_bodyid[g])
        q = quat_mul(self.body_quat(b), m.geom_quat[g])
        return self.body_pos(b) + self.body_rot(b) @ m.geom_pos[g], quat_matrix(q)

    def interval(self, g: Geom, u: np.ndarray) -> tuple[float, float]:
        """The extent ``(lo, hi)`` of geom ``g`` along the unit direction ``u`` (3,)."""
        c, r, s = float(u @ g.pos), g.rot, g.size
        a = abs(float(u @ r[:, 2]))
        if g.kind == "box":
            h = sum(abs(float(u @ r[:, i])) * s[i] for i in range(3))
        elif g.kind == "cylinder":
            h = a * s[1] + s[0] * math.sqrt(max(0.0, 1 - a * a))
        elif g.kind == "capsule":
            h = a * s[1] + s[0]
        elif g.kind == "sphere":
            h = s[0]
        elif g.kind == "ellipsoid":
            h = math.sqrt(sum((float(u @ r[:, i]) * s[i]) ** 2 for i in range(3)))
        elif g.kind == "mesh":
            pos, rot = self.mesh_frame(g.id)
            p = (self.local_vertices(g.id) @ rot.T + pos) @ u
            return float(p.min()), float(p.max())
        elif g.kind in ("hfield", "sdf"):
            lo, hi = self.model.geom_aabb[g.id][:3], self.model.geom_aabb[g.id][3:]
            h = sum(abs(float(u @ r[:, i])) * hi[i] for i in range(3))
            c += float(u @ (r @ lo))
        else:  # an infinite plane
            return -math.inf, math.inf
        return c - h, c + h

    def aabb(self, geoms: list[Geom], yaw: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) (3,) of ``geoms`` along the axes of a frame turned by ``yaw`` about z."""
        axes = rot_z(yaw).T
        spans = np.array([[self.interval(g, u) for u in axes] for g in geoms])
        return spans[:, :, 0].min(axis=0), spans[:, :, 1].max(axis=0)

    def upright_box(self, g: Geom) -> tuple[np.ndarray, np.ndarray, float] | None:
        """A box geom standing on one of its faces: ``(centre, half extents with the
        vertical one last, yaw)``, or None when it is tilted."""
        r = g.rot
        for i in range(3):
            if abs(r[2, i]) >= math.cos(UPRIGHT_TOLERANCE):
                j, k = (i + 1) % 3, (i + 2) % 3
                if i == 2 and r[2, 2] > 0:
                    yaw = twist_yaw(g.quat)
                else:
                    yaw = math.atan2(r[1, j], r[0, j])
                return g.pos, np.array([g.size[j], g.size[k], g.size[i]]), yaw
        return None

    def upright_cylinder(self, g: Geom) -> float | None:
        """The yaw of a cylinder geom whose axis is vertical, or None when it is not."""
        r = g.rot
        if abs(r[2, 2]) < math.cos(UPRIGHT_TOLERANCE):
            return None
        return twist_yaw(g.quat) if r[2, 2] > 0 else math.atan2(r[1, 0], r[0, 0])

    def tilt(self, g: Geom) -> float:
        """Degrees between the geom's nearest-to-vertical axis and vertical."""
        c = max(abs(g.rot[2, i]) for i in range(3)) if g.kind == "box" else abs(g.rot[2, 2])
        return math.degrees(math.acos(min(1.0, c)))
