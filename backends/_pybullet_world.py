"""The PyBullet world behind :class:`~ocl.backends.pybullet.PyBulletBackend`: one
``DIRECT`` client holding the scene, its state array and the builds of every body.

How the scene is modelled in Bullet (static compound, objects), the state layout and why
every state load rebuilds the world are in ``docs/design.md`` ("PyBullet"). The robot is
built, driven and read back from its description by :mod:`ocl.backends._pybullet_robot`
(this module knows no robot type). It is one module because the world's builds and its
state loads are one thing: every state load is a full rebuild.
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import sys
from collections import OrderedDict
from collections.abc import Callable, Iterator
from types import ModuleType
from typing import Any, ParamSpec, TypeVar

import numpy as np

from ocl.backend import (
    GripperKinematics,
    Observation,
    WorldParams,
)
from ocl.errors import BackendError
from ocl.geometry import yaw_quaternion
from ocl.robots import description_of
from ocl.scene import Box, Cylinder, Mesh, Scene

from . import _pybullet_mesh, _pybullet_robot
from ._pybullet_robot import PyBulletRobot

GRAVITY = (0.0, 0.0, -9.81)
OBJECT_STATE = 13
"""Entries per object in the full state: position, quaternion wxyz, linear, angular velocity."""
STATIC_FRICTION = 1.0
"""lateralFriction of the shelf and obstacles (and of the robots, in their builders): 1, so
that products give each object's own coefficient (see ``docs/design.md``)."""
STATIC_COLOR = (0.72, 0.6, 0.45, 1.0)
PREPARED_WORLDS = 16
"""Worlds whose objects' build arguments a client keeps (a plan uses N_w + 1)."""

_P = ParamSpec("_P")
_R = TypeVar("_R")


@contextlib.contextmanager
def _quiet_stdio() -> Iterator[None]:
    """Point the process's stdout and stderr at /dev/null, C-level buffers included.

    PyBullet prints a "pybullet build time" banner with C's printf when it is imported and
    connected; on stdout it would corrupt ``ocl --json`` output and on stderr it would break
    the one-line error rule, so both are silenced meanwhile. The banner can sit in C's
    stdio buffer, so that is flushed before the streams come back.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            os.dup2(null.fileno(), 2)
            try:
                yield
            finally:
                try:
                    import ctypes

                    ctypes.CDLL(None).fflush(None)
                except (OSError, AttributeError):  # no C library: nothing buffered there
                    pass
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)


@functools.cache
def _pybullet() -> ModuleType:
    """pybullet, imported on first use rather than when OCL loads its backends."""
    with _quiet_stdio():
        import pybullet
    return pybullet


def _engine(what: str) -> Callable[[Callable[_P, _R]], Callable[_P, _R]]:
    """Re-raise ``pybullet.error`` from the wrapped function as a BackendError on ``what``."""

    def wrap(fn: Callable[_P, _R]) -> Callable[_P, _R]:
        @functools.wraps(fn)
        def call(*args: _P.args, **kwargs: _P.kwargs) -> _R:
            try:
                return fn(*args, **kwargs)
            except _pybullet().error as e:
                raise BackendError(f"pybullet: {what} failed: {e}") from e

        return call

    return wrap


def check_scene(scene: Scene) -> None:
    """Reject what this backend cannot build, with the reason."""
    description_of(scene)  # a robot that cannot be described says so here
    for o in scene.objects:
        _pybullet_mesh.check_mesh(o)


def robot_state_size(scene: Scene) -> int:
    """Leading robot entries of the full state (:func:`ocl.backends._pybullet_robot.
    state_size`: 9 for the planar gripper, ``4 n + 4`` for the Panda)."""
    return _pybullet_robot.state_size(description_of(scene))


def state_size(scene: Scene) -> int:
    """Length ``R + 13 K`` of the full state of ``scene`` (``R`` robot entries)."""
    return robot_state_size(scene) + OBJECT_STATE * len(scene.objects)


def _robot_state(scene: Scene, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Robot entries at joints ``q`` moving at ``qd`` (the command), held joints held."""
    return _pybullet_robot.state(description_of(scene), q, qd)


def _xyzw(q: tuple[float, float, float, float]) -> list[float]:
    """A wxyz quaternion in Bullet's order, xyzw."""
    return [q[1], q[2], q[3], q[0]]


