"""Planner and executor parameters: one frozen value, its defaults, and the ``paper`` preset.

The defaults keep Table I's metric, graph and cost parameters and add OCL's search
(``docs/design.md``, "Search"); ``preset: paper`` restores the paper's Table I search exactly.
Every parameter can be set, in increasing priority, in the scene file's ``planner:``
section, in a config file (YAML/JSON mapping), and on the command line
(``--set name=value``; ``--preset`` names the base). Invalid names or values raise
:class:`~ocl.errors.ConfigError` naming the parameter, where it came from and what is valid.

Units (docs/design.md): the goal cost is ``||r_GO||²`` in **cm²** plus ``w_φ φ²`` with φ in
**degrees**, so Table I's ``alpha = 10`` means "within about 3 cm and 15°" and
``beta = 50`` is exceeded by a single static collision (``v_c = 200``) or topple
(``v_y = 200``). The disturbance cost is in **m²** per step, as in the paper.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from ocl.errors import ConfigError

if TYPE_CHECKING:
    from ocl.scene import Scene


@dataclass(frozen=True)
class PlannerConfig:
    """All parameters of STO/RobustSTO, the robustness graph and the executor.

    Robustness graph: ``c_ro``, ``c_nr``; ``threshold`` τ on ``E^r_e`` (1.2, not the paper's
    strict "< 1", which round-off decides in free space: see :mod:`ocl.planning.graph`).
    Divergence metrics: ``n_c`` = N_c perturbed initial states per world, ``n_w`` = N_w
    randomised worlds, ``combine`` how worlds are combined (``worst`` — the paper's max —,
    ``mean``, ``cvar:A``), ``world_nominal`` what world ``j``'s samples are compared with
    (``per_world``: the nominal controls rolled out from the observed state in world ``j``,
    ``x̄^j``, the default; ``shared``: the nominal model's trajectory ``x̄`` for
    every world, the paper's cost count ``S (1 + N_c (N_w + 1))``), ``metric_mode``
    (``active``/``all`` objects),
    ``active_threshold`` (m), ``metric_joints``, ``metric_orientation_scale`` (m per rad).
    Planning: ``alpha``, ``beta`` (feasibility: ``L_N <= alpha`` and ``J < beta``), ``s`` =
    S samples per RobustSTO iteration, ``i_max`` = its I_max (10, as Table I), ``sto_s`` and
    ``sto_i_max`` the same for every STO search (OL's and CC's plans, RobustSTO's STO
    stage; null: ``s`` and ``i_max``, as in the paper), ``sto_stage`` (RobustSTO first runs
    STO; its ``s`` best distinct plans start the robust search), ``acceptance``
    (``feasible_first``: feasible plans within ``goal_margin · alpha`` rank first, then
    other feasible plans, then the rest, each by the objective; ``cost``: the objective
    alone, the paper), ``goal_margin`` (a search stops only once its plan is feasible with
    ``L_N <= goal_margin · alpha``), ``optimizer`` (``greedy``: sample around the best plan,
    keep a better sample, the paper's; ``cem``: move a sampling mean toward the ``elites``
    best with smoothing ``cem_smoothing`` and adapt the noise to their spread, never below
    ``noise_floor`` of ν), ``noise_decay`` (greedy: ν shrinks by this factor per iteration),
    ``detours`` and ``detour_scale`` (the first batch adds, per joint and sign, ``detours``
    swings out and back of up to ``detour_scale`` × the velocity bound),
    ``robust_sampling_ratio``
    (RobustSTO's ν as a share of STO's), ``v_p`` (weight of non-target objects inside the
    gripper's pre-grasp region at the end, added to the objective the search ranks by; ``J``
    and feasibility stay the paper's), ``topple_margin`` (the planner counts an object as
    toppled once it tilts past this share of the task's ``topple_angle``: a safety margin
    for the execution world, 1 in the paper), ``v_r`` (RobustSTO and CP: weight of the
    topple risk, the share of a sample's metric rollouts in which an object topples or
    drops, added to ``J_R``; 0 in the paper), ``preset`` (the base the other values override:
    ``default`` or ``paper``; :data:`PRESETS`). ``sampling_scale`` sets the
    sampling standard deviation ν of every joint to this fraction of its velocity bound
    (``sampling_std``, if given, sets ν per joint instead), weights ``v_e, v_m, v_j`` of
    ``J_R`` and ``v_a, v_c, v_d, v_y, w_phi, v_f`` of ``J``.
    ``v_f = 1``: Table I lists it without a value; with 1, a goal cost at the edge of the
    terminal set (``alpha = 10``) uses a fifth of the feasibility budget ``beta = 50``,
    leaving the rest to the running costs, and one collision or topple exceeds it alone.
    Execution: ``mpc_iterations`` (STO iterations per MPC step), ``mpc_patience`` (an MPC
    re-plan, CC's or OCL's, also stops after this many iterations in a row without a better
    plan; 0: never), ``cc_step_budget``
    (most CC actions, as a multiple of N), ``ocl_recovery`` (OCL runs an infeasible plan's
    end with MPC and continues with CC's MPC within the same budget if the goal does not
    hold; see :mod:`ocl.execution.executor`), ``obs_position_noise`` (m) and
    ``obs_yaw_noise`` (rad), the executor's observation noise (uniform, per object).
    ``seed`` seeds every random draw of a planning call.
    """

    c_ro: float = 1.0
    c_nr: float = 1000.0
    threshold: float = 1.2
    n_c: int = 4
    n_w: int = 4
    combine: str = "worst"
    world_nominal: str = "per_world"
    metric_mode: str = "active"
    active_threshold: float = 1e-3
    metric_joints: bool = False
    metric_orientation_scale: float | None = None
    alpha: float = 10.0
    beta: float = 50.0
    s: int = 4
    i_max: int = 10
    sampling_scale: float = 0.25
    preset: str = "default"
    sto_s: int | None = 16
    sto_i_max: int | None = 30
    sto_stage: bool = True
    acceptance: str = "feasible_first"
    goal_margin: float = 0.5
    optimizer: str = "greedy"
    elites: int = 4
    cem_smoothing: float = 0.7
    noise_floor: float = 0.2
    noise_decay: float = 1.0
    detours: int = 1
    detour_scale: float = 0.5
    robust_sampling_ratio: float = 0.5
    v_p: float = 20.0
    topple_margin: float = 0.5
    v_r: float = 50.0
    sampling_std: tuple[float, ...] | None = None
    v_e: float = 2.0
    v_m: float = 0.5
    v_j: float = 1.0
    v_a: float = 0.001
    v_c: float = 200.0
    v_d: float = 1000.0
    v_y: float = 200.0
    w_phi: float = 0.019
    v_f: float = 1.0
    mpc_iterations: int = 10
    mpc_patience: int = 0
    ocl_recovery: bool = True
    cc_step_budget: float = 2.0
    obs_position_noise: float = 0.003
    obs_yaw_noise: float = 0.03
    seed: int = 0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _check_value(f.name, getattr(self, f.name), "value")
        if self.c_ro >= self.c_nr:
            raise ConfigError(f"c_ro must be smaller than c_nr, got c_ro={self.c_ro}, "
                              f"c_nr={self.c_nr}")
        from ocl.planning.risk import get_combination

        get_combination(self.combine)

    @property
    def sto_samples(self) -> int:
        """S of every STO search (``sto_s``, or ``s`` when that is null)."""
        return self.s if self.sto_s is None else self.sto_s

    @property
    def sto_iterations(self) -> int:
        """I_max of every STO search (``sto_i_max``, or ``i_max`` when that is null)."""
        return self.i_max if self.sto_i_max is None else self.sto_i_max

    def replace(self, **changes: Any) -> PlannerConfig:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        if d["sampling_std"] is not None:
            d["sampling_std"] = list(d["sampling_std"])
        return d

    @classmethod
    def from_preset(cls, name: str = "default", **changes: Any) -> PlannerConfig:
        """The preset's values (``default``: the defaults; ``paper``: the paper's Table I
        search, see :data:`PRESETS`), with ``changes`` on top."""
        _check_value("preset", name, "preset")
        return cls(**{**PRESETS[name], "preset": name, **changes})

    @classmethod
    def for_scene(cls, scene: Scene) -> PlannerConfig:
        """The defaults with the scene's own ``planner:`` section on top (what the CLI and
        the experiment runner use when nothing else is given)."""
        return resolve_config(scene.planner_overrides(), scene_source=scene.source or scene.name)

    @classmethod
    def from_sources(cls, *layers: tuple[str, Mapping[str, Any]]) -> PlannerConfig:
        """Defaults, overridden by each ``(source name, mapping)`` layer in turn. A
        ``preset`` named by any layer (the last one wins) replaces the defaults underneath
        every layer: values set explicitly anywhere still override it."""
        values: dict[str, Any] = {}
        for source, mapping in layers:
            for key, raw in mapping.items():
                values[key] = _parse(key, raw, source)
        return cls.from_preset(values.pop("preset", "default"), **values)


PRESETS: dict[str, dict[str, Any]] = {
    "default": {},
    # The paper's search (Alg. 2, Table I), exactly as OCL ran it before the default preset
    # existed: one candidate, greedy acceptance on the objective alone, stop at the first
    # feasible (and robust) plan, no STO stage before RobustSTO.
    "paper": {"s": 4, "i_max": 10, "sto_s": None, "sto_i_max": None, "sto_stage": False,
              "acceptance": "cost", "goal_margin": 1.0, "optimizer": "greedy", "elites": 1,
              "noise_decay": 1.0, "detours": 0,
              "robust_sampling_ratio": 1.0, "v_p": 0.0, "topple_margin": 1.0, "v_r": 0.0,
              "mpc_patience": 0},
}
"""Named bases for a config: ``default`` (the dataclass defaults) and ``paper``."""

_POSITIVE = {"c_ro", "c_nr", "threshold", "alpha", "beta", "sampling_scale", "cc_step_budget",
             "active_threshold", "detour_scale", "robust_sampling_ratio"}
_FRACTIONS = {"goal_margin", "cem_smoothing", "noise_decay", "topple_margin"}  # in (0, 1]
_NONNEG = {"v_e", "v_m", "v_j", "v_a", "v_c", "v_d", "v_y", "w_phi", "v_f",
           "obs_position_noise", "obs_yaw_noise", "v_p", "v_r", "noise_floor"}
_COUNTS = {"n_c": 1, "n_w": 0, "s": 1, "i_max": 0, "mpc_iterations": 1, "seed": 0,
           "elites": 1, "detours": 0, "mpc_patience": 0}
_OPTIONAL_COUNTS = {"sto_s": 1, "sto_i_max": 0}  # None: the same as s / i_max
# Largest values (counts, and numbers that multiply the work of a plan); the total work of
# a command is estimated and refused up front when far too large (ocl.execution.budget).
_MAXIMA = {"n_c": 256, "n_w": 64, "s": 4096, "i_max": 10_000, "mpc_iterations": 10_000,
           "elites": 4096, "detours": 64, "mpc_patience": 10_000, "sto_s": 4096,
           "sto_i_max": 10_000,
           "seed": 2**63 - 1, "cc_step_budget": 100.0, "c_ro": 1e12, "c_nr": 1e12,
           "threshold": 1e6, "alpha": 1e12, "beta": 1e12, "sampling_scale": 10.0,
           "active_threshold": 10.0, "detour_scale": 10.0, "robust_sampling_ratio": 1.0,
           "obs_position_noise": 0.1, "obs_yaw_noise": math.pi}
_CHOICES = {"metric_mode": ("active", "all"), "world_nominal": ("per_world", "shared"),
            "acceptance": ("cost", "feasible_first"), "optimizer": ("greedy", "cem"),
            "preset": ("default", "paper")}
_BOOLS = {"metric_joints", "ocl_recovery", "sto_stage"}
_FIELDS = {f.name: f for f in dataclasses.fields(PlannerConfig)}


def _check_value(name: str, v: Any, source: str) -> None:
    def bad(expected: str) -> ConfigError:
        return ConfigError(f"{source}: planner parameter {name}: expected {expected}, "
                           f"got {v!r}")

    top = _MAXIMA.get(name)
    if name in _COUNTS:
        if isinstance(v, bool) or not isinstance(v, int) or v < _COUNTS[name] \
                or (top is not None and v > top):
            raise bad(f"an integer in [{_COUNTS[name]}, {top}]")
    elif name in _OPTIONAL_COUNTS:
        if v is not None and (isinstance(v, bool) or not isinstance(v, int)
                              or not _OPTIONAL_COUNTS[name] <= v <= _MAXIMA[name]):
            raise bad(f"an integer in [{_OPTIONAL_COUNTS[name]}, {_MAXIMA[name]}] or null")
    elif name in _FRACTIONS:
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0 < v <= 1:
            raise bad("a number in (0, 1]")
    elif name in _POSITIVE or name in _NONNEG:
        if isinstance(v, bool) or not isinstance(v, int | float) or not -math.inf < v < math.inf:
            raise bad("a finite number")
        if name in _POSITIVE and v <= 0:
            raise bad("a positive number" if top is None else f"a number in (0, {top:g}]")
        if v < 0:
            raise bad("a non-negative number" if top is None else f"a number in [0, {top:g}]")
        if top is not None and v > top:
            raise bad(f"a number in {'(0' if name in _POSITIVE else '[0'}, {top:g}]")
    elif name in _CHOICES:
        if v not in _CHOICES[name]:
            raise bad(f"one of {', '.join(_CHOICES[name])}")
    elif name in _BOOLS:
        if not isinstance(v, bool):
            raise bad("true or false")
    elif name == "metric_orientation_scale":
        if v is not None and (isinstance(v, bool) or not isinstance(v, int | float)
                              or not 0 < v < math.inf):
            raise bad("a positive finite number or null")
    elif name == "sampling_std":
        if v is not None and (not isinstance(v, tuple) or not v or any(
                isinstance(x, bool) or not isinstance(x, int | float) or not 0 < x < math.inf
                for x in v)):
            raise bad("a list of positive finite numbers, one per joint, or null")
    elif name == "combine" and not isinstance(v, str):
        raise bad("'worst', 'mean' or 'cvar:A'")


def _parse(key: str, raw: Any, source: str) -> Any:
    """Turn a raw value (from YAML or a ``name=value`` string) into the field's type."""
    if not isinstance(key, str) or key not in _FIELDS:
        close = [k for k in _FIELDS if k.startswith(str(key)[:2])]
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise ConfigError(f"{source}: unknown planner parameter {key!r}{hint}; valid: "
                          f"{', '.join(_FIELDS)}")
    if isinstance(raw, str) and key != "combine" and key not in _CHOICES:
        try:
            raw = yaml.safe_load(raw)
        except (yaml.YAMLError, RecursionError, ValueError):
            raise ConfigError(f"{source}: planner parameter {key}: cannot parse "
                              f"{raw[:60]!r}") from None
    if key == "sampling_std" and isinstance(raw, list):
        raw = tuple(raw)
    if key in _POSITIVE | _NONNEG | _FRACTIONS and isinstance(raw, int) \
            and not isinstance(raw, bool) and abs(raw) < 2**1023:
        raw = float(raw)
    _check_value(key, raw, source)
    return raw


def parse_assignments(items: list[str] | None, source: str = "--set") -> dict[str, Any]:
    """``["n_c=8", "combine=mean"]`` -> ``{"n_c": "8", "combine": "mean"}`` (raw strings)."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"{source} {item!r}: expected NAME=VALUE")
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
                   **explicit: Any) -> PlannerConfig:
    """Defaults < scene ``planner:`` < config file < ``--set`` < explicit keyword values."""
    layers: list[tuple[str, Mapping[str, Any]]] = [(f"{scene_source}: planner", scene_overrides)]
    if config_file is not None:
        layers.append((str(config_file), load_config_file(config_file)))
    layers.append(("--set", parse_assignments(assignments)))
    layers.append(("command line", {k: v for k, v in explicit.items() if v is not None}))
    return PlannerConfig.from_sources(*layers)
