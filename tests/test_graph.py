"""Robustness graph and GetSegments (ocl.planning.graph): brute force, the paper's example,
errors."""

from __future__ import annotations

import itertools
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ocl.errors import ConfigError, MetricsError
from ocl.planning.graph import DEFAULT_THRESHOLD, Segment, get_segments, robust_matrix
from ocl.planning.metrics import segment_metrics


def robust_from_edges(n: int, edges: list[tuple[int, int]]) -> np.ndarray:
    robust = np.zeros((n + 1, n + 1), dtype=bool)
    for i, j in edges:
        robust[i, j] = True
    return robust


def cost_of(segments: list[Segment], c_ro: float = 1.0, c_nr: float = 1000.0) -> Fraction:
    """Exact path cost; a merged non-robust segment costs the sum of its edges' costs."""
    return sum(
        Fraction(c_ro) / (s.end - s.start) if s.robust else Fraction(c_nr) * (s.end - s.start)
        for s in segments
    )


def merge(edges: list[tuple[int, int, bool]]) -> list[Segment]:
    out: list[Segment] = []
    for i, j, robust in edges:
        if not robust and out and not out[-1].robust:
            out[-1] = Segment(out[-1].start, j, False)
        else:
            out.append(Segment(i, j, robust))
    return out


def brute_force(robust: np.ndarray, c_ro: float = 1.0, c_nr: float = 1000.0):
    """Enumerate every path 0 -> N; exact costs; ties to the documented rule.

    The documented rule (earliest predecessor at every node, tracing back from N) picks the
    optimal path whose node list read backwards from N is lexicographically smallest.
    """
    n = robust.shape[0] - 1
    best = None
    for keep in itertools.product([False, True], repeat=n - 1):
        nodes = [0, *(k for k, kept in zip(range(1, n), keep, strict=True) if kept), n]
        edges = [(i, j, bool(robust[i, j])) for i, j in itertools.pairwise(nodes)]
        cost = sum(Fraction(c_ro) / (j - i) if r else Fraction(c_nr) * (j - i) for i, j, r in edges)
        key = (cost, nodes[::-1])
        if best is None or key < best[0]:
            best = (key, edges)
    return best[0][0], merge(best[1])


def check_cover(segments: list[Segment], n: int) -> None:
    assert segments[0].start == 0 and segments[-1].end == n
    for a, b in itertools.pairwise(segments):
        assert a.end == b.start
        assert a.robust or b.robust  # non-robust runs are merged
    assert all(s.start < s.end for s in segments)


def test_paper_fig3_example() -> None:
    # 6 time points; robust edges 0-1, 3-4, 4-5, 3-5; 1-2 and 2-3 are not robust.
    robust = robust_from_edges(5, [(0, 1), (3, 4), (4, 5), (3, 5)])
    segments = get_segments(robust)
    assert segments == [Segment(0, 1, True), Segment(1, 3, False), Segment(3, 5, True)]
    # 1 (0-1) + 1000 * 2 (1-3) + 1/2 (3-5): beats e.g. 0-1, 1-5 (4001) and 0-3, 3-5 (3000.5).
    assert cost_of(segments) == Fraction(4003, 2)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_equals_brute_force_exhaustively(n: int) -> None:
    upper = list(zip(*np.triu_indices(n + 1, 1), strict=True))
    for flags in itertools.product([False, True], repeat=len(upper)):
        robust = robust_from_edges(n, [e for e, f in zip(upper, flags, strict=True) if f])
        segments = get_segments(robust)
        cost, expected = brute_force(robust)
        assert segments == expected, robust.astype(int)
        assert cost_of(segments) == cost
        check_cover(segments, n)


@settings(deadline=None, max_examples=200)
@given(
    st.integers(1, 7).flatmap(lambda n: arrays(bool, (n + 1, n + 1))),
    st.sampled_from([(1.0, 1000.0), (1.0, 3.0), (0.5, 2.0), (2.5, 40.0)]),
)
def test_equals_brute_force_random(robust: np.ndarray, costs: tuple[float, float]) -> None:
    c_ro, c_nr = costs
    segments = get_segments(robust, c_ro=c_ro, c_nr=c_nr)
    cost, expected = brute_force(np.triu(robust, 1), c_ro, c_nr)
    assert segments == expected
    assert cost_of(segments, c_ro, c_nr) == cost
    check_cover(segments, robust.shape[0] - 1)


