"""The episode report: a frozen, JSON-serialisable record of one executed episode."""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

WALL_TIME_FIELDS = ("planning_time", "execution_time", "replanning_time", "replan_times")
"""Fields that measure wall time: they differ between otherwise identical runs."""
REACH_BEFORE_TASKS = {"type": "reach", "goal": "pre-grasp region", "alpha": 10.0}
"""The task of a report stored before reports named theirs (every such run reached)."""


CONTROLLER_FIELDS = ("planned", "policy", "rewards")
"""Fields only a controller's episode (``policy``) writes; the others' reports leave them
out, and read back as planned, with no policy and no rewards."""


@dataclass(frozen=True)
class EpisodeReport:
    """What happened in one episode (see :mod:`ocl.execution.executor`).

    Times in seconds: ``planning_time`` is the wall time before the first action;
    ``execution_time = motion_time + replanning_time`` (actions × dt plus wall time spent
    re-planning during execution). ``segments`` are ``(start, end, robust)``; ``E_e``/``E_m``
    are the first plan's ``E^r_e``/``E^r_m`` (NaN for STO plans, which compute none).
    Trajectories are nested lists: ``executed_*`` has one entry per action plus the start;
    ``metric_samples`` are the plan's perturbed rollouts' object positions
    ``(W, N_c, N+1, K, 3)``.
    """

    scene: str
    method: str
    plan_backend: str
    exec_backend: str
    seed: int
    success: bool
    failures: tuple[str, ...]
    planning_time: float
    execution_time: float
    motion_time: float
    replanning_time: float
    actions: int
    open_loop_actions: int
    open_loop_fraction: float
    segments: tuple[tuple[int, int, bool], ...]
    E_e: float
    E_m: float
    plan_feasible: bool
    plan_robust: bool
    terminal_cost: float
    plan_controls: list
    plan_joints: list
    plan_positions: list
    metric_samples: list | None
    executed_joints: list
    executed_positions: list
    executed_quaternions: list
    true_params: dict[str, list[float]]
    config: dict[str, Any]
    task: dict[str, Any] = dataclasses.field(default_factory=lambda: dict(REACH_BEFORE_TASKS))
    """The task's type, what its goal set means and its level ``alpha``."""
    replan_times: list = dataclasses.field(default_factory=list)
    """Wall time (s) of each MPC re-plan during execution, in order (their sum is
    ``replanning_time``; the first plan's is ``planning_time``)."""
    replan_steps: list = dataclasses.field(default_factory=list)
    """Physics steps of each MPC re-plan during execution, in order."""
    fell_back: bool = False
    """Whether OCL dropped its first plan for CC's MPC (``ocl_fallback``)."""
    planned: bool = True
    """Whether the method made a first plan (``policy`` makes none: its plan fields are
    empty, ``E_e``/``E_m`` NaN)."""
    policy: str | None = None
    """The import path of the controller a ``policy`` episode ran."""
    rewards: list = dataclasses.field(default_factory=list)
    """A ``policy`` episode's reward of each action, as the Gymnasium environment gives
    them (:mod:`ocl.execution.policy`; empty for the paper's methods)."""

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        for k in ("E_e", "E_m", "terminal_cost"):
            if not math.isfinite(d[k]):
                d[k] = None
        d["failures"] = list(self.failures)
        d["segments"] = [list(s) for s in self.segments]
        if self.planned:  # the paper's methods: their reports as before the policy method
            for k in CONTROLLER_FIELDS:
                d.pop(k)
        return d

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EpisodeReport:
        d = dict(d)
        if "task" not in d:  # stored before reports named their task
            alpha = (d.get("config") or {}).get("alpha", REACH_BEFORE_TASKS["alpha"])
            d["task"] = {**REACH_BEFORE_TASKS, "alpha": alpha}
        for k in ("E_e", "E_m", "terminal_cost"):
            d[k] = math.nan if d[k] is None else float(d[k])
        d["failures"] = tuple(d["failures"])
        d["segments"] = tuple((int(a), int(b), bool(r)) for a, b, r in d["segments"])
        return cls(**d)

    @classmethod
    def from_json(cls, text: str) -> EpisodeReport:
        return cls.from_dict(json.loads(text))

    def without_wall_times(self) -> dict[str, Any]:
        """The report with wall-time fields removed: equal for equal seeds."""
        d = self.to_dict()
        for k in WALL_TIME_FIELDS:
            d.pop(k)
        return d

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(self.to_json())
        tmp.replace(path)
        return path

    def summary(self) -> str:
        segs = ", ".join(f"{a}-{b} {'open-loop' if r else 'MPC'}" for a, b, r in self.segments)
        outcome = "SUCCESS" if self.success else "FAILURE: " + "; ".join(self.failures)
        lines = [
            f"{self.method.upper()} on {self.scene!r}: planned in {self.plan_backend}, "
            f"executed in {self.exec_backend} (seed {self.seed})",
            f"  result      {outcome}",
            f"  goal cost   {self.terminal_cost:.3g} ({self.task['goal']}: <= "
            f"{self.task['alpha']:g})",
            (f"  plan        feasible {self.plan_feasible}, E^r_e {self.E_e:.3f}, E^r_m "
             f"{self.E_m:.3f}, segments {segs}" if self.planned
             else f"  plan        none: the controller {self.policy} acts from every "
                  f"observation"),
            f"  actions     {self.actions} ({self.open_loop_actions} open-loop, "
            f"{100 * self.open_loop_fraction:.0f}%)"
            + ("; the plan was dropped for CC's MPC" if self.fell_back else ""),
            f"  time        planning {self.planning_time:.2f} s, execution "
            f"{self.execution_time:.2f} s (motion {self.motion_time:.2f} s + re-planning "
            f"{self.replanning_time:.2f} s)",
        ]
        return "\n".join(lines)
