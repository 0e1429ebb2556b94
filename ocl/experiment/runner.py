"""The experiment runner: methods × scenes × seeds, with a result store that survives a kill.

:func:`run_experiment` runs every ``(scene, method, seed)`` episode once (paper Sec. VII:
20 generated scenes × the 5 methods) on local processes or on a Ray cluster, and writes
each finished episode to ``out_dir/results.sqlite`` the moment it finishes.

A run goes through one module per concern, in this order, and creates nothing in the
folder before the last step:

1. :mod:`~ocl.experiment.request`: every argument checked on its own (and the executor
   able to run here: Ray installed);
2. :mod:`~ocl.experiment.resume`: the settings reconciled with the experiment the folder
   holds (a resume continues it, a contradicting flag is refused);
3. :mod:`~ocl.experiment.scenes`: the scenes (stored, given, files, or generated);
4. the physics work estimated and refused when runaway (:mod:`ocl.execution.budget`);
   generated scenes made, in memory;
5. :mod:`~ocl.experiment.workspace`: the folder locked, the scenes and the store written,
   the episodes run by the executor (:mod:`~ocl.experiment.executors`, chosen by name);
   what the run created is removed again if it ends before its first episode is stored.

What the store guarantees (a kill loses at most the episodes in flight; ``resume`` runs only
the missing ones and never rewrites an ``ok`` row; one runner per ``out_dir``, by an advisory
lock) and why it is SQLite: :mod:`ocl.experiment.store` and ``docs/design.md``. A crashing
episode is recorded as an error and the others go on. Episodes run scene by scene, and
within a scene the longest methods first (:data:`LONGEST_FIRST`), so that the workers
finish together.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ocl.catalog import save
from ocl.config import PlannerConfig
from ocl.errors import PolicyError
from ocl.experiment.episodes import POLICY_ERROR, EpisodeTask, run_task
from ocl.experiment.executors import run_local, run_ray
from ocl.experiment.request import Request, check_request
from ocl.experiment.resume import RESUME_KEYS, Settings, Stored, reconcile, stored
from ocl.experiment.scenes import SceneChoice, choose_scenes, generated, proxy_scene
from ocl.experiment.store import STORE, EpisodeOutcome, ResultStore
from ocl.experiment.workspace import Workspace
from ocl.methods import POLICY
from ocl.scene import Scene

LONGEST_FIRST = ("ocl", "rol", "cc", "cp", "ol")
"""Methods by typical episode length, longest first: within each scene the runner starts
the long episodes first, so that parallel workers finish an experiment together instead of
one of them running a long last episode alone."""


@dataclass(frozen=True)
class Tick:
    """Progress: counts of this session's episodes, after each stored one (``last``), and
    once before the first (``last`` None)."""

    done: int
    errors: int
    total: int
    skipped: int
    last: EpisodeOutcome | None


@dataclass(frozen=True)
class ExperimentResult:
    """What a run did: episodes in the plan, run now, skipped as stored, errors now."""

    out_dir: Path
    store: Path
    total: int
    ran: int
    skipped: int
    errors: int


def _length_rank(method: str) -> int:
    return LONGEST_FIRST.index(method) if method in LONGEST_FIRST else len(LONGEST_FIRST)


def run_experiment(out_dir: str | Path, *, scenes: int | str | Sequence[Scene] | None = None,
                   methods: Sequence[str] | None = None, seeds: int | None = None,
                   plan_backend: str | None = None, exec_backend: str | None = None,
                   executor: str = "local", workers: int | None = None, resume: bool = False,
                   retry_errors: bool = False, difficulty: str | None = None,
                   objects: int | None = None, config: PlannerConfig | None = None,
                   progress: Callable[[Tick], None] | None = None,
                   yes: bool = False, task: str | None = None,
                   policy: str | None = None) -> ExperimentResult:
    """Run every (scene, method, seed) episode into ``out_dir/results.sqlite``.

    ``scenes``: a count of generated scenes of task type ``task`` (seeds ``0..scenes-1``,
    ``difficulty``, ``objects``; see :func:`ocl.catalog.generate_scene`), a scene-set
    string (:func:`ocl.catalog.parse_scene_set`: ``"20"``, ``"100:150"``, a file, folder or
    glob of scene files) or the scenes themselves; every scene of an experiment has one task
    type. ``seeds``: episode seeds ``0..seeds-1``. ``config``: the planner config of every
    episode, made for that task type (``None``: each scene's ``planner:`` section over the
    defaults).
    ``executor``: a name of :data:`ocl.experiment.executors.EXECUTORS` (``local``, ``ray``);
    ``workers``: local processes (default 1), or the most Ray tasks in flight (default: as
    many as the cluster schedules). See :mod:`ocl.experiment.store` for the store's
    guarantees. ``policy``: the controller (``MODULE:CALLABLE``) of the method ``policy``,
    which then must be among ``methods``; it is imported here first, and in each worker
    (the current folder on the import path); a controller that fails or returns no valid
    action stops the run with one line, storing nothing of that episode.

    Every setting that defines the experiment (scenes, task, methods, seeds, engines,
    difficulty, objects, config, policy) is stored. With ``resume``, a setting left ``None``
    is the stored one (defaults: 20 scenes, reach, every method, 1 seed, ``mujoco``, the
    other engine, ``medium``), and one that contradicts the stored one raises
    :class:`ConfigError`; a resume of a folder holding nothing needs ``scenes``. The
    physics work is estimated first and refused when far too large, unless ``yes``
    (:mod:`ocl.execution.budget`). Nothing is created in ``out_dir`` before all of that
    passed, and what the run created is removed if it ends before its first episode.
    """
    request = check_request(out_dir, scenes=scenes, methods=methods, seeds=seeds,
                            plan_backend=plan_backend, exec_backend=exec_backend,
                            executor_name=executor, workers=workers, resume=resume,
                            retry_errors=retry_errors, difficulty=difficulty,
                            objects=objects, config=config, task=task, yes=yes,
                            policy=policy)
    out = request.out_dir
    with Workspace(out) as workspace:
        if out.is_dir():  # held while the stored experiment is read
            workspace.lock()
        old = stored(out)
        settings = reconcile(request, old)
        choice = choose_scenes(request, old, settings)
        _check_work(request, settings, choice)
        scene_list = choice.scenes
        if scene_list is None:
            assert choice.generate is not None
            scene_list = generated(out, choice.generate.seeds, settings.task,
                                   str(settings.values["difficulty"]),
                                   settings.values["objects"], reuse=request.resume)
        workspace.lock()
        _write_scenes(workspace, scene_list)
        workspace.note(out / STORE, "-wal", "-shm", "-journal")
        with ResultStore(out / STORE) as store:
            store.set_meta({**settings.values, "created": old.meta.get("created", time.time()),
                            "scene_set": settings.spec or "given",
                            "methods": list(settings.methods),
                            "scenes": [x.name for x in scene_list], "seeds": settings.seeds})
            return _run(request, settings, scene_list, store, workspace, progress)


def _check_work(request: Request, settings: Settings, choice: SceneChoice) -> None:
    """Runaway work is refused before anything is generated or written: each episode's
    physics steps, weighted by what a step of its scene costs in the planning engine
    (:func:`ocl.execution.budget.step_cost`); generated scenes are stood in for by a
    shipped scene of the task with their object count."""
    from ocl.execution.budget import check_budget, episode_steps, step_cost

    cores = request.executor.cores(request.workers)
    proxy = choice.scenes or [proxy_scene(settings.task)]
    objects = None
    if choice.scenes is None:
        from ocl.tasks.layout import DIFFICULTIES

        level = DIFFICULTIES[str(settings.values["difficulty"])]
        objects = (settings.values["objects"] or level.objects) + 1  # and the task's own
    engine = str(settings.values["plan_backend"])
    steps = weighted = 0.0
    for sc in proxy:
        cfg = settings.config if settings.config is not None else PlannerConfig.for_scene(sc)
        n = sum(episode_steps(sc, cfg, m) for m in settings.methods)
        steps += n
        weighted += n * step_cost(sc, engine, objects)
    scale = settings.seeds * len(choice) / len(proxy)
    check_budget(steps * scale, cost=weighted / max(steps, 1.0), workers=cores,
                 yes=request.yes,
                 what=f"this experiment ({len(choice)} scenes x {len(settings.methods)} "
                      f"methods x {settings.seeds} seeds)")


def _write_scenes(workspace: Workspace, scenes: Sequence[Scene]) -> None:
    folder = workspace.out_dir / "scenes"
    workspace.create_folder(folder)
    for sc in scenes:
        path = folder / f"{sc.name}.yaml"
        workspace.note(path)
        save(sc, path)


def _run(request: Request, settings: Settings, scene_list: Sequence[Scene],
         store: ResultStore, workspace: Workspace,
         progress: Callable[[Tick], None] | None) -> ExperimentResult:
    """Every episode not stored yet, run by the request's executor into ``store``."""
    from ocl.plugins import run_time_registrations

    runtime = run_time_registrations()
    v = settings.values
    tasks = [EpisodeTask(sc, m, seed, v["plan_backend"], v["exec_backend"],
                         settings.config if settings.config is not None
                         else PlannerConfig.for_scene(sc), runtime,
                         v.get("policy") if m == POLICY else None)
             for seed in range(settings.seeds) for sc in scene_list
             for m in sorted(settings.methods, key=_length_rank)]
    finished = store.keys("ok") if request.retry_errors else store.keys()
    todo = [t for t in tasks if t.key not in finished]
    if len(todo) < len(tasks):
        workspace.keep()  # the folder already holds results
    counts = {"done": 0, "errors": 0}

    def sink(o: EpisodeOutcome) -> None:
        if o.status != "ok" and (o.error or "").startswith(POLICY_ERROR):
            # The user's controller is wrong, not this episode: stop, store nothing of it.
            raise PolicyError(str(o.error)[len(POLICY_ERROR):])
        store.record(o)
        workspace.keep()
        counts["done"] += 1
        counts["errors"] += o.status != "ok"
        if progress is not None:
            progress(Tick(counts["done"], counts["errors"], len(todo),
                          len(tasks) - len(todo), o))

    if progress is not None:
        progress(Tick(0, 0, len(todo), len(tasks) - len(todo), None))
    request.executor.run(todo, request.workers, sink)
    workspace.keep()
    return ExperimentResult(request.out_dir, request.out_dir / STORE, len(tasks),
                            counts["done"], len(tasks) - len(todo), counts["errors"])


def experiment_task(out_dir: Path, scenes: Any, task: str | None) -> str:
    """The task type an experiment runs: ``task`` if given, else a stored experiment's,
    else that of the first scene file of ``scenes`` (a scene-set string), else reach."""
    from ocl.experiment.resume import task_of_scene_set

    if task is not None:
        return task
    old = stored(Path(out_dir))
    if old.meta.get("task"):
        return str(old.meta["task"])
    if isinstance(scenes, str):
        return task_of_scene_set(scenes) or "reach"
    return "reach"


__all__ = ["LONGEST_FIRST", "RESUME_KEYS", "EpisodeTask", "ExperimentResult", "Stored",
           "Tick", "experiment_task", "run_experiment", "run_local", "run_ray", "run_task"]
