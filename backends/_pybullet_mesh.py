"""Mesh objects in the PyBullet backend (see :class:`ocl.scene.Mesh`).

An object is one rigid body (maximal coordinates, like the primitives) whose collision
shape is a *compound*: one convex hull per part file (``createCollisionShapeArray``,
``GEOM_MESH``, ``meshScale`` = the world's size scale times the mesh's scale), so both
engines collide with exactly the same part files. Its visual shape (live worlds only) is
the repaired visual mesh.

Inertia. Bullet's rigid body keeps a *diagonal* inertia in its own frame, and that frame
is the centre-of-mass frame its pose is reported in. So the Bullet body's frame is the
mesh's principal frame at its centre of mass: the parts are placed in it by the inverse of
that transform (``collisionFramePositions``/``Orientations``), ``localInertiaDiagonal`` is
the principal moments times the mass, and the conversion between Bullet's pose and the
contract's *body frame* pose (the importer's frame, at the centre of mass) lives in
:func:`to_bullet` / :func:`from_bullet`::

    p_bullet = p_body + R_body c            q_bullet = q_body * q_principal
    v_bullet = v_body + w x (R_body c)      (angular velocity: the same vector)

with ``c`` the centre of mass in the body frame (zero for imported meshes) and
``q_principal`` the principal frame. Nothing of this applies to boxes and cylinders, whose
code path is unchanged. Friction and restitution are set exactly as for the primitives.

**Known difference:** Bullet pads every convex hull with its collision margin (1 mm),
outside the hull, whereas boxes and cylinders keep theirs inside the shape. A mesh object
therefore rests 1.0 mm higher than in MuJoCo and is touched 1 mm early. ``changeDynamics
(collisionMargin=...)`` changes only a compound's own margin, not its children's (measured:
no effect on a 5-part compound), so the difference is documented rather than hidden; it is
well inside the size uncertainty (±5% of an 8 cm object is 4 mm).

Replay. PyBullet's ``saveState``/``restoreState`` does not replay compound bodies exactly
(bullet3#4387), but this backend never restores Bullet's own state: every state load
rebuilds the world from the state array, so a compound's trajectory is a function of the
state alone, like a primitive's (measured in :mod:`ocl.conformance`: ``mesh_replay``).
Loading the part files costs about 0.3 ms per part and rebuild, on top of the ~2.5 ms a
rebuild costs.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np

from ocl.errors import BackendError
from ocl.geometry import quat_conj, quat_mul, rotate
from ocl.scene import Mesh, SceneObject

Frame = tuple[np.ndarray, np.ndarray]
"""(c (3,), q_principal (4,) wxyz): the Bullet body frame in the mesh's body frame."""


def check_mesh(o: SceneObject) -> None:
    """A mesh object the engine can build: convex parts and mass properties are given."""
    if isinstance(o.shape, Mesh) and not o.shape.simulable:
        raise BackendError(f"pybullet: object {o.name!r}: mesh {o.shape.file} has no convex "
                           f"parts or mass properties; make them with 'ocl scene import'")


def frame_of(shape: Any) -> Frame | None:
    """The Bullet body frame of a (scaled) shape, or None where it is the body frame."""
    if not isinstance(shape, Mesh) or shape.mass_properties is None:
        return None
    mp = shape.mass_properties
    q = np.asarray(mp.frame, dtype=float)
    q /= np.linalg.norm(q)
    c = np.asarray(mp.com, dtype=float)
    if not c.any() and np.array_equal(q, [1.0, 0.0, 0.0, 0.0]):
        return None
    return c, q


def to_bullet(s: np.ndarray, frame: Frame) -> tuple[list, list, list, list]:
    """Body-frame object state ``s`` (13,) -> Bullet's position, quaternion xyzw, linear and
    angular velocity."""
    c, qp = frame
    q = s[3:7] / np.linalg.norm(s[3:7])
    arm = rotate(q, c)
    w, x, y, z = quat_mul(q, qp)
    lin = s[7:10] + np.cross(s[10:13], arm)
    return (list(s[0:3] + arm), [x, y, z, w], list(lin), list(s[10:13]))


def from_bullet(pos: Any, xyzw: Any, lin: Any, ang: Any, frame: Frame) -> np.ndarray:
    """Bullet's pose and velocities -> the body-frame object state (13,)."""
    c, qp = frame
    x, y, z, w = xyzw
    q = quat_mul(np.array([w, x, y, z]), quat_conj(qp))
    q /= np.linalg.norm(q)
    arm = rotate(q, c)
    ang = np.asarray(ang, dtype=float)
    return np.concatenate([np.asarray(pos) - arm, q, np.asarray(lin) - np.cross(ang, arm),
                           ang])


def build_object(pb: ModuleType, kw: dict[str, Any], obj: SceneObject, shape: Mesh,
                 mass: float, friction: float, s: np.ndarray, render: bool) -> int:
    """Create ``obj`` (``shape`` scaled to the world) in object state ``s`` (13,); the body
    id. ``mass`` 0 makes it fixed."""
    mp = shape.mass_properties
    if mp is None or not shape.parts:
        raise BackendError(f"pybullet: object {obj.name!r}: mesh {shape.file} has no convex "
                           f"parts or mass properties; make them with 'ocl scene import'")
    frame = frame_of(shape)
    n = len(shape.parts)
    if frame is None:
        offset, turn = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]
    else:  # the parts in the Bullet (principal) frame: the inverse of that frame
        c, qp = frame
        inv = quat_conj(qp)
        offset = list(-rotate(inv, c))
        turn = [inv[1], inv[2], inv[3], inv[0]]
    scale = [shape.scale] * 3
    col = pb.createCollisionShapeArray(
        shapeTypes=[pb.GEOM_MESH] * n, fileNames=list(shape.parts), meshScales=[scale] * n,
        collisionFramePositions=[offset] * n, collisionFrameOrientations=[turn] * n, **kw)
    if col < 0:
        raise BackendError(f"pybullet: object {obj.name!r}: cannot load the parts of "
                           f"{shape.file}")
    vis = -1
    if render:
        vis = pb.createVisualShape(pb.GEOM_MESH, fileName=shape.file, meshScale=scale,
                                   rgbaColor=list(obj.color), visualFramePosition=offset,
                                   visualFrameOrientation=turn, **kw)
    if frame is None:
        w, x, y, z = s[3:7]
        pos, xyzw, lin, ang = list(s[0:3]), [x, y, z, w], list(s[7:10]), list(s[10:13])
    else:
        pos, xyzw, lin, ang = to_bullet(s, frame)
    body = pb.createMultiBody(mass, col, vis, pos, xyzw, useMaximalCoordinates=True, **kw)
    dyn: dict[str, Any] = {}
    if mass > 0:
        dyn = {"mass": mass, "localInertiaDiagonal": [mass * i for i in mp.inertia],
               "linearDamping": 0.0, "angularDamping": 0.0,
               "activationState": pb.ACTIVATION_STATE_DISABLE_SLEEPING}
    pb.changeDynamics(body, -1, lateralFriction=friction, restitution=0.0,
                      spinningFriction=0.0, rollingFriction=0.0, **dyn, **kw)
    if mass > 0:
        pb.resetBaseVelocity(body, lin, ang, **kw)
    return body
