"""The scene model: frozen values for a reaching-in-clutter task, loaded from YAML or JSON.

A scene describes, in SI units with z up and angles in radians, the robot, the static shelf
and obstacles, the objects on the shelf, the target, the uncertainty bounds (state and
model, the paper's Table I) and the task timing. Loading validates every field; a bad file
raises one :class:`~ocl.errors.SceneError` that names the file, the field and what was
expected, and nothing half-loads. ``save`` followed by ``load`` gives an equal scene.

Frame conventions: the shelf surface's top face is at ``shelf.surface_z``; the robot reaches
along +x into the shelf; an object's pose is ``(x, y, yaw)`` of its body frame, which sits at
the object's geometric centre (boxes, cylinders) or, for imported meshes, at its centre of
mass ``half_height`` above its lowest point, so its resting height is
``surface_z + half_height``.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from ocl.errors import OCLError, SceneError


def shipped_scenes_dir() -> Path:
    """Folder of the scenes shipped with OCL (``default.yaml``, ...), found by bare name.

    The repository's top-level ``scenes/`` is installed as the package ``ocl.scenes``.
    """
    return Path(str(importlib.resources.files("ocl.scenes")))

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
        return Box(tuple(h * s for h in self.half_extents))  # type: ignore[arg-type]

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
    from. :mod:`ocl.meshes` computes them once, with trimesh, and both engines set them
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


@dataclass(frozen=True)
class GripperGeometry:
    """The planar parallel-jaw gripper, in its own frame (x forward, z up).

    The palm is a box centred at the robot frame's origin; two fingers of ``finger_length``
    stick out forward from the palm's front face, ``opening`` apart (inner faces). The robot
    frame moves at height ``z`` (palm centre), ``clearance`` above the shelf surface at its
    lowest point. The gripper point G lies between the fingers, ``grasp_depth`` in front of
    the palm's front face; the forward axis is the frame's +x.
    """

    palm_half_extents: tuple[float, float, float] = (0.02, 0.07, 0.03)
    finger_length: float = 0.08
    finger_half_thickness: float = 0.008
    opening: float = 0.10
    mass: float = 1.0
    grasp_depth: float = 0.045
    clearance: float = 0.004

    @property
    def finger_offset_y(self) -> float:
        """|y| of each finger's centre line."""
        return self.opening / 2 + self.finger_half_thickness


@dataclass(frozen=True)
class Robot:
    """The robot: its type, initial joint values and joint-velocity bounds ``b_l, b_u``.

    For ``planar_gripper`` the joints are slide-x, slide-y (metres, world axes) and
    hinge-yaw (radians), and the joint values are the gripper frame's world ``(x, y, yaw)``;
    ``gripper`` is its geometry.

    For ``panda`` (the Franka Panda of ``pybullet_data/franka_panda/panda.urdf``) the joints
    are the seven arm joints (radians); ``base`` is the fixed base's world pose
    ``(x, y, z, yaw)`` and the fingers are held open with a gap of ``finger_opening`` metres
    (each finger joint at half of it). ``base`` and ``finger_opening`` mean nothing to the
    planar gripper.
    """

    type: str = "planar_gripper"
    initial: tuple[float, ...] = (-0.12, 0.0, 0.0)
    velocity_lower: tuple[float, ...] = (-0.5, -0.5, -math.pi)
    velocity_upper: tuple[float, ...] = (0.5, 0.5, math.pi)
    gripper: GripperGeometry = field(default_factory=GripperGeometry)
    base: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    finger_opening: float = 0.076

    @property
    def n_joints(self) -> int:
        return len(self.initial)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return ROBOT_JOINTS[self.type]

    @property
    def is_arm(self) -> bool:
        """Whether the robot is an arm on a fixed base (joint limits, ``base``, fingers)."""
        return ROBOT_KINDS[self.type].position_lower is not None


ROBOT_JOINTS: dict[str, tuple[str, ...]] = {
    "planar_gripper": ("slide_x", "slide_y", "yaw"),
    "panda": tuple(f"panda_joint{i}" for i in range(1, 8)),
}


