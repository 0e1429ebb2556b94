"""What an experiment run is asked for, every argument checked before anything is read
from the experiment folder or created in it (``docs/design.md``, "Bad input and
interrupts"): a bad one is one line, and the folder is left as it was."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ocl.catalog import SceneSet
from ocl.config import PlannerConfig
from ocl.errors import ConfigError
from ocl.experiment.executors import Executor, executor
from ocl.methods import ALL_METHODS, POLICY
from ocl.scene import Scene


@dataclass(frozen=True)
class Request:
    """A run's arguments as given (``None``: not given, so a resume takes the stored
    setting), each valid on its own; ``scene_set`` is ``scenes`` parsed when it is a count
    or a scene-set string."""

    out_dir: Path
    scenes: int | str | Sequence[Scene] | None
    scene_set: SceneSet | None
    methods: tuple[str, ...] | None
    seeds: int | None
    plan_backend: str | None
    exec_backend: str | None
    executor: Executor
    workers: int | None
    resume: bool
    retry_errors: bool
    difficulty: str | None
    objects: int | None
    config: PlannerConfig | None
    task: str | None
    yes: bool
    policy: str | None = None
    """The ``policy`` method's controller (``MODULE:CALLABLE``), imported once here."""

    @property
    def spec(self) -> str | None:
        """How the scenes were given, as stored: the set's string, ``given`` for scenes
        passed in, ``None`` when not given."""
        if self.scene_set is not None:
            return self.scene_set.spec
        return None if self.scenes is None else "given"


def count(name: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise ConfigError(f"experiment: {name} must be an integer >= 1, got {v!r}")
    return v


def check_request(out_dir: str | Path, *, scenes: int | str | Sequence[Scene] | None,
                  methods: Sequence[str] | None, seeds: int | None, plan_backend: str | None,
                  exec_backend: str | None, executor_name: str, workers: int | None,
                  resume: bool, retry_errors: bool, difficulty: str | None,
                  objects: int | None, config: PlannerConfig | None, task: str | None,
                  yes: bool, policy: str | None = None) -> Request:
    """Every argument of :func:`ocl.experiment.runner.run_experiment` checked on its own
    (that they agree with a stored experiment is :mod:`ocl.experiment.resume`'s); the
    executor can run here (Ray is installed); the folder can be created; the ``policy``
    controller imports (in this process, as the workers will import it) and goes with the
    ``policy`` method (:func:`check_policy`)."""
    from ocl.catalog import parse_scene_set
    from ocl.engines import backend_class
    from ocl.outputs import output_folder
    from ocl.tasks import available_tasks
    from ocl.tasks.layout import DIFFICULTIES, MAX_OBJECTS

    if methods is not None:
        methods = tuple(methods)
        bad = [m for m in methods if m not in ALL_METHODS]
        if not methods or bad or len(set(methods)) != len(methods):
            raise ConfigError(f"experiment: methods must be distinct names from "
                              f"{', '.join(ALL_METHODS)}, got {', '.join(methods) or 'none'}")
        if not resume:
            check_policy(policy, methods)
    if policy is not None:
        from ocl.execution.policy import load_policy

        if methods is None and not resume:
            check_policy(policy, ())
        load_policy(policy)
    if seeds is not None:
        count("seeds", seeds)
    if isinstance(scenes, int | bool):
        count("scenes", scenes)
    elif scenes is not None and not isinstance(scenes, str) and not scenes:
        raise ConfigError("experiment: no scenes given")
    runner = executor(executor_name)
    if workers is not None:
        count("workers", workers)
    if difficulty is not None and difficulty not in DIFFICULTIES:
        raise ConfigError(f"experiment: difficulty must be one of {', '.join(DIFFICULTIES)}, "
                          f"got {difficulty!r}")
    if objects is not None and (isinstance(objects, bool) or not isinstance(objects, int)
                                or not 1 <= objects <= MAX_OBJECTS):
        raise ConfigError(f"experiment: objects (besides the task's own) must be an integer "
                          f"in [1, {MAX_OBJECTS}], got {objects!r}")
    if task is not None and task not in available_tasks():
        raise ConfigError(f"experiment: task must be one of {', '.join(available_tasks())}, "
                          f"got {task!r}")
    for b in (plan_backend, exec_backend):
        if b is not None:
            backend_class(b)
    scene_set = parse_scene_set(scenes) if isinstance(scenes, int | str) else None
    out = Path(out_dir)
    output_folder(out, "experiment: --out")
    runner.check()
    return Request(out, scenes, scene_set, methods, seeds, plan_backend, exec_backend, runner,
                   workers, resume, retry_errors, difficulty, objects, config, task, yes,
                   policy)


def check_policy(policy: str | None, methods: Sequence[str],
                 hint: str = f"add {POLICY} to the methods") -> None:
    """``--policy`` goes with the method ``policy``, and it with ``--policy`` (one line;
    ``hint`` says how to add the method where the command names it differently)."""
    if policy is not None and POLICY not in methods:
        raise ConfigError(f"--policy {policy}: only the method {POLICY} runs a controller; "
                          f"{hint}")
    if policy is None and POLICY in methods:
        raise ConfigError(f"the method {POLICY} runs a controller of yours: name it with "
                          f"--policy MODULE:CALLABLE")


__all__ = ["Request", "check_policy", "check_request", "count"]
