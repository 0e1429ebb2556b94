"""Scenes: a manipulation problem as frozen values, loaded from YAML or JSON.

:mod:`~ocl.scene.model` holds the values, :mod:`~ocl.scene.parse` validates plain data into
them (a scene's ``task:`` section through its task type, :mod:`ocl.tasks`),
:mod:`~ocl.scene.io` reads and writes files (and finds the shipped scenes by name), and
:mod:`~ocl.scene.footprint` tests footprints for overlap. MuJoCo's MJCF worlds are read
and written by :mod:`ocl.mjcf`, above this layer. Random scenes are each task's own
(:func:`ocl.tasks.generate_scene`).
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
    TaskSpec,
    Uncertainty,
)
from ocl.scene.parse import INERTIA_SLACK, from_dict

__all__ = [
    "INERTIA_SLACK", "Box", "Cylinder", "MassProperties", "Mesh", "Pose2D", "PoseNoise", "Robot",
    "Scene", "SceneObject", "Shape", "Shelf", "StaticBox", "TaskSpec", "Uncertainty", "dumps",
    "footprints_overlap", "from_dict", "load", "read_data_file", "resolve", "save",
    "shipped_scenes_dir", "to_dict",
]
