"""The planner's parameters by concern: small frozen values with declared ranges.

Each concern is a :class:`~ocl.fields.Params` whose fields declare their rule
(:data:`ocl.fields.param`): the robustness graph (:class:`GraphParams`), the divergence
metrics (:class:`MetricParams`) and their metric state (:class:`MetricStateConfig`), the
search (:class:`SearchParams`), the robust objective ``J_R`` (:class:`RobustParams`), the
executor (:class:`ExecutionParams`), and the base of every task type's cost weights
(:class:`TaskWeights`). :mod:`ocl.config` composes them (with the task's weights and the
chosen optimiser's parameters) into one :class:`~ocl.config.PlannerConfig` and reads them
from files and the command line.

This module sits low (the metrics and the tasks read it), so it imports no task, robot,
engine or scene: the risk measure and the optimiser are checked against their registries,
which are leaves too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

from ocl import optimizers
from ocl.errors import ConfigError
from ocl.fields import Field, Params, param
from ocl.risk import WorldCombination, get_combination, risk_measures


def _risk_measure(v: Any, f: Field) -> Any:
    """A registered risk measure's spec (``worst``, ``cvar:0.25``) or an instance."""
    if isinstance(v, WorldCombination):
        return v
    if not isinstance(v, str):
        raise f.fail("a risk measure: 'worst', 'mean', 'cvar:A' or a registered name", v)
    try:
        get_combination(v)
    except ConfigError as e:  # the registry's message, said of this field
        raise f.fail(str(e)) from None
    return v


def _optimizer_names(v: Any, f: Field) -> str:
    """Registered optimisers' names, comma-separated; ``none`` (or nothing) for none."""
    if not isinstance(v, str):
        raise f.fail("optimiser names separated by commas (or none)", v)
    if v.strip().lower() == "none":
        return ""
    names = optimizers.available_optimizers()
    bad = [n for n in _split(v) if n not in names]
    if bad:
        raise f.fail(f"registered optimisers ({', '.join(names)}), separated by commas, "
                     "or none", v)
    return ",".join(_split(v))


def _split(text: str) -> list[str]:
    return [n.strip() for n in text.split(",") if n.strip()]


def _optimizer_name(v: Any, f: Field) -> str:
    names = optimizers.available_optimizers()
    if not isinstance(v, str) or v not in names:
        raise f.fail(f"a registered optimiser ({', '.join(names)})", v)
    return v


@dataclass(frozen=True)
class GraphParams(Params):
    """The robustness graph (paper Sec. IV): edge costs ``c_ro`` and ``c_nr`` and the
    threshold τ on ``E^r_e`` (1.2, not the paper's strict "< 1", which round-off decides in
    free space: ``docs/design.md``)."""

    c_ro: float = param.number(1.0, positive=True, hi=1e12)
    c_nr: float = param.number(1000.0, positive=True, hi=1e12)
    threshold: float = param.number(1.2, positive=True, hi=1e6)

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

    n_c: int = param.count(4, 1, 256)
    n_w: int = param.count(4, 0, 64)
    combine: str | WorldCombination = param.custom("worst", _risk_measure, text=True,
                                                   choices=risk_measures)
    world_nominal: str = param.choice("per_world", ("per_world", "shared"))


