"""How an experiment's episodes are run: executors, chosen by name from :data:`EXECUTORS`.

An :class:`Executor` says up front whether it can run here (:meth:`Executor.check`, called
before the runner creates anything: Ray that is not installed is one line, and nothing is
left behind), how many cores a run of it gets (for the work estimate), and runs a list of
:class:`~ocl.experiment.episodes.EpisodeTask`, handing every outcome to a ``sink`` in the
parent process as it arrives (only the parent writes the store).

``local``: ``workers`` spawned processes (each episode with ``workers=1``, so that N
parallel episodes use N cores without oversubscription), or in-process for one worker. A
worker process that dies outright (a segfault, the OOM killer) breaks the pool: the
episodes it held are re-run, each alone, and the one that kills its worker again is
recorded as an error. ``ray``: the same episodes as Ray tasks (``ray.init(address=
$RAY_ADDRESS)``, else a local instance; the cluster's nodes need OCL installed), collected
with ``ray.wait``. Both stop their workers when interrupted.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from ocl.errors import ConfigError
from ocl.experiment.episodes import EpisodeTask, error_outcome, run_task
from ocl.experiment.store import EpisodeOutcome, Key

Sink = Callable[[EpisodeOutcome], None]
TaskFn = Callable[[EpisodeTask], EpisodeOutcome]


class Executor:
    """One way of running episodes (see the module docstring)."""

    name = ""
    description = ""

    def check(self) -> None:
        """Raise a one-line :class:`ConfigError` if this executor cannot run here."""

    def cores(self, workers: int | None) -> int:
        """Cores a run with ``workers`` gets, for the work estimate."""
        return workers or 1

    def run(self, tasks: Iterable[EpisodeTask], workers: int | None, sink: Sink,
            fn: TaskFn = run_task) -> None:
        raise NotImplementedError


# ------------------------------------------------------------------------------- local


def _watch_parent(parent: int) -> None:
    """Worker initializer: exit when the runner dies (a kill -9 leaves no orphans), and
    leave Ctrl-C, which reaches the whole process group, to the runner: it stops the
    workers itself."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="ocl-parent-watch", daemon=True).start()


def run_local(tasks: Iterable[EpisodeTask], workers: int, sink: Sink,
              fn: TaskFn = run_task) -> None:
    """Run ``tasks`` on ``workers`` spawned processes (in-process for one), never more in
    flight than running; ``sink`` gets every outcome in the parent as it arrives."""
    import multiprocessing

    pending = deque(tasks)
    if workers == 1:
        while pending:
            sink(fn(pending.popleft()))
        return
    ctx = multiprocessing.get_context("spawn")
    inflight: dict[Any, EpisodeTask] = {}
    suspects: set[Key] = set()
    pool: ProcessPoolExecutor | None = None

    def can_submit() -> bool:
        if not pending or any(t.key in suspects for t in inflight.values()):
            return False
        return not inflight if pending[0].key in suspects else len(inflight) < workers

    clean = False
    try:
        while pending or inflight:
            if pool is None:
                pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_watch_parent,
                                           initargs=(os.getpid(),))
            while can_submit():
                t = pending.popleft()
                inflight[pool.submit(fn, t)] = t
            done, _ = wait(inflight, return_when=FIRST_COMPLETED)
            lost = []
            for f in done:
                t = inflight.pop(f)
                try:
                    outcome = f.result()
                except BrokenProcessPool:
                    lost.append(t)
                    continue
                except Exception as e:  # e.g. an outcome that cannot be sent
                    outcome = error_outcome(t, f"{type(e).__name__}: {e}")
                sink(outcome)
            if lost:
                # Every episode the broken pool held is lost; re-run each alone, and blame
                # the one that kills its worker when nothing else runs beside it.
                lost += list(inflight.values())
                inflight.clear()
                pool.shutdown(wait=True, cancel_futures=True)
                pool = None
                for t in reversed(lost):
                    if t.key in suspects:
                        sink(error_outcome(t, "worker process died while running this "
                                              "episode alone (a crash inside the engine, or "
                                              "out of memory)"))
                    else:
                        suspects.add(t.key)
                        pending.appendleft(t)
        clean = True
    finally:
        if pool is not None:
            if not clean:  # interrupted: the episodes in flight are abandoned, not awaited
                _stop_workers(pool)
            pool.shutdown(wait=True, cancel_futures=True)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Terminate a pool's worker processes (SIGTERM, then SIGKILL after a grace period)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        with contextlib.suppress(OSError, ValueError):
            p.terminate()
    deadline = time.monotonic() + 5.0
    for p in procs:
        with contextlib.suppress(OSError, ValueError, AssertionError):
            p.join(max(0.0, deadline - time.monotonic()))
            if p.is_alive():
                p.kill()
                p.join(1.0)


