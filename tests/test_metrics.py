"""Divergence metrics (ocl.planning.metrics): oracle, invariants, metric states, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ocl.errors import ConfigError, MetricsError, OCLError
from ocl.planning.metrics import (
    EPS,
    MetricStateConfig,
    distance_profile,
    expected_metric,
    maximal_metric,
    metric_states,
    real_world_metric,
    segment_metrics,
)
from ocl.risk import CVaR, Mean

coords = st.floats(-10, 10, allow_nan=False, width=64)
KINDS = ("expected", "maximal")


# --- a slow, obvious reference ----------------------------------------------------------


def ref_distance(nominal: np.ndarray, samples: np.ndarray, i: int, t: int) -> float:
    return math.sqrt(sum((samples[i, t, k] - nominal[t, k]) ** 2 for k in range(nominal.shape[1])))


def ref_profile(nominal: np.ndarray, samples: np.ndarray) -> list[float]:
    n_c = samples.shape[0]
    return [
        sum(ref_distance(nominal, samples, i, t) for i in range(n_c)) / n_c
        for t in range(nominal.shape[0])
    ]


def ref_metric(nominal: np.ndarray, samples: np.ndarray, kind: str, p: int, q: int) -> float:
    if kind == "expected":
        profile = ref_profile(nominal, samples)
        return (profile[q] + EPS) / (profile[p] + EPS)
    best = -math.inf
    for i in range(samples.shape[0]):
        m_p, m_q = ref_distance(nominal, samples, i, p), ref_distance(nominal, samples, i, q)
        best = max(best, (m_q + EPS) / (m_p + EPS))
    return best


def ref_segment_matrix(worlds: list, kind: str) -> np.ndarray:
    n = worlds[0][0].shape[0]
    out = np.full((n, n), np.nan)
    for p in range(n):
        out[p, p] = 1.0
        for q in range(p + 1, n):
            out[p, q] = max(ref_metric(nom, smp, kind, p, q) for nom, smp in worlds)
    return out


@st.composite
def world_sets(draw, same_nc: bool = False, min_times: int = 1) -> list:
    n_times, d = draw(st.integers(min_times, 6)), draw(st.integers(0, 3))
    n_c = draw(st.integers(1, 4))
    worlds = []
    for _ in range(draw(st.integers(1, 3))):
        n = n_c if same_nc else draw(st.integers(1, 4))
        nominal = draw(arrays(float, (n_times, d), elements=coords))
        samples = draw(arrays(float, (n, n_times, d), elements=coords))
        worlds.append((nominal, samples))
    return worlds


@st.composite
def separated_world(draw, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A world whose every sample deviates by at least 0.1 from the nominal at all t."""
    n_times, d, n_c = draw(st.integers(2, 6)), draw(st.integers(1, 3)), draw(st.integers(1, 4))
    nominal = draw(arrays(float, (n_times, d), elements=coords))
    size = draw(arrays(float, (n_c, n_times, d), elements=st.floats(0.1, 1.0)))
    sign = draw(arrays(bool, (n_c, n_times, d)))
    return nominal, nominal + np.where(sign, size, -size)


@settings(deadline=None)
@given(world_sets())
def test_segment_metrics_equal_the_reference(worlds: list) -> None:
    for kind in KINDS:
        expected = ref_segment_matrix(worlds, kind)
        np.testing.assert_allclose(segment_metrics(worlds, kind=kind), expected, rtol=1e-12)


@settings(deadline=None)
@given(world_sets(min_times=2))
def test_single_world_functions_equal_the_reference(worlds: list) -> None:
    nominal, samples = worlds[0]
    np.testing.assert_allclose(
        distance_profile(nominal, samples), ref_profile(nominal, samples), rtol=1e-12, atol=0
    )
    last = nominal.shape[0] - 1
    ref = ref_metric(nominal, samples, "expected", 0, last)
    assert math.isclose(expected_metric(nominal, samples), ref, rel_tol=1e-12)
    ref = ref_metric(nominal, samples, "maximal", 0, last)
    assert math.isclose(maximal_metric(nominal, samples), ref, rel_tol=1e-12)


