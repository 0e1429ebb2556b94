"""Robot types: plugins, found by name, like tasks and physics engines.

A robot type is one module and its description: the module defines its scene fields and
their validation, its :class:`~ocl.robots.base.RobotModel` (kinematics, footprint, the
parts the 3-D view draws, candidates) and the :class:`~ocl.robots.description.
RobotDescription` both engines build it from (a URDF, with the joints it drives, holds and
how), all gathered in one :class:`~ocl.robots.base.RobotType` exposed as ``ROBOT_TYPE``.
Types are found, in this order:

1. OCL's own, :data:`BUILTIN`: ``planar_gripper`` (the paper's planar parallel-jaw
   gripper), ``panda`` (the Franka Panda of ``pybullet_data``), ``kuka_iiwa`` (the KUKA
   LBR iiwa of ``pybullet_data``);
2. the entry-point group ``ocl.robots`` of installed packages
   (``name = "package.module:ROBOT_TYPE"``);
3. :func:`register_robot` at run time (``register_robot("myrobot", "my_module:ROBOT_TYPE")``,
   or a :class:`~ocl.robots.base.RobotType` itself). A registration by import path reaches
   the experiment runner's worker processes and PyBullet's rollout workers too.

Nothing outside a robot's own module tests a robot type (``docs/design.md``, "Adding a
robot"). This package imports no robot module itself (a type's module is imported the first
time the type is asked for), so that the scene layer, on which the robot modules build, can
look a type up without importing it.
"""

from __future__ import annotations

import collections
import importlib
import importlib.metadata
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING, Any

from ocl.errors import SceneError

if TYPE_CHECKING:
    from ocl.robots.base import RobotModel, RobotType
    from ocl.robots.description import RobotDescription
    from ocl.scene.model import Scene

ENTRY_POINT_GROUP = "ocl.robots"
BUILTIN: dict[str, str] = {
    "planar_gripper": "ocl.robots.planar:ROBOT_TYPE",
    "panda": "ocl.robots.panda:ROBOT_TYPE",
    "kuka_iiwa": "ocl.robots.kuka:ROBOT_TYPE",
}
"""OCL's own robot types: name -> ``module:attribute``."""
DEFAULT = "planar_gripper"
"""The type of a scene whose ``robot:`` section names none."""

_registered: dict[str, Any] = {}
_loaded: dict[str, RobotType] = {}


def _entry_points() -> dict[str, str]:
    return {ep.name: ep.value for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


def _sources() -> dict[str, Any]:
    """Every known type: name -> ``module:attribute`` or a RobotType (later sources win)."""
    return {**BUILTIN, **_entry_points(), **_registered}


def available_robots() -> list[str]:
    """Names of every known robot type, OCL's own first."""
    names = list(_sources())
    return [n for n in BUILTIN if n in names] + sorted(n for n in names if n not in BUILTIN)


class _Names(Mapping[str, Any]):
    """The registry as a read-only mapping, name -> source, read afresh on every use (so
    that entry points and run-time registrations show up)."""

    def __getitem__(self, name: str) -> Any:
        return _sources()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(available_robots())

    def __len__(self) -> int:
        return len(_sources())


ROBOT_TYPES: Mapping[str, Any] = _Names()
"""Every registered robot type's name -> where it is defined (``module:attribute``), in
:func:`available_robots` order."""


def register_robot(name: str, source: Any) -> None:
    """Make robot type ``name`` known at run time: ``source`` is ``"module:attribute"`` (a
    :class:`~ocl.robots.base.RobotType`) or the RobotType itself."""
    if not isinstance(name, str) or not name.isidentifier():
        raise SceneError(f"a robot type's name must be an identifier, got {name!r}")
    _registered[name] = source
    _loaded.pop(name, None)
    _descriptions.clear()


def registrations() -> dict[str, str]:
    """The run-time registrations made by import path (what worker processes replay)."""
    return {n: t for n, t in _registered.items() if isinstance(t, str)}


def replay(registered: Mapping[str, str]) -> None:
    """Register ``registered`` (a :func:`registrations` of another process) here, leaving
    registrations that are already the same alone."""
    for name, source in registered.items():
        if registrations().get(name) != source:
            register_robot(name, source)


def robot_type(name: str) -> RobotType:
    """The robot type called ``name`` (imports its module on first use)."""
    if name in _loaded:
        return _loaded[name]
    sources = _sources()
    if name not in sources:
        raise SceneError(f"no robot type {name!r}; registered: {', '.join(available_robots())} "
                         f"(a robot registers under the entry-point group "
                         f"{ENTRY_POINT_GROUP!r}, or with ocl.robots.register_robot)")
    source = sources[name]
    if isinstance(source, str):
        module, _, attr = source.partition(":")
        try:
            value = getattr(importlib.import_module(module), attr or "ROBOT_TYPE")
        except (ImportError, AttributeError) as e:
            raise SceneError(f"robot type {name!r} is registered ({source}) but cannot be "
                             f"loaded: {e}") from None
    else:
        value = source
    # Checked by shape, not by class: the registry imports no robot module (see above).
    if not all(hasattr(value, a) for a in ("joint_names", "parse_params", "dump_params",
                                           "model", "fields")):
        raise SceneError(f"robot type {name!r} ({source}) is not an ocl.robots.base.RobotType")
    if value.name != name:
        raise SceneError(f"robot type {name!r} ({source}) calls itself {value.name!r}")
    loaded: RobotType = value
    _loaded[name] = loaded
    return loaded


def robot_types() -> list[RobotType]:
    """Every robot type that loads, in :func:`available_robots` order (a registered type
    whose module cannot be loaded is left out here; asking for it by name says why)."""
    out = []
    for name in available_robots():
        try:
            out.append(robot_type(name))
        except SceneError:
            continue
    return out


def module_of(name: str) -> str:
    """Where robot type ``name`` is defined (for ``ocl robots``)."""
    source = _sources().get(name)
    if isinstance(source, str):
        return source.partition(":")[0]
    return robot_type(name).model.__module__


def robot_model(scene: Scene) -> RobotModel:
    """The model of ``scene``'s robot."""
    return robot_type(scene.robot.type).model(scene)


_descriptions: collections.OrderedDict[int, tuple[Scene, RobotDescription]] = \
    collections.OrderedDict()
_DESCRIPTIONS = 16
"""Scenes whose robot description is kept (the engines ask for it on every state load)."""


def description_of(scene: Scene) -> RobotDescription:
    """The description both engines build ``scene``'s robot from
    (:meth:`~ocl.robots.base.RobotModel.description`), made once per scene object."""
    hit = _descriptions.get(id(scene))
    if hit is not None and hit[0] is scene:
        _descriptions.move_to_end(id(scene))
        return hit[1]
    made = robot_model(scene).description()
    _descriptions[id(scene)] = (scene, made)
    if len(_descriptions) > _DESCRIPTIONS:
        _descriptions.popitem(last=False)
    return made


__all__ = ["BUILTIN", "DEFAULT", "ENTRY_POINT_GROUP", "ROBOT_TYPES", "available_robots",
           "description_of", "module_of", "register_robot", "registrations", "replay",
           "robot_model", "robot_type", "robot_types"]
