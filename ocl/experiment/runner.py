"""The experiment runner: methods × scenes × seeds, with a result store that survives a kill.

:func:`run_experiment` runs every ``(scene, method, seed)`` episode once (paper Sec. VII:
20 generated scenes × the 5 methods) on local processes or on a Ray cluster, and writes
each finished episode to ``out_dir/results.sqlite`` the moment it finishes.

What the store guarantees (a kill loses at most the episodes in flight; ``resume`` runs only
the missing ones and never rewrites an ``ok`` row; one runner per ``out_dir``, by an advisory
lock) and why it is SQLite: :mod:`ocl.experiment.store` and ``docs/design.md``.

A crashing episode is recorded as an error and the others go on. A worker process that dies
outright (a segfault, the OOM killer) breaks the local pool: the episodes it held are re-run,
each alone, and the one that kills its worker again is recorded as an error.

Local executor: ``workers`` processes (``spawn``; each episode gets ``workers=1`` so that N
parallel episodes use N cores without oversubscription), or in-process for one worker.
Episodes run scene by scene, and within a scene the longest methods first
(:data:`LONGEST_FIRST`), so that the workers finish together.
Ray executor: the same episodes as Ray tasks (``ray.init(address=$RAY_ADDRESS)``, else a
local instance; the cluster's nodes need OCL installed), collected with ``ray.wait``.

(Over 500 lines: the two executors share the task, resume and interrupt logic kept here,
next to the settings check that a resume must pass.)
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import socket
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ocl.config import PlannerConfig
from ocl.errors import ConfigError
from ocl.execution.executor import run_episode
from ocl.experiment.store import STORE, EpisodeOutcome, Key, ResultStore
from ocl.methods import METHODS
from ocl.scene import Scene, load, save

RESUME_KEYS = ("plan_backend", "exec_backend", "difficulty", "objects", "task", "config",
               "methods", "seeds", "scene_set", "scenes")
"""Settings stored with an experiment: a resume continues them, and refuses others."""

LONGEST_FIRST = ("ocl", "rol", "cc", "cp", "ol")
"""Methods by typical episode length, longest first: within each scene the runner starts
the long episodes first, so that parallel workers finish an experiment together instead of
one of them running a long last episode alone."""



@dataclass(frozen=True)
class EpisodeTask:
    """One episode to run; picklable, sent to a worker."""

    scene: Scene
    method: str
    seed: int
    plan_backend: str
    exec_backend: str
    config: PlannerConfig
    tasks: tuple[tuple[str, str], ...] = ()
    """Task types registered at run time by import path (:func:`ocl.tasks.register_task`),
    replayed in the worker that runs the episode."""
    robots: tuple[tuple[str, str], ...] = ()
    """Robot types registered at run time by import path
    (:func:`ocl.robots.register_robot`), replayed there too."""

    @property
    def key(self) -> Key:
        return (self.scene.name, self.method, self.seed)


def _error(task: EpisodeTask, message: str, tb: str | None = None,
           started: float | None = None) -> EpisodeOutcome:
    now = time.time()
    return EpisodeOutcome(*task.key, "error", None, message, tb, started or now, now,
                          f"{socket.gethostname()}:{os.getpid()}")


def run_task(task: EpisodeTask) -> EpisodeOutcome:
    """Run one episode; never raises for the episode's own failure (it becomes an error)."""
    started = time.time()
    try:
        from ocl import robots
        from ocl.tasks import register_task, registrations

        for name, source in task.tasks:
            if registrations().get(name) != source:
                register_task(name, source)
        robots.replay(dict(task.robots))
        report = run_episode(task.scene, task.method, plan_backend=task.plan_backend,
                             exec_backend=task.exec_backend, seed=task.seed,
                             config=task.config, workers=1)
    except Exception as e:  # any crash of one episode is recorded, not raised
        return _error(task, f"{type(e).__name__}: {e}", traceback.format_exc(), started)
    return EpisodeOutcome(*task.key, "ok", report.to_json(indent=None), None, None, started,
                          time.time(), f"{socket.gethostname()}:{os.getpid()}")


