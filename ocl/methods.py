"""The names of the five execution methods (paper Sec. VII); each one is an object in
:mod:`ocl.execution.methods` (its planner, how it executes, the physics it needs).

Numpy-free on purpose: the CLI reads these names to build its parser, and registering
commands must not load the planner.

- ``ol``: STO on ``J``, executed open-loop;
- ``rol``: RobustSTO on ``J_R``, open-loop;
- ``cp``: RobustSTO with the nominal-model ("normal") metrics only, open-loop;
- ``cc``: MPC, re-planning with STO before every action;
- ``ocl``: RobustSTO, GetSegments, robust segments open-loop and the others with MPC.
"""

from __future__ import annotations

from typing import Literal

PlannerKind = Literal["sto", "robust", "cp"]
"""The planner's methods: STO on ``J``, RobustSTO on ``J_R``, RobustSTO with the nominal
model's metrics only."""

METHODS: tuple[str, ...] = ("ol", "rol", "cp", "cc", "ocl")
"""Every execution method, in the paper's order."""

PLAN_METHODS: tuple[str, ...] = ("ol", "rol", "cp")
"""The methods ``ocl plan`` accepts: those that plan once (their planner is distinct)."""

__all__ = ["METHODS", "PLAN_METHODS", "PlannerKind"]