@dataclass(frozen=True)
class MetricStateConfig(Params):
    """Which observation components the metrics compare (see
    :func:`ocl.planning.metrics.metric_states`): ``mode`` ``active`` (movable objects moving
    more than ``active_threshold`` m, default 1 mm) or ``all``; ``include_joints`` appends
    the robot's entries; ``orientation_scale`` ``L`` (m per rad) appends orientations. Flat
    names: ``metric_mode``, ``active_threshold``, ``metric_joints``,
    ``metric_orientation_scale``."""

    mode: Literal["active", "all"] = param.choice("active", ("active", "all"),
                                                  name="metric_mode")
    active_threshold: float = param.number(1e-3, positive=True, hi=10.0)
    include_joints: bool = param.flag(False, name="metric_joints")
    orientation_scale: float | None = param.number(None, optional=True,
                                                   name="metric_orientation_scale")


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
    feasible with ``L_N <= goal_margin · alpha``); ``optimizer`` (the registered optimiser
    that proposes the samples, :mod:`ocl.optimizers`: ``greedy`` by default; its own
    parameters are a concern of their own, :attr:`ocl.config.PlannerConfig.optimizer`);
    ``portfolio`` (optimisers, comma-separated, that a first plan's STO search tries in
    turn, each from the same first batch, while its best plan is still infeasible; the best
    of them is kept; ``none``: no portfolio); ``extend_infeasible`` (a first plan's search
    whose best plan is still infeasible when its iterations run out goes on, up to this many
    times its iteration budget; 1: no extension; MPC re-plans never extend);
    ``extend_horizon`` (a first plan whose STO search, portfolio included, still ends
    infeasible searches again with the configured optimiser over a longer horizon,
    ``⌈N (1 + 0.4 k)⌉`` steps for k = 1, 2, ... up to ``extend_horizon × N``, until a plan
    is feasible; the best plan of them all is kept, whatever its length; at most 1: the
    scene's horizon only); ``detours`` and
    ``detour_scale`` (the first
    batch adds, per joint and sign,
    ``detours`` swings out and back of up to ``detour_scale`` × the velocity bound);
    ``robust_sampling_ratio`` (RobustSTO's ν as a share of STO's); ``racing`` (a RobustSTO
    iteration rolls out each sample's nominal first, then its nominal model's perturbed
    starts, then the other worlds, and stops with a sample as soon as a lower bound of its
    ``J_R`` shows it cannot beat the plan it competes with: the same plans for a fraction
    of the physics; wherever the optimiser exposes an incumbent); ``sleep`` (objects at rest
    sleep in the planning model while it plans, where the engine can:
    :meth:`ocl.backend.PhysicsBackend.set_sleep`, MuJoCo's island sleeping, a rollout still
    a function of its start and controls; ``first``: in first plans only, the episode's and
    OCL's fallback plan; ``all``: also in every MPC re-plan; ``off``: never);
    ``sampling_scale`` sets the sampling standard deviation ν of every joint to this
    fraction of its velocity bound (``sampling_std``, if given, sets ν per joint instead)."""

    s: int = param.count(4, 1, 4096)
    i_max: int = param.count(10, 0, 10_000)
    sampling_scale: float = param.number(0.25, positive=True, hi=10.0)
    sampling_std: tuple[float, ...] | None = param.numbers(None)
    sto_s: int | None = param.count(16, 1, 4096, optional=True)
    sto_i_max: int | None = param.count(30, 0, 10_000, optional=True)
    sto_stage: bool = param.flag(True)
    acceptance: str = param.choice("feasible_first", ("cost", "feasible_first"))
    goal_margin: float = param.number(0.5, fraction=True)
    optimizer: str = param.custom("greedy", _optimizer_name, text=True,
                                  choices=optimizers.available_optimizers)
    portfolio: str = param.custom("mppi", _optimizer_names, text=True)
    extend_infeasible: float = param.number(1.0, positive=True, hi=100.0)
    extend_horizon: float = param.number(1.8, positive=True, hi=10.0)
    detours: int = param.count(1, 0, 64)
    detour_scale: float = param.number(0.5, positive=True, hi=10.0)
    robust_sampling_ratio: float = param.number(0.5, positive=True, hi=1.0)
    racing: bool = param.flag(True)
    sleep: str = param.choice("off", ("off", "first", "all"))

    @property
    def portfolio_names(self) -> tuple[str, ...]:
        """The ``portfolio``'s optimisers, in order."""
        return tuple(_split(self.portfolio))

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

    v_e: float = param.number(2.0)
    v_m: float = param.number(0.5)
    v_j: float = param.number(1.0)
    v_r: float = param.number(50.0)


@dataclass(frozen=True)
class ExecutionParams(Params):
    """The executor: ``mpc_iterations`` (STO iterations per MPC step), ``mpc_patience`` (an
    MPC re-plan, CC's or OCL's, also stops after this many iterations in a row without a
    better plan; 0: never), ``mpc_deadline`` (an MPC re-plan's wall-clock budget as a share
    of the control period Δt: it stops once the budget is spent, or before a batch it could
    not finish within it, and acts on the best plan so far; 0: no deadline, only
    ``mpc_iterations`` bound a re-plan), ``cc_step_budget`` (most CC actions, as a multiple
    of N), ``ocl_recovery`` (OCL runs an infeasible plan's end with MPC and continues with
    CC's MPC within the same budget if the goal does not hold), ``ocl_fallback`` (OCL runs
    CC's MPC from the start when its first plan is infeasible, and drops the plan for CC's
    MPC when a segment's re-plan cannot get within α of the plan's state at the segment's
    end; :mod:`ocl.execution.methods`), ``ocl_fallback_plan`` (OCL, dropping its plan
    during execution, first plans afresh from the observed state as CC did before its first
    action, then runs CC's MPC from that plan; off: CC's MPC re-plans from the task's
    candidates), ``obs_position_noise`` (m) and ``obs_yaw_noise``
    (rad), the observation noise (uniform, per object)."""

    mpc_iterations: int = param.count(10, 1, 10_000)
    mpc_patience: int = param.count(0, 0, 10_000)
    mpc_deadline: float = param.number(0.0, hi=100.0)
    ocl_recovery: bool = param.flag(True)
    ocl_fallback: bool = param.flag(True)
    ocl_fallback_plan: bool = param.flag(True)
    cc_step_budget: float = param.number(2.0, positive=True, hi=100.0)
    obs_position_noise: float = param.number(0.003, hi=0.1)
    obs_yaw_noise: float = param.number(0.03, hi=math.pi)


@dataclass(frozen=True)
class TaskWeights(Params):
    """Base of a task type's cost weights (declared in the task's module, e.g.
    :class:`ocl.tasks.reach.ReachWeights`; its class variable ``task`` names the task type);
    ``beta`` bounds a feasible plan's ``J``."""

    task: ClassVar[str] = ""
    beta: float = param.number(50.0, positive=True, hi=1e12)
