"""The planner's own cost pieces: the robust objective ``J_R`` and feasibility (paper Sec. VI).

A task gives the cost ``J = v_f L_N + Σ_t L_t`` of each rollout and its goal set
``L_N <= alpha`` (:mod:`ocl.tasks`); the planner combines ``J`` with the divergence metrics
into ``J_R = v_e (E^r_e)² + v_m (E^r_m)² + v_j J`` (plus ``v_r`` times the topple risk, see
:class:`ocl.config.RobustParams`) and calls a plan feasible when ``L_N <= alpha``,
``J < beta`` and every control lies within the velocity bounds.
"""

from __future__ import annotations

import numpy as np

from ocl.params import RobustParams
from ocl.tasks.base import Costs


def robust_objective(j: np.ndarray | np.floating, e_e: np.ndarray | np.floating,
                     e_m: np.ndarray | np.floating, weights: RobustParams) -> np.ndarray:
    """``J_R = v_e (E^r_e)² + v_m (E^r_m)² + v_j J``."""
    return weights.v_e * np.square(e_e) + weights.v_m * np.square(e_m) + weights.v_j * j


def feasible(costs: Costs, controls: np.ndarray, lower: np.ndarray, upper: np.ndarray,
             alpha: float, beta: float) -> np.ndarray:
    """(B,) bool: ``L_N <= alpha``, ``J < beta`` and every control within ``[b_l, b_u]``."""
    in_bounds = np.all((controls >= lower - 1e-12) & (controls <= upper + 1e-12), axis=(1, 2))
    return (costs.terminal <= alpha) & (beta > costs.J) & in_bounds