@dataclass(frozen=True)
class RobotKind:
    """Per-type data the scene format needs before any engine or URDF is read: defaults for
    ``initial`` and the velocity bounds, and (arms) the joint position and velocity limits.

    The Panda's numbers are its URDF's (``pybullet_data/franka_panda/panda.urdf``:
    ``<limit lower upper velocity>``); ``tests/test_panda.py`` checks them against the file.
    The default initial pose is the Panda's usual "ready" pose.
    """

    initial: tuple[float, ...]
    velocity_lower: tuple[float, ...]
    velocity_upper: tuple[float, ...]
    position_lower: tuple[float, ...] | None = None
    position_upper: tuple[float, ...] | None = None
    velocity_limit: tuple[float, ...] | None = None


_PANDA_VELOCITY = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
ROBOT_KINDS: dict[str, RobotKind] = {
    "planar_gripper": RobotKind((-0.12, 0.0, 0.0), (-0.5, -0.5, -math.pi),
                                (0.5, 0.5, math.pi)),
    "panda": RobotKind(
        initial=(0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785),
        velocity_lower=tuple(-v for v in _PANDA_VELOCITY), velocity_upper=_PANDA_VELOCITY,
        position_lower=(-2.9671, -1.8326, -2.9671, -3.1416, -2.9671, -0.0873, -2.9671),
        position_upper=(2.9671, 1.8326, 2.9671, 0.0, 2.9671, 3.8223, 2.9671),
        velocity_limit=_PANDA_VELOCITY),
}
PANDA_FINGER_TRAVEL = 0.04
"""m: each Panda finger joint's range is [0, 0.04], so the gap is at most 0.08 m."""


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
class Task:
    """Timing: physics ``timestep`` (s), control duration ``dt`` (s), horizon ``N`` steps.

    ``goal_alpha`` is the terminal-set level ``alpha`` of the goal cost (cm² + w_φ deg², see
    :mod:`ocl.costs`); ``topple_angle`` is the tilt (rad) past which an object counts as
    toppled; ``drop_margin`` is how far (m) below the surface an object must fall, or how
    far past its edge it must be, to count as dropped.
    """

    timestep: float = 0.005
    dt: float = 0.2
    horizon: int = 5
    goal_alpha: float = 10.0
    topple_angle: float = math.radians(45.0)
    drop_margin: float = 0.02

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return int(round(self.dt / self.timestep))


@dataclass(frozen=True)
class Scene:
    """A whole reaching-in-clutter task. Build with :func:`load` or :func:`from_dict`."""

    name: str
    robot: Robot
    shelf: Shelf
    objects: tuple[SceneObject, ...]
    target: str
    obstacles: tuple[StaticBox, ...] = ()
    uncertainty: Uncertainty = field(default_factory=Uncertainty)
    task: Task = field(default_factory=Task)
    planner: tuple[tuple[str, Any], ...] = ()
    source: str | None = field(default=None, compare=False)

    @property
    def object_names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.objects)

    @property
    def target_index(self) -> int:
        return self.object_names.index(self.target)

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

    def planner_overrides(self) -> dict[str, Any]:
        return dict(self.planner)


# --------------------------------------------------------------------------------- parsing


class _Field:
    """Where a value came from, for error messages: ``file: objects[2].mass``."""

    def __init__(self, source: str, path: str = "") -> None:
        self.source, self.path = source, path

    def __truediv__(self, key: str | int) -> _Field:
        if isinstance(key, int):
            return _Field(self.source, f"{self.path}[{key}]")
        return _Field(self.source, f"{self.path}.{key}" if self.path else key)

    def fail(self, expected: str, got: Any = dataclasses.MISSING) -> SceneError:
        where = f"{self.source}: {self.path or '<top level>'}"
        if got is dataclasses.MISSING:
            return SceneError(f"{where}: {expected}")
        return SceneError(f"{where}: expected {expected}, got {_show(got)}")


