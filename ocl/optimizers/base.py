"""The optimiser interface: an ask/tell object that proposes controls and learns from their
scores, and never touches physics.

A planning search (:mod:`ocl.planning.search`) owns the physics and the scoring: it rolls
out every batch, scores it (``J`` or ``J_R``, feasibility, the ranking key) and hands the
optimiser a :class:`Scores`. The optimiser only decides what to try next:

- :meth:`Optimizer.init` — the state after the first batch (the task's candidates and
  their detours, or a warm start);
- :meth:`Optimizer.sample` — the next batch of controls (S, N, m) from the state and the
  search's random stream (the search clips them to the velocity bounds);
- :meth:`Optimizer.update` — the state after that batch's scores;
- :meth:`Optimizer.incumbent` — the ranking key the next batch competes against, if only
  a sample that beats it can change the state (the greedy update): the search then races
  the batch, rolling out in full only the samples that still can; ``None`` when every
  sample's full score matters (CEM's elites, MPPI's weights).

Whatever the optimiser does, the search keeps the best plan it has seen and returns it.
An optimiser's parameters are a frozen :class:`~ocl.fields.Params` with declared ranges
(:attr:`Optimizer.params_type`), set like every planner parameter (``--set``, config files, a
scene's ``planner:`` section). See :mod:`ocl.optimizers` for how one is registered.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ocl.fields import Params

Key = tuple[float, ...]
"""A plan's ranking key: smaller is better (the search's ranking, e.g. (tier, cost))."""


@dataclass(frozen=True, eq=False)
class Scores:
    """What an optimiser sees of one scored batch of ``S`` samples.

    controls: (S, N, m); cost: (S,) the objective (``J`` or ``J_R``; ``inf`` for a sample a
    race stopped because it could not beat the incumbent); tier: (S,) the ranking's tier
    (0 best; feasible plans well inside the goal set first under the default ranking);
    keys: the ranking key of each sample; order: (S,) the samples, best first.
    """

    controls: np.ndarray
    cost: np.ndarray
    tier: np.ndarray
    keys: tuple[Key, ...]
    order: np.ndarray

    def __len__(self) -> int:
        return int(self.cost.shape[0])

    @property
    def best(self) -> int:
        """The index of the best sample."""
        return int(self.order[0])


@dataclass(frozen=True)
class Space:
    """Where an optimiser searches: controls (N, m) within ``lower``/``upper`` (m,), its
    initial sampling standard deviation ``noise`` (m,) per joint, ``batch_size`` controls
    a batch (``S``)."""

    lower: np.ndarray
    upper: np.ndarray
    noise: np.ndarray
    batch_size: int


@dataclass(frozen=True)
class NoParams(Params):
    """The parameters of an optimiser that has none."""


class Optimizer(ABC):
    """One sampling optimiser; see the module docstring. Built once per search with its
    parameters and the search space."""

    name: ClassVar[str] = ""
    params_type: ClassVar[type[Params]] = NoParams
    """Its parameters (a frozen dataclass of declared fields, :data:`ocl.fields.param`)."""
    describe: ClassVar[str] = ""
    """One line for ``ocl optimizers``."""

    def __init__(self, params: Params, space: Space) -> None:
        self.params = params
        self.space = space

    @abstractmethod
    def init(self, first: Scores) -> Any:
        """The state after the first batch (a start's candidates or a warm start)."""

    @abstractmethod
    def sample(self, state: Any, rng: np.random.Generator) -> np.ndarray:
        """The next batch (S, N, m); the search clips it to the bounds."""

    @abstractmethod
    def update(self, state: Any, scores: Scores) -> Any:
        """The state after a batch's scores."""

    def incumbent(self, state: Any) -> Key | None:
        """The key the next batch must beat to matter (racing), or ``None``."""
        return None
