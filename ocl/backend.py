"""The backend contract: the only door between OCL's core and a physics engine.

One :class:`PhysicsBackend` instance holds one *live* world (one set of physical
parameters, :class:`WorldParams`) that can be stepped, observed, saved and restored, and it
rolls out *batches* of (initial state, control sequence) pairs over any number of worlds in
one call. An engine adapter implements a handful of primitives; validation, the sequential
reference rollout, blow-up detection and the registry live here, once.

Conventions at the boundary, identical in every backend (conversions live in the adapters):
quaternions are ``(w, x, y, z)``; positions are those of body frames (the geometric centre of
boxes and cylinders), not centres of mass; linear and angular velocities are world-frame;
joints are in :attr:`ocl.scene.Robot.joint_names` order.

Registration: engines are found through the entry-point group ``ocl.backends``
(``name = "package.module:Class"``); OCL's own MuJoCo and PyBullet adapters are registered
exactly that way, so a third-party engine plugs in with three lines of ``pyproject.toml``.
The contract is one module (a little over 500 lines) on purpose: an engine author reads and
imports one file, ``from ocl.backend import PhysicsBackend``.
"""

from __future__ import annotations

import contextlib
import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import Any, ClassVar

import numpy as np

from ocl.errors import BackendError, SceneError
from ocl.scene import Scene

BLOWUP_POSITION = 50.0
"""|position| in metres past which a world counts as blown up."""
BLOWUP_VELOCITY = 100.0
"""|velocity| in m/s or rad/s past which a world counts as blown up."""


# ----------------------------------------------------------------------------------- values


@dataclass(frozen=True)
class WorldParams:
    """Physical parameters of one world, one entry per scene object (scene order).

    ``mass`` in kg, ``friction`` the sliding coefficient of the object's contacts with the
    shelf and the robot, ``size_scale`` a uniform scale of the object's geometry.
    """

    mass: tuple[float, ...]
    friction: tuple[float, ...]
    size_scale: tuple[float, ...]

    @classmethod
    def nominal(cls, scene: Scene) -> WorldParams:
        """The scene's own values: the planner's nominal model ``f``."""
        return cls(tuple(o.mass for o in scene.objects),
                   tuple(o.friction for o in scene.objects),
                   tuple(1.0 for _ in scene.objects))

    def validate(self, scene: Scene) -> WorldParams:
        k = len(scene.objects)
        for name in ("mass", "friction", "size_scale"):
            v = getattr(self, name)
            if len(v) != k:
                raise SceneError(f"world parameters: {name} has {len(v)} entries, the scene "
                                 f"{scene.name!r} has {k} objects")
            if not all(np.isfinite(x) and x > 0 for x in v):
                raise SceneError(f"world parameters: {name} must be positive and finite, "
                                 f"got {list(v)}")
        return self

    def to_dict(self) -> dict[str, list[float]]:
        return {k: list(v) for k, v in dataclasses.asdict(self).items()}

    def select(self, objects: Sequence[int]) -> WorldParams:
        """The parameters of the scene's objects ``objects`` (indices, in that order): the
        world of a scene that keeps only those (:meth:`ocl.scene.model.Scene.keep`)."""
        idx = list(objects)
        return WorldParams(tuple(self.mass[i] for i in idx),
                           tuple(self.friction[i] for i in idx),
                           tuple(self.size_scale[i] for i in idx))


def draw_world_params(scene: Scene, rng: np.random.Generator, n: int = 1
                      ) -> tuple[WorldParams, ...]:
    """Draw ``n`` worlds uniformly within the scene's model bounds (the paper's ``N_w``).

    Every movable object gets an independent mass in ``[m_l, m_u]``, friction in
    ``[mu_l, mu_u]`` and size scale in ``[s_l, s_u]``; fixed objects keep their nominal
    values. The draw order is fixed, so the same generator state gives the same worlds.
    """
    u = scene.uncertainty
    movable = np.array(scene.movable_mask)
    nominal = WorldParams.nominal(scene)
    out = []
    for _ in range(n):
        k = len(scene.objects)
        mass = rng.uniform(*u.mass, size=k)
        friction = rng.uniform(*u.friction, size=k)
        scale = rng.uniform(*u.size_scale, size=k)
        out.append(WorldParams(
            tuple(np.where(movable, mass, nominal.mass).tolist()),
            tuple(np.where(movable, friction, nominal.friction).tolist()),
            tuple(np.where(movable, scale, 1.0).tolist()),
        ))
    return tuple(out)


