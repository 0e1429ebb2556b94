"""The robustness graph and GetSegments (paper Sec. IV, Alg. 1 line 2, Fig. 3).

Nodes are the time points ``0..N`` of a planned trajectory; every pair ``i < j`` has one
edge, robust when the real-world segment metric ``E^r_e(i, j)`` (:func:`ocl.planning.metrics.
segment_metrics`) is at most ``threshold``. A robust edge costs ``c_ro / (j - i)``, a
non-robust one ``c_nr * (j - i)``; the lowest-cost path from 0 to N is the execution plan:
robust edges run open-loop, non-robust ones with MPC. The total cost is
``c_nr * (non-robust steps) + c_ro * sum_k 1 / len_k`` over the robust segments, and the
second term is at most ``N c_ro``; so while ``N c_ro < c_nr`` (``N < 1000`` with the defaults)
the path first minimises the number of MPC steps and then prefers few, long open-loop
segments.

The default threshold is 1.2, not the paper's "< 1", which sampling noise and round-off
decide; edges use whole-segment ratios. The measurements: ``docs/design.md``, "The
robustness threshold".
"""

from __future__ import annotations

import math
import numbers
from typing import NamedTuple

import numpy as np

from ocl.errors import ConfigError, MetricsError

__all__ = ["DEFAULT_THRESHOLD", "Segment", "get_segments", "robust_matrix"]

#: Default robustness threshold on ``E^r_e`` for ``N_c = 4`` (see docs/design.md).
DEFAULT_THRESHOLD = 1.2

# Candidate path costs within this relative distance of the minimum count as ties, so that
# float round-off in sums of ``c_ro / k`` cannot decide between equally good paths.
_TIE_RTOL = 1e-12


class Segment(NamedTuple):
    """One piece of the execution plan: time points ``start -> end``, ``start < end``."""

    start: int
    end: int
    robust: bool


def _positive(name: str, value: object) -> float:
    real = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if not (real and math.isfinite(value) and value > 0):  # type: ignore[arg-type, operator]
        raise ConfigError(f"{name} must be a positive finite number; got {value!r}")
    return float(value)  # type: ignore[arg-type]


def robust_matrix(metrics: np.ndarray, threshold: float = DEFAULT_THRESHOLD) -> np.ndarray:
    """Which edges of the robustness graph are robust.

    Parameters
    ----------
    metrics : ndarray, shape ``(N+1, N+1)``
        Segment metrics ``E^r_e(p, q)`` (any numeric dtype, integers included: robust when
        ``<= threshold``; NaN counts as non-robust) or an already decided robust matrix (bool
        dtype only: ``True`` = robust, ``threshold`` unused). Only ``p < q`` is read.
    threshold : float
        Positive, finite.

    Returns
    -------
    ndarray of bool, shape ``(N+1, N+1)``
        ``True`` exactly for the robust edges ``p < q``; the diagonal and below are False.
    """
    threshold = _positive("threshold", threshold)
    m = np.asarray(metrics)
    if m.dtype.kind not in "biuf":
        raise MetricsError(f"metrics must be a bool or real numeric matrix; got dtype {m.dtype}")
    if m.ndim != 2 or m.shape[0] != m.shape[1] or m.shape[0] < 2:
        raise MetricsError(
            f"metrics must be a square (N+1, N+1) matrix with N >= 1; got shape {m.shape}"
        )
    robust = m if m.dtype == bool else m <= threshold  # NaN <= threshold is False
    return np.triu(robust, k=1)


def get_segments(
    metrics: np.ndarray,
    *,
    threshold: float = DEFAULT_THRESHOLD,
    c_ro: float = 1.0,
    c_nr: float = 1000.0,
) -> list[Segment]:
    """GetSegments: cut a trajectory into robust and non-robust segments.

    Solves the lowest-cost path from node 0 to node N on the robustness graph exactly, by
    dynamic programming over the DAG in ``O(N²)`` (one vectorised minimum per node).

    Parameters
    ----------
    metrics : ndarray, shape ``(N+1, N+1)``
        Float segment metrics or a bool robust matrix, as in :func:`robust_matrix`.
    threshold : float
        Robust when ``metrics[p, q] <= threshold``.
    c_ro, c_nr : float
        Edge cost constants, ``0 < c_ro < c_nr`` (paper: ``c_ro << c_nr``).

    Returns
    -------
    list of Segment
        Contiguous segments covering ``0..N`` in order. Consecutive non-robust edges are
        merged into one segment (one MPC episode; its cost is additive in length, so the
        merge changes nothing). Consecutive robust edges are *not* merged: the optimum
        never holds ``p -> q -> r`` robust when ``p -> r`` is robust (``1 / (r - p)`` is less
        than ``1 / (q - p) + 1 / (r - q)``), so two of them mean that the union is not
        certified; each keeps its own metric.

    Notes
    -----
    Ties between equally cheap paths (within a relative ``1e-12``) go to the earliest
    predecessor at every node, tracing back from N: among all optimal paths this picks the
    one whose node sequence read backwards from N is lexicographically smallest, i.e. the
    last segments as long as possible. Edge ``p -> q`` costs depend only on the robust flag
    and ``q - p``.
    """
    c_ro = _positive("c_ro", c_ro)
    c_nr = _positive("c_nr", c_nr)
    if not c_ro < c_nr:
        raise ConfigError(f"need c_ro < c_nr (paper: c_ro << c_nr); got c_ro={c_ro}, c_nr={c_nr}")
    robust = robust_matrix(metrics, threshold)
    n_nodes = robust.shape[0]
    nodes = np.arange(n_nodes)
    # edge[j, i]: cost of the edge i -> j, row-major per destination for the DP below.
    length = np.maximum(nodes[:, None] - nodes[None, :], 1)
    edge = np.where(robust.T, c_ro / length, c_nr * length)

    cost = np.zeros(n_nodes)
    pred = np.zeros(n_nodes, dtype=int)
    for j in range(1, n_nodes):
        total = cost[:j] + edge[j, :j]
        i = int(np.argmax(total <= total.min() * (1.0 + _TIE_RTOL)))  # earliest near-minimum
        pred[j], cost[j] = i, total[i]

    path = [n_nodes - 1]
    while path[-1] != 0:
        path.append(int(pred[path[-1]]))
    path.reverse()

    segments: list[Segment] = []
    for i, j in zip(path[:-1], path[1:], strict=True):
        is_robust = bool(robust[i, j])
        if not is_robust and segments and not segments[-1].robust:
            segments[-1] = Segment(segments[-1].start, j, False)
        else:
            segments.append(Segment(i, j, is_robust))
    return segments