class LocalExecutor(Executor):
    name = "local"
    description = "local processes"

    def run(self, tasks: Iterable[EpisodeTask], workers: int | None, sink: Sink,
            fn: TaskFn = run_task) -> None:
        run_local(tasks, workers or 1, sink, fn)


# --------------------------------------------------------------------------------- Ray

RAY_HINT = "--executor ray needs Ray, which is not installed: pip install 'ocl[cluster]'"


def run_ray(tasks: Iterable[EpisodeTask], workers: int | None, sink: Sink,
            fn: TaskFn = run_task) -> None:
    """Run ``tasks`` as Ray tasks (at most ``workers`` in flight if given), collecting each
    outcome with ``ray.wait`` as it completes."""
    try:
        import ray
    except ImportError:
        raise ConfigError(RAY_HINT) from None
    started_here = not ray.is_initialized()
    if started_here:
        # Ray installs its own SIGINT/SIGTERM handlers in the driver; the CLI's (one line,
        # exit 130/143, cleanup in the finally below) stay in charge.
        handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
        ray.init(address=os.environ.get("RAY_ADDRESS"), include_dashboard=False,
                 log_to_driver=False, logging_level=logging.WARNING)
        if threading.current_thread() is threading.main_thread():
            for sig, h in handlers.items():
                signal.signal(sig, h)
    # A system failure (a node lost) is retried once; an episode's own crash is an outcome.
    remote = ray.remote(num_cpus=1, max_retries=1)(fn)
    pending = deque(tasks)
    refs: dict[Any, EpisodeTask] = {}
    try:
        while pending or refs:
            while pending and (workers is None or len(refs) < workers):
                t = pending.popleft()
                refs[remote.remote(t)] = t
            ready, _ = ray.wait(list(refs), num_returns=1)
            for r in ready:
                t = refs.pop(r)
                try:
                    outcome = ray.get(r)
                except Exception as e:  # a lost worker is this episode's error
                    outcome = error_outcome(t, f"Ray task failed: {type(e).__name__}: "
                                               f"{str(e).splitlines()[0] if str(e) else ''}")
                sink(outcome)
    finally:
        if started_here:
            ray.shutdown()


class RayExecutor(Executor):
    name = "ray"
    description = "Ray tasks (RAY_ADDRESS, else a local Ray)"

    def check(self) -> None:
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ConfigError(RAY_HINT) from None

    def cores(self, workers: int | None) -> int:
        return workers or os.cpu_count() or 1

    def run(self, tasks: Iterable[EpisodeTask], workers: int | None, sink: Sink,
            fn: TaskFn = run_task) -> None:
        run_ray(tasks, workers, sink, fn)


EXECUTORS: dict[str, Executor] = {e.name: e for e in (LocalExecutor(), RayExecutor())}
"""The executors by name (``ocl experiment --executor``)."""


def executor(name: str) -> Executor:
    """The executor called ``name``; a one-line error listing them otherwise."""
    if name not in EXECUTORS:
        raise ConfigError(f"experiment: executor must be {' or '.join(EXECUTORS)}, got "
                          f"{name!r}")
    return EXECUTORS[name]


__all__ = ["EXECUTORS", "Executor", "LocalExecutor", "RayExecutor", "Sink", "executor",
           "run_local", "run_ray"]
