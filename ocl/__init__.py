"""OCL: robust physics-based manipulation by interleaving open and closed-loop execution.

The names a user or a plug-in author needs are importable from here (see :data:`__all__`):
scenes, the engine contract and its registry, the planner and its config, execution and
experiments, and the five seams — tasks (:class:`Task`, :class:`TaskType`), robots
(:class:`RobotType`, :class:`RobotModel`), engines (:class:`PhysicsBackend`), optimisers
(:class:`Optimizer`) and risk measures (:class:`WorldCombination`), each with its
registration function. Each name is loaded on first use, so ``import ocl`` itself loads no
engine, numpy or matplotlib. The layers, bottom up, are in ``docs/design.md`` ("Layers").
"""

from __future__ import annotations

import importlib
from pathlib import Path as _Path
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

# Installed, the top-level backends/ and scenes/ folders of the repository live inside this
# package as ocl.backends and ocl.scenes (see pyproject.toml). Run from a source checkout
# (``python -m ocl.cli`` in the repository), they sit beside it instead: let the package
# find them there. Installed copies are never redirected, since ocl/backends exists.
_here = _Path(__file__).resolve().parent
if not (_here / "backends").is_dir() and (_here.parent / "backends" / "__init__.py").is_file():
    __path__.append(str(_here.parent))
del _Path, _here

_EXPORTS: dict[str, str] = {
    # the engine contract and the engine registry
    "PhysicsBackend": "ocl.backend", "WorldParams": "ocl.backend", "Observation": "ocl.backend",
    "RolloutBatch": "ocl.backend", "RolloutResult": "ocl.backend", "StepInfo": "ocl.backend",
    "GripperKinematics": "ocl.backend",
    "create_backend": "ocl.engines", "available_backends": "ocl.engines",
    "backend_class": "ocl.engines", "default_exec_backend": "ocl.engines",
    "check_backend": "ocl.conformance",
    # scenes
    "Scene": "ocl.scene", "scene_from_dict": "ocl.catalog", "save_scene": "ocl.catalog",
    "load_scene": "ocl.catalog", "generate_scene": "ocl.catalog",
    # tasks
    "Task": "ocl.tasks.base", "TaskType": "ocl.tasks.base", "Marker": "ocl.tasks.base",
    "Costs": "ocl.tasks.base", "ClutterTask": "ocl.tasks.clutter",
    "ClutterParams": "ocl.tasks.clutter", "ClutterWeights": "ocl.tasks.clutter",
    "TaskWeights": "ocl.params", "register_task": "ocl.tasks",
    # robots
    "RobotType": "ocl.robots.base", "RobotModel": "ocl.robots.base",
    "GripperFrame": "ocl.robots.base", "VisualPart": "ocl.robots.base",
    "ConformanceCase": "ocl.robots.base", "RobotDescription": "ocl.robots.description",
    "Servo": "ocl.robots.description", "UrdfModel": "ocl.robots.urdf_model",
    "parse_urdf": "ocl.robots.urdf", "register_robot": "ocl.robots",
    # optimisers
    "Optimizer": "ocl.optimizers.base", "Scores": "ocl.optimizers.base",
    "Space": "ocl.optimizers.base", "register_optimizer": "ocl.optimizers",
    # risk measures
    "WorldCombination": "ocl.risk", "register_risk_measure": "ocl.risk",
    "get_combination": "ocl.risk",
    # declared parameters (tasks', optimisers' and the planner's)
    "Params": "ocl.fields", "param": "ocl.fields", "Field": "ocl.fields",
    # planning
    "Planner": "ocl.planning.planner", "PlanResult": "ocl.planning.planner",
    "PlannerConfig": "ocl.config", "get_segments": "ocl.planning.graph",
    "Segment": "ocl.planning.graph", "segment_metrics": "ocl.planning.metrics",
    "expected_metric": "ocl.planning.metrics", "maximal_metric": "ocl.planning.metrics",
    "real_world_metric": "ocl.planning.metrics", "metric_states": "ocl.planning.metrics",
    # execution
    "run_episode": "ocl.execution.executor", "Episode": "ocl.execution.executor",
    "EpisodeReport": "ocl.execution.episode", "METHODS": "ocl.methods",
    "run_experiment": "ocl.experiment.runner",
    # errors
    "OCLError": "ocl.errors", "SceneError": "ocl.errors", "ConfigError": "ocl.errors",
    "BackendError": "ocl.errors", "MetricsError": "ocl.errors", "PlanningError": "ocl.errors",
    "ExecutionError": "ocl.errors",
}
"""Public name -> the module that defines it."""
_ALIASES = {"load_scene": "load", "save_scene": "save", "scene_from_dict": "from_dict"}