# ---------------------------------------------------------------------------------- progress


@dataclass(frozen=True)
class Tick:
    """Progress: counts of this session's episodes, after each stored one (``last``), and
    once before the first (``last`` None)."""

    done: int
    errors: int
    total: int
    skipped: int
    last: EpisodeOutcome | None


# -------------------------------------------------------------------------------- executors

Sink = Callable[[EpisodeOutcome], None]
TaskFn = Callable[[EpisodeTask], EpisodeOutcome]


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
                    outcome = _error(t, f"{type(e).__name__}: {e}")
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
                        sink(_error(t, "worker process died while running this episode "
                                       "alone (a crash inside the engine, or out of memory)"))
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


def run_ray(tasks: Iterable[EpisodeTask], workers: int | None, sink: Sink,
            fn: TaskFn = run_task) -> None:
    """Run ``tasks`` as Ray tasks (at most ``workers`` in flight if given), collecting each
    outcome with ``ray.wait`` as it completes."""
    try:
        import ray
    except ImportError:
        raise ConfigError("--executor ray needs Ray, which is not installed: "
                          "pip install 'ocl[cluster]'") from None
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
                    outcome = _error(t, f"Ray task failed: {type(e).__name__}: "
                                        f"{str(e).splitlines()[0] if str(e) else ''}")
                sink(outcome)
    finally:
        if started_here:
            ray.shutdown()


# ----------------------------------------------------------------------------------- runner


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


def _check_count(name: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise ConfigError(f"experiment: {name} must be an integer >= 1, got {v!r}")
    return v


def _generated(out_dir: Path, seeds: Sequence[int], task: str, difficulty: str,
               objects: int | None, resume: bool) -> list[Scene]:
    """Generated scenes of task type ``task`` for ``seeds``, written to ``out_dir/scenes``;
    re-used from there on resume."""
    from ocl.tasks import generate_scene, task_type

    name = task_type(task).scene_name
    folder = out_dir / "scenes"
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for seed in seeds:
        path = folder / f"{name(seed, difficulty, objects)}.yaml" if name else None
        if resume and path is not None and path.is_file():
            out.append(load(path))
        else:
            out.append(generate_scene(seed, task=task, objects=objects, difficulty=difficulty))
            save(out[-1], folder / f"{out[-1].name}.yaml")
    return out


def _write_scenes(out_dir: Path, scenes: Sequence[Scene]) -> None:
    folder = out_dir / "scenes"
    folder.mkdir(parents=True, exist_ok=True)
    for sc in scenes:
        save(sc, folder / f"{sc.name}.yaml")


def _stored_scenes(out_dir: Path, names: Sequence[str]) -> list[Scene]:
    """The scenes a stored experiment ran on, from its ``scenes/`` folder."""
    missing = [n for n in names if not (out_dir / "scenes" / f"{n}.yaml").is_file()]
    if missing:
        raise ConfigError(f"{out_dir}/scenes: the stored experiment's scene files are missing "
                          f"({', '.join(missing[:3])}{', ...' if len(missing) > 3 else ''})")
    return [load(out_dir / "scenes" / f"{n}.yaml") for n in names]


def _lock(out_dir: Path) -> Any:
    """An exclusive advisory lock on the folder, released on exit or kill."""
    handle = open(out_dir / ".lock", "w")  # noqa: SIM115 - held for the whole run
    try:
        import fcntl

        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except ImportError:  # no fcntl (Windows): run unlocked
        pass
    except OSError:
        handle.close()
        raise ConfigError(f"{out_dir}: another ocl experiment is running on this folder") from None
    return handle


def _stored_meta(out_dir: Path) -> tuple[dict[str, Any], int]:
    """The settings and episode count of the experiment stored in ``out_dir`` (none: {}, 0)."""
    if not (out_dir / STORE).is_file():
        return {}, 0
    with ResultStore(out_dir / STORE) as store:
        return store.meta(), store.count()


def _resolve(old: dict[str, Any], given: dict[str, Any], defaults: dict[str, Any],
             out_dir: Path) -> dict[str, Any]:
    """Each setting: as given, else as stored, else its default; a given setting that
    contradicts the stored one is refused."""
    out = {}
    for key, value in given.items():
        if value is not None and key in old and _same(key, old[key], value) is False:
            if key == "config":
                raise ConfigError(
                    f"{out_dir} was run with another planner config than this run asks for "
                    f"(--config, --set, --preset); resume without them to continue it, or "
                    f"choose another --out")
            flag = "--" + key.replace("_", "-")
            raise ConfigError(
                f"{out_dir} was run with {flag} {_shown(key, old[key])}, this run asks for "
                f"{_shown(key, value)}; resume without {flag} to continue it, or choose "
                f"another --out")
        out[key] = value if value is not None else old.get(key, defaults.get(key))
    return out


def _same(key: str, a: Any, b: Any) -> bool:
    if key == "methods":
        return sorted(a) == sorted(b)
    return bool(json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True))


