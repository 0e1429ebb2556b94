"""Optimisers: plug-ins, found by name, like tasks, robots and engines.

An optimiser is one module: its parameters (a frozen :class:`~ocl.fields.Params` with
declared ranges) and an ask/tell :class:`~ocl.optimizers.base.Optimizer` that proposes
controls and learns from their scores without touching physics (the planning search does
the rollouts and the scoring for every optimiser alike). Types are found, in this order:

1. OCL's own, :data:`BUILTIN`: ``greedy`` (the default search's), ``paper`` (the paper's STO,
   Alg. 2, selected by the paper preset), ``cem``, ``mppi`` and ``mixture`` (greedy and MPPI
   sharing each batch);
2. the entry-point group ``ocl.optimizers`` of installed packages
   (``name = "package.module:Class"``);
3. :func:`register_optimizer` at run time (``register_optimizer("mine", "my_module:Mine")``
   or the class itself); a registration by import path reaches the experiment runner's
   worker processes too.

Chosen with ``--set optimizer=NAME`` (or ``optimizer: NAME`` in a config file or a scene's
``planner:`` section); ``ocl optimizers`` lists them with their parameters. This package
imports no optimiser module itself until one is asked for.
"""

from __future__ import annotations

import importlib
import importlib.metadata
from typing import TYPE_CHECKING, Any

from ocl.errors import ConfigError

if TYPE_CHECKING:
    from ocl.optimizers.base import Optimizer

ENTRY_POINT_GROUP = "ocl.optimizers"
BUILTIN: dict[str, str] = {
    "greedy": "ocl.optimizers.greedy:Greedy",
    "paper": "ocl.optimizers.greedy:PaperSTO",
    "cem": "ocl.optimizers.cem:CEM",
    "mppi": "ocl.optimizers.mppi:MPPI",
    "mixture": "ocl.optimizers.mixture:Mixture",
}
"""OCL's own optimisers: name -> ``module:Class``."""
DEFAULT = "greedy"

_registered: dict[str, Any] = {}
_loaded: dict[str, type[Optimizer]] = {}


def _sources() -> dict[str, Any]:
    eps = {ep.name: ep.value for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}
    return {**BUILTIN, **eps, **_registered}


def available_optimizers() -> list[str]:
    """Names of every known optimiser, OCL's own first."""
    names = list(_sources())
    return [n for n in BUILTIN if n in names] + sorted(n for n in names if n not in BUILTIN)


def register_optimizer(name: str, source: Any) -> None:
    """Make optimiser ``name`` known at run time: ``source`` is ``"module:Class"`` or an
    :class:`~ocl.optimizers.base.Optimizer` subclass."""
    if not isinstance(name, str) or not name.isidentifier():
        raise ConfigError(f"an optimiser's name must be an identifier, got {name!r}")
    _registered[name] = source
    _loaded.pop(name, None)


def registrations() -> dict[str, str]:
    """The run-time registrations made by import path (what worker processes replay)."""
    return {n: s for n, s in _registered.items() if isinstance(s, str)}


def optimizer_type(name: str) -> type[Optimizer]:
    """The optimiser class called ``name`` (imports its module on first use)."""
    if name in _loaded:
        return _loaded[name]
    sources = _sources()
    if name not in sources:
        raise ConfigError(f"no optimiser {name!r}; registered: "
                          f"{', '.join(available_optimizers())} (an optimiser registers "
                          f"under the entry-point group {ENTRY_POINT_GROUP!r}, or with "
                          f"ocl.optimizers.register_optimizer)")
    source = sources[name]
    if isinstance(source, str):
        module, _, attr = source.partition(":")
        try:
            value = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as e:
            raise ConfigError(f"optimiser {name!r} is registered ({source}) but cannot be "
                              f"loaded: {e}") from None
    else:
        value = source
    # Checked by shape: the registry imports no optimiser module (see above).
    if not (isinstance(value, type) and all(hasattr(value, a) for a in (
            "init", "sample", "update", "incumbent", "params_type"))):
        raise ConfigError(f"optimiser {name!r} ({source}) is not an "
                          f"ocl.optimizers.base.Optimizer subclass")
    _loaded[name] = value
    return value


def module_of(name: str) -> str:
    """Where optimiser ``name`` is defined (for ``ocl optimizers``)."""
    source = _sources().get(name)
    if isinstance(source, str):
        return source.partition(":")[0]
    return optimizer_type(name).__module__


__all__ = ["BUILTIN", "DEFAULT", "ENTRY_POINT_GROUP", "available_optimizers", "module_of",
           "optimizer_type", "register_optimizer", "registrations"]
