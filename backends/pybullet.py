"""PyBullet adapter of the backend contract (:class:`PyBulletBackend`).

Each backend instance owns its own ``DIRECT`` client (no GUI, no global client) and builds
the scene in it:

- the static boxes (shelf surface, walls, obstacles) as *one* fixed body with a compound
  collision shape, so one contact query per physics step finds every robot-static touch;
- every object as its own rigid body (maximal coordinates): a box (``GEOM_BOX``,
  half-extents) or an upright cylinder (``GEOM_CYLINDER``, whose ``height`` is the *full*
  length, ``2 * half_height``), scaled by the world's ``size_scale``, with the world's mass,
  the solid primitive's analytic inertia (uniform density), restitution, spinning and
  rolling friction 0, and its scene colour; objects marked ``movable: false`` have mass 0;
  a mesh object is a compound of its convex part files with the importer's mass
  properties, its Bullet frame being its principal frame (:mod:`ocl.backends._pybullet_mesh`,
  which also converts its pose to and from the body frame);
- the planar gripper as a fixed-base multibody: two massive carriages on prismatic joints
  along world x and y (no geometry), then a revolute joint about z carrying palm and fingers
  as one compound collision shape, with the mass, COM and inertia of
  :func:`~ocl.robot.gripper_mass_properties`. Joint values are the gripper frame's world
  ``(x, y, yaw)``; each joint is driven by ``VELOCITY_CONTROL`` (a hard velocity constraint
  capped at :data:`~ocl.robot.SLIDE_FORCE_LIMIT` / :data:`~ocl.robot.YAW_TORQUE_LIMIT`).
  The gripper hovers ``clearance`` above the shelf; no collision pair is filtered.

Gravity is ``(0, 0, -9.81)``, the timestep is the scene's, one physics step per
``stepSimulation`` (``numSubSteps=0``), linear and angular damping are 0 everywhere
(PyBullet's default is 0.04) and sleeping is disabled (a sleeping flag is hidden state).

Friction mapping. PyBullet combines the coefficients of two touching bodies by their
*product*. The shelf, the obstacles and the robot get ``lateralFriction = 1`` and object
``k`` gets ``mu_k = params.friction[k]``, so object-shelf and object-robot pairs get exactly
``mu_k``. **Known difference:** an object-object pair gets ``mu_a * mu_b`` here, whereas the
MuJoCo backend uses ``max(mu_a, mu_b)``; with Table I's ``mu in [0.2, 0.4]`` PyBullet's
object-object friction is 2.5 to 5 times lower.

The Franka Panda (``robot.type: panda``) is built by :mod:`ocl.backends._pybullet_arm`
(the cleaned URDF as a multibody, ``VELOCITY_CONTROL`` with the URDF's efforts plus an
integrated-command correction, fingers position-held); its robot state has ``4 n + 4 = 32``
values instead of the planar gripper's 9 (layout there). Observations carry G and the
forward axis from Bullet's own kinematics (``getLinkState``).

Full state (:meth:`PyBulletBackend.get_state`), a flat float64 array of ``9 + 13 K``
values for ``K`` objects (planar gripper)::

    [0:3]    robot joint values q (x, y, yaw)
    [3:6]    robot joint velocities
    [6:9]    the joint-velocity command in force (motor targets are not part of Bullet's
             state, so they are stored here and re-issued on restore)
    then per object k, 13 values at 9 + 13 k:
    [0:3]    position of the body frame (the geometric centre = the centre of mass)
    [3:7]    orientation quaternion (w, x, y, z)
    [7:10]   world-frame linear velocity
    [10:13]  world-frame angular velocity

Replay is bit-exact. Bullet's hidden state (contact manifolds with their warm-start
impulses, the order of bodies, pairs and manifolds, the broadphase's bookkeeping) survives
any ``reset*`` call and changes what follows, so every state load (``set_state``,
``set_from_observation``, a rollout row, a change of world parameters) rebuilds the world
from scratch with ``resetSimulation``: about 2.5 ms, the cost of 25-30 physics steps.
In exchange the trajectory is a function of the state array (and the world parameters)
alone: restore-then-replay, replay in a *fresh* instance and in a worker process give
identical arrays (see ``tests/test_pybullet_backend.py``). A non-finite state is never
handed to Bullet (NaN poses corrupt its broadphase for good): it is kept aside, observed as
it is and makes steps no-ops, so a rollout from it is reported blown up.

Static contact is read after every physics step from Bullet's contact list, which the step
computes at the positions it starts from; a touch counts when a contact point has distance
``<= 0``.

:meth:`PyBulletBackend.render` draws the live world with PyBullet's software renderer
(``ER_TINY_RENDERER``, no GPU needed) from the MuJoCo backend's camera; rollout worlds carry
no visual shapes. ``substep_callback`` is called after every physics step of
:meth:`~ocl.backend.PhysicsBackend.step`, never during batched rollouts.

Batched rollouts run in a persistent pool of worker processes (``spawn``), each with its
own ``DIRECT`` client; see :mod:`ocl.backends._pybullet_worker`. As with any ``spawn`` pool,
a script that runs rollouts at import level needs the usual
``if __name__ == "__main__":`` guard.
"""

