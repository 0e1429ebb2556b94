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
"""

from __future__ import annotations

import json
import os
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

from ocl.config import PlannerConfig, resolve_config
from ocl.errors import ConfigError
from ocl.execution.executor import run_episode
from ocl.experiment.store import STORE, EpisodeOutcome, Key, ResultStore
from ocl.methods import METHODS
from ocl.scene import Scene, load, save

RESUME_KEYS = ("plan_backend", "exec_backend", "difficulty", "objects", "config")
"""Settings a resume must share with the run it continues."""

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
    """Worker initializer: exit when the runner dies (a kill -9 leaves no orphans)."""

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
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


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
        ray.init(address=os.environ.get("RAY_ADDRESS"), include_dashboard=False,
                 log_to_driver=False)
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


def _union(old: Sequence[str], new: Sequence[str]) -> list[str]:
    return list(old) + [x for x in new if x not in old]


def _length_rank(method: str) -> int:
    return LONGEST_FIRST.index(method) if method in LONGEST_FIRST else len(LONGEST_FIRST)


def _check_count(name: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise ConfigError(f"experiment: {name} must be an integer >= 1, got {v!r}")
    return v


def _scenes(out_dir: Path, scenes: int | str | Sequence[Scene], difficulty: str,
            objects: int | None, resume: bool) -> list[Scene]:
    """The experiment's scenes, written to ``out_dir/scenes``; re-used from there on resume.

    ``scenes``: a count (seeds ``0..N-1``), a scene-set string (:mod:`ocl.scene.sets`: a
    count, a seed range ``A:B``, a file, folder or glob), or the scenes themselves."""
    from ocl.scene.generate import generate_scene, scene_name
    from ocl.scene.sets import parse_scene_set

    folder = out_dir / "scenes"
    folder.mkdir(parents=True, exist_ok=True)
    if isinstance(scenes, int):
        seeds: tuple[int, ...] = tuple(range(_check_count("scenes", scenes)))
    elif isinstance(scenes, str):
        scene_set = parse_scene_set(scenes)
        if not scene_set.generated:
            scenes = scene_set.load()
        seeds = scene_set.seeds
    if not isinstance(scenes, int | str):
        out = list(scenes)
        for s in out:
            save(s, folder / f"{s.name}.yaml")
        return out
    out = []
    for seed in seeds:
        path = folder / f"{scene_name(seed, difficulty, objects)}.yaml"
        if resume and path.is_file():
            out.append(load(path))
        else:
            out.append(generate_scene(seed, objects=objects, difficulty=difficulty))
            save(out[-1], path)
    return out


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


def run_experiment(out_dir: str | Path, *, scenes: int | str | Sequence[Scene] | None = None,
                   methods: Sequence[str] = METHODS, seeds: int = 1,
                   plan_backend: str = "mujoco", exec_backend: str | None = None,
                   executor: str = "local", workers: int | None = None, resume: bool = False,
                   retry_errors: bool = False, difficulty: str = "medium",
                   objects: int | None = None, config: PlannerConfig | None = None,
                   progress: Callable[[Tick], None] | None = None) -> ExperimentResult:
    """Run every (scene, method, seed) episode into ``out_dir/results.sqlite``.

    ``scenes``: a count of generated scenes (seeds ``0..scenes-1``, ``difficulty``,
    ``objects``; see :mod:`ocl.scene.generate`), a scene-set string (:mod:`ocl.scene.sets`:
    ``"20"``, ``"100:150"``, a file, folder or glob of scene files) or the scenes themselves;
    ``None``: 20, or, on resume, the stored experiment's scenes. ``seeds``: episode seeds
    ``0..seeds-1``. ``config``: the planner config of every episode (default: each scene's
    ``planner:`` section over the defaults). ``workers``: local processes (default 1), or
    the most Ray tasks in flight (default: as many as the cluster schedules). See
    :mod:`ocl.experiment.store` for the store's guarantees.
    """
    from ocl.backend import backend_class, default_exec_backend
    from ocl.scene.generate import DIFFICULTIES

    methods = tuple(methods)
    bad = [m for m in methods if m not in METHODS]
    if not methods or bad or len(set(methods)) != len(methods):
        raise ConfigError(f"experiment: methods must be distinct names from "
                          f"{', '.join(METHODS)}, got {', '.join(methods) or 'none'}")
    _check_count("seeds", seeds)
    if isinstance(scenes, int | bool):
        _check_count("scenes", scenes)
    elif scenes is not None and not scenes:
        raise ConfigError("experiment: no scenes given")
    if executor not in ("local", "ray"):
        raise ConfigError(f"experiment: executor must be local or ray, got {executor!r}")
    if workers is not None:
        _check_count("workers", workers)
    if difficulty not in DIFFICULTIES:
        raise ConfigError(f"experiment: difficulty must be one of {', '.join(DIFFICULTIES)}, "
                          f"got {difficulty!r}")
    exec_backend = exec_backend or default_exec_backend(plan_backend)
    backend_class(plan_backend)
    backend_class(exec_backend)

    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError(f"{out_dir}: exists and is not a folder")
    out_dir.mkdir(parents=True, exist_ok=True)
    lock = _lock(out_dir)
    try:
        existed = (out_dir / STORE).is_file()
        with ResultStore(out_dir / STORE) as store:
            settings = {"plan_backend": plan_backend, "exec_backend": exec_backend,
                        "difficulty": difficulty, "objects": objects,
                        "config": config.to_dict() if config is not None else None}
            old = store.meta()
            if existed and (old or store.count()) and not resume:
                raise ConfigError(f"{out_dir} already holds an experiment ({store.count()} "
                                  f"episodes stored); pass --resume to continue it, or "
                                  f"choose another --out")
            for k in RESUME_KEYS if old else ():
                if old.get(k) != settings[k]:
                    raise ConfigError(
                        f"{out_dir} was run with {k}={json.dumps(old.get(k))}, this run "
                        f"asks for {json.dumps(settings[k])}; resume with the same "
                        f"settings, or choose another --out")
            spec = (str(scenes) if isinstance(scenes, int | str) else
                    None if scenes is None else "given")
            if old.get("scene_set") is not None and spec is not None \
                    and spec != old["scene_set"]:
                raise ConfigError(f"{out_dir} was run with --scenes {old['scene_set']}, this "
                                  f"run asks for --scenes {spec}; resume without --scenes to "
                                  f"continue it, or choose another --out")
            if scenes is None and old.get("scenes"):
                scene_list = _stored_scenes(out_dir, old["scenes"])
                spec = old.get("scene_set")
            else:
                scene_list = _scenes(out_dir, 20 if scenes is None else scenes, difficulty,
                                     objects, resume)
                spec = spec or "20"
            names = [s.name for s in scene_list]
            if len(set(names)) != len(names):
                raise ConfigError(f"experiment: scene names must be distinct, got {names}")
            # What the folder holds over all its runs (a resume may add scenes or methods).
            store.set_meta({**settings, "created": old.get("created", time.time()),
                            "scene_set": spec,
                            "methods": _union(old.get("methods", []), methods),
                            "scenes": _union(old.get("scenes", []), names),
                            "seeds": max(seeds, old.get("seeds", 0))})
            tasks = [EpisodeTask(s, m, seed, plan_backend, exec_backend,
                                 config if config is not None else resolve_config(
                                     s.planner_overrides(), scene_source=s.name))
                     for seed in range(seeds) for s in scene_list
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
        lock.close()
