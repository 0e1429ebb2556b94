"""A portfolio in one search: the batch shared between the greedy update and MPPI.

Each iteration draws ``S`` samples, the first ``greedy_share`` of them around the best plan so
far (the greedy update) and the rest around MPPI's mean, and both learn from the whole
batch: the greedy side keeps any better sample, wherever it came from, and MPPI weighs every
sample. The two explore differently — greedy exploits the neighbourhood of the best plan,
MPPI follows the softmax-weighted mean along a valley of low cost — and in dense clutter
each finds feasible first plans the other misses (``docs/design.md``, "Dense clutter"), for
the price of one search. Every sample's score matters to MPPI, so the mixture exposes no
incumbent and its batches are not raced.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ocl.fields import Params, param
from ocl.optimizers.base import Key, Optimizer, Scores, Space
from ocl.optimizers.greedy import Greedy, GreedyParams, GreedyState
from ocl.optimizers.mppi import MPPI, MPPIParams, MPPIState


@dataclass(frozen=True)
class MixtureParams(Params):
    """``greedy_share``: the share of each batch the greedy update draws (at least one
    sample each side when ``S >= 2``); ``temperature`` and ``mppi_smoothing``: MPPI's; the
    sampling noise stays ν for both."""

    greedy_share: float = param.number(0.5, fraction=True)
    temperature: float = param.number(0.1, positive=True, hi=1e6)
    mppi_smoothing: float = param.number(1.0, fraction=True)


@dataclass
class MixtureState:
    greedy: GreedyState
    mppi: MPPIState


class Mixture(Optimizer):
    """See the module docstring."""

    name = "mixture"
    params_type: ClassVar[type[Params]] = MixtureParams
    describe = "the batch shared between the greedy update and MPPI, both learning from all"

    def __init__(self, params: Params, space: Space) -> None:
        super().__init__(params, space)
        assert isinstance(params, MixtureParams)
        s = space.batch_size
        k = min(max(1, round(params.greedy_share * s)), s - 1) if s >= 2 else s
        self.split = k
        self.greedy = Greedy(GreedyParams(), Space(space.lower, space.upper, space.noise, k))
        self.mppi = MPPI(MPPIParams(temperature=params.temperature,
                                    mppi_smoothing=params.mppi_smoothing),
                         Space(space.lower, space.upper, space.noise, max(s - k, 0)))

    def init(self, first: Scores) -> MixtureState:
        return MixtureState(self.greedy.init(first), self.mppi.init(first))

    def sample(self, state: MixtureState, rng: np.random.Generator) -> np.ndarray:
        parts = [self.greedy.sample(state.greedy, rng)]
        if self.mppi.space.batch_size > 0:
            parts.append(self.mppi.sample(state.mppi, rng))
        return np.concatenate(parts)

    def update(self, state: MixtureState, scores: Scores) -> MixtureState:
        state.greedy = self.greedy.update(state.greedy, scores)
        if self.mppi.space.batch_size > 0:
            state.mppi = self.mppi.update(state.mppi, scores)
        return state

    def incumbent(self, state: MixtureState) -> Key | None:
        return None
