"""What an episode reports to its progress display, one frozen dataclass per kind.

(Not to be confused with the physical events a task reads off observations, toppling and
dropping.) A display dispatches on the type, so a misspelt kind or field fails loudly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:
    from ocl.planning.graph import Segment
    from ocl.planning.planner import PlanResult
    from ocl.planning.search import IterationStats


@dataclass(frozen=True)
class PlanIteration:
    """One planner iteration: of the first plan (``stage="plan"``) or of an MPC re-plan."""

    stage: Literal["plan", "mpc"]
    stats: IterationStats


@dataclass(frozen=True)
class SegmentsPlanned:
    """The first plan is made and cut into the segments the episode will run."""

    segments: list[Segment]
    plan: PlanResult | None
    """``None``: the method plans nothing (``policy``), and ``segments`` is empty."""


@dataclass(frozen=True)
class SegmentStarted:
    """One segment (open-loop or MPC) starts."""

    segment: Segment


@dataclass(frozen=True)
class ActionTaken:
    """Control step ``k`` was executed in the execution world, open-loop or with MPC, or
    chosen ``by`` something else (``"policy"``: a controller of the user's)."""

    k: int
    open_loop: bool
    by: str | None = None


Event = PlanIteration | SegmentsPlanned | SegmentStarted | ActionTaken
Progress = Callable[[Event], None]

__all__ = ["ActionTaken", "Event", "PlanIteration", "Progress", "SegmentStarted",
           "SegmentsPlanned"]
