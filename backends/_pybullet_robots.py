"""The PyBullet adapter's robot builders: one per robot type, registered by type name.

A builder class knows its robot's part of the full state (its size and its value at given
joints, without a client); an instance is the robot in one ``DIRECT`` client
(:class:`ocl.backends._pybullet_world._World`): it builds the robot's multibody on every
state load, drives it (the control law), reads its state back and gives G, the forward
axis and, where Bullet computes them, the gripper's Jacobians. The world looks the builder
up by ``scene.robot.type`` (:func:`builder_class`) and never tests a robot type itself.
Every builder keeps these conventions, which the world relies on:

- The robot's part of the full state comes first and starts with its ``n`` joint values
  and their ``n`` velocities (the robot type's joint order); what follows (the velocity
  command in force, an arm's integrated command and held fingers) is the builder's.
- :meth:`~PyBulletRobotBuilder.command` is called once per control step with the joint
  velocities, :meth:`~PyBulletRobotBuilder.substep` before every physics step of it.
- :attr:`~PyBulletRobotBuilder.body` is the multibody whose contacts with the static body
  are the static-contact event.

The planar gripper's builder is :mod:`ocl.backends._pybullet_planar`, the Panda's
:mod:`ocl.backends._pybullet_arm`. A new robot type adds its builder's module and one line
in :data:`BUILDERS`.
"""

from __future__ import annotations

from typing import Any, ClassVar, Protocol

import numpy as np

from ocl.backend import GripperKinematics
from ocl.errors import BackendError
from ocl.scene import Scene

from . import _pybullet_arm, _pybullet_planar


class PyBulletRobotBuilder(Protocol):
    """One robot type in PyBullet (the conventions: module docstring)."""

    provides_kinematics: ClassVar[bool]
    """Whether :meth:`kinematics` gives the gripper's Jacobians (what inverse kinematics
    needs); if not, the backend says it provides no gripper kinematics for this robot."""
    body: int
    """The robot's body id in the client (valid after :meth:`build`)."""

    @staticmethod
    def state_size(scene: Scene) -> int:
        """Length of the robot's part of the full state."""
        ...

    @staticmethod
    def state(scene: Scene, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The robot's part of the full state at joints ``q`` moving at ``qd``, which is
        also the command; held joints held."""
        ...

    def __init__(self, pb: Any, kw: dict[str, int], scene: Scene, render: bool) -> None:
        """The robot of ``scene`` in the client ``kw`` of the pybullet module ``pb``
        (visual shapes only with ``render``)."""
        ...

    def build(self, s: np.ndarray) -> int:
        """Create the robot in its state ``s`` (in a world just reset) and return its body
        id; the command in ``s`` is in force."""
        ...

    def command(self, u: np.ndarray) -> None:
        """The joint-velocity command ``u`` (n,) for the control step that follows."""
        ...

    def substep(self, h: float) -> None:
        """Called before every physics step of ``h`` seconds."""
        ...

    def read(self) -> np.ndarray:
        """The robot's part of the full state, as it stands."""
        ...

    def gripper_frame(self) -> tuple[np.ndarray, np.ndarray]:
        """G and the forward axis (3,), from Bullet's kinematics of the robot as it
        stands."""
        ...

    def kinematics(self, joints: np.ndarray) -> GripperKinematics:
        """G, the gripper frame and its Jacobians at ``joints`` (n,): moves the robot there
        without stepping (only where :attr:`provides_kinematics`)."""
        ...


BUILDERS: dict[str, type[PyBulletRobotBuilder]] = {
    "planar_gripper": _pybullet_planar.PlanarGripperBuilder,
    "panda": _pybullet_arm.PandaBuilder,
}
"""Robot type name -> its PyBullet builder."""


def builder_class(scene: Scene) -> type[PyBulletRobotBuilder]:
    """The builder of ``scene``'s robot; a :class:`BackendError` for a type without one."""
    kind = scene.robot.type
    if kind not in BUILDERS:
        raise BackendError(f"pybullet: robot type {kind!r} is not supported by the pybullet "
                           f"backend (supported: {', '.join(map(repr, BUILDERS))})")
    return BUILDERS[kind]