def _shown(key: str, v: Any) -> str:
    if key == "methods":
        return ",".join(v)
    return "(none)" if v is None else str(v)


def run_experiment(out_dir: str | Path, *, scenes: int | str | Sequence[Scene] | None = None,
                   methods: Sequence[str] | None = None, seeds: int | None = None,
                   plan_backend: str | None = None, exec_backend: str | None = None,
                   executor: str = "local", workers: int | None = None, resume: bool = False,
                   retry_errors: bool = False, difficulty: str | None = None,
                   objects: int | None = None, config: PlannerConfig | None = None,
                   progress: Callable[[Tick], None] | None = None,
                   yes: bool = False, task: str | None = None) -> ExperimentResult:
    """Run every (scene, method, seed) episode into ``out_dir/results.sqlite``.

    ``scenes``: a count of generated scenes of task type ``task`` (seeds ``0..scenes-1``,
    ``difficulty``, ``objects``; see :func:`ocl.tasks.generate_scene`), a scene-set string
    (:mod:`ocl.scene.sets`: ``"20"``, ``"100:150"``, a file, folder or glob of scene files)
    or the scenes themselves; every scene of an experiment has one task type. ``seeds``:
    episode seeds ``0..seeds-1``. ``config``: the planner config of every episode, made for
    that task type (``None``: each scene's ``planner:`` section over the defaults).
    ``workers``: local processes (default 1), or the most Ray tasks in flight (default: as
    many as the cluster schedules). See :mod:`ocl.experiment.store` for the store's guarantees.

    Every setting that defines the experiment (scenes, task, methods, seeds, engines,
    difficulty, objects, config) is stored. With ``resume``, a setting left ``None`` is the
    stored one (defaults: 20 scenes, reach, every method, 1 seed, ``mujoco``, the other
    engine, ``medium``),
    and one that contradicts the stored one raises :class:`ConfigError`. The physics work
    is estimated first and refused when far too large, unless ``yes``
    (:mod:`ocl.execution.budget`).
    """
    from ocl.backend import backend_class, default_exec_backend
    from ocl.execution.budget import check_budget, episode_steps
    from ocl.scene.sets import parse_scene_set
    from ocl.tasks import available_tasks
    from ocl.tasks.layout import DIFFICULTIES

    if methods is not None:
        methods = tuple(methods)
        bad = [m for m in methods if m not in METHODS]
        if not methods or bad or len(set(methods)) != len(methods):
            raise ConfigError(f"experiment: methods must be distinct names from "
                              f"{', '.join(METHODS)}, got {', '.join(methods) or 'none'}")
    if seeds is not None:
        _check_count("seeds", seeds)
    if isinstance(scenes, int | bool):
        _check_count("scenes", scenes)
    elif scenes is not None and not isinstance(scenes, str) and not scenes:
        raise ConfigError("experiment: no scenes given")
    if executor not in ("local", "ray"):
        raise ConfigError(f"experiment: executor must be local or ray, got {executor!r}")
    if workers is not None:
        _check_count("workers", workers)
    if difficulty is not None and difficulty not in DIFFICULTIES:
        raise ConfigError(f"experiment: difficulty must be one of {', '.join(DIFFICULTIES)}, "
                          f"got {difficulty!r}")
    if task is not None and task not in available_tasks():
        raise ConfigError(f"experiment: task must be one of {', '.join(available_tasks())}, "
                          f"got {task!r}")
    for b in (plan_backend, exec_backend):
        if b is not None:
            backend_class(b)
    scene_set = parse_scene_set(scenes) if isinstance(scenes, int | str) else None

    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError(f"{out_dir}: exists and is not a folder")
    lock = _lock(out_dir) if out_dir.is_dir() else None
    try:
        old, count = _stored_meta(out_dir)
        if (old or count) and not resume:
            raise ConfigError(f"{out_dir} already holds an experiment ({count} episodes "
                              f"stored); pass --resume to continue it, or choose another "
                              f"--out")
        spec = (scene_set.spec if scene_set is not None else
                None if scenes is None else "given")
        if old.get("scene_set") is not None and spec is not None \
                and spec != old["scene_set"]:
            raise ConfigError(f"{out_dir} was run with --scenes {old['scene_set']}, this "
                              f"run asks for --scenes {spec}; resume without --scenes to "
                              f"continue it, or choose another --out")
        if task is None and not old.get("task"):
            # Scene files (or scenes) say their own task type.
            if scenes is not None and not isinstance(scenes, int | str):
                task = next((sc.task.type for sc in scenes), None)
            elif isinstance(scenes, str):
                task = experiment_task(out_dir, scenes, None)
        s = _resolve(old, {"plan_backend": plan_backend, "exec_backend": exec_backend,
                           "difficulty": difficulty, "objects": objects, "task": task,
                           "config": config.to_dict() if config is not None else None,
                           "methods": list(methods) if methods is not None else None,
                           "seeds": seeds},
                     {"plan_backend": "mujoco", "difficulty": "medium", "task": "reach",
                      "methods": list(METHODS), "seeds": 1}, out_dir)
        s["exec_backend"] = s["exec_backend"] or default_exec_backend(s["plan_backend"])
        backend_class(s["plan_backend"])
        backend_class(s["exec_backend"])
        methods, seeds = tuple(s["methods"]), int(s["seeds"])
        kind = str(s["task"])
        if config is None and s["config"] is not None:
            config = _config_from_dict(s["config"], out_dir, kind)
        difficulty = str(s["difficulty"])
        objects = s["objects"]

        # The scenes: the stored ones, given ones, or a set (files, or generator seeds).
        if scenes is None and old.get("scenes"):
            scene_list: list[Scene] | None = _stored_scenes(out_dir, old["scenes"])
            spec = old.get("scene_set")
            if spec is None:
                spec = "given"
        elif scene_set is not None and scene_set.generated:
            scene_list = None  # generated below, once the work is known to be sane
        elif scene_set is not None:
            scene_list = scene_set.load()
        elif scenes is None:
            scene_set, spec, scene_list = parse_scene_set(20), "20", None
        else:
            scene_list = list(scenes)  # type: ignore[arg-type]
        if scene_list is not None:
            names = [x.name for x in scene_list]
            if len(set(names)) != len(names):
                raise ConfigError(f"experiment: scene names must be distinct, got {names}")
            others = sorted({x.task.type for x in scene_list} - {kind})
            if others:
                raise ConfigError(f"experiment: every scene must be a {kind!r} task (--task), "
                                  f"got {', '.join(map(repr, others))} scenes")
            if old.get("scenes") and sorted(old["scenes"]) != sorted(names):
                raise ConfigError(f"{out_dir} was run on scenes {', '.join(old['scenes'][:3])}"
                                  f"{', ...' if len(old['scenes']) > 3 else ''}; these are "
                                  f"{', '.join(names[:3])}{', ...' if len(names) > 3 else ''}"
                                  f"; resume with the same scenes, or choose another --out")

        if config is not None and config.task_type != kind:
            raise ConfigError(f"experiment: the planner config was made for {config.task_type!r}"
                              f" tasks, the experiment's are {kind!r}")

        # Runaway work is refused before anything is generated or written.
        cores = workers or (1 if executor == "local" else (os.cpu_count() or 1))
        proxy = scene_list or [_proxy_scene(kind)]
        n_scenes = len(scene_list) if scene_list is not None else len(scene_set or ())
        per_scene = sum(episode_steps(sc, config if config is not None else
                                      PlannerConfig.for_scene(sc), m)
                        for sc in proxy for m in methods)
        steps = per_scene * seeds * n_scenes / len(proxy)
        check_budget(steps, workers=cores, yes=yes,
                     what=f"this experiment ({n_scenes} scenes x {len(methods)} methods x "
                          f"{seeds} seeds)")

        out_dir.mkdir(parents=True, exist_ok=True)
        if lock is None:
            lock = _lock(out_dir)
        if scene_list is None:
            assert scene_set is not None
            scene_list = _generated(out_dir, scene_set.seeds, kind, difficulty, objects, resume)
        else:
            _write_scenes(out_dir, scene_list)
        names = [x.name for x in scene_list]
        with ResultStore(out_dir / STORE) as store:
            store.set_meta({**s, "created": old.get("created", time.time()),
                            "scene_set": spec or "given", "methods": list(methods),
                            "scenes": names, "seeds": seeds})
            from ocl import robots
            from ocl.tasks import registrations

            runtime = tuple(sorted(registrations().items()))
            bodies = tuple(sorted(robots.registrations().items()))
            tasks = [EpisodeTask(sc, m, seed, s["plan_backend"], s["exec_backend"],
                                 config if config is not None else PlannerConfig.for_scene(sc),
                                 runtime, bodies)
                     for seed in range(seeds) for sc in scene_list
                     for m in sorted(methods, key=_length_rank)]
            finished = store.keys("ok") if retry_errors else store.keys()
            todo = [t for t in tasks if t.key not in finished]
            counts = {"done": 0, "errors": 0}

            def sink(o: EpisodeOutcome) -> None:
                store.record(o)
                counts["done"] += 1
                counts["errors"] += o.status != "ok"
                if progress is not None:
                    progress(Tick(counts["done"], counts["errors"], len(todo),
                                  len(tasks) - len(todo), o))

            if progress is not None:
                progress(Tick(0, 0, len(todo), len(tasks) - len(todo), None))
            if executor == "ray":
                run_ray(todo, workers, sink)
            else:
                run_local(todo, workers or 1, sink)
            return ExperimentResult(out_dir, out_dir / STORE, len(tasks), counts["done"],
                                    len(tasks) - len(todo), counts["errors"])
    finally:
        if lock is not None:
            lock.close()


