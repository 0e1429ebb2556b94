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
robot"). The lookup is :class:`ocl.registry.Registry`'s, shared with the other seams. This
package imports no robot module itself (a type's module is imported the first time the type
is asked for), so that the scene layer, on which the robot modules build, can look a type up
without importing it.
"""

from __future__ import annotations

import collections
from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING, Any

from ocl.errors import SceneError
from ocl.registry import Registry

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


def _shape(name: str, value: Any) -> str | None:
    """What is wrong with ``value`` as robot type ``name`` (None: nothing). Checked by shape,
    not by class: the registry imports no robot module (see above)."""
    if not all(hasattr(value, a) for a in ("joint_names", "parse_params", "dump_params",
                                           "model", "fields")):
        return "is not an ocl.robots.base.RobotType"
    if value.name != name:
        return f"calls itself {value.name!r}"
    return None


def _forget_descriptions() -> None:
    """Drop the robot descriptions made so far (a registration may change a type)."""
    _descriptions.clear()


_ROBOTS: Registry[RobotType] = Registry(
    kind="robot type", group=ENTRY_POINT_GROUP, builtin=BUILTIN, error=SceneError,
    unknown="no robot type {name!r}; registered: {names} (a robot registers under the "
            "entry-point group {group!r}, or with ocl.robots.register_robot)",
    check=_shape, attribute="ROBOT_TYPE", forget=_forget_descriptions)
_registered = _ROBOTS.registered
_loaded = _ROBOTS.loaded


def available_robots() -> list[str]:
    """Names of every known robot type, OCL's own first."""
    return _ROBOTS.names()


class _Names(Mapping[str, Any]):
    """The registry as a read-only mapping, name -> source, read afresh on every use (so
    that entry points and run-time registrations show up)."""

    def __getitem__(self, name: str) -> Any:
        return _ROBOTS.sources()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(available_robots())

    def __len__(self) -> int:
        return len(_ROBOTS.sources())


ROBOT_TYPES: Mapping[str, Any] = _Names()
"""Every registered robot type's name -> where it is defined (``module:attribute``), in
:func:`available_robots` order."""


def register_robot(name: str, source: Any) -> None:
    """Make robot type ``name`` known at run time: ``source`` is ``"module:attribute"`` (a
    :class:`~ocl.robots.base.RobotType`) or the RobotType itself."""
    _ROBOTS.register(name, source)


def registrations() -> dict[str, str]:
    """The run-time registrations made by import path (what worker processes replay)."""
    return _ROBOTS.registrations()


def replay(registered: Mapping[str, str]) -> None:
    """Register ``registered`` (a :func:`registrations` of another process) here, leaving
    registrations that are already the same alone."""
    for name, source in registered.items():
        if registrations().get(name) != source:
            register_robot(name, source)


def robot_type(name: str) -> RobotType:
    """The robot type called ``name`` (imports its module on first use)."""
    return _ROBOTS.load(name)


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
    return _ROBOTS.module_of(name, lambda kind: kind.model)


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
