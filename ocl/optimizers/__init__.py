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
``planner:`` section); ``ocl optimizers`` lists them with their parameters. The lookup is
:class:`ocl.registry.Registry`'s, shared with the other seams. This package imports no
optimiser module itself until one is asked for.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ocl.errors import ConfigError
from ocl.registry import Registry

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


def _shape(name: str, value: Any) -> str | None:
    """What is wrong with ``value`` as an optimiser (None: nothing). Checked by shape: the
    registry imports no optimiser module (see above)."""
    if isinstance(value, type) and all(hasattr(value, a) for a in (
            "init", "sample", "update", "incumbent", "params_type")):
        return None
    return "is not an ocl.optimizers.base.Optimizer subclass"


_OPTIMIZERS: Registry[type[Optimizer]] = Registry(
    kind="optimiser", group=ENTRY_POINT_GROUP, builtin=BUILTIN, error=ConfigError,
    unknown="no optimiser {name!r}; registered: {names} (an optimiser registers under the "
            "entry-point group {group!r}, or with ocl.optimizers.register_optimizer)",
    check=_shape)
_registered = _OPTIMIZERS.registered
_loaded = _OPTIMIZERS.loaded


def available_optimizers() -> list[str]:
    """Names of every known optimiser, OCL's own first."""
    return _OPTIMIZERS.names()


def register_optimizer(name: str, source: Any) -> None:
    """Make optimiser ``name`` known at run time: ``source`` is ``"module:Class"`` or an
    :class:`~ocl.optimizers.base.Optimizer` subclass."""
    _OPTIMIZERS.register(name, source)


def registrations() -> dict[str, str]:
    """The run-time registrations made by import path (what worker processes replay)."""
    return _OPTIMIZERS.registrations()


def optimizer_type(name: str) -> type[Optimizer]:
    """The optimiser class called ``name`` (imports its module on first use)."""
    return _OPTIMIZERS.load(name)


def module_of(name: str) -> str:
    """Where optimiser ``name`` is defined (for ``ocl optimizers``)."""
    return _OPTIMIZERS.module_of(name)


__all__ = ["BUILTIN", "DEFAULT", "ENTRY_POINT_GROUP", "available_optimizers", "module_of",
           "optimizer_type", "register_optimizer", "registrations"]
