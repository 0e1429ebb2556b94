"""The conformance suite, run against every registered backend (see ocl.conformance)."""

from __future__ import annotations

import pytest

from ocl.conformance import SIMPLE_CHECKS, check_backend, tolerance
from ocl.conformance.robots import (
    CROSS_ENGINE_TRACKING,
    MEASURED,
    ROBOT_TOLERANCES,
    cross_engine_tracking,
    robot_case,
    robot_tolerance,
)
from ocl.engines import available_backends
from ocl.robots import available_robots, robot_type

BACKENDS = available_backends()
ROBOTS = [r for r in available_robots() if robot_type(r).conformance is not None]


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
    "gripper_frame",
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


# ----------------------------------------------------------------- robot types

ROBOT_CHECKS = [*MEASURED, "gripper_frame", "push_moves_box", "static_contact_event",
                "no_false_static_contact", "blow_up_marked"]


def test_every_robot_type_of_ocl_has_a_case() -> None:
    assert {"planar_gripper", "panda", "kuka_iiwa"} <= set(ROBOTS)


@pytest.fixture(scope="module", params=[(b, r) for b in BACKENDS for r in ROBOTS],
                ids=lambda p: f"{p[0]}-{p[1]}")
def robot_report(request: pytest.FixtureRequest):
    backend, robot = request.param
    return check_backend(backend, robot=robot)


@pytest.mark.parametrize("check", ROBOT_CHECKS)
def test_robot_check(robot_report, check: str) -> None:
    """Every robot type's checks, from its own case, in every engine."""
    result = {r.name: r for r in robot_report.results}[check]
    assert result.passed, str(robot_report)
    assert robot_report.robot in ROBOTS


def test_every_robot_tolerance_has_a_reason() -> None:
    for tol in ROBOT_TOLERANCES.values():
        assert tol.value >= 0 and len(tol.reason) > 20
    for robot in ROBOTS:
        for check in [*MEASURED, "gripper_frame", "push_moves_box"]:
            tol = robot_tolerance(robot, check)
            assert tol.value >= 0 and len(tol.reason) > 20


@pytest.mark.parametrize("robot", ROBOTS)
def test_cross_engine_tracking(robot: str) -> None:
    """Both engines drive the robot case's free-space sequence with G within 2 mm."""
    if not {"mujoco", "pybullet"} <= set(BACKENDS):
        pytest.skip("needs both engines")
    t = cross_engine_tracking(robot=robot)
    assert t.distance.shape == (len(robot_case(robot).free),) and t.free_space
    assert t.max_distance <= CROSS_ENGINE_TRACKING.value, t.distance


def test_check_names_are_unique_across_the_suite() -> None:
    """Every check function of the suite has its own name, and a report never names two
    results alike (an arm's versions of the planar checks replace them, they do not join)."""
    import ast
    from pathlib import Path

    import ocl.conformance

    folder = Path(ocl.conformance.__file__).parent
    names = [node.name for path in sorted(folder.glob("*.py"))
             for node in ast.parse(path.read_text()).body
             if isinstance(node, ast.FunctionDef) and node.name.startswith("check_")]
    assert len(names) == len(set(names)), sorted(n for n in names if names.count(n) > 1)
    from ocl.conformance import SIMPLE_CHECKS, TOLERANCES

    assert set(SIMPLE_CHECKS) <= set(TOLERANCES)


def test_conformance_modules_share_helpers_only_through_common() -> None:
    import ast
    from pathlib import Path

    import ocl.conformance

    folder = Path(ocl.conformance.__file__).parent
    for path in folder.glob("*.py"):
        if path.name == "__init__.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith(
                    "ocl.conformance"):
                assert node.module == "ocl.conformance._common", (path.name, node.module)


def test_a_report_names_each_check_once(report) -> None:
    names = [r.name for r in report.results]
    assert len(names) == len(set(names)), names
