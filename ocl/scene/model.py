"""The scene model: frozen values for a manipulation problem among objects on a shelf.

SI units, z up, angles in radians. Build scenes with :func:`ocl.catalog.load_scene` or
:func:`ocl.catalog.scene_from_dict`; frame conventions are in ``docs/design.md`` ("Scenes").
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from ocl.errors import SceneError

# ----------------------------------------------------------------------------------- shapes


@dataclass(frozen=True)
class Box:
    """A box given by its half-extents ``(hx, hy, hz)`` in metres."""

    half_extents: tuple[float, float, float]
    kind: Literal["box"] = "box"

    @property
    def half_height(self) -> float:
        return self.half_extents[2]

    @property
    def footprint_radius(self) -> float:
        """Radius of the circle that bounds the footprint in the x-y plane."""
        return math.hypot(self.half_extents[0], self.half_extents[1])

    def scaled(self, s: float) -> Box:
        hx, hy, hz = self.half_extents
        return Box((hx * s, hy * s, hz * s))

    def solid_inertia(self, mass: float) -> tuple[float, float, float]:
        """Diagonal inertia (kg m²) about the centre of a uniform solid box of ``mass``."""
        hx, hy, hz = self.half_extents
        return (mass / 3 * (hy**2 + hz**2), mass / 3 * (hx**2 + hz**2),
                mass / 3 * (hx**2 + hy**2))


@dataclass(frozen=True)
class Cylinder:
    """An upright cylinder: ``radius`` and ``half_height`` in metres (MuJoCo's convention)."""

    radius: float
    half_height: float
    kind: Literal["cylinder"] = "cylinder"

    @property
    def footprint_radius(self) -> float:
        return self.radius

    def scaled(self, s: float) -> Cylinder:
        return Cylinder(self.radius * s, self.half_height * s)

    def solid_inertia(self, mass: float) -> tuple[float, float, float]:
        """Diagonal inertia (kg m²) about the centre of a uniform solid upright cylinder:
        ``m (3 r² + L²) / 12`` about x and y with the full length ``L = 2 h``."""
        r, h = self.radius, self.half_height
        side = mass * (r**2 / 4 + h**2 / 3)
        return (side, side, mass * r**2 / 2)


@dataclass(frozen=True)
class MassProperties:
    """How a rigid mesh's mass is distributed, *per kilogram* (the mass itself is the
    object's, or the world's), at the mesh's ``scale``, in its body frame.

    ``com`` (m): the centre of mass; ``inertia`` (m², i.e. kg m² per kg): the principal
    moments about the centre of mass; ``frame``: the principal axes as a unit quaternion
    (w, x, y, z) in the body frame, so that the inertia tensor of mass ``m`` is
    ``m R(frame) diag(inertia) R(frame)^T``; ``volume`` (m³) of the solid they were computed
    from. :mod:`ocl.meshes.importer` computes them once, with trimesh, and both engines set them
    explicitly (their own mesh inertias disagree). Its importer puts the body origin at the
    centre of mass, so ``com`` is zero in imported scenes.
    """

    inertia: tuple[float, float, float]
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frame: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    volume: float = 0.0

    def scaled(self, s: float) -> MassProperties:
        """The same body grown uniformly by ``s``: com ``* s``, inertia per kg ``* s²``."""
        (i1, i2, i3), (cx, cy, cz) = self.inertia, self.com
        return MassProperties((i1 * s * s, i2 * s * s, i3 * s * s), (cx * s, cy * s, cz * s),
                              self.frame, self.volume * s**3)


@dataclass(frozen=True)
class Mesh:
    """A mesh object: a visual mesh ``file`` and the convex ``parts`` that collide, all in
    the object's body frame and scaled by ``scale``; their geometry is read by the backends.

    ``half_height`` is the height of the body origin above the mesh's lowest point when it
    rests upright, and ``footprint_radius`` the radius of the x-y circle about the body
    origin that bounds its footprint, both of the scaled mesh; the importer writes them (and
    ``mass_properties``) so that the core can place and check the object without reading the
    mesh. ``parts`` are convex meshes (OBJ), each its own collision geom in MuJoCo and a
    child of one compound shape in PyBullet; a mesh without ``parts`` and
    ``mass_properties`` can be loaded and drawn but not simulated (``ocl scene import``
    makes them).
    """

    file: str
    scale: float = 1.0
    half_height: float = 0.0
    footprint_radius: float = 0.0
    kind: Literal["mesh"] = "mesh"
    parts: tuple[str, ...] = ()
    mass_properties: MassProperties | None = None

    def scaled(self, s: float) -> Mesh:
        mp = self.mass_properties.scaled(s) if self.mass_properties is not None else None
        return dataclasses.replace(self, scale=self.scale * s, half_height=self.half_height * s,
                                   footprint_radius=self.footprint_radius * s,
                                   mass_properties=mp)

    @property
    def simulable(self) -> bool:
        """Whether the engines can build it: convex parts and mass properties are given."""
        return bool(self.parts) and self.mass_properties is not None


Shape = Box | Cylinder | Mesh

# ----------------------------------------------------------------------------- components


@dataclass(frozen=True)
class Pose2D:
    """A planar pose: position ``(x, y)`` in metres and heading ``yaw`` in radians."""

    x: float
    y: float
    yaw: float = 0.0


@dataclass(frozen=True)
class SceneObject:
    """An object on the shelf. ``mass`` in kg; ``friction`` is the sliding coefficient that
    governs its contacts with the shelf and the robot (see the backends for how each engine's
    combination rule is mapped)."""

    name: str
    shape: Shape
    pose: Pose2D
    mass: float = 0.6
    friction: float = 0.3
    color: tuple[float, float, float, float] = (0.6, 0.6, 0.65, 1.0)
    movable: bool = True


@dataclass(frozen=True)
class StaticBox:
    """A fixed box obstacle: centre ``pos`` (x, y, z), ``half_extents``, heading ``yaw``."""

    name: str
    pos: tuple[float, float, float]
    half_extents: tuple[float, float, float]
    yaw: float = 0.0


@dataclass(frozen=True)
class Shelf:
    """The support surface with back and side walls.

    The surface spans ``x in [x_min, x_min + depth]`` and ``y in [y_center - width/2,
    y_center + width/2]``; its top face is at ``surface_z``. Walls stand on the surface's back
    (+x) and side (±y) edges, ``wall_height`` above the top face. The front (-x) is open.
    """

    x_min: float = 0.0
    depth: float = 0.5
    y_center: float = 0.0
    width: float = 0.8
    surface_z: float = 0.0
    thickness: float = 0.02
    wall_height: float = 0.15
    wall_thickness: float = 0.02
    walls: tuple[str, ...] = ("back", "left", "right")

    @property
    def x_max(self) -> float:
        return self.x_min + self.depth

    @property
    def y_min(self) -> float:
        return self.y_center - self.width / 2

    @property
    def y_max(self) -> float:
        return self.y_center + self.width / 2

    def boxes(self) -> tuple[StaticBox, ...]:
        """The shelf as static boxes: the surface slab, then each wall."""
        cx = self.x_min + self.depth / 2
        t, h, wt = self.thickness, self.wall_height, self.wall_thickness
        top = self.surface_z
        out = [StaticBox("shelf_surface", (cx, self.y_center, top - t / 2),
                         (self.depth / 2, self.width / 2, t / 2))]
        wz = top + h / 2
        if "back" in self.walls:
            out.append(StaticBox("shelf_back", (self.x_max + wt / 2, self.y_center, wz),
                                 (wt / 2, self.width / 2 + wt, h / 2)))
        if "left" in self.walls:
            out.append(StaticBox("shelf_left", (cx, self.y_max + wt / 2, wz),
                                 (self.depth / 2, wt / 2, h / 2)))
        if "right" in self.walls:
            out.append(StaticBox("shelf_right", (cx, self.y_min - wt / 2, wz),
                                 (self.depth / 2, wt / 2, h / 2)))
        return tuple(out)


def _own_field(section: Any, name: str, what: str) -> Any:
    """``section.params.name``: a section's type's own field, read as the section's."""
    if name.startswith("__") or name == "params":
        raise AttributeError(name)
    try:
        return getattr(section.params, name)
    except AttributeError:
        raise AttributeError(f"a {what} of type {section.type!r} has no field {name!r}") from None


@dataclass(frozen=True)
class Robot:
    """The robot: its type, initial joint values and joint-velocity bounds ``b_l, b_u``,
    and ``params``, the type's own scene fields.

    What the joints are, the type's fields, their defaults and their validation live in
    the type's module in :mod:`ocl.robots` (the planar gripper's geometry, the Panda's base
    and finger opening); the parser copies the joint names here, so that the scene layer
    never asks the robot registry. Those fields read as attributes of the robot:
    ``robot.gripper`` is ``robot.params.gripper``.
    """

    type: str
    initial: tuple[float, ...]
    velocity_lower: tuple[float, ...]
    velocity_upper: tuple[float, ...]
    params: Any = None
    joint_names: tuple[str, ...] = ()
    """The type's joint names, in control order (set by the parser from the type)."""
    position_lower: tuple[float, ...] | None = None
    position_upper: tuple[float, ...] | None = None
    """The type's joint position limits, where it declares them (set by the parser)."""

    @property
    def is_arm(self) -> bool:
        """Whether the robot is an arm on a fixed base (its type has joint position limits)."""
        return self.position_lower is not None

    @property
    def n_joints(self) -> int:
        return len(self.initial)

    def __getattr__(self, name: str) -> Any:
        # Only called for names that are not fields: the robot type's own fields.
        return _own_field(self, name, "robot")


@dataclass(frozen=True)
class PoseNoise:
    """Bounds of the state uncertainty: position offset radius (m) and yaw offset (rad)."""

    position: float = 0.01
    yaw: float = 0.1


@dataclass(frozen=True)
class Uncertainty:
    """State uncertainty (pose noise, with per-object overrides) and model bounds.

    ``mass``, ``friction`` and ``size_scale`` are the closed intervals ``[l, u]`` from which
    each object's parameters are drawn in a randomised world (Table I: mass 0.5–0.8 kg,
    friction 0.2–0.4).
    """

    pose: PoseNoise = field(default_factory=PoseNoise)
    per_object: tuple[tuple[str, PoseNoise], ...] = ()
    mass: tuple[float, float] = (0.5, 0.8)
    friction: tuple[float, float] = (0.2, 0.4)
    size_scale: tuple[float, float] = (0.95, 1.05)

    def pose_noise(self, name: str) -> PoseNoise:
        return dict(self.per_object).get(name, self.pose)


@dataclass(frozen=True)
class TaskSpec:
    """The scene's ``task:`` section: which task (``type``, a name registered in
    :mod:`ocl.tasks`; ``reach`` when a file gives none), the timing every task shares —
    physics ``timestep`` (s), control duration ``dt`` (s), horizon ``N`` steps — and
    ``params``, the task type's own fields (the object it is about, its goal, ...), parsed
    and validated by the task's module.

    Those fields read as attributes: ``scene.task.goal_alpha`` is
    ``scene.task.params.goal_alpha``.
    """

    type: str = "reach"
    timestep: float = 0.005
    dt: float = 0.2
    horizon: int = 5
    params: Any = None

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return int(round(self.dt / self.timestep))

    def __getattr__(self, name: str) -> Any:
        # Only called for names that are not fields: the task type's own fields.
        return _own_field(self, name, "task")


@dataclass(frozen=True)
class Scene:
    """A whole manipulation problem: the robot, the static world, the objects, the state
    and model uncertainty, and the task (:class:`TaskSpec`; its behaviour is the task
    type's, :mod:`ocl.tasks`). Build with :func:`ocl.catalog.load_scene` or
    :func:`ocl.catalog.scene_from_dict`."""

    name: str
    robot: Robot
    shelf: Shelf
    objects: tuple[SceneObject, ...]
    task: TaskSpec
    obstacles: tuple[StaticBox, ...] = ()
    uncertainty: Uncertainty = field(default_factory=Uncertainty)
    planner: tuple[tuple[str, Any], ...] = ()
    source: str | None = field(default=None, compare=False)

    @property
    def object_names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.objects)

    def index(self, name: str) -> int:
        """The position of object ``name`` in :attr:`objects` (a scene error if none)."""
        names = self.object_names
        if name not in names:
            raise SceneError(f"scene {self.name!r} has no object {name!r}; objects: "
                             f"{', '.join(names)}")
        return names.index(name)

    def object(self, name: str) -> SceneObject:
        for o in self.objects:
            if o.name == name:
                return o
        raise SceneError(f"scene {self.name!r} has no object {name!r}; objects: "
                         f"{', '.join(self.object_names)}")

    @property
    def static_boxes(self) -> tuple[StaticBox, ...]:
        return self.shelf.boxes() + self.obstacles

    @property
    def movable_mask(self) -> tuple[bool, ...]:
        return tuple(o.movable for o in self.objects)

    def resting_z(self, obj: SceneObject, scale: float = 1.0) -> float:
        """Height of an upright object's body frame when it rests on the surface."""
        return self.shelf.surface_z + obj.shape.half_height * scale

    def replace(self, **changes: Any) -> Scene:
        return dataclasses.replace(self, **changes)

    def keep(self, objects: Sequence[int]) -> Scene:
        """The same scene with only the objects ``objects`` (indices, in that order); the
        uncertainty's per-object noise of the others is left out. The task's own fields
        name objects, so every object they name must be kept (the caller's to ensure)."""
        kept = tuple(self.objects[i] for i in objects)
        names = {o.name for o in kept}
        u = self.uncertainty
        return dataclasses.replace(
            self, objects=kept,
            uncertainty=dataclasses.replace(u, per_object=tuple(
                (k, v) for k, v in u.per_object if k in names)))

    def planner_overrides(self) -> dict[str, Any]:
        return dict(self.planner)


