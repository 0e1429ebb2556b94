"""Robot models: what the core needs of each robot type (see :mod:`ocl.robots.base`).

``robot_model(scene)`` returns the model of a scene's robot: the planar gripper
(:mod:`ocl.robots.planar`) or the Franka Panda (:mod:`ocl.robots.panda`).
"""

from __future__ import annotations

from ocl.robots.base import ROBOT_MODELS, GripperFrame, RobotModel, robot_model
from ocl.robots.panda import PandaModel
from ocl.robots.planar import PlanarGripperModel

ROBOT_MODELS.update({PlanarGripperModel.type: PlanarGripperModel, PandaModel.type: PandaModel})

__all__ = ["ROBOT_MODELS", "GripperFrame", "PandaModel", "PlanarGripperModel", "RobotModel",
           "robot_model"]
