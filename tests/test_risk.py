"""Robustness strategies: how per-world metrics are combined (ocl.planning.risk)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from ocl.errors import ConfigError, MetricsError
from ocl.risk import CVaR, Mean, WorldCombination, WorstCase, get_combination

VALUES = np.array([1.0, 4.0, 2.0, 3.0])
finite = st.floats(-1e3, 1e3, allow_nan=False)


def test_known_values() -> None:
    assert WorstCase().combine(VALUES) == 4.0
    assert Mean().combine(VALUES) == 2.5
    assert CVaR(0.25).combine(VALUES) == 4.0  # worst ceil(0.25 * 4) = 1 world
    assert CVaR(0.5).combine(VALUES) == 3.5  # worst 2 worlds: 4, 3
    assert CVaR(0.6).combine(VALUES) == 3.0  # ceil(2.4) = 3 worlds: 4, 3, 2
    assert CVaR(1.0).combine(VALUES) == 2.5


def test_cvar_tail_size_is_not_fooled_by_round_off() -> None:
    # 0.28 * 25 == 7.000000000000001 in floats; a naive ceil would average 8 worlds.
    assert CVaR(0.28).tail_size(25) == 7
    assert CVaR(0.29).tail_size(25) == 8
    assert CVaR(1e-6).tail_size(5) == 1
    assert CVaR(1.0).tail_size(7) == 7


def test_combine_along_an_axis() -> None:
    values = np.array([[1.0, 5.0], [3.0, 2.0], [2.0, 0.0]])  # 3 worlds on axis 0
    np.testing.assert_array_equal(WorstCase().combine(values, axis=0), [3.0, 5.0])
    np.testing.assert_array_equal(WorstCase().combine(values.T, axis=1), [3.0, 5.0])
    np.testing.assert_array_equal(CVaR(0.5).combine(values, axis=0), [2.5, 3.5])
    np.testing.assert_array_equal(CVaR(0.5).combine(values.T, axis=-1), [2.5, 3.5])


@given(arrays(float, st.tuples(st.integers(1, 9), st.integers(1, 3)), elements=finite))
def test_ordering_and_limits(values: np.ndarray) -> None:
    worst = WorstCase().combine(values)
    mean = Mean().combine(values)
    tol = 1e-9 * (1 + np.abs(values).max())
    for alpha in (1e-9, 0.1, 0.25, 0.5, 0.9, 1.0):
        cvar = CVaR(alpha).combine(values)
        assert np.all(worst >= cvar - tol)
        assert np.all(cvar >= mean - tol)
    np.testing.assert_allclose(CVaR(1.0).combine(values), mean, rtol=1e-12, atol=tol)
    np.testing.assert_array_equal(CVaR(1.0 / values.shape[0]).combine(values), worst)


def test_get_combination_names() -> None:
    assert get_combination(None) == WorstCase()
    assert get_combination("worst") == WorstCase()
    assert get_combination(" Mean ") == Mean()
    assert get_combination("cvar:0.25") == CVaR(0.25)
    strategy = CVaR(0.3)
    assert get_combination(strategy) is strategy
    for s in (WorstCase(), Mean(), CVaR(0.25)):
        assert get_combination(s.spec) == s


def test_user_strategy_is_accepted() -> None:
    class Median(WorldCombination):
        def combine(self, values: np.ndarray, axis: int = 0) -> np.ndarray:
            return np.median(values, axis=axis)

        @property
        def spec(self) -> str:
            return "median"

    assert get_combination(Median()).combine(VALUES) == 2.5


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("max", "unknown risk measure 'max'; registered: worst, mean, cvar"),
        ("cvar", "needs its tail share: cvar:ALPHA"),
        ("mean:2", "risk measure 'mean' takes no argument, got '2'"),
        ("cvar:x", "CVaR alpha must be a number in (0, 1]; got 'x'"),
        ("cvar:0", "CVaR alpha must be in (0, 1]; got 0.0"),
        ("cvar:1.5", "CVaR alpha must be in (0, 1]"),
        ("cvar:nan", "CVaR alpha must be in (0, 1]"),
        (3, "must be a name or a WorldCombination; got int 3"),
    ],
)
def test_bad_names(name: object, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        get_combination(name)  # type: ignore[arg-type]
    assert message in str(info.value)


def test_bad_alpha_and_values() -> None:
    with pytest.raises(ConfigError, match="alpha must be a number"):
        CVaR(True)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="alpha must be in"):
        CVaR(-0.1)
    with pytest.raises(MetricsError, match="at least one world on axis 0; got shape"):
        WorstCase().combine(np.zeros((0, 3)))
    with pytest.raises(MetricsError, match="out of range"):
        Mean().combine(VALUES, axis=1)
    with pytest.raises(MetricsError, match="worlds axis"):
        CVaR(0.5).combine(np.float64(2.0))


def test_strategies_are_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        CVaR(0.5).alpha = 0.1  # type: ignore[misc]
    assert math.isclose(CVaR(np.float32(0.5)).combine(VALUES), 3.5)


@given(arrays(float, st.integers(1, 9), elements=st.floats(0, 1e3)), st.data(),
       st.sampled_from(["worst", "mean", "cvar:0.25", "cvar:0.6", "cvar:1"]))
def test_the_lower_bound_from_some_worlds_never_exceeds_the_combination(values, data, name):
    """What racing relies on: from any subset of the worlds (the others unknown but >= 0),
    the bound is at most the combination of all of them, and equals it with all known."""
    strategy = get_combination(name)
    m = data.draw(st.integers(0, len(values)))
    known = values[:m]
    assert strategy.lower_bound(known, len(values)) <= strategy.combine(values) + 1e-9
    assert strategy.lower_bound(values, len(values)) == pytest.approx(strategy.combine(values))


class Counting(WorldCombination):
    """A user's risk measure, the median world, counting how often the planner uses it."""

    name = "counting"
    calls = 0

    def combine(self, values: np.ndarray, axis: int = 0) -> np.ndarray:
        Counting.calls += 1
        return np.median(np.asarray(values, dtype=float), axis=axis)

    @property
    def spec(self) -> str:
        return "counting"


