"""What one physics step costs in a scene, for the estimates made before anything runs
(:mod:`ocl.execution.budget`) and for the size of each native batch call of the MuJoCo
backend (a call of bounded length is what lets Ctrl-C and SIGTERM stop a run promptly).

Contacts make a step costlier, and a scene's contacts grow with its objects: every object
rests on the surface, and dense clutter touches. Measured with ``tools/object_cost.py``
(objects packed on a larger shelf, the default scene's 5 mm apart or cubes touching,
one-worker batched rollouts of the default horizon with the gripper driven into the
clutter; the tables are in ``docs/design.md``, "Bad input and interrupts"), a step's cost
grows about linearly with the object count, by :data:`OBJECT_COST` of the default scene's
step per object beyond its :data:`REFERENCE_OBJECTS`. :data:`REFERENCE_RATE` is the default
scene's rate. Not modelled: a push that moves a packed grid as a whole (one contact island
of hundreds of objects) costs many times more again.

Numpy-free, engine-free.
"""

from __future__ import annotations

REFERENCE_RATE = 15_000.0
"""Physics steps per second per worker in the default scene: MuJoCo's batched rollouts on
one core of the 2-core reference machine (``ocl plan`` reports its own)."""
REFERENCE_OBJECTS = 9
"""The default scene's objects, at which a step costs 1."""
OBJECT_COST = {"mujoco": 0.17, "pybullet": 0.2}
"""Extra cost of a step per object beyond :data:`REFERENCE_OBJECTS`, in default-scene steps,
by engine (measured, see the module docstring): clutter whose objects touch, which costs
about twice clutter whose objects stand apart, so that the estimate stays one from above."""
UNMEASURED_COST = max(OBJECT_COST.values())
"""The same for an engine not measured: the costlier of OCL's own."""


def step_cost(objects: int, engine: str | None = None) -> float:
    """A physics step's cost in a scene of ``objects`` objects, in default-scene steps
    (at least 1); ``engine``: the engine that simulates it (None: the costlier)."""
    per = OBJECT_COST.get(engine, UNMEASURED_COST) if engine is not None else UNMEASURED_COST
    return 1.0 + per * max(0, int(objects) - REFERENCE_OBJECTS)


__all__ = ["OBJECT_COST", "REFERENCE_OBJECTS", "REFERENCE_RATE", "UNMEASURED_COST",
           "step_cost"]