def _show(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _mapping(v: Any, f: _Field, keys: Sequence[str], required: Sequence[str] = ()) -> dict:
    if not isinstance(v, Mapping):
        raise f.fail("a mapping", v)
    unknown = [k for k in v if k not in keys]
    if unknown:
        raise (f / str(unknown[0])).fail(
            f"unknown field; valid fields here: {', '.join(keys)}")
    for k in required:
        if k not in v:
            raise (f / k).fail("missing required field")
    return dict(v)


def _number(v: Any, f: _Field, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise f.fail("a finite number", v)
    if positive and v <= 0:
        raise f.fail("a positive number", v)
    if nonneg and v < 0:
        raise f.fail("a non-negative number", v)
    return float(v)


def _integer(v: Any, f: _Field, *, minimum: int = 0) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        raise f.fail(f"an integer >= {minimum}", v)
    return int(v)


def _vector(v: Any, f: _Field, n: int | None = None, **kw: bool) -> tuple[float, ...]:
    if not isinstance(v, list | tuple) or (n is not None and len(v) != n):
        raise f.fail(f"a list of {n} numbers" if n else "a list of numbers", v)
    return tuple(_number(x, f / i, **kw) for i, x in enumerate(v))


def _interval(v: Any, f: _Field, *, positive: bool = True) -> tuple[float, float]:
    lo, hi = _vector(v, f, 2)
    if positive and lo <= 0:
        raise f.fail("a positive lower bound [l, u]", list(v))
    if lo > hi:
        raise f.fail(f"expected bounds [l, u] with l <= u, got inverted bounds [{lo}, {hi}]")
    return (lo, hi)


def _string(v: Any, f: _Field) -> str:
    if not isinstance(v, str) or not v:
        raise f.fail("a non-empty string", v)
    return v


def _bool(v: Any, f: _Field) -> bool:
    if not isinstance(v, bool):
        raise f.fail("true or false", v)
    return v


def _parse_shape(d: dict, f: _Field, base: Path | None) -> Shape:
    kind = d.get("shape")
    if kind == "box":
        return Box(_vector(d.get("half_extents"), f / "half_extents", 3, positive=True))
    if kind == "cylinder":
        if "radius" not in d or "half_height" not in d:
            missing = "radius" if "radius" not in d else "half_height"
            raise (f / missing).fail("missing required field for a cylinder")
        return Cylinder(_number(d["radius"], f / "radius", positive=True),
                        _number(d["half_height"], f / "half_height", positive=True))
    if kind == "mesh":
        file = _string(d.get("file"), f / "file")
        path = Path(file)
        if not path.is_absolute() and base is not None:
            path = base / path
        if not path.is_file():
            raise (f / "file").fail(f"mesh file {file!r} not found (looked at {path})")
        raw_parts = d.get("parts", [])
        if not isinstance(raw_parts, list) or not all(isinstance(p, str) for p in raw_parts):
            raise (f / "parts").fail("a list of convex part files (OBJ)", raw_parts)
        parts = tuple(_mesh_path(p, f / "parts" / i, base) for i, p in enumerate(raw_parts))
        mp = d.get("mass_properties")
        mass_properties = (_parse_mass_properties(mp, f / "mass_properties")
                           if mp is not None else None)
        simulable = bool(parts) and mass_properties is not None
        height = _number(d.get("half_height", 0.0), f / "half_height",
                         nonneg=not simulable, positive=simulable)
        radius = _number(d.get("footprint_radius", 0.0), f / "footprint_radius",
                         nonneg=not simulable, positive=simulable)
        return Mesh(str(path), _number(d.get("scale", 1.0), f / "scale", positive=True),
                    height, radius, parts=parts, mass_properties=mass_properties)
    raise (f / "shape").fail("one of 'box', 'cylinder', 'mesh'", kind)


def _mesh_path(v: Any, f: _Field, base: Path | None) -> str:
    """A mesh file that exists, resolved against the scene file's folder."""
    file = _string(v, f)
    path = Path(file)
    if not path.is_absolute() and base is not None:
        path = base / path
    if not path.is_file():
        raise f.fail(f"mesh file {file!r} not found (looked at {path})")
    return str(path)


INERTIA_SLACK = 1e-6
"""Relative slack of the triangle inequality checked on principal moments (round-off)."""


def _parse_mass_properties(v: Any, f: _Field) -> MassProperties:
    d = _mapping(v, f, ("inertia", "com", "frame", "volume"), required=("inertia",))
    i1, i2, i3 = _vector(d["inertia"], f / "inertia", 3, positive=True)
    if max(i1, i2, i3) > (i1 + i2 + i3 - max(i1, i2, i3)) * (1 + INERTIA_SLACK):
        raise (f / "inertia").fail("principal moments of a rigid body (each at most the sum "
                                   "of the other two)", [i1, i2, i3])
    com = _vector(d.get("com", [0.0, 0.0, 0.0]), f / "com", 3)
    frame = _vector(d.get("frame", [1.0, 0.0, 0.0, 0.0]), f / "frame", 4)
    if abs(math.sqrt(sum(q * q for q in frame)) - 1.0) > 1e-6:
        raise (f / "frame").fail("a unit quaternion [w, x, y, z]", list(frame))
    return MassProperties((i1, i2, i3), com, frame,  # type: ignore[arg-type]
                          _number(d.get("volume", 0.0), f / "volume", nonneg=True))


_OBJECT_KEYS = ("name", "shape", "half_extents", "radius", "half_height", "file", "scale",
                "footprint_radius", "parts", "mass_properties", "pose", "mass", "friction",
                "color", "movable")


def _parse_object(v: Any, f: _Field, base: Path | None) -> SceneObject:
    d = _mapping(v, f, _OBJECT_KEYS, required=("name", "shape", "pose"))
    x, y, yaw = _vector(d["pose"], f / "pose", 3)
    color = _vector(d.get("color", [0.6, 0.6, 0.65, 1.0]), f / "color", 4)
    if any(not 0 <= c <= 1 for c in color):
        raise (f / "color").fail("RGBA values in [0, 1]", list(color))
    return SceneObject(
        name=_string(d["name"], f / "name"),
        shape=_parse_shape(d, f, base),
        pose=Pose2D(x, y, yaw),
        mass=_number(d.get("mass", 0.6), f / "mass", positive=True),
        friction=_number(d.get("friction", 0.3), f / "friction", positive=True),
        color=color,  # type: ignore[arg-type]
        movable=_bool(d.get("movable", True), f / "movable"),
    )


def _parse_dataclass(cls: type, v: Any, f: _Field, parsers: dict[str, Any]) -> Any:
    """Parse a flat mapping into dataclass ``cls``; absent keys keep their defaults."""
    keys = [fl.name for fl in dataclasses.fields(cls) if fl.name != "kind"]
    d = _mapping(v if v is not None else {}, f, keys)
    return cls(**{k: parsers[k](val, f / k) for k, val in d.items()})


def _parse_robot(v: Any, f: _Field) -> Robot:
    d = _mapping(v if v is not None else {}, f,
                 ("type", "initial", "velocity_bounds", "gripper", "base", "finger_opening"))
    rtype = d.get("type", "planar_gripper")
    if rtype not in ROBOT_JOINTS:
        raise (f / "type").fail(f"one of {', '.join(map(repr, ROBOT_JOINTS))}", rtype)
    kind = ROBOT_KINDS[rtype]
    arm = kind.position_lower is not None
    for key in ("base", "finger_opening") if not arm else ("gripper",):
        if key in d:
            raise (f / key).fail(f"not a field of robot type {rtype!r} (the planar gripper "
                                 f"has 'gripper'; arms have 'base' and 'finger_opening')")
    names = ROBOT_JOINTS[rtype]
    n = len(names)
    initial = _vector(d["initial"], f / "initial", n) if "initial" in d else kind.initial
    if arm:
        for i, (q, lo, hi) in enumerate(zip(initial, kind.position_lower,  # type: ignore[arg-type]
                                            kind.position_upper, strict=True)):  # type: ignore[arg-type]
            if not lo <= q <= hi:
                raise (f / "initial" / i).fail(
                    f"joint {names[i]} within its limits [{lo}, {hi}] rad, got {q}")
    lower, upper = kind.velocity_lower, kind.velocity_upper
    if "velocity_bounds" in d:
        fb = f / "velocity_bounds"
        b = _mapping(d["velocity_bounds"], fb, ("lower", "upper"), ("lower", "upper"))
        lower = _vector(b["lower"], fb / "lower", n)
        upper = _vector(b["upper"], fb / "upper", n)
        for i, (lo, hi) in enumerate(zip(lower, upper, strict=True)):
            if not lo < 0 < hi:
                raise (fb / "lower").fail(
                    f"lower < 0 < upper for joint {i} ({ROBOT_JOINTS[rtype][i]}), "
                    f"got lower={lo}, upper={hi}")
            if kind.velocity_limit is not None and max(-lo, hi) > kind.velocity_limit[i]:
                raise (fb / "upper").fail(
                    f"bounds within the URDF's velocity limit of joint {names[i]} "
                    f"(+-{kind.velocity_limit[i]} rad/s), got lower={lo}, upper={hi}")
    pos = lambda v, f: _number(v, f, positive=True)  # noqa: E731
    gripper = _parse_dataclass(GripperGeometry, d.get("gripper"), f / "gripper", {
        "palm_half_extents": lambda v, f: _vector(v, f, 3, positive=True),
        "finger_length": pos, "finger_half_thickness": pos, "opening": pos, "mass": pos,
        "grasp_depth": lambda v, f: _number(v, f, nonneg=True),
        "clearance": lambda v, f: _number(v, f, nonneg=True),
    })
    default = Robot()
    base = _vector(d["base"], f / "base", 4) if "base" in d else default.base
    opening = default.finger_opening
    if "finger_opening" in d:
        opening = _number(d["finger_opening"], f / "finger_opening", positive=True)
        if opening > 2 * PANDA_FINGER_TRAVEL:
            raise (f / "finger_opening").fail(
                f"a gap of at most {2 * PANDA_FINGER_TRAVEL} m (each finger travels "
                f"{PANDA_FINGER_TRAVEL} m)", opening)
    return Robot(rtype, initial, lower, upper, gripper, base,  # type: ignore[arg-type]
                 opening)


def _parse_walls(v: Any, f: _Field) -> tuple[str, ...]:
    if not isinstance(v, list | tuple) or any(w not in ("back", "left", "right") for w in v):
        raise f.fail("a list drawn from 'back', 'left', 'right'", v)
    return tuple(v)


def _parse_static(v: Any, f: _Field) -> tuple[Shelf, tuple[StaticBox, ...]]:
    d = _mapping(v if v is not None else {}, f, ("shelf", "obstacles"))
    pos = lambda v, f: _number(v, f, positive=True)  # noqa: E731
    num = lambda v, f: _number(v, f)  # noqa: E731
    shelf = _parse_dataclass(Shelf, d.get("shelf"), f / "shelf", {
        "x_min": num, "depth": pos, "y_center": num, "width": pos, "surface_z": num,
        "thickness": pos, "wall_height": pos, "wall_thickness": pos, "walls": _parse_walls,
    })
    obstacles = []
    raw = d.get("obstacles", [])
    if not isinstance(raw, list):
        raise (f / "obstacles").fail("a list", raw)
    for i, o in enumerate(raw):
        fo = f / "obstacles" / i
        od = _mapping(o, fo, ("name", "pos", "half_extents", "yaw"),
                      ("name", "pos", "half_extents"))
        obstacles.append(StaticBox(_string(od["name"], fo / "name"),
                                   _vector(od["pos"], fo / "pos", 3),  # type: ignore[arg-type]
                                   _vector(od["half_extents"], fo / "half_extents", 3,
                                           positive=True),  # type: ignore[arg-type]
                                   _number(od.get("yaw", 0.0), fo / "yaw")))
    return shelf, tuple(obstacles)


def _parse_noise(v: Any, f: _Field) -> PoseNoise:
    d = _mapping(v, f, ("position", "yaw"))
    base = PoseNoise()
    return PoseNoise(_number(d.get("position", base.position), f / "position", nonneg=True),
                     _number(d.get("yaw", base.yaw), f / "yaw", nonneg=True))


def _parse_uncertainty(v: Any, f: _Field) -> Uncertainty:
    d = _mapping(v if v is not None else {}, f,
                 ("pose", "per_object", "mass", "friction", "size_scale"))
    base = Uncertainty()
    per = d.get("per_object", {})
    if not isinstance(per, Mapping):
        raise (f / "per_object").fail("a mapping from object name to {position, yaw}", per)
    return Uncertainty(
        pose=_parse_noise(d["pose"], f / "pose") if "pose" in d else base.pose,
        per_object=tuple((str(k), _parse_noise(n, f / "per_object" / str(k)))
                         for k, n in per.items()),
        mass=_interval(d["mass"], f / "mass") if "mass" in d else base.mass,
        friction=_interval(d["friction"], f / "friction") if "friction" in d
        else base.friction,
        size_scale=_interval(d["size_scale"], f / "size_scale") if "size_scale" in d
        else base.size_scale,
    )


def _parse_task(v: Any, f: _Field) -> Task:
    pos = lambda v, f: _number(v, f, positive=True)  # noqa: E731
    task = _parse_dataclass(Task, v, f, {
        "timestep": pos, "dt": pos, "horizon": lambda v, f: _integer(v, f, minimum=1),
        "goal_alpha": pos, "topple_angle": pos, "drop_margin": pos,
    })
    ratio = task.dt / task.timestep
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise (f / "dt").fail(
            f"expected a whole multiple of timestep={task.timestep}, got dt={task.dt} "
            f"(ratio {ratio:.4g})")
    return task


_TOP_KEYS = ("name", "robot", "static", "objects", "target", "uncertainty", "task", "planner")


def from_dict(data: Any, source: str = "<scene>", base_dir: Path | None = None) -> Scene:
    """Build and validate a :class:`Scene` from plain data (as read from YAML/JSON)."""
    f = _Field(source)
    d = _mapping(data, f, _TOP_KEYS, required=("objects", "target"))
    shelf, obstacles = _parse_static(d.get("static"), f / "static")
    raw_objects = d["objects"]
    if not isinstance(raw_objects, list) or not raw_objects:
        raise (f / "objects").fail("a non-empty list of objects", raw_objects)
    objects = tuple(_parse_object(o, f / "objects" / i, base_dir)
                    for i, o in enumerate(raw_objects))
    names = [o.name for o in objects]
    for i, n in enumerate(names):
        if names.index(n) != i:
            raise (f / "objects" / i / "name").fail(f"unique object names ({n!r} repeats)")
    target = _string(d["target"], f / "target")
    if target not in names:
        raise (f / "target").fail(f"the name of an object ({', '.join(names)})", target)
    uncertainty = _parse_uncertainty(d.get("uncertainty"), f / "uncertainty")
    for name, _ in uncertainty.per_object:
        if name not in names:
            raise (f / "uncertainty" / "per_object" / name).fail(
                f"the name of an object ({', '.join(names)})")
    planner = d.get("planner", {}) or {}
    if not isinstance(planner, Mapping):
        raise (f / "planner").fail("a mapping of planner parameters", planner)
    scene = Scene(
        name=_string(d.get("name", Path(source).stem), f / "name"),
        robot=_parse_robot(d.get("robot"), f / "robot"),
        shelf=shelf,
        objects=objects,
        target=target,
        obstacles=obstacles,
        uncertainty=uncertainty,
        task=_parse_task(d.get("task"), f / "task"),
        planner=tuple(sorted(planner.items())),
        source=source,
    )
    _check_layout(scene, f)
    return scene


def _check_layout(scene: Scene, f: _Field) -> None:
    """Reject scenes that cannot be simulated: objects off the shelf or overlapping."""
    sh = scene.shelf
    for i, o in enumerate(scene.objects):
        inside = (sh.x_min <= o.pose.x <= sh.x_max and sh.y_min <= o.pose.y <= sh.y_max)
        if not inside:
            raise (f / "objects" / i / "pose").fail(
                f"a position on the shelf surface (x in [{sh.x_min}, {sh.x_max}], "
                f"y in [{sh.y_min}, {sh.y_max}]), got ({o.pose.x}, {o.pose.y})")
        for j in range(i):
            p = scene.objects[j]
            if _overlap(o, p):
                raise (f / "objects" / i / "pose").fail(
                    f"objects {p.name!r} and {o.name!r} overlap at their initial poses")


def _footprint(o: SceneObject) -> Any:
    """Footprint polygon corners (box) or ``None`` (circle), for overlap tests."""
    if isinstance(o.shape, Box):
        hx, hy = o.shape.half_extents[:2]
        c, s = math.cos(o.pose.yaw), math.sin(o.pose.yaw)
        return [(o.pose.x + c * px - s * py, o.pose.y + s * px + c * py)
                for px, py in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))]
    return None


