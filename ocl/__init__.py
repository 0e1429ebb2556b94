"""OCL: robust physics-based manipulation by interleaving open and closed-loop execution.

The names a user or an engine author needs are importable from here (see :data:`__all__`);
each is loaded on first use, so ``import ocl`` itself loads no engine, numpy or matplotlib.
The package's layers: :mod:`ocl.scene` (scene files), :mod:`ocl.backend` (the engine
contract; adapters in ``ocl.backends``), :mod:`ocl.robots`, :mod:`ocl.planning`,
:mod:`ocl.execution`, :mod:`ocl.experiment`, :mod:`ocl.conformance`, :mod:`ocl.cli`.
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
    # the engine contract
    "PhysicsBackend": "ocl.backend", "WorldParams": "ocl.backend", "Observation": "ocl.backend",
    "RolloutBatch": "ocl.backend", "RolloutResult": "ocl.backend", "StepInfo": "ocl.backend",
    "create_backend": "ocl.backend", "available_backends": "ocl.backend",
    "backend_class": "ocl.backend", "default_exec_backend": "ocl.backend",
    "check_backend": "ocl.conformance",
    # scenes
    "Scene": "ocl.scene", "from_dict": "ocl.scene", "save_scene": "ocl.scene",
    "load_scene": "ocl.scene",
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
_ALIASES = {"load_scene": "load", "save_scene": "save"}

__all__ = ["BackendError", "ConfigError", "Episode", "EpisodeReport", "ExecutionError", "METHODS",
           "MetricsError", "OCLError", "Observation", "PhysicsBackend", "PlanResult", "Planner",
           "PlannerConfig", "PlanningError", "RolloutBatch", "RolloutResult", "Scene",
           "SceneError", "Segment", "StepInfo", "WorldParams", "available_backends",
           "backend_class", "check_backend", "create_backend", "default_exec_backend",
           "expected_metric", "from_dict", "get_segments", "load_scene", "maximal_metric",
           "metric_states", "real_world_metric", "run_episode", "run_experiment", "save_scene",
           "segment_metrics"]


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
        Observation,
        PhysicsBackend,
        RolloutBatch,
        RolloutResult,
        StepInfo,
        WorldParams,
        available_backends,
        backend_class,
        create_backend,
        default_exec_backend,
    )
    from ocl.config import PlannerConfig
    from ocl.conformance import check_backend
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
    from ocl.methods import METHODS
    from ocl.planning.graph import Segment, get_segments
    from ocl.planning.metrics import (
        expected_metric,
        maximal_metric,
        metric_states,
        real_world_metric,
        segment_metrics,
    )
    from ocl.planning.planner import Planner, PlanResult
    from ocl.scene import Scene, from_dict
    from ocl.scene import load as load_scene
    from ocl.scene import save as save_scene
