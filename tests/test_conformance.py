"""The conformance suite, run against every registered backend (see ocl.conformance)."""

from __future__ import annotations

import pytest

from ocl.backend import available_backends
from ocl.conformance import SIMPLE_CHECKS, check_backend, tolerance

BACKENDS = available_backends()


@pytest.fixture(scope="module", params=BACKENDS)
def report(request: pytest.FixtureRequest):
    return check_backend(request.param)


def test_both_engines_are_registered() -> None:
    assert {"mujoco", "pybullet"} <= set(BACKENDS)


CHECKS = [
    *SIMPLE_CHECKS,
    "push_moves_box",
    "randomisation",
    "static_contact_event",
    "no_false_static_contact",
    "topple_event",
    "blow_up_marked",
]


@pytest.mark.parametrize("check", CHECKS)
def test_check(report, check: str) -> None:
    result = {r.name: r for r in report.results}[check]
    assert result.passed, str(report)


def test_every_tolerance_has_a_reason() -> None:
    for backend in BACKENDS:
        for check in SIMPLE_CHECKS:
            tol = tolerance(backend, check)
            assert tol.value >= 0 and len(tol.reason) > 20


def test_report_counts_failures() -> None:
    """A deliberately broken backend fails the checks it breaks, and the report says so."""
    from ocl.backends.mujoco import MuJoCoBackend

    class Sluggish(MuJoCoBackend):
        name = "sluggish"

        def _step(self, u):  # tracks only half the commanded velocity
            return super()._step(0.5 * u)

    rep = check_backend(Sluggish)
    by_name = {r.name: r for r in rep.results}
    assert not rep.passed
    assert not by_name["velocity_tracking"].passed
    assert by_name["state_round_trip"].passed
    assert "FAIL" in str(rep)
