"""The cross-entropy method: a sampling mean that moves toward the best samples.

Each iteration draws ``S`` samples around a mean, takes the ``elites`` best (the best plan
so far among them, so that the mean never forgets it) and moves the mean toward their mean
and the noise toward their spread, both with smoothing ``cem_smoothing``, the noise never
below ``noise_floor`` of ν. Every sample's full score decides the elites, so CEM exposes no
incumbent and its batches are not raced. Measured against the greedy update on STO in
``docs/design.md`` ("Optimisers").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocl.fields import Params, param
from ocl.optimizers.base import Key, Optimizer, Scores


@dataclass(frozen=True)
class CEMParams(Params):
    elites: int = param.count(4, 1, 4096)
    cem_smoothing: float = param.number(0.7, fraction=True)
    noise_floor: float = param.number(0.2)


@dataclass
class CEMState:
    mean: np.ndarray
    sigma: np.ndarray
    floor: np.ndarray
    best: np.ndarray
    key: Key


class CEM(Optimizer):
    """See the module docstring."""

    name = "cem"
    params_type = CEMParams
    describe = "cross-entropy: the sampling mean and spread move toward the elite samples"

    def init(self, first: Scores) -> CEMState:
        p = self.params
        assert isinstance(p, CEMParams)
        k = first.best
        mean = first.controls[k]
        sigma = np.broadcast_to(self.space.noise, mean.shape).astype(float)
        return CEMState(mean, sigma, p.noise_floor * sigma, mean, first.keys[k])

    def sample(self, state: CEMState, rng: np.random.Generator) -> np.ndarray:
        noise = rng.normal(0.0, 1.0, size=(self.space.batch_size, *state.mean.shape))
        return state.mean[None] + noise * state.sigma

    def update(self, state: CEMState, scores: Scores) -> CEMState:
        p = self.params
        assert isinstance(p, CEMParams)
        n_elite = max(1, min(p.elites, self.space.batch_size))
        k = scores.best
        accepted = scores.keys[k] < state.key
        if accepted:
            state.best, state.key = scores.controls[k], scores.keys[k]
        elite = scores.controls[scores.order[:n_elite]]
        if not accepted:  # the best plan so far stays among the elites
            elite = (np.concatenate([elite[:-1], state.best[None]]) if n_elite > 1
                     else state.best[None])
        a = p.cem_smoothing
        state.mean = (1 - a) * state.mean + a * elite.mean(axis=0)
        spread = elite.std(axis=0) if len(elite) > 1 else state.sigma
        state.sigma = np.maximum((1 - a) * state.sigma + a * spread, state.floor)
        return state
