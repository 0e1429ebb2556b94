"""MPPI: the sampling mean moves to the softmax-weighted average of the batch.

Model-predictive path integral control, as the sampling-MPC libraries run it: each
iteration draws ``S`` samples around a mean and sets the mean to their average weighted by
``exp(-(c - c_min) / λ)``, ``c`` each sample's objective. Here the costs are first scaled to
``[0, 1]`` over the batch, so that the temperature ``temperature`` (λ) means the same for
``J`` and ``J_R`` and for any task's cost units (λ → 0: the best sample; λ large: the plain
mean), and only the samples of the best tier present are weighted (a feasible plan is never
averaged with infeasible ones). ``mppi_smoothing`` blends the new mean with the old one; the
noise stays ν times ``noise_decay`` per iteration (never below ``noise_floor`` of ν). Every
sample's score decides the weights, so MPPI exposes no incumbent and its batches are not
raced.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocl.fields import Params, param
from ocl.optimizers.base import Optimizer, Scores


@dataclass(frozen=True)
class MPPIParams(Params):
    temperature: float = param.number(0.1, positive=True, hi=1e6)
    mppi_smoothing: float = param.number(1.0, fraction=True)
    noise_decay: float = param.number(1.0, fraction=True)
    noise_floor: float = param.number(0.2)


@dataclass
class MPPIState:
    mean: np.ndarray
    sigma: np.ndarray
    floor: np.ndarray


def softmax_weights(cost: np.ndarray, tier: np.ndarray, temperature: float) -> np.ndarray:
    """(S,) weights summing to 1 over the samples of the best tier with a finite cost:
    ``exp(-(c - c_min) / (λ (c_max - c_min)))`` (all equal when the costs are)."""
    ok = np.isfinite(cost)
    if not ok.any():
        return np.full(len(cost), 1.0 / len(cost))
    ok &= tier == tier[ok].min()
    c = cost[ok]
    span = float(c.max() - c.min())
    z = (c - c.min()) / span if span > 0 else np.zeros_like(c)
    w = np.zeros(len(cost))
    w[ok] = np.exp(-z / temperature)
    return w / w.sum()


class MPPI(Optimizer):
    """See the module docstring."""

    name = "mppi"
    params_type = MPPIParams
    describe = "MPPI: the mean moves to the softmax-weighted average of the batch"

    def _p(self) -> MPPIParams:
        assert isinstance(self.params, MPPIParams)
        return self.params

    def init(self, first: Scores) -> MPPIState:
        mean = first.controls[first.best]
        sigma = np.broadcast_to(self.space.noise, mean.shape).astype(float)
        return MPPIState(mean, sigma, self._p().noise_floor * sigma)

    def sample(self, state: MPPIState, rng: np.random.Generator) -> np.ndarray:
        noise = rng.normal(0.0, 1.0, size=(self.space.batch_size, *state.mean.shape))
        return state.mean[None] + noise * state.sigma

    def update(self, state: MPPIState, scores: Scores) -> MPPIState:
        p = self._p()
        w = softmax_weights(scores.cost, scores.tier, p.temperature)
        target = np.tensordot(w, scores.controls, axes=1)
        state.mean = (1 - p.mppi_smoothing) * state.mean + p.mppi_smoothing * target
        state.sigma = np.maximum(state.sigma * p.noise_decay, state.floor)
        return state
