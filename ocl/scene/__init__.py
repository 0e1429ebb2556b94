"""Scenes: the reaching-in-clutter task as frozen values, loaded from YAML or JSON.

:mod:`~ocl.scene.model` holds the values, :mod:`~ocl.scene.parse` validates plain data into
them, :mod:`~ocl.scene.io` reads and writes files (and finds the shipped scenes by name),
:mod:`~ocl.scene.footprint` tests footprints for overlap, and :mod:`~ocl.scene.generate`
makes random clutter scenes (it needs an engine, so it is not imported here), as
:mod:`~ocl.scene.mjcf` and :mod:`~ocl.scene.mjcf_export` read and write MuJoCo's MJCF worlds
(they need MuJoCo).
"""

from __future__ import annotations

from ocl.scene.footprint import footprints_overlap
from ocl.scene.io import dumps, load, read_data_file, resolve, save, shipped_scenes_dir, to_dict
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
    Task,
    Uncertainty,
)
from ocl.scene.parse import INERTIA_SLACK, from_dict

__all__ = [
    "INERTIA_SLACK", "Box", "Cylinder", "MassProperties", "Mesh", "Pose2D", "PoseNoise", "Robot",
    "Scene", "SceneObject", "Shape", "Shelf", "StaticBox", "Task", "Uncertainty", "dumps",
    "footprints_overlap", "from_dict", "load", "read_data_file", "resolve", "save",
    "shipped_scenes_dir", "to_dict",
]
