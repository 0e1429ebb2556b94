"""Where a robot stands in the scenes OCL makes: imported MJCF worlds and generated scenes.

Each robot type says it (:class:`~ocl.robots.base.RobotType`): ``scene``, the shipped scene
whose robot section, task timing and planner section such a scene takes, ``place``, the
robot fields that stand it in front of a shelf's open side, and ``retreat``, the field that
moves it back. This module applies that for any type; the importer
(:mod:`ocl.mjcf.importer`) and the generators (:func:`ocl.tasks.layout.with_robot`) call it
and never test a robot type.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ocl.robots import DEFAULT, robot_model, robot_type

START_GAP = 0.01
"""m: least clearance between a placed robot's start footprint and any object."""
BACK_OFF = (0.01, 0.5)
"""m: step and most distance a placed start moves back (-x) to reach that clearance."""


def home_sections(rtype: str) -> dict[str, Any]:
    """The ``robot``, ``task``, ``planner`` and ``uncertainty`` sections (as a scene file
    writes them) of robot type ``rtype``'s own scene; a type without one gets its defaults
    (``{"type": rtype}``) and the default robot's scene's other sections."""
    from ocl.scene.io import load, to_dict

    kind = robot_type(rtype)
    d = to_dict(load(kind.scene or robot_type(DEFAULT).scene or "default"))
    robot = d["robot"] if kind.scene is not None else {"type": rtype}
    return {"robot": robot, "task": d["task"], "planner": d["planner"],
            "uncertainty": d["uncertainty"]}


def placed(rtype: str, robot: dict[str, Any], x_min: float, y: float, surface_z: float,
           rounding: Callable[[float], float]) -> dict[str, Any]:
    """``robot`` (a robot section) with the fields robot type ``rtype`` gives to stand in
    front of a shelf whose open front edge is at ``x_min``, in line with ``y``, its surface
    at ``surface_z`` (every number through ``rounding``); unchanged for a type that says
    nothing (``place`` is ``None``)."""
    kind = robot_type(rtype)
    if kind.place is None:
        return dict(robot)
    fields = kind.place(x_min, y, surface_z)
    return {**robot, **{k: [rounding(float(v)) for v in val] if isinstance(val, list | tuple)
                        else val for k, val in fields.items()}}


def clear_start(data: dict[str, Any], source: str, rounding: Callable[[float], float], *,
                objects: bool = True) -> tuple[dict[str, Any], float]:
    """Move the robot of scene ``data`` (a scene file's mapping) back along -x (the first
    value of its type's ``retreat`` field) in steps of :data:`BACK_OFF` until its start
    footprint passes the executor's start check (which counts every static box, a board
    above the objects too) and, with ``objects``, clears every object by
    :data:`START_GAP`; the data and how far it moved."""
    from ocl.scene.footprint import footprints_overlap
    from ocl.scene.parse import from_dict

    step, most = BACK_OFF
    moved = 0.0
    while True:
        scene = from_dict(data, source=source)
        model = robot_model(scene)
        parts = model.footprint(np.asarray(scene.robot.initial, dtype=float))
        clear = not model.start_overlaps(objects=objects) and not (objects and any(
            footprints_overlap(p, o, START_GAP) for p in parts for o in scene.objects))
        if clear or moved >= most - 1e-9:
            return data, moved
        shift = robot_type(scene.robot.type).retreat
        robot = dict(data["robot"])
        first = robot.get(shift, getattr(scene.robot, shift))
        robot[shift] = [rounding(float(first[0]) - step), *first[1:]]
        data = {**data, "robot": robot}
        moved += step