def _overlap(a: SceneObject, b: SceneObject, margin: float = 0.0) -> bool:
    """Whether two footprints overlap (boxes exactly by separating axes, others as discs)."""
    d = math.hypot(a.pose.x - b.pose.x, a.pose.y - b.pose.y)
    ra, rb = a.shape.footprint_radius, b.shape.footprint_radius
    if d >= ra + rb + margin:
        return False
    pa, pb = _footprint(a), _footprint(b)
    if pa is None and pb is None:
        return d < ra + rb + margin
    if pa is not None and pb is not None:
        return _polygons_overlap(pa, pb, margin)
    poly, (cx, cy, r) = (pa, (b.pose.x, b.pose.y, rb)) if pa else (pb, (a.pose.x, a.pose.y, ra))
    return _polygon_disc_distance(poly, cx, cy) < r + margin


def _polygons_overlap(pa: list, pb: list, margin: float) -> bool:
    for poly in (pa, pb):
        for k in range(len(poly)):
            (x1, y1), (x2, y2) = poly[k], poly[(k + 1) % len(poly)]
            nx, ny = y2 - y1, x1 - x2
            n = math.hypot(nx, ny)
            nx, ny = nx / n, ny / n
            a = [nx * x + ny * y for x, y in pa]
            b = [nx * x + ny * y for x, y in pb]
            if max(a) + margin <= min(b) or max(b) + margin <= min(a):
                return False
    return True


