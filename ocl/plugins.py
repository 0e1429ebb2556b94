"""Run-time registrations of every plug-in seam, carried to worker processes.

Plug-ins installed as packages (entry points) are found by every process on its own; those
registered at run time by import path (:func:`ocl.tasks.register_task`,
:func:`ocl.optimizers.register_optimizer`, :func:`ocl.risk.register_risk_measure`,
:func:`ocl.robots.register_robot`) live in
the registering process only. :func:`run_time_registrations` collects them, and the
experiment runner's workers :func:`replay` them before an episode, so that a plug-in
registered in a script reaches every worker. (A registration of a class object rather than
an import path cannot be carried; workers find such a plug-in only if it is installed.)
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from ocl import optimizers, risk, robots, tasks

Registration = tuple[str, str, str]
"""``(seam, name, "module:attribute")``."""

_SEAMS: dict[str, tuple[Callable[[], dict[str, str]], Callable[[str, Any], None]]] = {
    "tasks": (tasks.registrations, tasks.register_task),
    "optimizers": (optimizers.registrations, optimizers.register_optimizer),
    "risk_measures": (risk.registrations, risk.register_risk_measure),
    "robots": (robots.registrations, robots.register_robot),
}


def run_time_registrations() -> tuple[Registration, ...]:
    """Every registration made by import path in this process, sorted."""
    return tuple(sorted((seam, name, source) for seam, (listed, _) in _SEAMS.items()
                        for name, source in listed().items()))


def replay(registrations: Iterable[Registration]) -> None:
    """Make each registration in this process (those already in force are left alone)."""
    for seam, name, source in registrations:
        listed, register = _SEAMS[seam]
        if listed().get(name) != source:
            register(name, source)