@pytest.mark.parametrize("n", [1, 2, 5, 30])
def test_all_and_none_robust(n: int) -> None:
    assert get_segments(np.ones((n + 1, n + 1), dtype=bool)) == [Segment(0, n, True)]
    assert get_segments(np.zeros((n + 1, n + 1), dtype=bool)) == [Segment(0, n, False)]
    assert get_segments(np.full((n + 1, n + 1), 0.5)) == [Segment(0, n, True)]
    assert get_segments(np.full((n + 1, n + 1), np.nan)) == [Segment(0, n, False)]


def test_consecutive_robust_edges_stay_separate() -> None:
    robust = robust_from_edges(2, [(0, 1), (1, 2)])  # but not 0-2
    assert get_segments(robust) == [Segment(0, 1, True), Segment(1, 2, True)]


def test_tie_goes_to_the_earliest_predecessor() -> None:
    # 0-2 robust + 2-3 non-robust and 0-1 non-robust + 1-3 robust both cost 1000.5.
    robust = robust_from_edges(3, [(0, 2), (1, 3)])
    assert get_segments(robust) == [Segment(0, 1, False), Segment(1, 3, True)]


@settings(deadline=None)
@given(
    st.integers(1, 8).flatmap(
        lambda n: arrays(float, (n + 1, n + 1), elements=st.floats(0.5, 2.0) | st.just(np.nan))
    ),
    st.floats(0.6, 1.9),
)
def test_float_matrix_equals_its_boolean_matrix(metrics: np.ndarray, threshold: float) -> None:
    robust = robust_matrix(metrics, threshold)
    assert robust.dtype == bool
    upper = np.triu(np.ones_like(robust), 1)
    np.testing.assert_array_equal(robust, upper & (metrics <= threshold))  # NaN -> False
    assert get_segments(metrics, threshold=threshold) == get_segments(robust)


def test_robust_matrix_conventions() -> None:
    metrics = np.array([[1.0, 1.2, 1.3], [0.1, 1.0, np.nan], [0.1, 0.1, 1.0]])
    np.testing.assert_array_equal(
        robust_matrix(metrics),  # threshold inclusive; below the diagonal and NaN ignored
        [[False, True, False], [False, False, False], [False, False, False]],
    )
    assert DEFAULT_THRESHOLD == 1.2
    assert get_segments(metrics) == [Segment(0, 1, True), Segment(1, 2, False)]
    np.testing.assert_array_equal(robust_matrix(np.ones((3, 3), bool)), np.triu(np.ones((3, 3)), 1))


def test_accepts_segment_metrics_output() -> None:
    nominal = np.zeros((4, 1))
    spread = np.array([1.0, 0.5, 2.0, 2.0])  # contracts 0-1, diverges 1-2, steady 2-3
    samples = np.ones((3, 4, 1)) * spread[None, :, None]
    segments = get_segments(segment_metrics([(nominal, samples)]))
    assert segments == [Segment(0, 1, True), Segment(1, 2, False), Segment(2, 3, True)]
    assert isinstance(segments[0], tuple) and segments[0].robust is True


@pytest.mark.parametrize(
    ("metrics", "message"),
    [
        (np.ones((3, 4)), "square (N+1, N+1) matrix with N >= 1; got shape (3, 4)"),
        (np.ones((1, 1)), "got shape (1, 1)"),
        (np.ones(4), "got shape (4,)"),
        (np.array([["a", "b"], ["c", "d"]]), "bool or real numeric matrix; got dtype <U1"),
    ],
)
def test_bad_matrix(metrics: np.ndarray, message: str) -> None:
    with pytest.raises(MetricsError) as info:
        get_segments(metrics)
    assert message in str(info.value)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"threshold": 0.0}, "threshold must be a positive finite number; got 0.0"),
        ({"threshold": np.nan}, "threshold must be a positive finite number"),
        ({"threshold": True}, "threshold must be a positive finite number; got True"),
        ({"c_ro": -1.0}, "c_ro must be a positive finite number"),
        ({"c_nr": np.inf}, "c_nr must be a positive finite number; got inf"),
        ({"c_ro": 5.0, "c_nr": 5.0}, "need c_ro < c_nr (paper: c_ro << c_nr); got c_ro=5.0"),
    ],
)
def test_bad_parameters(kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        get_segments(np.ones((3, 3)), **kwargs)
    assert message in str(info.value)
