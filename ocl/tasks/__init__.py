"""Tasks: plugins, found by name, like physics engines (see :mod:`ocl.tasks.base`).

A task type is a :class:`~ocl.tasks.base.TaskType` (its scene fields, its
:class:`~ocl.tasks.base.Task` class, its cost weights, its scene generator) exposed by a
module as ``TASK_TYPE``. Types are found, in this order:

1. OCL's own, :data:`BUILTIN`: ``reach`` (reaching in clutter, the paper's task) and
   ``push`` (pushing an object into a goal region);
2. the entry-point group ``ocl.tasks`` of installed packages
   (``name = "package.module:TASK_TYPE"``);
3. :func:`register_task` at run time (``register_task("mytask", "my_module:TASK_TYPE")``,
   or a :class:`~ocl.tasks.base.TaskType` itself). A registration by import path reaches the
   experiment runner's worker processes too.

The lookup is :class:`ocl.registry.Registry`'s, shared with the other seams. This package
imports no task module itself (a type's module is imported the first time the type is asked
for), and no task module imports it back: the package points at its plug-ins and nothing
points at it from below (the scene catalog, :mod:`ocl.catalog`, and the planner config,
:mod:`ocl.config`, which read it, sit above). Random scenes of a type come from
:func:`ocl.catalog.generate_scene`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ocl.errors import SceneError
from ocl.registry import Registry

if TYPE_CHECKING:
    from ocl.params import TaskWeights
    from ocl.scene.model import Scene
    from ocl.tasks.base import Task, TaskType

ENTRY_POINT_GROUP = "ocl.tasks"
BUILTIN: dict[str, str] = {
    "reach": "ocl.tasks.reach:TASK_TYPE",
    "push": "ocl.tasks.push:TASK_TYPE",
}
"""OCL's own task types: name -> ``module:attribute``."""
DEFAULT = "reach"
"""The type of a scene whose ``task:`` section names none (every scene file before tasks
became a seam)."""


def _shape(name: str, value: Any) -> str | None:
    """What is wrong with ``value`` as a task type (None: nothing). Checked by shape, not by
    class: the registry imports no task module (see above)."""
    if all(hasattr(value, a) for a in ("parse_params", "dump_params", "task", "fields")):
        return None
    return "is not an ocl.tasks.base.TaskType"


_TASKS: Registry[TaskType] = Registry(
    kind="task type", group=ENTRY_POINT_GROUP, builtin=BUILTIN, error=SceneError,
    unknown="no task type {name!r}; registered: {names} (a task registers under the "
            "entry-point group {group!r}, or with ocl.tasks.register_task)",
    check=_shape, attribute="TASK_TYPE")
_registered = _TASKS.registered
_loaded = _TASKS.loaded


def available_tasks() -> list[str]:
    """Names of every known task type, OCL's own first."""
    return _TASKS.names()


def register_task(name: str, source: Any) -> None:
    """Make task type ``name`` known at run time: ``source`` is ``"module:attribute"`` (a
    :class:`~ocl.tasks.base.TaskType`) or the TaskType itself."""
    _TASKS.register(name, source)


def registrations() -> dict[str, str]:
    """The run-time registrations made by import path (what worker processes replay)."""
    return _TASKS.registrations()


def task_type(name: str) -> TaskType:
    """The task type called ``name`` (imports its module on first use)."""
    return _TASKS.load(name)


def module_of(name: str) -> str:
    """Where task type ``name`` is defined (for ``ocl tasks``)."""
    return _TASKS.module_of(name, lambda kind: kind.task)


def task_of(scene: Scene, weights: TaskWeights | None = None) -> Task:
    """The task of ``scene``, with cost ``weights`` (default: the type's own defaults; a
    planner config gives its own with :meth:`ocl.config.PlannerConfig.task_of`)."""
    return task_type(scene.task.type).task(scene, weights)


def subject_of(scene: Scene) -> str | None:
    """The name of the object ``scene``'s task is about (:attr:`TaskType.subject`)."""
    field = task_type(scene.task.type).subject
    return None if field is None else getattr(scene.task.params, field)


def with_subject(scene: Scene, name: str) -> Scene:
    """``scene`` with ``name`` as the object its task is about."""
    import dataclasses

    kind = task_type(scene.task.type)
    if kind.subject is None:
        raise SceneError(f"a {scene.task.type!r} task is about no one object")
    params = dataclasses.replace(scene.task.params, **{kind.subject: name})
    return scene.replace(task=dataclasses.replace(scene.task, params=params))


__all__ = ["BUILTIN", "DEFAULT", "ENTRY_POINT_GROUP", "available_tasks", "module_of",
           "register_task", "registrations", "subject_of", "task_of", "task_type",
           "with_subject"]