@settings(deadline=None)
@given(world_sets(min_times=2))
def test_matrix_entries_equal_the_scalar_functions_exactly(worlds: list) -> None:
    n = worlds[0][0].shape[0]
    for kind in KINDS:
        matrix = segment_metrics(worlds, kind=kind)
        single = segment_metrics(worlds[:1], kind=kind)
        scalar = expected_metric if kind == "expected" else maximal_metric
        for p in range(n):
            for q in range(p + 1, n):
                assert matrix[p, q] == real_world_metric(worlds, kind=kind, start=p, end=q)
                assert single[p, q] == scalar(*worlds[0], start=p, end=q)


@settings(deadline=None)
@given(world_sets())
def test_worst_case_bounds_every_world_and_the_other_strategies(worlds: list) -> None:
    upper = np.triu_indices(worlds[0][0].shape[0], 1)
    for kind in KINDS:
        worst = segment_metrics(worlds, kind=kind)[upper]
        mean = segment_metrics(worlds, kind=kind, combine=Mean())[upper]
        cvar = segment_metrics(worlds, kind=kind, combine="cvar:0.5")[upper]
        for world in worlds:
            assert np.all(worst >= segment_metrics([world], kind=kind)[upper])
        assert np.all(worst * (1 + 1e-12) >= cvar) and np.all(cvar >= mean * (1 - 1e-12))


@settings(deadline=None)
@given(separated_world())
def test_telescoping(world: tuple[np.ndarray, np.ndarray]) -> None:
    nominal, samples = world
    n = nominal.shape[0]
    one_step = [expected_metric(nominal, samples, t, t + 1) for t in range(n - 1)]
    matrix = segment_metrics([world])
    for p in range(n):
        for q in range(p + 1, n):
            assert math.isclose(math.prod(one_step[p:q]), matrix[p, q], rel_tol=1e-10)


@settings(deadline=None)
@given(separated_world(), st.floats(1e-2, 1e2), arrays(float, 3, elements=coords))
def test_scaling_and_translation_invariance(world, factor: float, shift: np.ndarray) -> None:
    nominal, samples = world
    moved = nominal + shift[0], nominal + shift[0] + factor * (samples - nominal)
    for kind in KINDS:
        np.testing.assert_allclose(
            segment_metrics([moved], kind=kind), segment_metrics([world], kind=kind), rtol=1e-5
        )


def _geometric_world(rate: float, n_times: int = 6) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(3)
    nominal = rng.normal(size=(n_times, 3))
    offsets = rng.normal(size=(4, 1, 3)) * rate ** np.arange(n_times)[None, :, None]
    return nominal, nominal + offsets


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize(("rate", "contracting"), [(0.8, True), (1.25, False)])
def test_contracting_below_one_expanding_above(kind: str, rate: float, contracting: bool) -> None:
    matrix = segment_metrics([_geometric_world(rate)], kind=kind)
    p, q = np.triu_indices(6, 1)
    assert np.all(matrix[p, q] < 1) if contracting else np.all(matrix[p, q] > 1)
    np.testing.assert_allclose(matrix[p, q], rate ** (q - p), rtol=1e-8)


def test_known_small_example() -> None:
    nominal = np.zeros((3, 1))
    samples = np.array([[[1.0], [2.0], [4.0]], [[2.0], [2.0], [1.0]]])
    np.testing.assert_allclose(distance_profile(nominal, samples), [1.5, 2.0, 2.5])
    assert math.isclose(expected_metric(nominal, samples), 2.5 / 1.5, rel_tol=1e-8)
    assert math.isclose(maximal_metric(nominal, samples), 4.0, rel_tol=1e-8)
    assert math.isclose(maximal_metric(nominal, samples, 1, 2), 2.0, rel_tol=1e-8)
    world2 = (nominal, 3 * samples[:, ::-1])  # a world that contracts
    assert math.isclose(real_world_metric([(nominal, samples), world2]), 2.5 / 1.5, rel_tol=1e-8)
    mean = real_world_metric([(nominal, samples), world2], combine="mean")
    assert math.isclose(mean, (2.5 / 1.5 + 1.5 / 2.5) / 2, rel_tol=1e-8)


