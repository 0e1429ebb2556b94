"""Worker processes for PyBullet batched rollouts.

PyBullet holds the GIL and has no native batching, so :class:`RolloutPool` runs a batch in
``size`` persistent processes, each holding one ``DIRECT`` client for the backend's scene.
A batch is cut into one contiguous chunk of rows per worker. Every row's state load rebuilds
the world from scratch in whatever world parameters the row names (that is what makes a
load exact, see :meth:`ocl.backends._pybullet_world._World._build`), so one client serves every
world and there is nothing to gain from grouping rows by world. Chunks and results travel
pickled over pipes: about 0.5 MB for an 84 x 5 planner batch, against 0.7 s of physics, so
shared memory would not pay for itself.

Processes are started with ``spawn`` (never ``fork``: the parent may hold MuJoCo's or BLAS's
threads), lazily on the first batch. They stop on :meth:`RolloutPool.close`, when the pool
is garbage-collected or the interpreter exits (``weakref.finalize``), and by themselves when
their parent dies: they wait on their pipe with a timeout, see EOF when the parent's end
closes and check ``os.getppid()``. They are daemonic, so a daemonic parent (a
``multiprocessing.Pool`` worker) cannot start them: the backend then rolls out in-process.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.connection
import os
import signal
import weakref
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ocl import robots
from ocl.backend import Observation, WorldParams
from ocl.errors import BackendError
from ocl.scene import Scene

from ._pybullet_world import _World

POLL_S = 1.0
"""s between a waiting worker's checks that its parent is still alive."""
JOIN_S = 5.0
"""s a worker gets to exit after the shutdown message before it is terminated."""

Chunk = tuple[Any, ...]
"""(worlds, world_index (b,), states (b, n_state), controls (b, N, n_q)) for one worker."""


@dataclass
class RolloutArrays:
    """Outputs for ``b`` rows: observation fields (b, N+1, ...), contact (b, N), blown (b,)."""

    fields: dict[str, np.ndarray]
    contact: np.ndarray
    blown: np.ndarray

    @classmethod
    def empty(cls, b: int, n: int, k: int, n_joints: int = 3) -> RolloutArrays:
        shapes = {"joints": (n_joints,), "joint_velocities": (n_joints,), "positions": (k, 3),
                  "quaternions": (k, 4), "linear_velocities": (k, 3),
                  "angular_velocities": (k, 3), "gripper_point": (3,), "gripper_axis": (3,)}
        fields = (*Observation.FIELDS, *Observation.OPTIONAL_FIELDS)
        return cls({f: np.zeros((b, n + 1, *shapes[f])) for f in fields},
                   np.zeros((b, n), dtype=bool), np.zeros(b, dtype=bool))

    def put(self, i: int, t: int, obs: Observation) -> None:
        for f, a in self.fields.items():
            a[i, t] = getattr(obs, f)

    def observation(self) -> Observation:
        return Observation(*(self.fields[f] for f in Observation.FIELDS),
                           **{f: self.fields[f] for f in Observation.OPTIONAL_FIELDS})

    @classmethod
    def concatenate(cls, parts: Sequence[RolloutArrays]) -> RolloutArrays:
        """The rows of ``parts``, in order, as one."""
        if len(parts) == 1:
            return parts[0]
        return cls({f: np.concatenate([p.fields[f] for p in parts]) for f in parts[0].fields},
                   np.concatenate([p.contact for p in parts]),
                   np.concatenate([p.blown for p in parts]))


def roll_rows(world: _World, worlds: Sequence[WorldParams], world_index: np.ndarray,
              states: np.ndarray, controls: np.ndarray) -> RolloutArrays:
    """Roll out ``b`` rows in ``world``'s client: ``world_index`` (b,) into ``worlds``,
    ``states`` (b, n_state), ``controls`` (b, N, n_q).

    The blow-up rule is exactly the sequential reference's
    (:meth:`ocl.backend.PhysicsBackend._rollout`): after the first observation that is not
    :meth:`~ocl.backend.Observation.is_finite`, a row is blown up, stops stepping and
    repeats its last sane observation.
    """
    b, n = controls.shape[:2]
    out = RolloutArrays.empty(b, n, len(world.scene.objects), world.scene.robot.n_joints)
    for i in range(b):
        world.params = worlds[int(world_index[i])]  # used by the load below
        world.set_state(states[i])
        last = world.observe()
        out.put(i, 0, last)
        for t in range(n):
            if not out.blown[i]:
                out.contact[i, t] = world.step(controls[i, t])
                o = world.observe()
                if bool(o.is_finite()):
                    last = o
                else:
                    out.blown[i] = True
            out.put(i, t + 1, last)
    return out


def chunks(b: int, parts: int) -> Iterator[slice]:
    """``parts`` contiguous, nearly equal, non-empty slices of ``range(b)``."""
    edges = np.linspace(0, b, parts + 1).round().astype(int)
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        if hi > lo:
            yield slice(int(lo), int(hi))


