"""The backend conformance suite: one set of checks for every physics engine.

A third-party engine author runs ``check_backend(MyBackend)`` (or ``check_backend("name")``)
and gets a :class:`Report` of every check with the value it measured and the tolerance it
was held to. OCL's own test suite runs the same checks, parametrised over every registered
backend (``tests/test_conformance.py``).

The checks live in :mod:`~ocl.conformance.engine` (primitives: state, replay, batches,
physics, events), :mod:`~ocl.conformance.mesh` (compound meshes) and
:mod:`~ocl.conformance.robots` (robot-dependent checks, cross-engine tracking); they share
:mod:`~ocl.conformance._common`. Tolerances are data, each with its reason; where an engine
is intentionally less exact than another, the difference is written in
:data:`ENGINE_TOLERANCES` with the measured value, not hidden in a skip.
"""

from __future__ import annotations

import math
from typing import Any

from ocl.backend import PhysicsBackend, WorldParams
from ocl.conformance import engine, mesh
from ocl.conformance._common import (
    Check,
    CheckResult,
    Factory,
    Report,
    Tolerance,
    blow_up_check,
    tiny_scene,
)
from ocl.conformance.robots import run_robot_checks
from ocl.engines import backend_class
from ocl.robots import DEFAULT
from ocl.scene import Scene

TOLERANCES: dict[str, Tolerance] = {**engine.TOLERANCES, **mesh.TOLERANCES}
"""Tolerance of every measured robot-independent check, by check name."""
ENGINE_TOLERANCES: dict[tuple[str, str], Tolerance] = {**engine.ENGINE_TOLERANCES,
                                                       **mesh.ENGINE_TOLERANCES}
"""Engine-specific tolerances, by ``(backend, check)``, with their reasons."""
SIMPLE_CHECKS: dict[str, Check] = {**engine.CHECKS, **mesh.CHECKS}
"""Checks that measure a deviation: pass when ``measured <= tolerance``."""


def tolerance(backend: str, check: str) -> Tolerance:
    """The tolerance ``check`` holds ``backend`` to (an engine-specific one if written)."""
    return ENGINE_TOLERANCES.get((backend, check), TOLERANCES[check])


def check_backend(backend: str | type[PhysicsBackend], *, robot: str | None = None,
                  **kwargs: Any) -> Report:
    """Run every conformance check on ``backend`` (a registered name or a class).

    Without ``robot``: the robot-independent checks (state, replay, batches, free fall,
    rest, sliding, randomisation, events, meshes), on tiny scenes with the default robot
    (the planar gripper, :data:`ocl.robots.DEFAULT`), and that robot's gripper frame. With
    ``robot`` (a robot type's name): that type's robot checks, from its own conformance
    case (:mod:`ocl.conformance.robots`: state round trip, replay, batched = sequential,
    velocity tracking at G, observation round trip, gripper frame, push, static contact,
    blow-up). ``kwargs`` are passed to the backend's constructor (e.g. ``workers=2``).
    Never raises for a failing check: read :attr:`Report.passed` and print the report.
    """
    cls = backend_class(backend) if isinstance(backend, str) else backend
    name = cls.name

    def make(scene: Scene, params: WorldParams | None = None, **kw: Any) -> PhysicsBackend:
        return cls(scene, params, **{**kwargs, **kw})

    if robot is not None:
        rows = run_robot_checks(make, robot, every=True)
        return Report(name, tuple(CheckResult(*r) for r in rows), robot)
    results = []
    for check, fn in SIMPLE_CHECKS.items():
        tol = tolerance(name, check)
        try:
            measured, detail = fn(make)
            results.append(CheckResult(check, measured <= tol.value, measured, tol.value,
                                       detail))
        except Exception as e:  # a crashing check is a failed check, reported as such
            results.append(CheckResult(check, False, math.inf, tol.value,
                                       f"raised {type(e).__name__}: {e}"))
    try:
        for check, (ok, detail) in engine.boolean_checks(make).items():
            results.append(CheckResult(check, ok, float(ok), 1.0, detail))
    except Exception as e:
        results.append(CheckResult("events", False, math.inf, 1.0,
                                   f"raised {type(e).__name__}: {e}"))
    results += [CheckResult(*r) for r in run_robot_checks(make, DEFAULT, every=False)]
    return Report(name, tuple(results), DEFAULT)


__all__ = ["ENGINE_TOLERANCES", "SIMPLE_CHECKS", "TOLERANCES", "Check", "CheckResult",
           "Factory", "Report", "Tolerance", "blow_up_check", "check_backend", "tiny_scene",
           "tolerance"]