def test_nothing_moving_gives_exactly_one() -> None:
    empty = (np.zeros((5, 0)), np.zeros((3, 5, 0)))  # d = 0: no active object
    nominal = np.arange(15.0).reshape(5, 3)
    identical = (nominal, np.repeat(nominal[None], 4, axis=0))
    for world in (empty, identical):
        for kind in KINDS:
            matrix = segment_metrics([world, world], kind=kind)
            assert np.all(matrix[np.triu_indices(5)] == 1.0)
        assert expected_metric(*world) == 1.0 and maximal_metric(*world, 1, 3) == 1.0
        assert np.all(distance_profile(*world) == 0.0)


def test_matrix_conventions_and_mixed_sample_counts() -> None:
    rng = np.random.default_rng(0)
    worlds = [(rng.normal(size=(4, 2)), rng.normal(size=(n, 4, 2))) for n in (2, 5, 3)]
    for kind in KINDS:
        matrix = segment_metrics(worlds, kind=kind)
        assert matrix.shape == (4, 4)
        assert np.all(np.diag(matrix) == 1.0)
        assert np.all(np.isnan(matrix[np.tril_indices(4, -1)]))
        per_world = np.stack([segment_metrics([w], kind=kind) for w in worlds])
        np.testing.assert_array_equal(matrix, per_world.max(axis=0))
        np.testing.assert_allclose(
            segment_metrics(worlds, kind=kind, combine=CVaR(1.0)), per_world.mean(axis=0)
        )
    assert segment_metrics([(np.zeros((1, 2)), np.ones((2, 1, 2)))]).tolist() == [[1.0]]


# --- errors -----------------------------------------------------------------------------

NOM = np.zeros((6, 3))
SMP = np.ones((4, 6, 3))


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (
            lambda: expected_metric(NOM, np.ones((4, 5, 3))),
            "samples must have shape (N_c, T+1, d) = (N_c, 6, 3) to match nominal (6, 3); "
            "got (4, 5, 3)",
        ),
        (lambda: distance_profile(NOM, np.ones((6, 3))), "got (6, 3)"),
        (lambda: distance_profile(np.zeros(6), SMP), "nominal must have shape (T+1, d)"),
        (lambda: distance_profile(NOM, np.ones((0, 6, 3))), "N_c >= 1 rollouts; got (0, 6, 3)"),
        (lambda: maximal_metric(NOM, np.where(np.arange(3) == 1, np.nan, SMP)), "samples must be"),
        (lambda: distance_profile(NOM, SMP.astype(complex)), "real numeric array; got dtype"),
        (lambda: expected_metric(NOM, SMP, 3, 3), "0 <= start < end <= T = 5; got start=3, end=3"),
        (lambda: expected_metric(NOM, SMP, -1, 2), "got start=-1"),
        (lambda: maximal_metric(NOM, SMP, 0, 6), "end=6"),
        (lambda: expected_metric(NOM, SMP, 0.5), "start must be an integer time index"),
        (lambda: real_world_metric([]), "non-empty sequence of (nominal, samples) pairs"),
        (lambda: real_world_metric([NOM, SMP]), "worlds[0] must be a (nominal, samples) pair"),
        (
            lambda: segment_metrics([(NOM, SMP), (NOM[:5], SMP[:, :5])]),
            "worlds[1] nominal must have shape (T+1, d) = (6, 3) to match worlds[0]; got (5, 3)",
        ),
        (
            lambda: segment_metrics([(NOM, SMP), (NOM, SMP[:, :, :2])]),
            "worlds[1] samples must have shape (N_c, T+1, d) = (N_c, 6, 3)",
        ),
    ],
)
def test_bad_arrays_raise_metrics_error(call, message: str) -> None:
    with pytest.raises(MetricsError) as info:
        call()
    assert message in str(info.value)
    assert isinstance(info.value, OCLError) and isinstance(info.value, ValueError)


def test_nan_position_is_named() -> None:
    samples = SMP.copy()
    samples[1, 2, 0] = np.inf
    with pytest.raises(MetricsError, match=r"samples must be finite; got inf at index \(1, 2, 0\)"):
        distance_profile(NOM, samples)


def test_bad_options_raise_config_error() -> None:
    with pytest.raises(ConfigError, match="kind must be 'expected' or 'maximal'; got 'max'"):
        segment_metrics([(NOM, SMP)], kind="max")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="unknown risk measure 'best'"):
        real_world_metric([(NOM, SMP)], combine="best")