def initial_state(scene: Scene, params: WorldParams) -> np.ndarray:
    """(R + 13 K,) the scene's initial state in world ``params``: robot at
    ``robot.initial``, objects resting upright at their scene poses, everything at rest."""
    s = np.zeros(state_size(scene))
    r = robot_state_size(scene)
    q = np.array(scene.robot.initial, dtype=float)
    s[0:r] = _robot_state(scene, q, np.zeros_like(q))
    for k, o in enumerate(scene.objects):
        b = r + OBJECT_STATE * k
        s[b:b + 3] = (o.pose.x, o.pose.y, scene.resting_z(o, params.size_scale[k]))
        s[b + 3:b + 7] = (math.cos(o.pose.yaw / 2), 0.0, 0.0, math.sin(o.pose.yaw / 2))
    return s


def full_state_of(scene: Scene, obs: Observation) -> np.ndarray:
    """The full state ``obs`` describes, the velocity command being the joint velocities."""
    k, n = len(scene.objects), scene.robot.n_joints
    fields = {"joints": (n,), "joint_velocities": (n,), "positions": (k, 3),
              "quaternions": (k, 4), "linear_velocities": (k, 3),
              "angular_velocities": (k, 3)}
    for f, shape in fields.items():
        if np.shape(getattr(obs, f)) != shape:
            raise BackendError(f"pybullet: observation field {f} must have shape {shape} for "
                               f"scene {scene.name!r}, got {np.shape(getattr(obs, f))}")
    per_object = np.concatenate([obs.positions, obs.quaternions, obs.linear_velocities,
                                 obs.angular_velocities], axis=1)
    robot = _robot_state(scene, np.asarray(obs.joints, dtype=float),
                         np.asarray(obs.joint_velocities, dtype=float))
    return np.concatenate([robot, per_object.ravel()]).astype(float)


def observation_from_state(scene: Scene, state: np.ndarray) -> Observation:
    """The observation of a full state (no engine needed, so without G: see
    :meth:`_World.observe`)."""
    r, n = robot_state_size(scene), scene.robot.n_joints
    per = np.asarray(state[r:], dtype=float).reshape(len(scene.objects), OBJECT_STATE)
    return Observation(np.array(state[0:n], dtype=float), np.array(state[n:2 * n], dtype=float),
                       per[:, 0:3].copy(), per[:, 3:7].copy(), per[:, 7:10].copy(),
                       per[:, 10:13].copy())


# ------------------------------------------------------------------------------------ world