@dataclass(frozen=True, eq=False)
class Observation:
    """What a world shows, in engine-independent terms. Arrays may carry leading batch axes
    ``(...)``: one observation has none, a rollout result has ``(B, N+1)``.

    joints: (..., n_q)             robot joint values (m, rad)
    joint_velocities: (..., n_q)
    positions: (..., K, 3)         object body-frame positions (m)
    quaternions: (..., K, 4)       object orientations, (w, x, y, z)
    linear_velocities: (..., K, 3) world frame (m/s)
    angular_velocities: (..., K, 3) world frame (rad/s)
    gripper_point: (..., 3) or None  the gripper point G, world frame (m), computed by the
                                   engine's forward kinematics
    gripper_axis: (..., 3) or None   the gripper's forward unit axis, world frame

    The two gripper fields are optional (:data:`OPTIONAL_FIELDS`): OCL's backends fill them
    in every observation, hand-built observations may leave them out, and
    :meth:`ocl.robots.base.RobotModel.gripper_frame` then computes them from the joints. They
    describe the joints they were observed with: after ``replace(joints=...)`` they are
    stale, so drop them (``replace(gripper_point=None, gripper_axis=None)``).
    """

    joints: np.ndarray
    joint_velocities: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    linear_velocities: np.ndarray
    angular_velocities: np.ndarray
    gripper_point: np.ndarray | None = None
    gripper_axis: np.ndarray | None = None

    FIELDS: ClassVar[tuple[str, ...]] = ("joints", "joint_velocities", "positions",
                                         "quaternions", "linear_velocities",
                                         "angular_velocities")
    OPTIONAL_FIELDS: ClassVar[tuple[str, ...]] = ("gripper_point", "gripper_axis")

    def _optional(self) -> dict[str, np.ndarray]:
        """The optional fields this observation carries."""
        return {f: getattr(self, f) for f in self.OPTIONAL_FIELDS if getattr(self, f) is not None}

    def fields(self) -> dict[str, np.ndarray]:
        """Every field present, required ones first: ``{name: array}``."""
        return {**{f: getattr(self, f) for f in self.FIELDS}, **self._optional()}

    def __getitem__(self, index: Any) -> Observation:
        """Index the leading batch axes of every field at once."""
        return Observation(*(getattr(self, f)[index] for f in self.FIELDS),
                           **{f: a[index] for f, a in self._optional().items()})

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return self.joints.shape[:-1]

    def replace(self, **changes: np.ndarray | None) -> Observation:
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]

    def select_objects(self, objects: Sequence[int]) -> Observation:
        """The same observation of only the objects ``objects`` (indices, in that order)."""
        idx = np.asarray(list(objects), dtype=int)
        per_object = ("positions", "quaternions", "linear_velocities", "angular_velocities")
        return self.replace(**{f: getattr(self, f)[..., idx, :] for f in per_object})

    def at_rest(self) -> Observation:
        """The same poses with every velocity zeroed."""
        return self.replace(joint_velocities=np.zeros_like(self.joint_velocities),
                            linear_velocities=np.zeros_like(self.linear_velocities),
                            angular_velocities=np.zeros_like(self.angular_velocities))

    def to_dict(self) -> dict[str, list]:
        return {f: a.tolist() for f, a in self.fields().items()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Observation:
        return cls(*(np.asarray(d[f], dtype=float) for f in cls.FIELDS),
                   **{f: np.asarray(d[f], dtype=float) for f in cls.OPTIONAL_FIELDS
                      if d.get(f) is not None})

    @classmethod
    def stack(cls, items: Sequence[Observation], axis: int = 0) -> Observation:
        """Stack along a new axis; an optional field is kept when every item has it."""
        optional = {f: np.stack([getattr(o, f) for o in items], axis=axis)
                    for f in cls.OPTIONAL_FIELDS
                    if items and all(getattr(o, f) is not None for o in items)}
        return cls(*(np.stack([getattr(o, f) for o in items], axis=axis) for f in cls.FIELDS),
                   **optional)

    def is_finite(self) -> np.ndarray:
        """(...,) bool: every value finite and within the blow-up limits."""
        ok = np.ones(self.batch_shape, dtype=bool)
        for f, a in self.fields().items():
            limit = BLOWUP_POSITION if f in ("joints", "positions", "gripper_point") \
                else BLOWUP_VELOCITY
            if f in ("quaternions", "gripper_axis"):
                limit = 1.5
            lead = a.reshape(*self.batch_shape, -1)
            ok &= np.all(np.isfinite(lead) & (np.abs(lead) < limit), axis=-1)
        return ok


@dataclass(frozen=True, eq=False)
class GripperKinematics:
    """The gripper frame at given joint values, from an engine's forward kinematics.

    point: (3,) the gripper point G (m); rotation: (3, 3) the frame's axes as columns, the
    forward axis last; jac_point: (3, n_q) dG/dq; jac_rotation: (3, n_q) the frame's angular
    velocity per unit joint velocity (world frame).
    """

    point: np.ndarray
    rotation: np.ndarray
    jac_point: np.ndarray
    jac_rotation: np.ndarray


@dataclass(frozen=True, eq=False)
class RolloutBatch:
    """``B`` rollouts over ``W`` worlds, handed to a backend in one call.

    worlds: (W,) the distinct worlds of the batch
    world_index: (B,) int, which world each rollout runs in
    initial_states: (B, n_state) full states (from :meth:`PhysicsBackend.get_state` or
        :meth:`PhysicsBackend.state_from_observation`)
    controls: (B, N, m) joint velocities, each held for one control duration ``dt``
    """

    worlds: tuple[WorldParams, ...]
    world_index: np.ndarray
    initial_states: np.ndarray
    controls: np.ndarray

    @property
    def size(self) -> int:
        return int(self.controls.shape[0])

    @property
    def horizon(self) -> int:
        return int(self.controls.shape[1])


@dataclass(frozen=True, eq=False)
class RolloutResult:
    """The outcome of a :class:`RolloutBatch`.

    observations: arrays (B, N+1, ...): the initial observation, then one after every
        control step
    static_contact: (B, N) bool, the robot touched a static obstacle during step t
    blown_up: (B,) bool, the simulation diverged (non-finite or absurd values); such a
        rollout's later observations repeat its last sane one and it is infeasible
    physics_steps: physics steps simulated for the whole batch
    """

    observations: Observation
    static_contact: np.ndarray
    blown_up: np.ndarray
    physics_steps: int


@dataclass(frozen=True)
class StepInfo:
    """Events of one :meth:`PhysicsBackend.step`."""

    static_contact: bool
    blown_up: bool


# ---------------------------------------------------------------------------------- backend


class PhysicsBackend(ABC):
    """One physics engine holding one live world; see the module docstring.

    An adapter implements the primitives marked abstract. :meth:`rollout` has a sequential
    reference implementation built on the primitives, which adapters override with a
    parallel one (and which the conformance suite compares them against).
    """

    name: ClassVar[str] = "abstract"

    def __init__(self, scene: Scene, params: WorldParams | None = None, *,
                 workers: int | None = None) -> None:
        self.scene = scene
        self.workers = workers
        self._params = (params or WorldParams.nominal(scene)).validate(scene)
        self._closed = False
        self._sleep = False

    # -- primitives ------------------------------------------------------------------------

    @classmethod
    @abstractmethod
    def engine_version(cls) -> str:
        """The engine's name and version, e.g. ``"MuJoCo 4.0.1"``."""

    @abstractmethod
    def _apply_params(self, params: WorldParams) -> None:
        """Rebuild the live world with ``params``; its state becomes the scene's initial one."""

    @abstractmethod
    def get_state(self) -> np.ndarray:
        """The full state of the live world as a flat float array (opaque)."""

    @abstractmethod
    def set_state(self, state: np.ndarray) -> None:
        """Restore a state from :meth:`get_state` (any world of this scene)."""

    @abstractmethod
    def observe(self) -> Observation:
        """The live world's observation (no batch axes)."""

    @abstractmethod
    def set_from_observation(self, obs: Observation) -> None:
        """Put the live world into the state ``obs`` describes (robot held at its joints)."""

    @abstractmethod
    def _step(self, u: np.ndarray) -> bool:
        """Hold joint velocities ``u`` for one control duration; return static contact."""

    def gripper_kinematics(self, joints: np.ndarray) -> GripperKinematics:
        """The gripper frame and its Jacobians with the robot at ``joints`` (n_q,), from the
        engine's own kinematics (objects play no part; the live world is not changed).
        Optional: the robot models that need inverse kinematics (arms) call it."""
        raise BackendError(f"{self.name}: this backend does not provide gripper kinematics "
                           f"(needed by robot type {self.scene.robot.type!r})")

    def render(self, width: int = 320, height: int = 240) -> np.ndarray:
        """An RGB image (height, width, 3) uint8 of the live world from a fixed camera in
        front of and above the shelf. Optional: the default says the engine cannot."""
        raise BackendError(f"{self.name}: this backend cannot render images")

    supports_sleep: ClassVar[bool] = False
    """Whether the engine can let bodies at rest sleep (:meth:`set_sleep`)."""

    @property
    def sleep(self) -> bool:
        """Whether bodies at rest sleep in this backend's live world and rollouts."""
        return self._sleep

    def set_sleep(self, on: bool) -> None:
        """Let bodies at rest sleep (from now on, in the live world and every rollout): a
        body whose velocities stay below the engine's tolerance for a few physics steps is
        frozen, at no cost, until an awake body touches it. A planning model's
        approximation that makes dense clutter cheap (most objects never move). Sleep is not
        part of a state, so every state load wakes every body: a rollout is still a function
        of its initial state and controls, and a batch still equals the sequential
        reference. An engine without sleeping (:attr:`supports_sleep` false) ignores it;
        an adapter that has it overrides :meth:`_set_sleep`."""
        on = bool(on) and self.supports_sleep
        if on != self.sleep:
            self._set_sleep(on)
        self._sleep = on

    def _set_sleep(self, on: bool) -> None:
        """Switch the engine's sleeping on or off (only called where it supports it)."""
        raise BackendError(f"{self.name}: this backend cannot let bodies sleep")

    substep_callback: Callable[[int], None] | None = None
    """If set, :meth:`step` calls it with the physics substep index after every physics
    step (not during batched rollouts); the executor uses it to record video frames."""

    # -- owned by the base -----------------------------------------------------------------

    @property
    def params(self) -> WorldParams:
        return self._params

    def set_params(self, params: WorldParams) -> None:
        """Switch the live world to new physical parameters (state: the scene's initial)."""
        self._params = params.validate(self.scene)
        self._apply_params(self._params)

    def step(self, u: Sequence[float] | np.ndarray) -> StepInfo:
        """Hold joint velocities ``u`` (clipped to nothing: the caller owns the bounds)."""
        controls = self._check_controls(np.asarray(u, dtype=float)[None, None])[0, 0]
        contact = self._step(controls)
        return StepInfo(bool(contact), not bool(self.observe().is_finite()))

    def settle(self, duration: float = 1.0) -> None:
        """Step the live world with zero joint velocities for ``duration`` seconds, so that
        objects sink into their resting contacts once, before anything is measured."""
        zero = np.zeros(self.scene.robot.n_joints)
        for _ in range(max(1, round(duration / self.scene.task.dt))):
            self.step(zero)

    @contextlib.contextmanager
    def preserved_state(self) -> Iterator[None]:
        """Save the live world (its parameters and state), run the ``with`` body, restore
        it, even if the body raises: ``with backend.preserved_state(): ...``."""
        saved_params, saved_state = self._params, self.get_state()
        try:
            yield
        finally:
            if self._params != saved_params:
                self.set_params(saved_params)
            self.set_state(saved_state)

    def state_from_observation(self, obs: Observation,
                               params: WorldParams | None = None) -> np.ndarray:
        """A full state, valid in world ``params`` (default: the live one), that puts the
        world where ``obs`` says. The live world is left as it was."""
        with self.preserved_state():
            if params is not None and params != self._params:
                self.set_params(params)
            self.set_from_observation(obs)
            return self.get_state()

    def states_from_observations(self, observations: Sequence[Observation],
                                 params: WorldParams | None = None) -> np.ndarray:
        """(n, n_state): :meth:`state_from_observation` for many observations of one world,
        switching the live world once."""
        with self.preserved_state():
            if params is not None and params != self._params:
                self.set_params(params)
            out = []
            for obs in observations:
                self.set_from_observation(obs)
                out.append(self.get_state())
            return np.array(out)

    def rollout(self, batch: RolloutBatch) -> RolloutResult:
        """Roll out every (initial state, controls) pair of ``batch`` in its world."""
        self._check_batch(batch)
        return self._rollout(batch)

    def _rollout(self, batch: RolloutBatch) -> RolloutResult:
        """Sequential reference: set world, restore state, step, observe. Adapters override
        this with a parallel version that must return the same result."""
        b, n = batch.size, batch.horizon
        obs: list[list[Observation]] = []
        contact = np.zeros((b, n), dtype=bool)
        blown = np.zeros(b, dtype=bool)
        with self.preserved_state():
            order = np.argsort(batch.world_index, kind="stable")
            rows: dict[int, list[Observation]] = {}
            for i in order:
                world = batch.worlds[int(batch.world_index[i])]
                if world != self._params:
                    self.set_params(world)
                self.set_state(batch.initial_states[i])
                traj = [self.observe()]
                for t in range(n):
                    if not blown[i]:
                        contact[i, t] = self._step(batch.controls[i, t])
                        o = self.observe()
                        if not bool(o.is_finite()):
                            blown[i] = True
                            o = traj[-1]
                    traj.append(o if not blown[i] else traj[-1])
                rows[int(i)] = traj
            obs = [rows[i] for i in range(b)]
        stacked = Observation.stack([Observation.stack(t) for t in obs])
        return RolloutResult(stacked, contact, blown, b * n * self.scene.task.substeps)

    def close(self) -> None:
        """Release engine resources (worker processes, clients). Idempotent."""
        self._closed = True

    def __enter__(self) -> PhysicsBackend:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # -- validation ------------------------------------------------------------------------

    def _check_controls(self, controls: np.ndarray) -> np.ndarray:
        m = self.scene.robot.n_joints
        if controls.ndim != 3 or controls.shape[2] != m:
            raise BackendError(f"{self.name}: controls must have shape (B, N, {m}), got "
                               f"{controls.shape}")
        if not np.all(np.isfinite(controls)):
            raise BackendError(f"{self.name}: controls contain non-finite values")
        return controls

    def _check_batch(self, batch: RolloutBatch) -> None:
        self._check_controls(batch.controls)
        b = batch.size
        idx = np.asarray(batch.world_index)
        if idx.shape != (b,) or (b and (idx.min() < 0 or idx.max() >= len(batch.worlds))):
            raise BackendError(f"{self.name}: world_index must be (B,) = ({b},) with values in "
                               f"[0, {len(batch.worlds)}), got shape {idx.shape}")
        n_state = self.get_state().shape[0]
        if batch.initial_states.shape != (b, n_state):
            raise BackendError(f"{self.name}: initial_states must have shape (B, n_state) = "
                               f"({b}, {n_state}), got {batch.initial_states.shape}")
        for w in batch.worlds:
            w.validate(self.scene)