# --- metric states ----------------------------------------------------------------------


def _scene(n_roll: int = 5, n_times: int = 4) -> np.ndarray:
    """Objects: 0 pushed 5 cm in one rollout, 1 a bystander, 2 a moving non-movable one."""
    pos = np.zeros((n_roll, n_times, 3, 3))
    pos[:, :, 1] = [2.0, 1.0, 0.05]
    pos[:, :, 2] = [0.5, 0.5, 0.0]
    pos[1:, :, 1, 0] += np.arange(1, n_roll)[:, None] * 0.01  # perturbed, but at rest
    pos[3, 2:, 0, 1] = 0.05
    pos[:, 1:, 2, 0] += 0.2
    return pos


MOVABLE = np.array([True, True, False])


_STATE_KEYS = ("mode", "active_threshold", "include_joints", "orientation_scale")


def _ms(*args, **kw):
    """metric_states with the state options as keywords, as the tests read best."""
    state = MetricStateConfig(**{k: kw.pop(k) for k in list(kw) if k in _STATE_KEYS})
    return metric_states(*args, state, **kw)


def test_active_objects_are_selected() -> None:
    pos = _scene()
    states, selected = _ms(pos, movable_mask=MOVABLE)
    assert selected.tolist() == [True, False, False]
    np.testing.assert_array_equal(states, pos[:, :, 0])
    states, selected = _ms(pos, movable_mask=MOVABLE, mode="all")
    assert selected.tolist() == [True, True, False]
    np.testing.assert_array_equal(states, pos[:, :, :2].reshape(5, 4, 6))
    assert _ms(pos)[1].tolist() == [True, False, True]  # default: all movable


def test_active_threshold_boundary_is_strict() -> None:
    pos = np.zeros((2, 3, 2, 3))
    pos[1, 2, 0, 0] = 1e-3  # exactly 1 mm: not active
    pos[1, 2, 1, 0] = 1.001e-3
    assert _ms(pos)[1].tolist() == [False, True]
    assert _ms(pos, active_threshold=0.5e-3)[1].tolist() == [True, True]


def test_bystanders_do_not_dilute_the_ratio() -> None:
    pos = np.zeros((3, 2, 2, 3))
    pos[:, :, 1] = [1.0, 0.0, 0.0]
    pos[1:, :, 1, 1] = 0.02  # bystander displaced by the state noise, never moving
    pos[1:, 0, 0, 0] = [0.02, -0.02]  # pushed object: deviations halve
    pos[1:, 1, 0, 0] = [0.01 + 0.3, -0.01 + 0.3]
    pos[0, 1, 0, 0] = 0.3
    active = _ms(pos)[0]
    every = _ms(pos, mode="all")[0]
    assert math.isclose(expected_metric(active[0], active[1:]), 0.5, rel_tol=1e-6)
    assert 0.5 < expected_metric(every[0], every[1:]) < 0.9


def test_no_active_object_gives_empty_state_and_metric_one() -> None:
    pos = np.ones((4, 3, 2, 3))
    states, selected = _ms(pos)
    assert states.shape == (4, 3, 0) and not selected.any()
    assert segment_metrics([(states[0], states[1:])])[0, 2] == 1.0


def test_joints_and_orientation() -> None:
    pos = _scene()
    joints = np.arange(5 * 4 * 2, dtype=float).reshape(5, 4, 2)
    states, _ = _ms(pos, movable_mask=MOVABLE, include_joints=True, joints=joints)
    np.testing.assert_array_equal(states[..., 3:], joints)

    angle, scale = 0.3, 0.1
    quats = np.zeros((5, 4, 3, 4))
    quats[..., 0] = 1.0
    quats[2, 3, 1] = [np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)]  # only turns
    states, selected = _ms(pos, object_quats=-quats, orientation_scale=scale)
    assert selected.tolist() == [True, True, True]  # the turning object is now active
    assert states.shape == (5, 4, 18)
    distance = np.linalg.norm(states[2, 3] - states[0, 3])
    assert math.isclose(distance, math.hypot(scale * angle, 0.01 * 2), rel_tol=1e-12)
    flipped = quats.copy()
    flipped[2] *= -1  # q and -q are the same orientation
    np.testing.assert_allclose(
        _ms(pos, object_quats=flipped, orientation_scale=scale)[0], states, atol=1e-15
    )