from __future__ import annotations

import contextlib
import functools
import importlib.metadata
import math
import multiprocessing
import os
import sys
import weakref
from collections.abc import Callable, Iterator
from types import ModuleType
from typing import TYPE_CHECKING, Any, ParamSpec, TypeVar

import numpy as np

from ocl.backend import (
    GripperKinematics,
    Observation,
    PhysicsBackend,
    RolloutBatch,
    RolloutResult,
    WorldParams,
)
from ocl.errors import BackendError
from ocl.robot import (
    CARRIAGE_INERTIA,
    CARRIAGE_MASS,
    SLIDE_FORCE_LIMIT,
    YAW_TORQUE_LIMIT,
    gripper_boxes,
    gripper_height,
    gripper_mass_properties,
    gripper_point_offset,
)
from ocl.scene import Box, Cylinder, Mesh, Scene

from . import _pybullet_arm, _pybullet_mesh

if TYPE_CHECKING:
    from ocl.backends._pybullet_worker import RolloutPool

GRAVITY = (0.0, 0.0, -9.81)
ROBOT_STATE = 9
"""Leading entries of the full state for the planar gripper: joint values, joint velocities,
velocity command (an arm has :func:`robot_state_size` entries)."""
ROBOTS = ("planar_gripper", "panda")
"""Robot types this backend builds."""
OBJECT_STATE = 13
"""Entries per object in the full state: position, quaternion wxyz, linear, angular velocity."""
STATIC_FRICTION = 1.0
"""lateralFriction of the shelf, obstacles and robot: 1, so that products give each object's
own coefficient (see the module docstring)."""
STATIC_COLOR = (0.72, 0.6, 0.45, 1.0)
ROBOT_COLOR = (0.25, 0.25, 0.3, 1.0)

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
    if scene.robot.type not in ROBOTS:
        raise BackendError(f"pybullet: robot type {scene.robot.type!r} is not supported by the "
                           f"pybullet backend (supported: {', '.join(map(repr, ROBOTS))})")
    for o in scene.objects:
        _pybullet_mesh.check_mesh(o)


def robot_state_size(scene: Scene) -> int:
    """Leading robot entries of the full state: 9 (planar gripper), ``4 n + 4`` (arm)."""
    if scene.robot.is_arm:
        return _pybullet_arm.state_size(scene.robot.n_joints)
    return ROBOT_STATE


def state_size(scene: Scene) -> int:
    """Length ``R + 13 K`` of the full state of ``scene`` (``R`` robot entries)."""
    return robot_state_size(scene) + OBJECT_STATE * len(scene.objects)