def _config_from_dict(d: Any, out_dir: Path, task: str) -> PlannerConfig:
    """The stored planner config of an experiment of task type ``task``."""
    if not isinstance(d, dict):
        raise ConfigError(f"{out_dir}/{STORE}: the stored config is not a mapping")
    return PlannerConfig.from_sources((f"{out_dir}/{STORE}: config", d), task=task)


def experiment_task(out_dir: Path, scenes: Any, task: str | None) -> str:
    """The task type an experiment runs: ``task`` if given, else a stored experiment's,
    else that of the first scene file of ``scenes`` (a scene-set string), else reach."""
    from ocl.scene.sets import parse_scene_set

    if task is not None:
        return task
    old, _ = _stored_meta(out_dir)
    if old.get("task"):
        return str(old["task"])
    if isinstance(scenes, str):
        files = parse_scene_set(scenes).files
        if files:
            return load(files[0]).task.type
    return "reach"


def _proxy_scene(task: str) -> Scene:
    """A scene of task type ``task`` that stands in for scenes not generated yet when the
    work is estimated: the type's first shipped scene, else the default scene."""
    from ocl.scene.io import shipped_scenes_dir

    for path in sorted(shipped_scenes_dir().glob("*.yaml")):
        scene = load(path)
        if scene.task.type == task:
            return scene
    return load("default")
