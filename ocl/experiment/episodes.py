"""One episode of an experiment as a worker runs it: :class:`EpisodeTask` (picklable, sent
to a worker process or a Ray task) and :func:`run_task`, which turns the episode's own
failure into an error outcome instead of raising it."""

from __future__ import annotations

import os
import socket
import time
import traceback
from dataclasses import dataclass

from ocl.config import PlannerConfig
from ocl.errors import PolicyError
from ocl.execution.executor import run_episode
from ocl.experiment.store import EpisodeOutcome, Key
from ocl.scene import Scene


@dataclass(frozen=True)
class EpisodeTask:
    """One episode to run; picklable, sent to a worker."""

    scene: Scene
    method: str
    seed: int
    plan_backend: str
    exec_backend: str
    config: PlannerConfig
    plugins: tuple[tuple[str, str, str], ...] = ()
    """Plug-ins registered at run time by import path (:mod:`ocl.plugins`: tasks, robots,
    optimisers, risk measures), replayed in the worker that runs the episode."""
    policy: str | None = None
    """The ``policy`` method's controller, ``MODULE:CALLABLE``: the path travels, and the
    worker imports it (:func:`ocl.execution.policy.load_policy`)."""

    @property
    def key(self) -> Key:
        return (self.scene.name, self.method, self.seed)


POLICY_ERROR = "PolicyError: "
"""How an outcome's error starts when the episode's controller was at fault (not the
episode): the runner stops the experiment with that one line rather than store it."""


def error_outcome(task: EpisodeTask, message: str, tb: str | None = None,
                  started: float | None = None) -> EpisodeOutcome:
    """The outcome of an episode that failed with ``message``."""
    now = time.time()
    return EpisodeOutcome(*task.key, "error", None, message, tb, started or now, now,
                          f"{socket.gethostname()}:{os.getpid()}")


def run_task(task: EpisodeTask) -> EpisodeOutcome:
    """Run one episode; never raises for the episode's own failure (it becomes an error)."""
    started = time.time()
    try:
        from ocl.plugins import replay

        replay(task.plugins)
        report = run_episode(task.scene, task.method, plan_backend=task.plan_backend,
                             exec_backend=task.exec_backend, seed=task.seed,
                             config=task.config, workers=1, policy=task.policy)
    except PolicyError as e:  # the user's controller is wrong: the runner stops on it
        return error_outcome(task, f"{POLICY_ERROR}{e}", traceback.format_exc(), started)
    except Exception as e:  # any crash of one episode is recorded, not raised
        return error_outcome(task, f"{type(e).__name__}: {e}", traceback.format_exc(),
                             started)
    return EpisodeOutcome(*task.key, "ok", report.to_json(indent=None), None, None, started,
                          time.time(), f"{socket.gethostname()}:{os.getpid()}")


__all__ = ["POLICY_ERROR", "EpisodeTask", "error_outcome", "run_task"]
