"""A run reconciled with the experiment its folder already holds (``docs/design.md``,
"The result store" and "Bad input and interrupts").

The store records every setting that defines an experiment (:data:`RESUME_KEYS`). A run
without ``resume`` on a folder that holds one is refused (nothing is overwritten); a resume
takes every setting it was not given from the store and refuses one that contradicts it; a
resume of a folder that holds nothing, with no scenes to start one on, is refused too
(rather than quietly starting a new 20-scene experiment).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ocl.config import PlannerConfig
from ocl.errors import ConfigError
from ocl.experiment.request import Request, check_policy
from ocl.experiment.store import STORE, ResultStore
from ocl.methods import METHODS

RESUME_KEYS = ("plan_backend", "exec_backend", "difficulty", "objects", "task", "config",
               "methods", "seeds", "scene_set", "scenes", "policy")
"""Settings stored with an experiment: a resume continues them, and refuses others."""
DEFAULTS: dict[str, Any] = {"plan_backend": "mujoco", "difficulty": "medium", "task": "reach",
                            "methods": list(METHODS), "seeds": 1}
"""The settings of a new experiment that gives none (``exec_backend``: the plan engine's
partner, :func:`ocl.backend.default_exec_backend`; scenes: 20 generated ones)."""


@dataclass(frozen=True)
class Stored:
    """What the folder holds: the stored settings (``{}`` when none) and episode count."""

    meta: dict[str, Any]
    count: int

    @property
    def empty(self) -> bool:
        return not self.meta and not self.count


def stored(out_dir: Path) -> Stored:
    """The experiment stored in ``out_dir`` (none: ``Stored({}, 0)``)."""
    if not (out_dir / STORE).is_file():
        return Stored({}, 0)
    with ResultStore(out_dir / STORE) as store:
        return Stored(store.meta(), store.count())


@dataclass(frozen=True)
class Settings:
    """The settings this run goes on with (as given, else stored, else the defaults):
    ``values`` holds them as stored (the config as a dict); ``config`` is the planner
    config of every episode (``None``: each scene's own); ``spec`` how the scenes are
    given (``None``: not given, and none stored)."""

    values: dict[str, Any]
    config: PlannerConfig | None
    spec: str | None

    @property
    def methods(self) -> tuple[str, ...]:
        return tuple(self.values["methods"])

    @property
    def seeds(self) -> int:
        return int(self.values["seeds"])

    @property
    def task(self) -> str:
        return str(self.values["task"])


def reconcile(request: Request, old: Stored) -> Settings:
    """This run's settings against the stored experiment ``old`` (see the module
    docstring); one-line errors."""
    from ocl.engines import backend_class, default_exec_backend

    out_dir = request.out_dir
    if not old.empty and not request.resume:
        raise ConfigError(f"{out_dir} already holds an experiment ({old.count} episodes "
                          f"stored); pass --resume to continue it, or choose another --out")
    if old.empty and request.resume and request.scenes is None:
        raise ConfigError(f"{out_dir}: nothing to resume (no experiment is stored there); "
                          f"start one with --scenes N|A:B|PATH, or give the --out of the "
                          f"experiment to continue")
    meta = old.meta
    spec = request.spec
    if meta.get("scene_set") is not None and spec is not None and spec != meta["scene_set"]:
        raise ConfigError(f"{out_dir} was run with --scenes {meta['scene_set']}, this run "
                          f"asks for --scenes {spec}; resume without --scenes to continue "
                          f"it, or choose another --out")
    task = request.task
    if task is None and not meta.get("task"):
        # Scene files (or scenes) say their own task type.
        scenes = request.scenes
        if scenes is not None and not isinstance(scenes, int | str):
            task = next((sc.task.type for sc in scenes), None)
        elif isinstance(scenes, str):
            task = task_of_scene_set(scenes)
    config = request.config
    values = _resolve(meta, {"plan_backend": request.plan_backend,
                             "exec_backend": request.exec_backend,
                             "difficulty": request.difficulty, "objects": request.objects,
                             "task": task,
                             "config": config.to_dict() if config is not None else None,
                             "methods": list(request.methods) if request.methods is not None
                             else None,
                             "seeds": request.seeds, "policy": request.policy},
                      DEFAULTS, out_dir)
    check_policy(values["policy"], values["methods"])
    values["exec_backend"] = values["exec_backend"] or default_exec_backend(
        values["plan_backend"])
    backend_class(values["plan_backend"])
    backend_class(values["exec_backend"])
    kind = str(values["task"])
    if config is None and values["config"] is not None:
        config = config_from_dict(values["config"], out_dir, kind)
    if config is not None and config.task_type != kind:
        raise ConfigError(f"experiment: the planner config was made for {config.task_type!r}"
                          f" tasks, the experiment's are {kind!r}")
    if request.scenes is None and meta.get("scenes"):
        spec = meta.get("scene_set") or "given"
    return Settings(values, config, spec)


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


def config_from_dict(d: Any, out_dir: Path, task: str) -> PlannerConfig:
    """The stored planner config of an experiment of task type ``task``."""
    if not isinstance(d, dict):
        raise ConfigError(f"{out_dir}/{STORE}: the stored config is not a mapping")
    return PlannerConfig.from_sources((f"{out_dir}/{STORE}: config", d), task=task)


def task_of_scene_set(scenes: str) -> str | None:
    """The task type of the first scene file of a scene-set string (None: generated)."""
    from ocl.catalog import load, parse_scene_set

    files = parse_scene_set(scenes).files
    return load(files[0]).task.type if files else None


__all__ = ["DEFAULTS", "RESUME_KEYS", "Settings", "Stored", "config_from_dict", "reconcile",
           "stored", "task_of_scene_set"]
