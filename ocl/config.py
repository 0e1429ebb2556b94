"""The planner's configuration: the concerns composed, one flat set of names, and sources.

:class:`PlannerConfig` gathers one value per concern (:mod:`ocl.params`): the robustness
graph, the divergence metrics and their metric state, the search, the robust objective
``J_R``, the executor, the task's own cost weights (a :class:`~ocl.params.TaskWeights`
declared by the task type, e.g. :class:`ocl.tasks.clutter.ClutterWeights`) and the chosen
optimiser's parameters (declared by the optimiser, :mod:`ocl.optimizers`). Every parameter
has one flat name, unique among the concerns in force (``n_c``, ``v_d``, ``mpc_iterations``,
``noise_decay``, ...), and can be set by it, in increasing priority, in the scene file's
``planner:`` section, in a config file (YAML/JSON mapping) and on the command line
(``--set name=value``; ``--preset`` names the base). Each field declares its own range, so
validation is the field's, and an invalid name or value raises
:class:`~ocl.errors.ConfigError` naming the parameter, where it came from and what is valid.

The task's weights are those of the config's task type and the optimiser's parameters those
of the optimiser it names: a weight of another task or a parameter of another optimiser is
an error that says which one it belongs to.

The defaults keep Table I's metric, graph and cost parameters and add OCL's search
(``docs/design.md``, "Search"); ``preset: paper`` restores the paper's Table I search exactly.
The goal set's level ``alpha`` is the task's (the scene's ``task.goal_alpha``), not a planner
parameter.

Units (``docs/design.md``): the reach task's goal cost is ``||r_GO||²`` in **cm²** plus
``w_φ φ²`` with φ in **degrees**, so ``alpha = 10`` means "within about 3 cm and 15°" and
``beta = 50`` is exceeded by a single static collision (``v_c = 200``) or topple
(``v_y = 200``). The disturbance cost is in **m²** per step, as in the paper.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ocl import optimizers, tasks
from ocl.errors import ConfigError
from ocl.fields import Params, read_data_file
from ocl.params import (
    ExecutionParams,
    GraphParams,
    MetricParams,
    MetricStateConfig,
    RobustParams,
    SearchParams,
    TaskWeights,
)

if TYPE_CHECKING:
    from ocl.scene import Scene
    from ocl.tasks.base import Task

CONCERNS: dict[str, type[Params]] = {
    "graph": GraphParams, "metrics": MetricParams, "metric_state": MetricStateConfig,
    "search": SearchParams, "robust": RobustParams, "execution": ExecutionParams}
"""The planner's own concerns (besides the task's weights and the optimiser's parameters),
by attribute name."""
_OWNER = {flat: concern for concern, cls in CONCERNS.items() for flat in cls.flat()}
_TOP = ("preset", "seed")
"""Parameters of the config itself: the preset it starts from and the seed of its draws."""


def task_weights_type(task: str) -> type[TaskWeights]:
    """The weights declared by task type ``task``."""
    weights: type[TaskWeights] = tasks.task_type(task).weights
    return weights


def optimizer_params_type(name: str) -> type[Params]:
    """The parameters declared by optimiser ``name``."""
    params: type[Params] = optimizers.optimizer_type(name).params_type
    return params


def _elsewhere(key: str, optimizer: str) -> str | None:
    """The other registered optimisers that have parameter ``key`` (for the error)."""
    owners = []
    for name in optimizers.available_optimizers():
        if name == optimizer:
            continue
        try:
            if key in optimizer_params_type(name).flat():
                owners.append(name)
        except ConfigError:  # a registered optimiser that cannot load says so when chosen
            continue
    return ", ".join(owners) or None


# ---------------------------------------------------------------------------- the config


@dataclass(frozen=True, init=False)
class PlannerConfig:
    """Every parameter of the planner, the robustness graph and the executor, by concern.

    Build it from flat names, ``PlannerConfig(n_c=8, v_d=500)`` (the defaults of task type
    ``task`` for the rest, ``reach`` unless given), or from sources (:meth:`for_scene`,
    :func:`resolve_config`). Read a concern (``config.search.s``) or a flat name
    (``config.s``); :meth:`replace` takes flat names. ``task`` holds the task type's
    weights, ``optimizer_params`` the optimiser's (``config.search.optimizer`` names it);
    ``seed`` seeds every random draw of a planning call; ``preset`` is the base the other
    values override (:data:`PRESETS`).
    """

    graph: GraphParams
    metrics: MetricParams
    metric_state: MetricStateConfig
    search: SearchParams
    robust: RobustParams
    execution: ExecutionParams
    task: TaskWeights
    optimizer_params: Params
    task_type: str
    preset: str
    seed: int

    def __init__(self, *, task: str | TaskWeights = "reach", preset: str = "default",
                 seed: int = 0, task_type: str | None = None,
                 optimizer_params: Params | None = None, **values: Any) -> None:
        if isinstance(task, TaskWeights):
            weights, task_type = task, task_type or _task_name(type(task))
        else:
            task_type = task
            weights = task_weights_type(task)()
        _check_top("preset", preset, "value")
        _check_top("seed", seed, "value")
        parts: dict[str, Any] = {}
        by_concern: dict[str, dict[str, Any]] = {c: {} for c in CONCERNS}
        for key, v in values.items():
            if key in CONCERNS:
                parts[key] = v
            elif key in _OWNER:
                concern = _OWNER[key]
                by_concern[concern][CONCERNS[concern].flat()[key]] = v
        for concern, cls in CONCERNS.items():
            base = parts.get(concern, cls())
            value = dataclasses.replace(base, **by_concern[concern]) if by_concern[concern] \
                else base
            object.__setattr__(self, concern, value)
        optimizer = self.search.optimizer
        own = optimizer_params_type(optimizer)
        if optimizer_params is not None and not isinstance(optimizer_params, own):
            optimizer_params = None  # another optimiser's: this one starts from its defaults
        task_values: dict[str, Any] = {}
        optimizer_values: dict[str, Any] = {}
        for key, v in values.items():
            if key in CONCERNS or key in _OWNER:
                continue
            if key in type(weights).flat():
                task_values[type(weights).flat()[key]] = v
            elif key in own.flat():
                optimizer_values[own.flat()[key]] = v
            else:
                raise ConfigError(_unknown(key, "value", type(weights), optimizer))
        object.__setattr__(self, "task", dataclasses.replace(weights, **task_values)
                           if task_values else weights)
        base_params = optimizer_params if optimizer_params is not None else own()
        object.__setattr__(self, "optimizer_params",
                           dataclasses.replace(base_params, **optimizer_values)  # type: ignore[type-var]
                           if optimizer_values else base_params)
        object.__setattr__(self, "task_type", task_type)
        object.__setattr__(self, "preset", preset)
        object.__setattr__(self, "seed", seed)

    def _parts(self) -> Iterator[Params]:
        for concern in CONCERNS:
            yield getattr(self, concern)
        yield self.task
        yield self.optimizer_params

    def __getattr__(self, name: str) -> Any:
        # Only called for names that are not attributes: the concerns' flat names.
        if name.startswith("__"):
            raise AttributeError(name)
        for part in self._parts():
            flat = part.flat()
            if name in flat:
                return getattr(part, flat[name])
        raise AttributeError(f"PlannerConfig has no parameter {name!r}")

    @property
    def sto_samples(self) -> int:
        return self.search.sto_samples

    @property
    def sto_iterations(self) -> int:
        return self.search.sto_iterations

    def replace(self, **changes: Any) -> PlannerConfig:
        """The same config with flat-named parameters (or whole concerns) changed; naming
        another optimiser starts its parameters from their defaults."""
        kw: dict[str, Any] = {c: getattr(self, c) for c in CONCERNS}
        kw.update(task=self.task, task_type=self.task_type, preset=self.preset, seed=self.seed,
                  optimizer_params=self.optimizer_params)
        if isinstance(changes.get("task"), str):
            kw["task_type"] = None
        kw.update(changes)
        return PlannerConfig(**kw)

    def to_dict(self) -> dict[str, Any]:
        """Every parameter by its flat name (the config file's form)."""
        d: dict[str, Any] = {}
        for part in self._parts():
            d.update(part.values())
        d["preset"], d["seed"] = self.preset, self.seed
        if d["sampling_std"] is not None:
            d["sampling_std"] = list(d["sampling_std"])
        combine = d["combine"]
        if not isinstance(combine, str):
            d["combine"] = combine.spec
        return d

    def task_of(self, scene: Scene) -> Task:
        """The task of ``scene`` with this config's weights (they must be its type's)."""
        if self.task_type != scene.task.type:
            raise ConfigError(f"scene {scene.name!r} is a {scene.task.type!r} task, but the "
                              f"planner config was made for {self.task_type!r} (build it "
                              f"with PlannerConfig.for_scene)")
        return tasks.task_of(scene, self.task)

    @classmethod
    def from_preset(cls, name: str = "default", task: str = "reach",
                    **changes: Any) -> PlannerConfig:
        """The preset's values (``default``: the defaults; ``paper``: the paper's Table I
        search, see :data:`PRESETS`) for task type ``task``, with ``changes`` on top. A preset
        value of a weight the task does not have is left out."""
        _check_top("preset", name, "preset")
        own = task_weights_type(task).flat()
        optimizer = changes.get("optimizer", PRESETS[name].get("optimizer",
                                                               optimizers.DEFAULT))
        mine = optimizer_params_type(optimizer).flat() if isinstance(optimizer, str) else {}
        base = {k: v for k, v in PRESETS[name].items() if k in _OWNER or k in own or k in mine}
        return cls(task=task, preset=name, **{**base, **changes})

    @classmethod
    def for_scene(cls, scene: Scene) -> PlannerConfig:
        """The defaults with the scene's own ``planner:`` section on top (what the CLI and
        the experiment runner use when nothing else is given)."""
        return resolve_config(scene.planner_overrides(), scene_source=scene.source or scene.name,
                              task=scene.task.type)

    @classmethod
    def from_sources(cls, *layers: tuple[str, Mapping[str, Any]],
                     task: str = "reach") -> PlannerConfig:
        """Defaults, overridden by each ``(source name, mapping)`` layer in turn. A
        ``preset`` named by any layer (the last one wins) replaces the defaults underneath
        every layer: values set explicitly anywhere still override it. The optimiser named
        last (or the preset's) decides whose parameters the layers may set."""
        weights = task_weights_type(task)
        values: dict[str, Any] = {}
        for source, mapping in layers:
            for key in ("preset", "optimizer"):
                if key in mapping:
                    values[key] = _parse(key, mapping[key], source, weights, None)
        preset = values.get("preset", "default")
        optimizer = values.get("optimizer", PRESETS[preset].get("optimizer",
                                                                 optimizers.DEFAULT))
        for source, mapping in layers:
            for key, raw in mapping.items():
                if key not in ("preset", "optimizer"):
                    values[key] = _parse(key, raw, source, weights, optimizer)
        return cls.from_preset(values.pop("preset", "default"), task, **values)


def _task_name(weights: type[TaskWeights]) -> str:
    name: str = getattr(weights, "task", "") or ""
    if not name:
        raise ConfigError(f"{weights.__name__} names no task type (its 'task' class variable)")
    return name


PRESETS: dict[str, dict[str, Any]] = {
    "default": {},
    # The paper's search (Alg. 2, Table I), exactly as OCL ran it before the default preset
    # existed: one candidate, the paper's STO update, ranking on the objective alone, stop at
    # the first feasible (and robust) plan, no STO stage before RobustSTO.
    "paper": {"s": 4, "i_max": 10, "sto_s": None, "sto_i_max": None, "sto_stage": False,
              "acceptance": "cost", "goal_margin": 1.0, "optimizer": "paper", "detours": 0,
              "robust_sampling_ratio": 1.0, "v_p": 0.0, "topple_margin": 1.0, "v_r": 0.0,
              "mpc_patience": 0, "racing": False, "ocl_fallback": False, "portfolio": "",
              "extend_horizon": 1.0, "sleep": "off"},
}
"""Named bases for a config: ``default`` (the declared defaults) and ``paper``."""

MOVED: dict[str, str] = {
    "alpha": "the goal set's level is the task's now: set goal_alpha in the scene's task "
             "section (task: {goal_alpha: ...})",
}
"""Former planner parameters, and where they went (one line for a config that names one)."""


def _check_top(name: str, v: Any, source: str) -> None:
    if name == "preset" and (not isinstance(v, str) or v not in PRESETS):
        raise ConfigError(f"{source}: planner parameter preset: expected one of "
                          f"{', '.join(PRESETS)}, got {v!r}")
    if name == "seed" and (isinstance(v, bool) or not isinstance(v, int)
                           or not 0 <= v <= 2**63 - 1):
        raise ConfigError(f"{source}: planner parameter seed: expected an integer in "
                          f"[0, {2**63 - 1}], got {v!r}")


def _fields(weights: type[TaskWeights], optimizer: str | None
            ) -> dict[str, tuple[type[Params], dataclasses.Field]]:
    """Every flat name in force, its concern and its declaring field."""
    out: dict[str, tuple[type[Params], dataclasses.Field]] = {}
    classes: list[type[Params]] = [*CONCERNS.values(), weights]
    if optimizer is not None:
        classes.append(optimizer_params_type(optimizer))
    for cls in classes:
        for name, f in cls.declared().items():
            out[name] = (cls, f)
    return out


def parameter_names(task: str = "reach", optimizer: str = optimizers.DEFAULT) -> list[str]:
    """Every parameter's flat name for task type ``task`` and optimiser ``optimizer``."""
    return [*_fields(task_weights_type(task), optimizer), *_TOP]


def _unknown(key: Any, source: str, weights: type[TaskWeights], optimizer: str | None) -> str:
    if isinstance(key, str) and key in MOVED:
        return f"{source}: planner parameter {key}: {MOVED[key]}"
    if isinstance(key, str) and optimizer is not None and (other := _elsewhere(key, optimizer)):
        return (f"{source}: planner parameter {key} belongs to optimizer {other}, but the "
                f"optimizer is {optimizer!r} (set optimizer={other.split(', ')[0]} with it)")
    names = [*_fields(weights, optimizer), *_TOP]
    close = [k for k in names if k.startswith(str(key)[:2])]
    hint = f" (did you mean {', '.join(close)}?)" if close else ""
    task = getattr(weights, "task", "")
    return (f"{source}: unknown planner parameter {key!r}{hint}; valid"
            f"{f' for task {task!r}' if task else ''}: {', '.join(names)}")


def _parse(key: Any, raw: Any, source: str, weights: type[TaskWeights],
           optimizer: str | None) -> Any:
    """Turn a raw value (from YAML or a ``name=value`` string) into the field's type."""
    if key in _TOP:
        value = raw
        if isinstance(raw, str) and key == "seed":
            value = _top_value(key, raw, source)
        _check_top(key, value, source)
        return value
    fields = _fields(weights, optimizer)
    if not isinstance(key, str) or key not in fields:
        raise ConfigError(_unknown(key, source, weights, optimizer))
    cls, _ = fields[key]
    return cls.parse(key, raw, source)


def _top_value(key: str, raw: str, source: str) -> Any:
    import yaml

    try:
        return yaml.safe_load(raw)
    except (yaml.YAMLError, RecursionError, ValueError):
        raise ConfigError(f"{source}: planner parameter {key}: cannot parse "
                          f"{raw[:60]!r}") from None


def parse_assignments(items: list[str] | None, source: str = "--set") -> dict[str, Any]:
    """``["n_c=8", "combine=mean"]`` -> ``{"n_c": "8", "combine": "mean"}`` (raw strings)."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"{source} {item!r}: expected NAME=VALUE")
        if not value.strip():
            raise ConfigError(f"{source} {item!r}: no value after '='; expected NAME=VALUE "
                              f"(leave out --set {key.strip()} for its default)")
        out[key.strip()] = value.strip()
    return out


def load_config_file(path: str | Path) -> dict[str, Any]:
    """A YAML/JSON mapping of planner parameters (a top-level ``planner:`` key is allowed)."""
    p = Path(path)
    data = read_data_file(p, "config file", ConfigError)
    if isinstance(data, Mapping) and set(data) == {"planner"}:
        data = data["planner"]
    if not isinstance(data, Mapping):
        raise ConfigError(f"{p}: expected a mapping of planner parameters")
    return dict(data)


def resolve_config(scene_overrides: Mapping[str, Any], config_file: str | Path | None = None,
                   assignments: list[str] | None = None, *, scene_source: str = "scene",
                   task: str = "reach", **explicit: Any) -> PlannerConfig:
    """Defaults (of task type ``task``) < scene ``planner:`` < config file < ``--set`` <
    explicit keyword values."""
    layers: list[tuple[str, Mapping[str, Any]]] = [(f"{scene_source}: planner", scene_overrides)]
    if config_file is not None:
        layers.append((str(config_file), load_config_file(config_file)))
    layers.append(("--set", parse_assignments(assignments)))
    layers.append(("command line", {k: v for k, v in explicit.items() if v is not None}))
    return PlannerConfig.from_sources(*layers, task=task)