def _worker_main(conn: multiprocessing.connection.Connection, scene: Scene,
                 parent_pid: int, registered: dict[str, str]) -> None:
    """A worker's loop: roll out each chunk it receives, reply, stop on ``None`` or EOF.
    ``registered``: the parent's run-time robot registrations, replayed here first (the
    scene's robot type may be one of them)."""
    # Ctrl-C reaches the whole process group; the parent decides when workers stop.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    world: _World | None = None
    try:
        robots.replay(registered)
        while True:
            if not conn.poll(POLL_S):
                if os.getppid() != parent_pid:
                    return  # orphaned: the parent died without closing the pool
                continue
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                return
            if msg is None:
                return
            try:
                if world is None:
                    world = _World(scene, msg[0][0], render=False)
                reply: tuple[str, Any] = ("ok", roll_rows(world, *msg))
            except Exception as e:  # reported to the parent, which raises it as ours
                reply = ("error", f"{type(e).__name__}: {e}")
            try:
                conn.send(reply)
            except OSError:
                return
    finally:
        if world is not None:
            world.close()


def _shutdown(procs: list[multiprocessing.process.BaseProcess],
              conns: list[multiprocessing.connection.Connection],
              graceful: bool = True) -> None:
    """Ask every worker to stop, wait for it, terminate stragglers; close the pipes. Not
    ``graceful`` (interrupted mid-batch: a worker would only read the request after its
    chunk, seconds later in a large scene), terminate them at once: a worker keeps
    SIGTERM's default action, which ends it even inside a native call."""
    if graceful:
        for c in conns:
            with contextlib.suppress(OSError, ValueError):
                c.send(None)
    for p in procs:
        if graceful:
            p.join(JOIN_S)
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(JOIN_S)
        if p.is_alive():
            p.kill()
            p.join(JOIN_S)
    for c in conns:
        with contextlib.suppress(OSError):
            c.close()
    procs.clear()
    conns.clear()


class RolloutPool:
    """``size`` worker processes for one scene; :meth:`run` rolls out one chunk per worker."""

    def __init__(self, scene: Scene, size: int) -> None:
        if size < 1:
            raise BackendError(f"pybullet: a rollout pool needs >= 1 worker, got {size}")
        self.scene, self.size = scene, size
        ctx = multiprocessing.get_context("spawn")
        self._procs: list[multiprocessing.process.BaseProcess] = []
        self._conns: list[multiprocessing.connection.Connection] = []
        self._finalizer = weakref.finalize(self, _shutdown, self._procs, self._conns)
        try:
            for i in range(size):
                mine, theirs = ctx.Pipe(duplex=True)
                proc = ctx.Process(target=_worker_main,
                                   args=(theirs, scene, os.getpid(), robots.registrations()),
                                   name=f"ocl-pybullet-worker-{i}", daemon=True)
                proc.start()
                theirs.close()  # so that the worker's death shows here as EOF
                self._procs.append(proc)
                self._conns.append(mine)
        except (OSError, RuntimeError) as e:
            self.close()
            raise BackendError(f"pybullet: cannot start rollout worker processes ({e}); a "
                               f"script that starts them at import level needs an "
                               f"'if __name__ == \"__main__\":' guard") from e

    def run(self, parts: Sequence[Chunk]) -> RolloutArrays:
        """The rows of ``parts`` (at most ``size`` chunks, one per worker), in order."""
        if not self._procs:
            raise BackendError("pybullet: the rollout pool is closed")
        if len(parts) > self.size:
            raise BackendError(f"pybullet: {len(parts)} chunks for {self.size} workers")
        errors: list[str] = []
        out: list[RolloutArrays] = []
        try:
            sent = []
            for i, (conn, chunk) in enumerate(zip(self._conns, parts, strict=False)):
                try:
                    conn.send(chunk)
                    sent.append(i)
                except OSError:
                    errors.append(self._dead(i))
            for i in sent:
                try:
                    status, value = self._conns[i].recv()
                except (EOFError, OSError):
                    errors.append(self._dead(i))
                    continue
                if status == "ok":
                    out.append(value)
                else:
                    errors.append(f"worker {i}: {value}")
        except BaseException:
            # Interrupted (Ctrl-C, SIGTERM) with replies still in flight: the pipes are out
            # of step, so this pool is done (the next batch starts a new one), and its
            # workers are stopped now rather than after their chunks.
            _shutdown(self._procs, self._conns, graceful=False)
            self.close()
            raise
        if errors:
            if any("exited" in e for e in errors):
                self.close()
            raise BackendError("pybullet: batched rollout failed: " + "; ".join(errors))
        return RolloutArrays.concatenate(out)

    def _dead(self, i: int) -> str:
        """What to say about worker ``i``, whose pipe broke."""
        self._procs[i].join(JOIN_S)
        code = self._procs[i].exitcode
        hint = ""
        if code == 1:  # a Python error, typically the spawned child re-running a script
            hint = ("; a script that runs rollouts at import level needs an "
                    "'if __name__ == \"__main__\":' guard")
        return f"worker {i} exited unexpectedly (exit code {code}{hint})"

    @property
    def alive(self) -> bool:
        """Whether the workers are running (False after close or a worker's death)."""
        return bool(self._procs)

    def close(self) -> None:
        """Stop the workers. Idempotent."""
        self._finalizer()
