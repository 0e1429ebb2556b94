"""Planner and executor parameters: small frozen values by concern, one flat set of names.

:class:`PlannerConfig` gathers one value per concern: the robustness graph
(:class:`GraphParams`), the divergence metrics (:class:`MetricParams`) and their metric state
(:class:`MetricStateConfig`), the search (:class:`SearchParams`), the robust objective
``J_R`` (:class:`RobustParams`), the executor (:class:`ExecutionParams`), and the task's own
cost weights (a :class:`TaskWeights` declared by the task type, e.g.
:class:`ocl.tasks.clutter.ClutterWeights`). Every parameter has one flat name, unique across
concerns (``n_c``, ``v_d``, ``mpc_iterations``, ...), and can be set by it, in increasing
priority, in the scene file's ``planner:`` section, in a config file (YAML/JSON mapping) and
on the command line (``--set name=value``; ``--preset`` names the base). Each field declares
its own range (:func:`count`, :func:`number`, ...), so validation is the field's, and an
invalid name or value raises :class:`~ocl.errors.ConfigError` naming the parameter, where it
came from and what is valid.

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

import contextlib
import dataclasses
import importlib
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Literal

import yaml

from ocl.errors import ConfigError

if TYPE_CHECKING:
    from ocl.scene import Scene

# ------------------------------------------------------------------------- declared fields


def _spec(default: Any, kind: str, **rule: Any) -> Any:
    factory = rule.pop("factory", None)
    meta = {"kind": kind, **rule}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


def count(default: int | None, lo: int, hi: int, *, optional: bool = False) -> Any:
    """An integer in ``[lo, hi]`` (``optional``: or null)."""
    return _spec(default, "count", lo=lo, hi=hi, optional=optional)


def number(default: float | None, *, positive: bool = False, hi: float | None = None,
           fraction: bool = False, optional: bool = False) -> Any:
    """A finite number: ``>= 0`` (``positive``: ``> 0``), at most ``hi``; ``fraction``: in
    ``(0, 1]``; ``optional``: a positive number or null."""
    return _spec(default, "number", positive=positive, hi=hi, fraction=fraction,
                 optional=optional)


def choice(default: str, options: tuple[str, ...]) -> Any:
    return _spec(default, "choice", options=options)


def flag(default: bool) -> Any:
    return _spec(default, "flag")


def _check(f: dataclasses.Field, v: Any, source: str) -> None:
    """Raise unless ``v`` is a valid value of field ``f`` (its declared rule)."""
    name = f.metadata.get("name", f.name)
    rule = f.metadata

    def bad(expected: str) -> ConfigError:
        return ConfigError(f"{source}: planner parameter {name}: expected {expected}, got {v!r}")

    kind = rule.get("kind")
    is_number = isinstance(v, int | float) and not isinstance(v, bool)
    if kind == "count":
        lo, hi = rule["lo"], rule["hi"]
        if v is None and rule["optional"]:
            return
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise bad(f"an integer in [{lo}, {hi}]" + (" or null" if rule["optional"] else ""))
    elif kind == "number":
        hi = rule["hi"]
        if rule["optional"]:
            if v is not None and (not is_number or not 0 < v < math.inf):
                raise bad("a positive finite number or null")
            return
        if rule["fraction"]:
            if not is_number or not 0 < v <= 1:
                raise bad("a number in (0, 1]")
            return
        if not is_number or not -math.inf < v < math.inf:
            raise bad("a finite number")
        low = "(0" if rule["positive"] else "[0"
        if (rule["positive"] and v <= 0) or v < 0 or (hi is not None and v > hi):
            if hi is None:
                raise bad("a positive number" if rule["positive"] else "a non-negative number")
            raise bad(f"a number in {low}, {hi:g}]")
    elif kind == "choice":
        if v not in rule["options"]:
            raise bad(f"one of {', '.join(rule['options'])}")
    elif kind == "flag":
        if not isinstance(v, bool):
            raise bad("true or false")
    elif kind == "std":
        if v is not None and (not isinstance(v, tuple) or not v or any(
                isinstance(x, bool) or not isinstance(x, int | float) or not 0 < x < math.inf
                for x in v)):
            raise bad("a list of positive finite numbers, one per joint, or null")
    elif kind == "combine":
        if not isinstance(v, str):
            raise bad("'worst', 'mean' or 'cvar:A'")
        from ocl.planning.risk import get_combination

        get_combination(v)


_FLAT: dict[type, dict[str, str]] = {}


class Params:
    """Base of the concern values: each field validated by its declared rule, one flat
    name per field (the field's own, or ``metadata["name"]``)."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            _check(f, getattr(self, f.name), "value")

    @classmethod
    def flat(cls) -> dict[str, str]:
        """``{flat name: field name}`` of this concern."""
        if cls not in _FLAT:
            _FLAT[cls] = {f.metadata.get("name", f.name): f.name
                          for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        return _FLAT[cls]

    def values(self) -> dict[str, Any]:
        """``{flat name: value}``."""
        return {flat: getattr(self, name) for flat, name in self.flat().items()}

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> Any:
        """Build from a mapping of field names; an unknown key is an error naming the valid
        ones."""
        if not isinstance(values, Mapping):
            raise ConfigError(f"{cls.__name__} needs a mapping, got {type(values).__name__}")
        valid = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
        unknown = sorted(str(k) for k in values if k not in valid)
        if unknown:
            raise ConfigError(f"unknown {cls.__name__} option(s) {', '.join(unknown)}; "
                              f"valid: {', '.join(valid)}")
        return cls(**values)


# -------------------------------------------------------------------------------- concerns


@dataclass(frozen=True)
class GraphParams(Params):
    """The robustness graph (paper Sec. IV): edge costs ``c_ro`` and ``c_nr`` and the
    threshold τ on ``E^r_e`` (1.2, not the paper's strict "< 1", which round-off decides in
    free space: ``docs/design.md``)."""

    c_ro: float = number(1.0, positive=True, hi=1e12)
    c_nr: float = number(1000.0, positive=True, hi=1e12)
    threshold: float = number(1.2, positive=True, hi=1e6)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.c_ro >= self.c_nr:
            raise ConfigError(f"c_ro must be smaller than c_nr, got c_ro={self.c_ro}, "
                              f"c_nr={self.c_nr}")


@dataclass(frozen=True)
class MetricParams(Params):
    """The divergence metrics (paper Sec. V): ``n_c`` = N_c perturbed initial states per
    world, ``n_w`` = N_w randomised worlds, ``combine`` how worlds are combined (``worst`` —
    the paper's max —, ``mean``, ``cvar:A``), ``world_nominal`` what world ``j``'s samples
    are compared with (``per_world``: the nominal controls rolled out from the observed state
    in world ``j``; ``shared``: the nominal model's trajectory for every world, the paper's
    cost count ``S (1 + N_c (N_w + 1))``)."""

    n_c: int = count(4, 1, 256)
    n_w: int = count(4, 0, 64)
    combine: str = _spec("worst", "combine")
    world_nominal: str = choice("per_world", ("per_world", "shared"))


@dataclass(frozen=True)
class MetricStateConfig(Params):
    """Which observation components the metrics compare (see
    :func:`ocl.planning.metrics.metric_states`): ``mode`` ``active`` (movable objects moving
    more than ``active_threshold`` m, default 1 mm) or ``all``; ``include_joints`` appends
    the robot's entries; ``orientation_scale`` ``L`` (m per rad) appends orientations. Flat
    names: ``metric_mode``, ``active_threshold``, ``metric_joints``,
    ``metric_orientation_scale``."""

    mode: Literal["active", "all"] = field(
        default="active", metadata={"kind": "choice", "options": ("active", "all"),
                                    "name": "metric_mode"})
    active_threshold: float = number(1e-3, positive=True, hi=10.0)
    include_joints: bool = field(default=False,
                                 metadata={"kind": "flag", "name": "metric_joints"})
    orientation_scale: float | None = field(
        default=None, metadata={"kind": "number", "optional": True, "positive": True,
                                "hi": None, "fraction": False,
                                "name": "metric_orientation_scale"})


@dataclass(frozen=True)
class SearchParams(Params):
    """The sampling search (Alg. 2 and OCL's default search, ``docs/design.md``).

    ``s`` = S samples per RobustSTO iteration, ``i_max`` = its I_max (10, as Table I);
    ``sto_s`` and ``sto_i_max`` the same for every STO search (OL's and CC's plans,
    RobustSTO's STO stage; null: ``s`` and ``i_max``, as in the paper); ``sto_stage``
    (RobustSTO first runs STO; its ``s`` best distinct plans start the robust search);
    ``acceptance`` (``feasible_first``: feasible plans within ``goal_margin · alpha`` rank
    first, then other feasible plans, then the rest, each by the objective; ``cost``: the
    objective alone, the paper); ``goal_margin`` (a search stops only once its plan is
    feasible with ``L_N <= goal_margin · alpha``); ``optimizer`` (``greedy``: sample around
    the best plan, keep a better sample, the paper's; ``cem``: move a sampling mean toward
    the ``elites`` best with smoothing ``cem_smoothing`` and adapt the noise to their spread,
    never below ``noise_floor`` of ν); ``noise_decay`` (greedy: ν shrinks by this factor per
    iteration); ``detours`` and ``detour_scale`` (the first batch adds, per joint and sign,
    ``detours`` swings out and back of up to ``detour_scale`` × the velocity bound);
    ``robust_sampling_ratio`` (RobustSTO's ν as a share of STO's); ``racing`` (a RobustSTO
    iteration rolls out each sample's nominal first, then its nominal model's perturbed
    starts, then the other worlds, and stops with a sample as soon as a lower bound of its
    ``J_R`` shows it cannot beat the plan it competes with: the same plans for a fraction
    of the physics; greedy search only); ``sampling_scale`` sets the sampling standard
    deviation ν of every joint to this fraction of its velocity bound (``sampling_std``, if
    given, sets ν per joint instead)."""

    s: int = count(4, 1, 4096)
    i_max: int = count(10, 0, 10_000)
    sampling_scale: float = number(0.25, positive=True, hi=10.0)
    sampling_std: tuple[float, ...] | None = _spec(None, "std")
    sto_s: int | None = count(16, 1, 4096, optional=True)
    sto_i_max: int | None = count(30, 0, 10_000, optional=True)
    sto_stage: bool = flag(True)
    acceptance: str = choice("feasible_first", ("cost", "feasible_first"))
    goal_margin: float = number(0.5, fraction=True)
    optimizer: str = choice("greedy", ("greedy", "cem"))
    elites: int = count(4, 1, 4096)
    cem_smoothing: float = number(0.7, fraction=True)
    noise_floor: float = number(0.2)
    noise_decay: float = number(1.0, fraction=True)
    detours: int = count(1, 0, 64)
    detour_scale: float = number(0.5, positive=True, hi=10.0)
    robust_sampling_ratio: float = number(0.5, positive=True, hi=1.0)
    racing: bool = flag(True)

    @property
    def sto_samples(self) -> int:
        """S of every STO search (``sto_s``, or ``s`` when that is null)."""
        return self.s if self.sto_s is None else self.sto_s

    @property
    def sto_iterations(self) -> int:
        """I_max of every STO search (``sto_i_max``, or ``i_max`` when that is null)."""
        return self.i_max if self.sto_i_max is None else self.sto_i_max


@dataclass(frozen=True)
class RobustParams(Params):
    """The robust objective ``J_R = v_e (E^r_e)² + v_m (E^r_m)² + v_j J + v_r r``, ``r`` the
    topple risk (RobustSTO and CP: the share of a sample's metric rollouts in which the task
    counts an object upset; 0 in the paper)."""

    v_e: float = number(2.0)
    v_m: float = number(0.5)
    v_j: float = number(1.0)
    v_r: float = number(50.0)


@dataclass(frozen=True)
class ExecutionParams(Params):
    """The executor: ``mpc_iterations`` (STO iterations per MPC step), ``mpc_patience`` (an
    MPC re-plan, CC's or OCL's, also stops after this many iterations in a row without a
    better plan; 0: never), ``cc_step_budget`` (most CC actions, as a multiple of N),
    ``ocl_recovery`` (OCL runs an infeasible plan's end with MPC and continues with CC's MPC
    within the same budget if the goal does not hold; see :mod:`ocl.execution.executor`),
    ``obs_position_noise`` (m) and ``obs_yaw_noise`` (rad), the observation noise (uniform,
    per object)."""

    mpc_iterations: int = count(10, 1, 10_000)
    mpc_patience: int = count(0, 0, 10_000)
    ocl_recovery: bool = flag(True)
    cc_step_budget: float = number(2.0, positive=True, hi=100.0)
    obs_position_noise: float = number(0.003, hi=0.1)
    obs_yaw_noise: float = number(0.03, hi=math.pi)


@dataclass(frozen=True)
class TaskWeights(Params):
    """Base of a task type's cost weights (declared in the task's module, e.g.
    :class:`ocl.tasks.reach.ReachWeights`; its class variable ``task`` names the task type);
    ``beta`` bounds a feasible plan's ``J``."""

    task: ClassVar[str] = ""
    beta: float = number(50.0, positive=True, hi=1e12)


CONCERNS: dict[str, type[Params]] = {
    "graph": GraphParams, "metrics": MetricParams, "metric_state": MetricStateConfig,
    "search": SearchParams, "robust": RobustParams, "execution": ExecutionParams}
"""The planner's own concerns (besides the task's weights), by attribute name."""
_OWNER = {flat: concern for concern, cls in CONCERNS.items() for flat in cls.flat()}
_TOP = ("preset", "seed")
"""Parameters of the config itself: the preset it starts from and the seed of its draws."""


def task_weights_type(task: str) -> type[TaskWeights]:
    """The weights declared by task type ``task`` (looked up by name in :mod:`ocl.tasks`,
    which builds on this module)."""
    weights: type[TaskWeights] = importlib.import_module("ocl.tasks").task_type(task).weights
    return weights


# ---------------------------------------------------------------------------- the config


@dataclass(frozen=True, init=False)
class PlannerConfig:
    """Every parameter of STO/RobustSTO, the robustness graph and the executor, by concern.

    Build it from flat names, ``PlannerConfig(n_c=8, v_d=500)`` (the defaults of task type
    ``task`` for the rest, ``reach`` unless given), or from sources (:meth:`for_scene`,
    :func:`resolve_config`). Read a concern (``config.search.s``) or a flat name
    (``config.s``); :meth:`replace` takes flat names. ``seed`` seeds every random draw of a
    planning call; ``preset`` is the base the other values override (:data:`PRESETS`).
    """

    graph: GraphParams
    metrics: MetricParams
    metric_state: MetricStateConfig
    search: SearchParams
    robust: RobustParams
    execution: ExecutionParams
    task: TaskWeights
    task_type: str
    preset: str
    seed: int

    def __init__(self, *, task: str | TaskWeights = "reach", preset: str = "default",
                 seed: int = 0, task_type: str | None = None, **values: Any) -> None:
        if isinstance(task, TaskWeights):
            weights, task_type = task, task_type or _task_name(type(task))
        else:
            task_type = task
            weights = task_weights_type(task)()
        _check_top("preset", preset, "value")
        _check_top("seed", seed, "value")
        parts: dict[str, Any] = {}
        by_concern: dict[str, dict[str, Any]] = {c: {} for c in CONCERNS}
        task_values: dict[str, Any] = {}
        for key, v in values.items():
            if key in CONCERNS:
                parts[key] = v
            elif key in _OWNER:
                concern = _OWNER[key]
                by_concern[concern][CONCERNS[concern].flat()[key]] = v
            elif key in type(weights).flat():
                task_values[type(weights).flat()[key]] = v
            else:
                raise ConfigError(_unknown(key, "value", type(weights)))
        for concern, cls in CONCERNS.items():
            base = parts.get(concern, cls())
            value = dataclasses.replace(base, **by_concern[concern]) if by_concern[concern] \
                else base
            object.__setattr__(self, concern, value)
        object.__setattr__(self, "task", dataclasses.replace(weights, **task_values)
                           if task_values else weights)
        object.__setattr__(self, "task_type", task_type)
        object.__setattr__(self, "preset", preset)
        object.__setattr__(self, "seed", seed)

    def _parts(self) -> Iterator[Params]:
        for concern in CONCERNS:
            yield getattr(self, concern)
        yield self.task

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
        """The same config with flat-named parameters (or whole concerns) changed."""
        kw: dict[str, Any] = {c: getattr(self, c) for c in CONCERNS}
        kw.update(task=self.task, task_type=self.task_type, preset=self.preset, seed=self.seed)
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
        return d

    @classmethod
    def from_preset(cls, name: str = "default", task: str = "reach",
                    **changes: Any) -> PlannerConfig:
        """The preset's values (``default``: the defaults; ``paper``: the paper's Table I
        search, see :data:`PRESETS`) for task type ``task``, with ``changes`` on top. A preset
        value of a weight the task does not have is left out."""
        _check_top("preset", name, "preset")
        own = task_weights_type(task).flat()
        base = {k: v for k, v in PRESETS[name].items() if k in _OWNER or k in own}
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
        every layer: values set explicitly anywhere still override it."""
        weights = task_weights_type(task)
        values: dict[str, Any] = {}
        for source, mapping in layers:
            for key, raw in mapping.items():
                values[key] = _parse(key, raw, source, weights)
        return cls.from_preset(values.pop("preset", "default"), task, **values)


def _task_name(weights: type[TaskWeights]) -> str:
    name: str = getattr(weights, "task", "") or ""
    if not name:
        raise ConfigError(f"{weights.__name__} names no task type (its 'task' class variable)")
    return name


PRESETS: dict[str, dict[str, Any]] = {
    "default": {},
    # The paper's search (Alg. 2, Table I), exactly as OCL ran it before the default preset
    # existed: one candidate, greedy acceptance on the objective alone, stop at the first
    # feasible (and robust) plan, no STO stage before RobustSTO.
    "paper": {"s": 4, "i_max": 10, "sto_s": None, "sto_i_max": None, "sto_stage": False,
              "acceptance": "cost", "goal_margin": 1.0, "optimizer": "greedy", "elites": 1,
              "noise_decay": 1.0, "detours": 0,
              "robust_sampling_ratio": 1.0, "v_p": 0.0, "topple_margin": 1.0, "v_r": 0.0,
              "mpc_patience": 0, "racing": False},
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


def _fields(weights: type[TaskWeights]) -> dict[str, dataclasses.Field]:
    """Every flat name and its declaring field."""
    out: dict[str, dataclasses.Field] = {}
    for cls in (*CONCERNS.values(), weights):
        flat = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        for name, attr in cls.flat().items():
            out[name] = flat[attr]
    return out


def parameter_names(task: str = "reach") -> list[str]:
    """Every parameter's flat name for task type ``task``."""
    return [*_fields(task_weights_type(task)), *_TOP]


def _unknown(key: Any, source: str, weights: type[TaskWeights]) -> str:
    if isinstance(key, str) and key in MOVED:
        return f"{source}: planner parameter {key}: {MOVED[key]}"
    names = [*_fields(weights), *_TOP]
    close = [k for k in names if k.startswith(str(key)[:2])]
    hint = f" (did you mean {', '.join(close)}?)" if close else ""
    task = getattr(weights, "task", "")
    return (f"{source}: unknown planner parameter {key!r}{hint}; valid"
            f"{f' for task {task!r}' if task else ''}: {', '.join(names)}")


def _parse(key: Any, raw: Any, source: str, weights: type[TaskWeights]) -> Any:
    """Turn a raw value (from YAML or a ``name=value`` string) into the field's type."""
    if key in _TOP:
        value = raw
        if isinstance(raw, str) and key == "seed":
            value = _yaml_value(key, raw, source)
        _check_top(key, value, source)
        return value
    fields = _fields(weights)
    if not isinstance(key, str) or key not in fields:
        raise ConfigError(_unknown(key, source, weights))
    f = fields[key]
    kind = f.metadata.get("kind")
    if isinstance(raw, str) and kind not in ("choice", "combine"):
        text, raw = raw, _yaml_value(key, raw, source)
        if kind == "number" and isinstance(raw, str):
            # YAML 1.1 reads "1e-9" (no dot) as a string: a number is meant.
            with contextlib.suppress(ValueError):
                raw = float(text)
    if kind == "std" and isinstance(raw, list):
        raw = tuple(raw)
    if kind == "number" and isinstance(raw, int) and not isinstance(raw, bool) \
            and abs(raw) < 2**1023:
        raw = float(raw)
    _check(f, raw, source)
    return raw


def _yaml_value(key: str, raw: str, source: str) -> Any:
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
    from ocl.scene import read_data_file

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

