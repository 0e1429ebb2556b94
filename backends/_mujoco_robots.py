"""The MuJoCo adapter's robot builders: one per robot type, registered by type name.

A builder puts its robot into the scene's ``MjSpec`` (bodies, joints, actuators, the site
of G) and tells :class:`~ocl.backends.mujoco.MuJoCoBackend` the little it needs to know of
it; the backend looks the builder up by ``scene.robot.type`` (:func:`builder`) and never
tests a robot type itself. Every builder keeps these conventions, which the backend relies
on:

- The robot is built right after the static body, before any object, so its ``n`` joints
  (the robot type's joint order) are the first ``n`` entries of ``qpos`` and ``qvel``.
- Its actuators are the scene's first ``2 n``: ``n`` ``intvelocity`` servos on those joints
  (their activations, the integrated commands, are the first ``n`` of ``act``), then ``n``
  ``velocity`` feed-forwards, both driven by the joint-velocity command (``docs/design.md``,
  "Velocity control"). The gains and force limits are the builder's.
- It adds a site named ``site`` at G whose z axis is the forward axis: the backend's
  sensors read G and the axis from it, ``mj_jacSite`` gives its Jacobians.
- :attr:`~MuJoCoRobotBuilder.root_body`: the body whose subtree is every robot body that
  counts for static contact (the backend's contact sensor matches it against the static
  body).
- :meth:`~MuJoCoRobotBuilder.held_joints`: joints held at a fixed value rather than
  controlled (an arm's fingers), which the backend puts there whenever it sets a state
  from joint values.

The planar gripper's builder is :mod:`ocl.backends._mujoco_planar`, the Panda's
:mod:`ocl.backends._mujoco_arm`. A new robot type adds its builder's module and one line in
:data:`BUILDERS`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import mujoco

from ocl.errors import BackendError
from ocl.scene import Scene

from . import _mujoco_arm, _mujoco_planar


class MuJoCoRobotBuilder(Protocol):
    """How one robot type is built in MuJoCo (the conventions: module docstring)."""

    @property
    def root_body(self) -> str:
        """The body whose subtree is the robot (its contact with the static body is the
        static-contact event)."""
        ...

    def build(self, spec: mujoco.MjSpec, site: str) -> None:
        """Add the robot, its actuators and the site ``site`` at G to ``spec``."""
        ...

    def held_joints(self) -> dict[str, float]:
        """Joint name -> the value it is held at (not controlled); empty if none."""
        ...


BUILDERS: dict[str, Callable[[Scene], MuJoCoRobotBuilder]] = {
    "planar_gripper": _mujoco_planar.PlanarGripperBuilder,
    "panda": _mujoco_arm.PandaBuilder,
}
"""Robot type name -> its MuJoCo builder (called with the scene)."""


def builder(scene: Scene) -> MuJoCoRobotBuilder:
    """The builder of ``scene``'s robot; a :class:`BackendError` for a type without one."""
    kind = scene.robot.type
    if kind not in BUILDERS:
        raise BackendError(f"mujoco: robot type {kind!r} is not supported "
                           f"(supported: {', '.join(map(repr, BUILDERS))})")
    return BUILDERS[kind](scene)