def test_orientation_distance_is_geodesic_from_the_nominal() -> None:
    def quat(axis: int, angle: float) -> np.ndarray:
        q = np.zeros(4)
        q[0], q[1 + axis] = np.cos(angle / 2), np.sin(angle / 2)
        return q

    def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        w = a[0] * b[0] - a[1:] @ b[1:]
        return np.r_[w, a[0] * b[1:] + b[0] * a[1:] + np.cross(a[1:], b[1:])]

    pos = np.zeros((2, 2, 1, 3))
    quats = np.zeros((2, 2, 1, 4))
    quats[:, 0, 0] = quat(0, 0.0)
    turn, extra, scale = quat(2, np.pi / 2), 0.2, 0.5
    quats[0, 1, 0] = turn  # the nominal turns 90 degrees about z
    quats[1, 1, 0] = mul(turn, quat(0, extra))  # the sample also tilts about its own x
    states, _ = _ms(pos, object_quats=quats, orientation_scale=scale)
    assert np.allclose(states[0], 0.0)
    assert np.isclose(np.linalg.norm(states[1, 1] - states[0, 1]), scale * extra, rtol=1e-12)
    np.testing.assert_allclose(states[1, 1, 3:], [scale * extra, 0, 0], atol=1e-15)  # body x


def test_config_validation_and_mapping() -> None:
    config = MetricStateConfig.from_mapping({"mode": "all", "include_joints": False})
    assert config == MetricStateConfig(mode="all")
    pos = _scene()
    got = metric_states(pos, config, movable_mask=MOVABLE)
    want = _ms(pos, movable_mask=MOVABLE, mode="all")
    np.testing.assert_array_equal(got[0], want[0])
    with pytest.raises(ConfigError) as info:
        MetricStateConfig.from_mapping({"mode": "all", "treshold": 1e-3})
    assert "unknown MetricStateConfig option(s) treshold; valid: mode, active_threshold" in \
        str(info.value)
    bad = [
        ({"mode": "some"}, "metric_mode: expected one of active, all"),
        ({"active_threshold": -1.0}, "active_threshold: expected a number in (0, 10]"),
        ({"active_threshold": math.nan}, "active_threshold: expected a finite number"),
        ({"include_joints": 1}, "metric_joints: expected true or false"),
        ({"orientation_scale": 0.0}, "metric_orientation_scale: expected a positive finite"),
    ]
    for values, message in bad:
        with pytest.raises(ConfigError) as info:
            MetricStateConfig.from_mapping(values)
        assert message in str(info.value)
    with pytest.raises(ConfigError, match="needs a MetricStateConfig"):
        metric_states(pos, {"mode": "all"})  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"object_positions": np.zeros((5, 4, 3))}, "object_positions must have shape (R, T+1"),
        ({"movable_mask": np.ones(2, bool)}, "movable_mask must be a bool array of shape (K,)"),
        ({"movable_mask": np.ones(3)}, "got dtype float64"),
        ({"include_joints": True}, "include_joints=True needs joints"),
        (
            {"include_joints": True, "joints": np.zeros((5, 3, 2))},
            "joints must have shape (R, T+1, n_q) = (5, 4, n_q); got (5, 3, 2)",
        ),
        ({"orientation_scale": 1.0}, "orientation_scale needs object_quats"),
        (
            {"orientation_scale": 1.0, "object_quats": np.ones((5, 4, 3, 3))},
            "object_quats must have shape (R, T+1, K, 4) = (5, 4, 3, 4)",
        ),
        (
            {"orientation_scale": 1.0, "object_quats": np.zeros((5, 4, 3, 4))},
            "non-zero quaternions",
        ),
    ],
)
def test_metric_states_bad_inputs(kwargs: dict, message: str) -> None:
    kwargs = {"object_positions": _scene(), **kwargs}
    with pytest.raises(MetricsError) as info:
        _ms(kwargs.pop("object_positions"), **kwargs)
    assert message in str(info.value)
