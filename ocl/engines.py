"""The engine registry: physics backends found by name through the entry-point group
``ocl.backends``, as a third-party engine registers one.

It sits above the engine contract (:mod:`ocl.backend`) and the adapters that implement it
(``ocl.backends.*``, registered in OCL's own ``pyproject.toml`` exactly as an outside
engine would be), so that the contract imports no adapter and no adapter imports the
registry. Which engine plays the real world by default is :data:`EXECUTION_PAIRS`'s, not an
accident of names.
"""

from __future__ import annotations

import importlib.metadata
from typing import Any

from ocl.backend import PhysicsBackend, WorldParams
from ocl.errors import BackendError
from ocl.scene import Scene

ENTRY_POINT_GROUP = "ocl.backends"

def _entry_points() -> dict[str, importlib.metadata.EntryPoint]:
    return {ep.name: ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


def available_backends() -> list[str]:
    """Names of every registered backend (installed or not), sorted."""
    return sorted(_entry_points())


def backend_class(name: str) -> type[PhysicsBackend]:
    """The backend class registered as ``name``; a clear error if unknown or not installed."""
    eps = _entry_points()
    if name not in eps:
        known = ", ".join(sorted(eps)) or "none"
        raise BackendError(
            f"unknown physics backend {name!r}; available: {known} (a third-party engine "
            f"registers a PhysicsBackend under the entry-point group {ENTRY_POINT_GROUP!r})")
    try:
        cls = eps[name].load()
    except ImportError as e:
        missing = (e.name or "").split(".")[0]
        hint = (f"; install it with: pip install {missing}" if missing and missing != "ocl"
                else "; reinstall OCL or the package that registered it")
        raise BackendError(
            f"physics backend {name!r} is registered ({eps[name].value}) but cannot be "
            f"imported: {e}{hint}") from None
    if not (isinstance(cls, type) and issubclass(cls, PhysicsBackend)):
        raise BackendError(f"entry point {name!r} ({eps[name].value}) is not a PhysicsBackend")
    return cls


EXECUTION_PAIRS: dict[str, str] = {"mujoco": "pybullet", "pybullet": "mujoco"}
"""The engine that plays the real world by default for a planning engine: OCL's two play
each other's real world. A plan made in any other engine executes in MuJoCo unless an
execution engine is named; registering an engine never changes these defaults."""
DEFAULT_EXECUTION = "mujoco"


def default_exec_backend(plan_backend: str) -> str:
    """The engine that plays the real world by default when planning in ``plan_backend``
    (:data:`EXECUTION_PAIRS`, else :data:`DEFAULT_EXECUTION`)."""
    return EXECUTION_PAIRS.get(plan_backend, DEFAULT_EXECUTION)


def create_backend(name: str, scene: Scene, params: WorldParams | None = None,
                   **kwargs: Any) -> PhysicsBackend:
    """Build the backend ``name`` for ``scene`` with world ``params`` (default: nominal)."""
    return backend_class(name)(scene, params, **kwargs)


def backend_versions() -> dict[str, str]:
    """``{name: engine version or the reason it cannot load}`` for every registered backend."""
    out = {}
    for name in available_backends():
        try:
            out[name] = backend_class(name).engine_version()
        except BackendError as e:
            out[name] = f"unavailable: {e}"
    return out