@pytest.fixture
def _registry_restored():
    """The risk-measure registry as it was before the test (later tests, such as the
    workbench's dropdowns, see only the measures that ship)."""
    from ocl import risk

    before = dict(risk._registered)
    yield
    risk._registered.clear()
    risk._registered.update(before)


@pytest.mark.usefixtures("_registry_restored")
def test_a_risk_measure_registered_by_name_reaches_configs_and_the_planner() -> None:
    from _scenes import reach_scene

    from ocl.config import PlannerConfig, resolve_config
    from ocl.engines import create_backend
    from ocl.planning.planner import Planner
    from ocl.risk import register_risk_measure, risk_measures

    with pytest.raises(ConfigError, match="unknown risk measure 'counting'"):
        resolve_config({}, None, ["combine=counting"])
    register_risk_measure("counting", Counting)
    assert "counting" in risk_measures()
    assert isinstance(get_combination("Counting"), Counting)
    by_name = resolve_config({}, None, ["combine=counting"])
    assert by_name.combine == "counting" and by_name.to_dict()["combine"] == "counting"
    quick = dict(n_c=2, n_w=2, s=2, i_max=1, sto_s=2, sto_i_max=1)
    with create_backend("mujoco", reach_scene()) as be:
        be.settle()
        obs = be.observe()
        Counting.calls = 0
        named = Planner(be, PlannerConfig(combine="counting", **quick), "robust").plan(obs)
        used_by_name = Counting.calls
        Counting.calls = 0
        instance = Planner(be, PlannerConfig(combine=Counting(), **quick), "robust").plan(obs)
        used_as_instance = Counting.calls
    assert used_by_name > 0 and used_as_instance == used_by_name
    np.testing.assert_array_equal(named.controls, instance.controls)
    assert PlannerConfig(combine=Counting()).to_dict()["combine"] == "counting"