__all__ = ["BackendError", "ClutterParams", "ClutterTask", "ClutterWeights", "ConfigError",
           "ConformanceCase", "Costs", "Episode", "EpisodeReport", "ExecutionError", "Field",
           "GripperFrame", "GripperKinematics", "METHODS", "Marker", "MetricsError", "OCLError",
           "Observation", "Optimizer", "Params", "PhysicsBackend", "PlanResult", "Planner",
           "PlannerConfig", "PlanningError", "RobotDescription", "RobotModel", "RobotType",
           "RolloutBatch", "RolloutResult", "Scene", "SceneError", "Scores", "Segment", "Servo",
           "Space", "StepInfo", "Task", "TaskType", "TaskWeights", "UrdfModel", "VisualPart",
           "WorldCombination", "WorldParams", "available_backends", "backend_class",
           "check_backend", "create_backend", "default_exec_backend", "expected_metric",
           "generate_scene", "get_combination", "get_segments", "load_scene", "maximal_metric",
           "metric_states", "param", "parse_urdf", "real_world_metric", "register_optimizer",
           "register_risk_measure", "register_robot", "register_task", "run_episode",
           "run_experiment", "save_scene", "scene_from_dict", "segment_metrics"]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'ocl' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), _ALIASES.get(name, name))
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])


if TYPE_CHECKING:
    from ocl.backend import (
        GripperKinematics,
        Observation,
        PhysicsBackend,
        RolloutBatch,
        RolloutResult,
        StepInfo,
        WorldParams,
    )
    from ocl.catalog import from_dict as scene_from_dict
    from ocl.catalog import generate_scene
    from ocl.catalog import load as load_scene
    from ocl.catalog import save as save_scene
    from ocl.config import PlannerConfig
    from ocl.conformance import check_backend
    from ocl.engines import available_backends, backend_class, create_backend, default_exec_backend
    from ocl.errors import (
        BackendError,
        ConfigError,
        ExecutionError,
        MetricsError,
        OCLError,
        PlanningError,
        SceneError,
    )
    from ocl.execution.episode import EpisodeReport
    from ocl.execution.executor import Episode, run_episode
    from ocl.experiment.runner import run_experiment
    from ocl.fields import Field, Params, param
    from ocl.methods import METHODS
    from ocl.optimizers import register_optimizer
    from ocl.optimizers.base import Optimizer, Scores, Space
    from ocl.params import TaskWeights
    from ocl.planning.graph import Segment, get_segments
    from ocl.planning.metrics import (
        expected_metric,
        maximal_metric,
        metric_states,
        real_world_metric,
        segment_metrics,
    )
    from ocl.planning.planner import Planner, PlanResult
    from ocl.risk import WorldCombination, get_combination, register_risk_measure
    from ocl.robots import register_robot
    from ocl.robots.base import ConformanceCase, GripperFrame, RobotModel, RobotType, VisualPart
    from ocl.robots.description import RobotDescription, Servo
    from ocl.robots.urdf import parse_urdf
    from ocl.robots.urdf_model import UrdfModel
    from ocl.scene import Scene
    from ocl.tasks import register_task
    from ocl.tasks.base import Costs, Marker, Task, TaskType
    from ocl.tasks.clutter import ClutterParams, ClutterTask, ClutterWeights
