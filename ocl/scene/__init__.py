"""Scenes: a manipulation problem as frozen values, and the parser that validates plain
data into them.

:mod:`~ocl.scene.model` holds the values, :mod:`~ocl.scene.parse` validates plain data into
them (a scene's ``robot:`` and ``task:`` sections through their types, which the caller
gives), :mod:`~ocl.scene.io` finds the shipped scenes and turns a scene back into plain
data, :mod:`~ocl.scene.bounds` holds every value's range and :mod:`~ocl.scene.footprint`
tests footprints for overlap. This package is the ground floor of the scene format: it
imports no robot, task, engine or registry. Scene files are read and written, scenes
generated and scene sets resolved by :mod:`ocl.catalog`, with the registered robot and task
types; MuJoCo's MJCF worlds by :mod:`ocl.mjcf`.
"""

from __future__ import annotations

from ocl.scene.footprint import footprints_overlap
from ocl.scene.io import resolve, shipped_scenes_dir
from ocl.scene.model import (
    Box,
    Cylinder,
    MassProperties,
    Mesh,
    Pose2D,
    PoseNoise,
    Robot,
    Scene,
    SceneObject,
    Shape,
    Shelf,
    StaticBox,
    TaskSpec,
    Uncertainty,
)
from ocl.scene.parse import INERTIA_SLACK

__all__ = [
    "INERTIA_SLACK", "Box", "Cylinder", "MassProperties", "Mesh", "Pose2D", "PoseNoise", "Robot",
    "Scene", "SceneObject", "Shape", "Shelf", "StaticBox", "TaskSpec", "Uncertainty",
    "footprints_overlap", "resolve", "shipped_scenes_dir",
]
