"""Tiny scenes shared by the planner, executor and CLI tests."""

from __future__ import annotations

from ocl.conformance import tiny_scene
from ocl.scene import Scene


def target_scene(blocker_y: float | None, target_x: float = 0.25) -> Scene:
    """A target cylinder straight ahead of the gripper, and either a box partly in the way
    (``blocker_y``: its y offset from the straight line) or a far bystander box."""
    second = ({"name": "box", "shape": "box", "half_extents": [0.03, 0.03, 0.05],
               "pose": [0.12, blocker_y, 0.0]} if blocker_y is not None else
              {"name": "far", "shape": "box", "half_extents": [0.03, 0.03, 0.05],
               "pose": [0.3, 0.22, 0.0]})
    return tiny_scene([
        {"name": "target", "shape": "cylinder", "radius": 0.03, "half_height": 0.05,
         "pose": [target_x, 0.0, 0.0]}, second], initial=(-0.05, 0.0, 0.0))


def reach_scene() -> Scene:
    """The target behind a box slightly off the straight line: planning has work to do."""
    return target_scene(-0.06)


def free_scene() -> Scene:
    """The target in free space, straight ahead, nothing in the way."""
    return target_scene(None, target_x=0.2)
