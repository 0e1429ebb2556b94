"""The greedy update: sample around the best plan so far, keep a sample that ranks better.

:class:`Greedy` is the default search's optimiser; :class:`PaperSTO` is the paper's STO
update (Alg. 2) exactly, with no parameters, so that the paper preset stays the paper's
whatever the default optimiser's defaults become. Both expose their incumbent: a sample
matters only if it beats the best plan, so the search races their batches.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ocl.fields import Params, param
from ocl.optimizers.base import Key, NoParams, Optimizer, Scores


@dataclass(frozen=True)
class GreedyParams(Params):
    """``noise_decay``: the sampling noise shrinks by this factor every iteration (1: it
    stays ν), never below ``noise_floor`` of ν."""

    noise_decay: float = param.number(1.0, fraction=True)
    noise_floor: float = param.number(0.2)


@dataclass
class GreedyState:
    controls: np.ndarray
    """(N, m) the best plan so far."""
    key: Key
    sigma: np.ndarray
    """(N, m) the sampling noise."""
    floor: np.ndarray


class Greedy(Optimizer):
    """``S`` Gaussian samples around the best plan; the best of them replaces it if it
    ranks better; the noise optionally decays."""

    name = "greedy"
    params_type: ClassVar[type[Params]] = GreedyParams
    describe = "samples around the best plan, keeps a better sample (the default search)"

    def _decay(self) -> tuple[float, float]:
        p = self.params
        assert isinstance(p, GreedyParams)
        return p.noise_decay, p.noise_floor

    def init(self, first: Scores) -> GreedyState:
        k = first.best
        best = first.controls[k]
        sigma = np.broadcast_to(self.space.noise, best.shape).astype(float)
        return GreedyState(best, first.keys[k], sigma, self._decay()[1] * sigma)

    def sample(self, state: GreedyState, rng: np.random.Generator) -> np.ndarray:
        noise = rng.normal(0.0, 1.0, size=(self.space.batch_size, *state.controls.shape))
        return state.controls[None] + noise * state.sigma

    def update(self, state: GreedyState, scores: Scores) -> GreedyState:
        k = scores.best
        if scores.keys[k] < state.key:
            state.controls, state.key = scores.controls[k], scores.keys[k]
        state.sigma = np.maximum(state.sigma * self._decay()[0], state.floor)
        return state

    def incumbent(self, state: GreedyState) -> Key:
        return state.key


class PaperSTO(Greedy):
    """The paper's STO update (Alg. 2): ``S`` samples around the current plan with the
    fixed noise ν; the best replaces it if it lowers the cost."""

    name = "paper"
    params_type = NoParams
    describe = "the paper's STO (Alg. 2): the greedy update with fixed noise, no options"

    def _decay(self) -> tuple[float, float]:
        return 1.0, 0.0
