"""Robot types: one module each, holding everything OCL knows about that robot.

A robot type's module (:mod:`ocl.robots.planar`, :mod:`ocl.robots.panda`) defines its scene
fields and their validation, its kinematics and footprint, and its
:class:`~ocl.robots.base.RobotModel` (what the core asks of a robot), all gathered in one
:class:`~ocl.robots.base.RobotType` named ``ROBOT_TYPE``. :data:`ROBOT_TYPES` names the
module of every type; the scene parser and :func:`robot_model` find a type through it.
Adding a robot is one module here, one line in :data:`ROBOT_TYPES` and one builder per
engine, registered by type name in that engine's registry (``BUILDERS`` in
:mod:`ocl.backends._mujoco_robots` and :mod:`ocl.backends._pybullet_robots`; the engines
never test a robot type themselves). See ``docs/design.md``, "Adding a robot".

This package imports no robot module itself: a type's module is imported the first time the
type is asked for, so that the scene layer (which the robot modules build on) can read the
registry without importing the robots.
"""

from __future__ import annotations

import functools
import importlib
from typing import TYPE_CHECKING

from ocl.errors import SceneError

if TYPE_CHECKING:
    from ocl.robots.base import RobotModel, RobotType
    from ocl.scene.model import Scene

ROBOT_TYPES: dict[str, str] = {
    "planar_gripper": "ocl.robots.planar",
    "panda": "ocl.robots.panda",
}
"""Robot type name -> the module that defines it (as its ``ROBOT_TYPE``)."""
DEFAULT = "planar_gripper"
"""The type of a scene whose ``robot:`` section names none."""


def available_robots() -> list[str]:
    """Names of every robot type."""
    return list(ROBOT_TYPES)


@functools.cache
def robot_type(name: str) -> RobotType:
    """The robot type called ``name`` (imports its module on first use)."""
    if name not in ROBOT_TYPES:
        raise SceneError(f"no robot type {name!r}; known: {', '.join(ROBOT_TYPES)}")
    kind: RobotType = importlib.import_module(ROBOT_TYPES[name]).ROBOT_TYPE
    return kind


def robot_types() -> list[RobotType]:
    """Every robot type, in :data:`ROBOT_TYPES` order."""
    return [robot_type(name) for name in ROBOT_TYPES]


def robot_model(scene: Scene) -> RobotModel:
    """The model of ``scene``'s robot."""
    return robot_type(scene.robot.type).model(scene)


__all__ = ["DEFAULT", "ROBOT_TYPES", "available_robots", "robot_model", "robot_type",
           "robot_types"]