def _polygon_disc_distance(poly: list, cx: float, cy: float) -> float:
    """Distance from a point to a convex polygon (0 inside)."""
    inside = True
    best = math.inf
    for k in range(len(poly)):
        (x1, y1), (x2, y2) = poly[k], poly[(k + 1) % len(poly)]
        ex, ey = x2 - x1, y2 - y1
        if ex * (cy - y1) - ey * (cx - x1) < 0:
            inside = False
        t = max(0.0, min(1.0, ((cx - x1) * ex + (cy - y1) * ey) / (ex * ex + ey * ey)))
        best = min(best, math.hypot(cx - x1 - t * ex, cy - y1 - t * ey))
    return 0.0 if inside else best


def footprints_overlap(a: SceneObject, b: SceneObject, margin: float = 0.0) -> bool:
    """Public overlap test used by the scene generator and the executor."""
    return _overlap(a, b, margin)


# ------------------------------------------------------------------------------ load/save


def resolve(name_or_path: str | Path) -> Path:
    """A scene file from a path, or a bare name of a shipped scene (``default``)."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml", ".json") or p.exists():
        if not p.is_file():
            raise SceneError(f"{p}: scene file not found")
        return p
    shipped = shipped_scenes_dir() / f"{name_or_path}.yaml"
    if shipped.is_file():
        return shipped
    names = sorted(q.stem for q in shipped_scenes_dir().glob("*.yaml"))
    raise SceneError(f"{name_or_path}: no such scene file, and not a shipped scene name "
                     f"(shipped: {', '.join(names)})")


def read_data_file(path: Path, what: str, error: type[OCLError] = SceneError) -> Any:
    """Parse a YAML (or, for ``.json``, JSON) file; unreadable or malformed files raise
    ``error`` naming the file, the line and column where known, and what is wrong."""
    try:
        text = path.read_text()
    except OSError as e:
        raise error(f"{path}: cannot read {what} ({e.strerror})") from None
    try:
        return json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    except (yaml.YAMLError, json.JSONDecodeError) as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        msg = getattr(e, "problem", None) or str(e).splitlines()[0]
        kind = "JSON" if path.suffix == ".json" else "YAML"
        raise error(f"{path}: malformed {kind}{where}: {msg}") from None


def load(name_or_path: str | Path) -> Scene:
    """Load and validate a scene from a YAML/JSON file or a shipped scene name."""
    path = resolve(name_or_path)
    data = read_data_file(path, "scene file")
    return from_dict(data, source=str(path), base_dir=path.parent)


def to_dict(scene: Scene, base_dir: str | Path | None = None) -> dict[str, Any]:
    """Plain data for :func:`save`; :func:`from_dict` of it equals ``scene``.

    Mesh files inside ``base_dir`` (the folder the scene file is written to) are written
    relative to it, so that a scene folder with its ``meshes/`` can be moved as a whole;
    :func:`from_dict` with the same ``base_dir`` resolves them back.
    """

    def mesh_path(file: str) -> str:
        if base_dir is None:
            return file
        path, base = Path(file).absolute(), Path(base_dir).absolute()
        return path.relative_to(base).as_posix() if path.is_relative_to(base) else file

    def shape(s: Shape) -> dict[str, Any]:
        if isinstance(s, Box):
            return {"shape": "box", "half_extents": list(s.half_extents)}
        if isinstance(s, Cylinder):
            return {"shape": "cylinder", "radius": s.radius, "half_height": s.half_height}
        out: dict[str, Any] = {"shape": "mesh", "file": mesh_path(s.file), "scale": s.scale,
                               "half_height": s.half_height,
                               "footprint_radius": s.footprint_radius}
        if s.parts:
            out["parts"] = [mesh_path(p) for p in s.parts]
        if s.mass_properties is not None:
            mp = s.mass_properties
            out["mass_properties"] = {"inertia": list(mp.inertia), "com": list(mp.com),
                                      "frame": list(mp.frame), "volume": mp.volume}
        return out

    def plain(v: Any) -> Any:
        if dataclasses.is_dataclass(v):
            return {k: plain(x) for k, x in dataclasses.asdict(v).items()}
        if isinstance(v, tuple | list):
            return [plain(x) for x in v]
        return v

    r = scene.robot
    robot: dict[str, Any] = {"type": r.type, "initial": list(r.initial),
                             "velocity_bounds": {"lower": list(r.velocity_lower),
                                                 "upper": list(r.velocity_upper)}}
    if r.is_arm:
        robot.update(base=list(r.base), finger_opening=r.finger_opening)
    else:
        robot["gripper"] = plain(r.gripper)
    return {
        "name": scene.name,
        "robot": robot,
        "static": {"shelf": plain(scene.shelf),
                   "obstacles": [plain(o) for o in scene.obstacles]},
        "objects": [{"name": o.name, **shape(o.shape), "pose": [o.pose.x, o.pose.y, o.pose.yaw],
                     "mass": o.mass, "friction": o.friction, "color": list(o.color),
                     "movable": o.movable} for o in scene.objects],
        "target": scene.target,
        "uncertainty": {"pose": plain(scene.uncertainty.pose),
                        "per_object": {k: plain(v) for k, v in scene.uncertainty.per_object},
                        "mass": list(scene.uncertainty.mass),
                        "friction": list(scene.uncertainty.friction),
                        "size_scale": list(scene.uncertainty.size_scale)},
        "task": plain(scene.task),
        "planner": {k: plain(v) for k, v in scene.planner},
    }


def dumps(scene: Scene, fmt: Literal["yaml", "json"] = "yaml",
          base_dir: str | Path | None = None) -> str:
    data = to_dict(scene, base_dir)
    if fmt == "json":
        return json.dumps(data, indent=2)
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None)


def save(scene: Scene, path: str | Path) -> Path:
    """Write ``scene`` to ``path`` (YAML, or JSON for a ``.json`` suffix), atomically."""
    path = Path(path)
    text = dumps(scene, "json" if path.suffix == ".json" else "yaml", base_dir=path.parent)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)
    return path