def _robot_state(scene: Scene, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Robot entries at joints ``q`` moving at ``qd`` (the command), fingers held."""
    if not scene.robot.is_arm:
        return np.concatenate([q, qd, qd])
    w = scene.robot.finger_opening / 2
    return np.concatenate([q, qd, qd, q, [w, w], [0.0, 0.0]])


def _yaw_quat_xyzw(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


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
        self._n = scene.robot.n_joints
        self._nr = robot_state_size(scene)
        self._cmd = np.zeros(self._n)
        self._q_ref = np.zeros(self._n)  # arms: the integrated command
        self._arm: _pybullet_arm.PandaBuilder | None = None
        self._bodies: list[int] = []
        self._robot = self._static = -1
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
            if scene.robot.is_arm:
                self._arm = _pybullet_arm.PandaBuilder(self._pb, self._kw, scene, render)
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
        differences once contacts separated. A ``resetSimulation`` and a full rebuild (about
        2.5 ms, the cost of 25-30 physics steps) is the one load that is bit-exact.
        """
        pb, kw = self._pb, self._kw
        pb.resetSimulation(**kw)
        pb.setGravity(*GRAVITY, **kw)
        # deterministicOverlappingPairs sorts the broadphase pairs every step, so the order
        # in which contacts reach the solver does not depend on where pairs were found.
        pb.setPhysicsEngineParameter(fixedTimeStep=self.scene.task.timestep, numSubSteps=0,
                                     deterministicOverlappingPairs=1, **kw)
        self._static = self._build_static()
        # Mesh objects' Bullet frame is their principal frame (see _pybullet_mesh).
        self._frames = [_pybullet_mesh.frame_of(o.shape.scaled(self.params.size_scale[k]))
                        for k, o in enumerate(self.scene.objects)]
        self._bodies = [self._build_object(k, s[self._slot(k)])
                        for k in range(len(self.scene.objects))]
        if self._arm is not None:
            self._robot = self._arm.build(s[0:self._nr])
            n = self._n
            self._cmd, self._q_ref = s[2 * n:3 * n].copy(), s[3 * n:4 * n].copy()
        else:
            self._robot = self._build_robot(s[0:ROBOT_STATE])
        pb.performCollisionDetection(**kw)  # contacts are stale until a collision pass

    def _build_static(self) -> int:
        pb, kw = self._pb, self._kw
        boxes = self.scene.static_boxes
        n = len(boxes)
        args: dict[str, Any] = {
            "shapeTypes": [pb.GEOM_BOX] * n,
            "halfExtents": [list(b.half_extents) for b in boxes],
        }
        frames = {"Positions": [list(b.pos) for b in boxes],
                  "Orientations": [list(_yaw_quat_xyzw(b.yaw)) for b in boxes]}
        col = pb.createCollisionShapeArray(
            **args, **{f"collisionFrame{k}": v for k, v in frames.items()}, **kw)
        vis = -1
        if self._render:
            vis = pb.createVisualShapeArray(
                **args, **{f"visualFrame{k}": v for k, v in frames.items()},
                rgbaColors=[list(STATIC_COLOR)] * n, **kw)
        body = pb.createMultiBody(0.0, col, vis, [0, 0, 0], [0, 0, 0, 1], **kw)
        pb.changeDynamics(body, -1, lateralFriction=STATIC_FRICTION, restitution=0.0,
                          spinningFriction=0.0, rollingFriction=0.0, **kw)
        return body

    def _slot(self, k: int) -> slice:
        b = self._nr + OBJECT_STATE * k
        return slice(b, b + OBJECT_STATE)

    def _build_object(self, k: int, s: np.ndarray) -> int:
        """Create object ``k``'s body in object state ``s`` (13,)."""
        pb, kw = self._pb, self._kw
        obj = self.scene.objects[k]
        shape = obj.shape.scaled(self.params.size_scale[k])
        if isinstance(shape, Mesh):
            return _pybullet_mesh.build_object(
                pb, kw, obj, shape, self.params.mass[k] if obj.movable else 0.0,
                self.params.friction[k], s, self._render)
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
        col = pb.createCollisionShape(**geom, **kw)
        vis = -1
        if self._render:
            vis = pb.createVisualShape(**vgeom, rgbaColor=list(obj.color), **kw)
        mass = self.params.mass[k] if obj.movable else 0.0
        w, x, y, z = s[3:7]
        # Maximal coordinates (a plain rigid body rather than a one-link multibody) step
        # about 20% faster here, with the same contact model and combination rules.
        body = pb.createMultiBody(mass, col, vis, s[0:3], [x, y, z, w],
                                  useMaximalCoordinates=True, **kw)
        dyn: dict[str, Any] = {}
        if obj.movable:
            # Bullet derives an inertia from the collision shape; the analytic one of the
            # solid primitive replaces it, identically in every world.
            dyn = {"mass": mass, "localInertiaDiagonal": shape.solid_inertia(mass),
                   "linearDamping": 0.0, "angularDamping": 0.0,
                   "activationState": pb.ACTIVATION_STATE_DISABLE_SLEEPING}
        pb.changeDynamics(body, -1, lateralFriction=self.params.friction[k], restitution=0.0,
                          spinningFriction=0.0, rollingFriction=0.0, **dyn, **kw)
        if obj.movable:
            pb.resetBaseVelocity(body, s[7:10], s[10:13], **kw)
        return body

    def _build_robot(self, s: np.ndarray) -> int:
        """Create the robot in robot state ``s`` (9,): joints, joint velocities, command."""
        pb, kw = self._pb, self._kw
        boxes = gripper_boxes(self.scene.robot.gripper)
        mass, com, inertia = gripper_mass_properties(self.scene.robot.gripper)
        n = len(boxes)
        args = {"shapeTypes": [pb.GEOM_BOX] * n,
                "halfExtents": [list(b.half_extents) for b in boxes]}
        # createMultiBody places a link's collision shapes in the *link* frame (measured:
        # they do not move with linkInertialFramePositions), so the boxes keep their gripper-
        # frame positions while the inertial frame sits at the COM; the link frame, and thus
        # the joint value, stays the gripper frame.
        col = pb.createCollisionShapeArray(
            **args, collisionFramePositions=[list(b.pos) for b in boxes], **kw)
        vis = -1
        if self._render:
            vis = pb.createVisualShapeArray(
                **args, visualFramePositions=[list(b.pos) for b in boxes],
                rgbaColors=[list(ROBOT_COLOR)] * n, **kw)
        robot = pb.createMultiBody(
            0.0, -1, -1, [0.0, 0.0, gripper_height(self.scene)], [0, 0, 0, 1],
            linkMasses=[CARRIAGE_MASS, CARRIAGE_MASS, mass],
            linkCollisionShapeIndices=[-1, -1, col], linkVisualShapeIndices=[-1, -1, vis],
            linkPositions=[[0, 0, 0]] * 3, linkOrientations=[[0, 0, 0, 1]] * 3,
            linkInertialFramePositions=[[0, 0, 0], [0, 0, 0], list(com)],
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * 3,
            linkParentIndices=[0, 1, 2],  # 0 is the base: a chain base -> x -> y -> yaw
            linkJointTypes=[pb.JOINT_PRISMATIC, pb.JOINT_PRISMATIC, pb.JOINT_REVOLUTE],
            linkJointAxis=[[1, 0, 0], [0, 1, 0], [0, 0, 1]], **kw)
        # Body-wide settings go in a call of their own: PyBullet 3.2.7 applies a link's
        # ``mass`` to the *base* when damping or activationState come in the same call.
        pb.changeDynamics(robot, -1, linearDamping=0.0, angularDamping=0.0,
                          activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING, **kw)
        for link, (m, diag) in enumerate(((CARRIAGE_MASS, CARRIAGE_INERTIA),
                                          (CARRIAGE_MASS, CARRIAGE_INERTIA),
                                          (mass, tuple(inertia)))):
            pb.changeDynamics(robot, link, mass=m, localInertiaDiagonal=diag,
                              lateralFriction=STATIC_FRICTION, restitution=0.0,
                              spinningFriction=0.0, rollingFriction=0.0, jointDamping=0.0,
                              **kw)
        # Joints come with a braking default motor: switch it off before driving them.
        pb.setJointMotorControlArray(robot, [0, 1, 2], pb.VELOCITY_CONTROL,
                                     targetVelocities=[0.0] * 3, forces=[0.0] * 3, **kw)
        pb.resetJointStatesMultiDof(robot, [0, 1, 2], [[v] for v in s[0:3]],
                                    targetVelocities=[[v] for v in s[3:6]], **kw)
        self._robot = robot
        self._command(s[6:9])
        return robot

    def apply_params(self, params: WorldParams) -> None:
        """Switch to ``params``; the state becomes the scene's initial one."""
        self.params = params
        self.set_state(initial_state(self.scene, params))

    # -- state -----------------------------------------------------------------------------

    def _command(self, u: np.ndarray) -> None:
        self._cmd = np.array(u, dtype=float)
        if self._arm is not None:
            return  # an arm's motors are set every physics step (see step)
        self._pb.setJointMotorControlArray(
            self._robot, [0, 1, 2], self._pb.VELOCITY_CONTROL, targetVelocities=self._cmd,
            forces=[SLIDE_FORCE_LIMIT, SLIDE_FORCE_LIMIT, YAW_TORQUE_LIMIT], **self._kw)

    @_engine("reading the state")
    def get_state(self) -> np.ndarray:
        """(R + 13 K,) the full state (layout: module docstring)."""
        if self._held is not None:
            return self._held.copy()
        pb, kw = self._pb, self._kw
        s = np.empty(state_size(self.scene))
        if self._arm is not None:
            q, qd, fq, fqd = self._arm.read(self._robot)
            s[0:self._nr] = np.concatenate([q, qd, self._cmd, self._q_ref, fq, fqd])
        else:
            joints = pb.getJointStates(self._robot, [0, 1, 2], **kw)
            s[0:3] = [j[0] for j in joints]
            s[3:6] = [j[1] for j in joints]
            s[6:9] = self._cmd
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
        g, axis = self.gripper_frame()
        return obs.replace(gripper_point=g, gripper_axis=axis)

    def gripper_frame(self) -> tuple[np.ndarray, np.ndarray]:
        """G and the forward axis (3,) of the robot as Bullet holds it."""
        if self._arm is not None:
            g, rot = self._arm.gripper_frame(self._robot)
            return g, rot[:, 2].copy()
        pb = self._pb
        st = pb.getLinkState(self._robot, 2, computeForwardKinematics=True, **self._kw)
        forward = np.array(pb.getMatrixFromQuaternion(st[5])).reshape(3, 3)[:, 0]
        off = gripper_point_offset(self.scene.robot.gripper)
        return np.array(st[4]) + off * forward, forward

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
        self._command(u)
        robot, static = self._robot, self._static
        contact = False
        h = self.scene.task.timestep
        for i in range(self._substeps):
            if self._arm is not None:
                self._arm.command(robot, self._cmd, self._q_ref)
                self._q_ref = self._q_ref + self._cmd * h
            pb.stepSimulation(**kw)
            if not contact:
                contact = any(c[8] <= 0.0 for c in
                              pb.getContactPoints(bodyA=robot, bodyB=static, **kw))
            if hook is not None:
                hook(i)
        return contact

    @_engine("computing kinematics")
    def kinematics(self, joints: np.ndarray) -> GripperKinematics:
        """G, the gripper frame and its Jacobians at arm ``joints`` (n,). Moves this world's
        robot there without stepping: use a world kept for kinematics only."""
        if self._arm is None:
            raise BackendError("pybullet: gripper kinematics are provided for arms only")
        pb, arm = self._pb, self._arm
        q = np.asarray(joints, dtype=float)
        width = self.scene.robot.finger_opening / 2
        movable = arm.arm + arm.fingers
        pb.resetJointStatesMultiDof(self._robot, movable,
                                    [[v] for v in (*q, width, width)], **self._kw)
        self._held = None
        point, rot = arm.gripper_frame(self._robot)
        jp, jr = arm.jacobian(self._robot, q)
        return GripperKinematics(point, rot, jp, jr)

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


# ---------------------------------------------------------------------------------- backend


class PyBulletBackend(PhysicsBackend):
    """The PyBullet physics backend; see the module docstring for the model and state.

    ``workers``: processes for batched rollouts (default ``os.cpu_count()``); with 1, or for a
    batch of one rollout, rollouts run in this process.
    """

    name = "pybullet"

    def __init__(self, scene: Scene, params: WorldParams | None = None, *,
                 workers: int | None = None) -> None:
        super().__init__(scene, params, workers=workers)
        if workers is not None and workers < 1:
            raise BackendError(f"pybullet: workers must be >= 1, got {workers}")
        check_scene(scene)
        self._world = _World(scene, self._params)
        self._rollout_world: _World | None = None  # in-process rollouts, never the live one
        self._kin_world: _World | None = None  # inverse kinematics, never stepped
        self._pool: RolloutPool | None = None  # started on the first parallel batch
        # Clients to disconnect on close, on garbage collection or at exit (not holding self).
        self._clients = [self._world]
        self._finalizer = weakref.finalize(self, _disconnect, self._clients)

    @classmethod
    def engine_version(cls) -> str:
        return f"PyBullet {importlib.metadata.version('pybullet')}"

    def _check_open(self) -> None:
        if self._closed:
            raise BackendError("pybullet: the backend is closed")

    # -- primitives ------------------------------------------------------------------------

    def _apply_params(self, params: WorldParams) -> None:
        self._check_open()
        self._world.apply_params(params)

    def get_state(self) -> np.ndarray:
        self._check_open()
        return self._world.get_state()

    def set_state(self, state: np.ndarray) -> None:
        self._check_open()
        self._world.set_state(state)

    def observe(self) -> Observation:
        self._check_open()
        return self._world.observe()

    def set_from_observation(self, obs: Observation) -> None:
        self._check_open()
        self._world.set_state(full_state_of(self.scene, obs))

    def _step(self, u: np.ndarray) -> bool:
        self._check_open()
        return self._world.step(np.asarray(u, dtype=float), self.substep_callback)

    def gripper_kinematics(self, joints: np.ndarray) -> GripperKinematics:
        """Bullet's ``getLinkState`` and ``calculateJacobian`` of the gripper link with the
        arm at ``joints``, in a world of its own (the live world is not touched)."""
        self._check_open()
        if not self.scene.robot.is_arm:
            return super().gripper_kinematics(joints)
        if self._kin_world is None:
            self._kin_world = _World(self.scene, self._params, render=False)
            self._clients.append(self._kin_world)
        return self._kin_world.kinematics(joints)

    def render(self, width: int = 320, height: int = 240) -> np.ndarray:
        """(height, width, 3) uint8 RGB of the live world (software renderer, no GPU)."""
        self._check_open()
        if width < 1 or height < 1:
            raise BackendError(f"pybullet: image size must be positive, got {width}x{height}")
        return self._world.render(width, height)

    def state_from_observation(self, obs: Observation,
                               params: WorldParams | None = None) -> np.ndarray:
        """The full state ``obs`` describes, in any world (the state holds no parameters).

        Computed without the engine, so the live world is not touched at all (the base
        implementation would reload it, dropping its contact caches).
        """
        self._check_open()
        if params is not None:
            params.validate(self.scene)
        return full_state_of(self.scene, obs)

    # -- batched rollouts ------------------------------------------------------------------

    @property
    def n_workers(self) -> int:
        """Processes used for batched rollouts: ``workers``, else ``os.cpu_count()``."""
        return self.workers or os.cpu_count() or 1

    def _rollout(self, batch: RolloutBatch) -> RolloutResult:
        """Every row in a freshly built world (never the live one, whose state is left
        alone), in worker processes when there are several workers and rows; the result
        equals the sequential reference's bit for bit (each load is a full rebuild)."""
        from ocl.backends import _pybullet_worker as batching

        self._check_open()
        b, n = batch.size, batch.horizon
        idx = np.asarray(batch.world_index)
        states = np.asarray(batch.initial_states, dtype=float)
        controls = np.asarray(batch.controls, dtype=float)
        parts = min(self.n_workers, b)
        # A daemonic process (a multiprocessing.Pool worker) may not start processes.
        if parts <= 1 or multiprocessing.current_process().daemon:
            if self._rollout_world is None:
                self._rollout_world = _World(self.scene, self._params, render=False)
                self._clients.append(self._rollout_world)
            out = batching.roll_rows(self._rollout_world, batch.worlds, idx, states, controls)
        else:
            if self._pool is None or not self._pool.alive:
                self._pool = batching.RolloutPool(self.scene, self.n_workers)
            out = self._pool.run([(batch.worlds, idx[s], states[s], controls[s])
                                  for s in batching.chunks(b, parts)])
        return RolloutResult(out.observation(), out.contact, out.blown,
                             b * n * self.scene.task.substeps)

    def close(self) -> None:
        """Disconnect every client and stop the workers. Idempotent."""
        if self._pool is not None:
            self._pool.close()
            self._pool = None
        self._finalizer()
        super().close()


def _disconnect(clients: list[_World]) -> None:
    """Finalizer: disconnect the backend's clients (it must not hold the backend)."""
    for c in clients:
        c.close()
    clients.clear()
