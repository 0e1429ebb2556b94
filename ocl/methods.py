"""The names of the five execution methods (paper Sec. VII); each one is an object in
:mod:`ocl.execution.methods` (its planner, how it executes, the physics it needs).

Numpy-free on purpose: the CLI reads these names to build its parser, and registering
commands must not load the planner.

- ``ol``: STO on ``J``, executed open-loop;
- ``rol``: RobustSTO on ``J_R``, open-loop;
- ``cp``: RobustSTO with the nominal-model ("normal") metrics only, open-loop;
- ``cc``: MPC, re-planning with STO before every action;
- ``ocl``: RobustSTO, GetSegments, robust segments open-loop and the others with MPC.

Beside them, ``policy`` runs a controller of the user's (``--policy MODULE:CALLABLE``, an
observation-to-action callable, :mod:`ocl.execution.policy`) in the same execution world:
it plans nothing, so that OCL's methods can be held up against it.
"""

from __future__ import annotations

from typing import Literal

PlannerKind = Literal["sto", "robust", "cp"]
"""The planner's methods: STO on ``J``, RobustSTO on ``J_R``, RobustSTO with the nominal
model's metrics only."""

METHODS: tuple[str, ...] = ("ol", "rol", "cp", "cc", "ocl")
"""The paper's execution methods, in its order (an experiment's default)."""

POLICY = "policy"
"""The method that runs a controller of the user's, named with ``--policy``."""

ALL_METHODS: tuple[str, ...] = (*METHODS, POLICY)
"""Every method an episode or an experiment can run."""

PLAN_METHODS: tuple[str, ...] = ("ol", "rol", "cp")
"""The methods ``ocl plan`` accepts: those that plan once (their planner is distinct)."""

__all__ = ["ALL_METHODS", "METHODS", "PLAN_METHODS", "POLICY", "PlannerKind"]
