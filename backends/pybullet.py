"""PyBullet adapter of the backend contract (:class:`PyBulletBackend`).

Each backend instance owns its own ``DIRECT`` client (:mod:`ocl.backends._pybullet_world`,
no GUI, no global client); batched rollouts run in a persistent pool of ``spawn`` worker
processes (:mod:`ocl.backends._pybullet_worker`), so a script that runs rollouts at import
level needs the usual ``if __name__ == "__main__":`` guard. The model, the friction
mapping, the state layout and why every state load rebuilds the world: ``docs/design.md``
("PyBullet").
"""

from __future__ import annotations

import importlib.metadata
import multiprocessing
import os
import weakref
from typing import TYPE_CHECKING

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
from ocl.scene import Scene

from . import _pybullet_worker as batching
from ._pybullet_world import (
    _World,
    check_scene,
    full_state_of,
    initial_state,
    observation_from_state,
    state_size,
)

if TYPE_CHECKING:
    from ._pybullet_worker import RolloutPool

__all__ = ["PyBulletBackend", "full_state_of", "initial_state", "observation_from_state",
           "state_size"]

# ---------------------------------------------------------------------------------- backend


class PyBulletBackend(PhysicsBackend):
    """The PyBullet physics backend; the model and the state: docs/design.md ("PyBullet").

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
