"""The range every number of a scene file may take, and the physics-step budget of a plan.

A value outside its range is rejected when the scene loads, with one error naming the
field, the value and the range (:mod:`ocl.scene.parse`). The ranges are those a real
shelf scene can have, wide enough for every scene OCL ships or generates and narrow
enough that no accepted value can overflow an engine (an object 1e300 m across) or make
a single episode endless (a control duration of days): ``horizon × dt / timestep``, the
physics steps of one plan, is at most :data:`MAX_PLAN_STEPS`. docs/design.md ("Bad input
and interrupts") has the table users read; :func:`table` prints it from these values.
"""

from __future__ import annotations

import math

from ocl.fields import FILE_BYTES, Range, show_range

POSITION: Range = (-10.0, 10.0)
"""m: shelf ``x_min``, ``y_center``, ``surface_z``; obstacle ``pos``; an arm's base
x, y, z; a mesh's ``com``; a non-arm robot's initial joint values (m or rad)."""
SHELF_SIZE: Range = (0.05, 10.0)
"""m: shelf ``depth`` and ``width``."""
SLAB: Range = (0.001, 1.0)
"""m: shelf ``thickness``, ``wall_thickness``."""
WALL_HEIGHT: Range = (0.001, 2.0)
"""m: shelf ``wall_height``."""
OBJECT_SIZE_MIN = 0.001
"""m: the smallest half-size of an object (half extent, radius, half height)."""
OBSTACLE_SIZE: Range = (0.001, 10.0)
"""m: an obstacle's half extents."""
ANGLE: Range = (-2 * math.pi, 2 * math.pi)
"""rad: every yaw (objects, obstacles, an arm's base)."""
MASS: Range = (0.001, 100.0)
"""kg: object masses, the gripper's mass, the uncertainty's mass bounds."""
FRICTION: Range = (0.001, 5.0)
"""Friction coefficients of objects and the uncertainty's friction bounds."""
SIZE_SCALE: Range = (0.5, 2.0)
"""The uncertainty's size-scale bounds."""
NOISE_POSITION: Range = (0.0, 0.1)
"""m: pose-noise radius."""
NOISE_YAW: Range = (0.0, math.pi)
"""rad: pose-noise yaw."""
MESH_SCALE: Range = (0.001, 1000.0)
"""A mesh object's ``scale``."""
INERTIA_PER_KG: Range = (1e-12, 100.0)
"""m²: principal moments of a mesh's mass properties (kg m² per kg)."""
VOLUME: Range = (0.0, 1000.0)
"""m³: a mesh's solid volume."""
TIMESTEP: Range = (1e-4, 0.05)
"""s: the physics timestep."""
DT: Range = (1e-4, 10.0)
"""s: the control duration (also at least the timestep, and a whole multiple of it)."""
HORIZON: Range = (1, 1000)
"""Control steps of a plan."""
MAX_PLAN_STEPS = 20_000
"""Physics steps of one plan (``horizon × dt / timestep``); 200 in the default scene."""
GOAL_ALPHA: Range = (1e-6, 1e6)
"""cm² + w_φ deg²: the task's terminal-set level."""
TOPPLE_ANGLE: Range = (1e-3, math.pi)
"""rad: the tilt past which an object counts as toppled."""
DROP_MARGIN: Range = (1e-4, 10.0)
"""m: how far an object must fall or leave the shelf to count as dropped."""
PLANAR_VELOCITY_LIMIT = (5.0, 5.0, 4 * math.pi)
"""m/s, m/s, rad/s: the planar gripper's largest velocity bounds (slide x, slide y, yaw)."""
GRIPPER_SIZE: Range = (0.001, 0.5)
"""m: the planar gripper's palm half extents, finger length and opening."""
FINGER_THICKNESS: Range = (0.001, 0.1)
"""m: the planar gripper's finger half thickness."""
GRIPPER_OFFSET: Range = (0.0, 0.5)
"""m: the planar gripper's grasp depth and clearance."""


def object_size_max(depth: float, width: float) -> float:
    """m: the largest half-size of an object on a shelf: half its larger side."""
    return max(depth, width) / 2


def table() -> list[tuple[str, str]]:
    """(fields, range) rows of the bounds: the table in docs/design.md (a test keeps the
    two equal)."""
    return [
        ("shelf x_min, y_center, surface_z; obstacle pos; an arm's base x, y, z; mesh com",
         show_range(POSITION, "m")),
        ("shelf depth, width", show_range(SHELF_SIZE, "m")),
        ("shelf thickness, wall_thickness", show_range(SLAB, "m")),
        ("shelf wall_height", show_range(WALL_HEIGHT, "m")),
        ("object half_extents, radius, half_height, footprint_radius",
         f"[{OBJECT_SIZE_MIN:g}, max(depth, width) / 2] m"),
        ("obstacle half_extents", show_range(OBSTACLE_SIZE, "m")),
        ("every yaw", "[-2π, 2π] rad"),
        ("object mass, gripper mass, uncertainty mass bounds", show_range(MASS, "kg")),
        ("object friction, uncertainty friction bounds", show_range(FRICTION)),
        ("uncertainty size_scale bounds", show_range(SIZE_SCALE)),
        ("pose noise position / yaw", f"{show_range(NOISE_POSITION, 'm')} / [0, π] rad"),
        ("mesh scale", show_range(MESH_SCALE)),
        ("mesh inertia (per kg) / volume", f"{show_range(INERTIA_PER_KG, 'm²')} / "
                                           f"{show_range(VOLUME, 'm³')}"),
        ("task timestep", show_range(TIMESTEP, "s")),
        ("task dt", f"{show_range(DT, 's')}, a whole multiple of timestep"),
        ("task horizon", f"integer in {show_range(HORIZON)}"),
        ("horizon × dt / timestep", f"at most {MAX_PLAN_STEPS} physics steps"),
        ("task goal_alpha / topple_angle / drop_margin",
         f"{show_range(GOAL_ALPHA)} / {show_range(TOPPLE_ANGLE, 'rad')} / "
         f"{show_range(DROP_MARGIN, 'm')}"),
        ("planar velocity bounds", "lower < 0 < upper, each within 5 m/s (x, y), 4π rad/s "
                                   "(yaw)"),
        ("an arm's velocity bounds (the Panda, the KUKA)",
         "lower < 0 < upper, each within the URDF's joint limit"),
        ("non-arm initial joints", show_range(POSITION, "m or rad")),
        ("gripper palm half extents, finger length, opening", show_range(GRIPPER_SIZE, "m")),
        ("gripper finger_half_thickness", show_range(FINGER_THICKNESS, "m")),
        ("gripper grasp_depth, clearance", show_range(GRIPPER_OFFSET, "m")),
        ("a scene, config or report file", f"at most {FILE_BYTES // 2**20} MiB"),
    ]