class _World:
    """One ``DIRECT`` client holding one world of a scene (engine level, no contract).

    Used by :class:`PyBulletBackend` for its live world and, through
    :func:`ocl.backends._pybullet_worker.roll_rows`, for rollouts in the parent and in
    worker processes, so that all run the same code.
    ``render=False`` (rollout worlds) skips visual shapes and unloads PyBullet's built-in
    software renderer: both only serve pictures, and they make building a world, which every
    state load does, about twice as slow (a cylinder's visual shape alone triples the cost
    of creating its body).
    """

    def __init__(self, scene: Scene, params: WorldParams, *, render: bool = True) -> None:
        check_scene(scene)
        self.scene = scene
        self.params = params
        self._pb = _pybullet()
        self._substeps = scene.task.substeps
        self._nr = robot_state_size(scene)
        # What every build hands Bullet, worked out once (the static body) or once per world
        # (the objects): a build is a state load, the same calls with less Python.
        self._prepared: OrderedDict[WorldParams, tuple[list[Any], list[Any]]] = OrderedDict()
        self._static_args = self._prepare_static()
        self._bodies: list[int] = []
        self._static = -1
        # The state as loaded, reported as it is until the world steps: Bullet stores a
        # rigid body's orientation as a matrix, and reading it back as a quaternion moves the
        # last bits. A non-finite state is never handed to Bullet (NaN poses corrupt its
        # broadphase for good): it stays here and steps are no-ops until the next load.
        self._held: np.ndarray | None = None
        self._render = render
        self._cid = -1
        try:
            with _quiet_stdio():
                self._cid = self._pb.connect(self._pb.DIRECT)
        except self._pb.error as e:
            raise BackendError(f"pybullet: cannot start a DIRECT client: {e}") from e
        if self._cid < 0:
            raise BackendError("pybullet: cannot start a DIRECT client")
        self._kw = {"physicsClientId": self._cid}
        try:
            if not render:
                self._unload_renderer()
            self._robot = PyBulletRobot(self._pb, self._kw, scene, render)  # in this client
            self.set_state(initial_state(scene, params))
        except BaseException:
            self.close()
            raise

    def _unload_renderer(self) -> None:
        # loadPlugin of the statically linked renderer returns its existing id.
        with contextlib.suppress(self._pb.error):
            plugin = self._pb.loadPlugin("tinyRendererPlugin", **self._kw)
            if plugin >= 0:
                self._pb.unloadPlugin(plugin, **self._kw)

    # -- building --------------------------------------------------------------------------

    @_engine("building the scene")
    def _build(self, s: np.ndarray) -> None:
        """Build the whole world afresh in the finite state ``s``.

        Bullet keeps, beyond anything a ``reset*`` call sets, the contact manifolds of every
        broadphase pair (points, warm-start impulses, friction directions), the order of
        its bodies, pairs and manifolds (the order in which the solver sees contacts) and
        the broadphase's incremental bookkeeping (which stale pair it drops when). All of it
        changes what follows. Measured on the default scene: teleporting bodies apart to
        drop pairs left 7e-3 m differences after 0.6 s; re-creating the dynamic bodies left
        differences once contacts separated; restoring Bullet's own snapshot after another
        rollout, or removing every body and building again without a reset, is not exact
        either (``docs/design.md``, "PyBullet"). A ``resetSimulation`` and a full rebuild
        (about 2.5 ms, the cost of 25-30 physics steps) is the one load that is bit-exact;
        its arguments are prepared once (:meth:`_world_args`), so a load is Bullet's work.
        """
        pb, kw = self._pb, self._kw
        pb.resetSimulation(**kw)
        pb.setGravity(*GRAVITY, **kw)
        # deterministicOverlappingPairs sorts the broadphase pairs every step, so the order
        # in which contacts reach the solver does not depend on where pairs were found.
        pb.setPhysicsEngineParameter(fixedTimeStep=self.scene.task.timestep, numSubSteps=0,
                                     deterministicOverlappingPairs=1, **kw)
        self._static = self._build_static()
        self._frames, objects = self._world_args()
        self._bodies = [self._build_object(k, s[self._slot(k)], args)
                        for k, args in enumerate(objects)]
        self._robot.build(s[0:self._nr])
        pb.performCollisionDetection(**kw)  # contacts are stale until a collision pass

    def _prepare_static(self) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
        """The static compound's shape arguments and its collision and visual frames."""
        pb, boxes = self._pb, self.scene.static_boxes
        args: dict[str, Any] = {"shapeTypes": [pb.GEOM_BOX] * len(boxes),
                                "halfExtents": [list(b.half_extents) for b in boxes]}
        positions = [list(b.pos) for b in boxes]
        orientations = [_xyzw(yaw_quaternion(b.yaw)) for b in boxes]
        return (args, {"collisionFramePositions": positions,
                       "collisionFrameOrientations": orientations},
                {"visualFramePositions": positions, "visualFrameOrientations": orientations,
                 "rgbaColors": [list(STATIC_COLOR)] * len(boxes)})

    def _build_static(self) -> int:
        pb, kw = self._pb, self._kw
        args, collision, visual = self._static_args
        col = pb.createCollisionShapeArray(**args, **collision, **kw)
        vis = -1
        if self._render:
            vis = pb.createVisualShapeArray(**args, **visual, **kw)
        body = pb.createMultiBody(0.0, col, vis, [0, 0, 0], [0, 0, 0, 1], **kw)
        pb.changeDynamics(body, -1, lateralFriction=STATIC_FRICTION, restitution=0.0,
                          spinningFriction=0.0, rollingFriction=0.0, **kw)
        return body

    def _slot(self, k: int) -> slice:
        b = self._nr + OBJECT_STATE * k
        return slice(b, b + OBJECT_STATE)

    def _world_args(self) -> tuple[list[Any], list[Any]]:
        """For the current world parameters: each object's Bullet frame (a mesh's is its
        principal frame, see _pybullet_mesh; ``None`` for a primitive) and its build
        arguments (``None`` for a mesh, which _pybullet_mesh builds); kept for a few
        worlds."""
        got = self._prepared.get(self.params)
        if got is not None:
            self._prepared.move_to_end(self.params)
            return got
        shapes = [o.shape.scaled(self.params.size_scale[k])
                  for k, o in enumerate(self.scene.objects)]
        got = ([_pybullet_mesh.frame_of(shape) for shape in shapes],
               [self._object_args(k, shape) for k, shape in enumerate(shapes)])
        self._prepared[self.params] = got
        if len(self._prepared) > PREPARED_WORLDS:
            self._prepared.popitem(last=False)
        return got

    def _object_args(self, k: int, shape: Any) -> Any:
        """Object ``k``'s collision and visual shape arguments, mass, surface and
        dynamics in the current world (``None`` for a mesh)."""
        pb, obj, params = self._pb, self.scene.objects[k], self.params
        if isinstance(shape, Mesh):
            return None
        if isinstance(shape, Box):
            geom = {"shapeType": pb.GEOM_BOX, "halfExtents": list(shape.half_extents)}
            vgeom = geom
        elif isinstance(shape, Cylinder):
            # GEOM_CYLINDER's height is the full length (MuJoCo's size is the half-length);
            # visual shapes call the same thing "length".
            geom = {"shapeType": pb.GEOM_CYLINDER, "radius": shape.radius,
                    "height": 2 * shape.half_height}
            vgeom = {"shapeType": pb.GEOM_CYLINDER, "radius": shape.radius,
                     "length": 2 * shape.half_height}
        else:
            raise BackendError(f"pybullet: object {obj.name!r}: unknown shape {shape.kind!r}")
        mass = params.mass[k] if obj.movable else 0.0
        dyn: dict[str, Any] = {"lateralFriction": params.friction[k], "restitution": 0.0,
                               "spinningFriction": 0.0, "rollingFriction": 0.0}
        if obj.movable:
            # Bullet derives an inertia from the collision shape; the analytic one of the
            # solid primitive replaces it, identically in every world.
            dyn.update(mass=mass, localInertiaDiagonal=shape.solid_inertia(mass),
                       linearDamping=0.0, angularDamping=0.0,
                       activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING)
        return geom, {**vgeom, "rgbaColor": list(obj.color)}, mass, dyn

    def _build_object(self, k: int, s: np.ndarray, args: Any) -> int:
        """Create object ``k``'s body in object state ``s`` (13,) from its prepared
        ``args`` (:meth:`_object_args`)."""
        pb, kw = self._pb, self._kw
        obj = self.scene.objects[k]
        if args is None:
            shape = obj.shape.scaled(self.params.size_scale[k])
            if not isinstance(shape, Mesh):
                raise BackendError(f"pybullet: object {obj.name!r} has no build arguments")
            return _pybullet_mesh.build_object(
                pb, kw, obj, shape, self.params.mass[k] if obj.movable else 0.0,
                self.params.friction[k], s, self._render)
        geom, visual, mass, dyn = args
        col = pb.createCollisionShape(**geom, **kw)
        vis = pb.createVisualShape(**visual, **kw) if self._render else -1
        w, x, y, z = s[3:7]
        # Maximal coordinates (a plain rigid body rather than a one-link multibody) step
        # about 20% faster here, with the same contact model and combination rules.
        body = pb.createMultiBody(mass, col, vis, s[0:3], [x, y, z, w],
                                  useMaximalCoordinates=True, **kw)
        pb.changeDynamics(body, -1, **dyn, **kw)
        if obj.movable:
            pb.resetBaseVelocity(body, s[7:10], s[10:13], **kw)
        return body

    def apply_params(self, params: WorldParams) -> None:
        """Switch to ``params``; the state becomes the scene's initial one."""
        self.params = params
        self.set_state(initial_state(self.scene, params))

    # -- state -----------------------------------------------------------------------------

    @_engine("reading the state")
    def get_state(self) -> np.ndarray:
        """(R + 13 K,) the full state (layout: module docstring)."""
        if self._held is not None:
            return self._held.copy()
        pb, kw = self._pb, self._kw
        s = np.empty(state_size(self.scene))
        s[0:self._nr] = self._robot.read()
        for k, body in enumerate(self._bodies):
            pos, (x, y, z, w) = pb.getBasePositionAndOrientation(body, **kw)
            lin, ang = pb.getBaseVelocity(body, **kw)
            frame = self._frames[k]
            if frame is None:
                s[self._slot(k)] = (*pos, w, x, y, z, *lin, *ang)
            else:  # a mesh's Bullet frame is its principal frame
                s[self._slot(k)] = _pybullet_mesh.from_bullet(pos, (x, y, z, w), lin, ang, frame)
        return s

    def set_state(self, state: np.ndarray) -> None:
        """Load a full state; what follows depends on ``state`` alone (see :meth:`_build`).

        Quaternions further than 1e-9 from unit norm are normalised (Bullet would do it
        silently) and fixed objects are at rest, so that the state reported back until the
        first step is the one the engine holds.
        """
        s = np.array(state, dtype=float)
        if s.shape != (state_size(self.scene),):
            raise BackendError(f"pybullet: state must have shape ({state_size(self.scene)},) "
                               f"for scene {self.scene.name!r}, got {s.shape}")
        if np.all(np.isfinite(s)):
            for k, obj in enumerate(self.scene.objects):
                o = s[self._slot(k)]
                norm = float(np.linalg.norm(o[3:7]))
                if norm == 0.0:
                    raise BackendError(f"pybullet: object {obj.name!r} has a zero quaternion")
                if abs(norm - 1.0) > 1e-9:
                    o[3:7] /= norm
                if not obj.movable:
                    o[7:13] = 0.0
            self._build(s)
        self._held = s

    @_engine("observing the world")
    def observe(self) -> Observation:
        """The observation (no batch axes) in the contract's conventions, with G and the
        forward axis from Bullet's kinematics of the robot as it stands."""
        obs = observation_from_state(self.scene, self.get_state())
        if self._held is not None and not np.all(np.isfinite(self._held)):
            nan = np.full(3, np.nan)
            return obs.replace(gripper_point=nan, gripper_axis=nan.copy())
        g, axis = self._robot.gripper_frame()
        return obs.replace(gripper_point=g, gripper_axis=axis)

    # -- stepping --------------------------------------------------------------------------

    @_engine("stepping the simulation")
    def step(self, u: np.ndarray, hook: Callable[[int], None] | None = None) -> bool:
        """Hold joint velocities ``u`` (n,) for one control duration; return whether the
        robot touched a static box (contact distance <= 0) in any physics step. ``hook``
        is called with the substep index after every physics step."""
        if self._held is not None:
            if not np.all(np.isfinite(self._held)):
                return False
            self._held = None
        pb, kw = self._pb, self._kw
        self._robot.command(u)
        robot, static = self._robot.body, self._static
        contact = False
        h = self.scene.task.timestep
        for i in range(self._substeps):
            self._robot.substep(h)
            pb.stepSimulation(**kw)
            if not contact:
                contact = any(c[8] <= 0.0 for c in
                              pb.getContactPoints(bodyA=robot, bodyB=static, **kw))
            if hook is not None:
                hook(i)
        return contact

    @_engine("computing kinematics")
    def kinematics(self, joints: np.ndarray) -> GripperKinematics:
        """G, the gripper frame and its Jacobians at ``joints`` (n,). Moves this world's
        robot there without stepping: use a world kept for kinematics only."""
        k = self._robot.kinematics(np.asarray(joints, dtype=float))
        self._held = None
        return k

    @_engine("rendering")
    def render(self, width: int, height: int) -> np.ndarray:
        """(height, width, 3) uint8 RGB from behind the robot, 55 degrees above the shelf
        (the MuJoCo backend's camera), drawn by PyBullet's software renderer."""
        if not self._render:
            raise BackendError("pybullet: this world was built without visual shapes")
        pb, sh = self._pb, self.scene.shelf
        target = np.array([sh.x_min + 0.45 * sh.depth, sh.y_center, sh.surface_z])
        dist, elev = 1.25 * max(sh.depth, sh.width), math.radians(55.0)
        eye = target + dist * np.array([-math.cos(elev), 0.0, math.sin(elev)])
        view = pb.computeViewMatrix(eye.tolist(), target.tolist(), [0.0, 0.0, 1.0])
        proj = pb.computeProjectionMatrixFOV(45.0, width / height, 0.01, 10.0)
        img = pb.getCameraImage(width, height, view, proj, renderer=pb.ER_TINY_RENDERER,
                                **self._kw)
        rgba = np.asarray(img[2], dtype=np.uint8).reshape(height, width, 4)
        return np.ascontiguousarray(rgba[:, :, :3])

    def close(self) -> None:
        if self._cid >= 0:
            with contextlib.suppress(Exception):
                self._pb.disconnect(**self._kw)
            self._cid = -1


