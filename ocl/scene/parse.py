"""Plain data (as read from a scene file) to :class:`~ocl.scene.model.Scene` values: every
field validated.

A bad value raises one :class:`~ocl.errors.SceneError` naming the file, the field and what
was expected; nothing half-loads. The scene's own sections (shelf, obstacles, objects,
uncertainty, the task's timing, the robot's generic part: type, initial joints, velocity
bounds) are read here with the kit of :mod:`ocl.fields`. The robot type's and the task
type's own fields belong to those types: :func:`from_dict` is given their owners
(:class:`SectionOwners`, which :mod:`ocl.catalog` builds from the robot and task registries)
and hands each section to its type, so that this layer knows no robot, no task and no
registry (``docs/design.md``, "Layers").
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

from ocl.errors import SceneError
from ocl.fields import (
    Field,
    Range,
    boolean,
    integer,
    interval,
    mapping,
    number,
    parse_flat,
    ranged,
    string,
    vector,
    vector3,
    vector4,
)
from ocl.scene import bounds
from ocl.scene.footprint import CONTACT_TOLERANCE, footprints_overlap
from ocl.scene.model import (
    Box,
    Cylinder,
    MassProperties,
    Mesh,
    Pose2D,
    PoseNoise,
    Robot,
    Scene,
    SceneObject,
    Shape,
    Shelf,
    StaticBox,
    TaskSpec,
    Uncertainty,
)


def _parse_shape(d: dict, f: Field, base: Path | None, size: Range) -> Shape:
    """``size``: the range of every half-size (m), set by the shelf."""
    kind = d.get("shape")
    if kind == "box":
        return Box(vector3(d.get("half_extents"), f / "half_extents", within=size, unit="m"))
    if kind == "cylinder":
        if "radius" not in d or "half_height" not in d:
            missing = "radius" if "radius" not in d else "half_height"
            raise (f / missing).fail("missing required field for a cylinder")
        return Cylinder(number(d["radius"], f / "radius", within=size, unit="m"),
                        number(d["half_height"], f / "half_height", within=size, unit="m"))
    if kind == "mesh":
        file = string(d.get("file"), f / "file")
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
        # A mesh that is only drawn may leave its sizes at 0; one that is simulated may not.
        sizes = size if simulable else (0.0, size[1])
        height = number(d.get("half_height", 0.0), f / "half_height", within=sizes, unit="m")
        radius = number(d.get("footprint_radius", 0.0), f / "footprint_radius",
                        within=sizes, unit="m")
        return Mesh(str(path), number(d.get("scale", 1.0), f / "scale",
                                      within=bounds.MESH_SCALE),
                    height, radius, parts=parts, mass_properties=mass_properties)
    raise (f / "shape").fail("one of 'box', 'cylinder', 'mesh'", kind)


def _mesh_path(v: Any, f: Field, base: Path | None) -> str:
    """A mesh file that exists, resolved against the scene file's folder."""
    file = string(v, f)
    path = Path(file)
    if not path.is_absolute() and base is not None:
        path = base / path
    if not path.is_file():
        raise f.fail(f"mesh file {file!r} not found (looked at {path})")
    return str(path)


INERTIA_SLACK = 1e-6
"""Relative slack of the triangle inequality checked on principal moments (round-off)."""


def _parse_mass_properties(v: Any, f: Field) -> MassProperties:
    d = mapping(v, f, ("inertia", "com", "frame", "volume"), required=("inertia",))
    i1, i2, i3 = vector(d["inertia"], f / "inertia", 3, within=bounds.INERTIA_PER_KG,
                        unit="m² (per kg)")
    if max(i1, i2, i3) > (i1 + i2 + i3 - max(i1, i2, i3)) * (1 + INERTIA_SLACK):
        raise (f / "inertia").fail("principal moments of a rigid body (each at most the sum "
                                   "of the other two)", [i1, i2, i3])
    com = vector3(d.get("com", [0.0, 0.0, 0.0]), f / "com", within=bounds.POSITION, unit="m")
    frame = vector4(d.get("frame", [1.0, 0.0, 0.0, 0.0]), f / "frame", within=(-1.0, 1.0))
    if abs(math.sqrt(sum(q * q for q in frame)) - 1.0) > 1e-6:
        raise (f / "frame").fail("a unit quaternion [w, x, y, z]", list(frame))
    return MassProperties((i1, i2, i3), com, frame,
                          number(d.get("volume", 0.0), f / "volume", within=bounds.VOLUME,
                                 unit="m³"))


_OBJECT_KEYS = ("name", "shape", "half_extents", "radius", "half_height", "file", "scale",
                "footprint_radius", "parts", "mass_properties", "pose", "mass", "friction",
                "color", "movable")


def _parse_object(v: Any, f: Field, base: Path | None, size: Range) -> SceneObject:
    d = mapping(v, f, _OBJECT_KEYS, required=("name", "shape", "pose"))
    x, y, yaw = vector(d["pose"], f / "pose", 3)
    number(yaw, f / "pose" / 2, within=bounds.ANGLE, unit="rad")  # x, y: on the shelf
    color = vector4(d.get("color", [0.6, 0.6, 0.65, 1.0]), f / "color")
    if any(not 0 <= c <= 1 for c in color):
        raise (f / "color").fail("RGBA values in [0, 1]", list(color))
    return SceneObject(
        name=string(d["name"], f / "name"),
        shape=_parse_shape(d, f, base, size),
        pose=Pose2D(x, y, yaw),
        mass=number(d.get("mass", 0.6), f / "mass", within=bounds.MASS, unit="kg"),
        friction=number(d.get("friction", 0.3), f / "friction", within=bounds.FRICTION),
        color=color,
        movable=boolean(d.get("movable", True), f / "movable"),
    )


_ROBOT_KEYS = ("type", "initial", "velocity_bounds")
"""The robot section's generic fields; each robot type adds its own (``RobotType.fields``)."""


def _parse_robot(v: Any, f: Field, owners: SectionOwners) -> Robot:
    names_known = list(owners.robot_names())
    types = []
    for known in names_known:  # a registered type that cannot load says so when named
        try:
            types.append(owners.robot_type(known))
        except SceneError:
            continue
    own = tuple(k for t in types for k in t.fields)
    d = mapping(v if v is not None else {}, f, _ROBOT_KEYS + own)
    rtype = d.get("type", owners.default_robot)
    if not isinstance(rtype, str) or rtype not in names_known:
        raise (f / "type").fail(f"one of {', '.join(map(repr, names_known))}", rtype)
    kind = owners.robot_type(rtype)
    for key in own:
        if key in d and key not in kind.fields:
            raise (f / key).fail(f"not a field of robot type {rtype!r} "
                                 f"({'; '.join(t.fields_hint for t in types)})")
    names = kind.joint_names
    n = len(names)
    initial = (vector(d["initial"], f / "initial", n, within=bounds.POSITION,
                      unit="m or rad") if "initial" in d else kind.initial)
    if kind.position_lower is not None and kind.position_upper is not None:
        for i, (q, lo, hi) in enumerate(zip(initial, kind.position_lower,
                                            kind.position_upper, strict=True)):
            if not lo <= q <= hi:
                raise (f / "initial" / i).fail(
                    f"joint {names[i]} within its limits [{lo}, {hi}] rad, got {q}")
    lower, upper = kind.velocity_lower, kind.velocity_upper
    if "velocity_bounds" in d:
        fb = f / "velocity_bounds"
        b = mapping(d["velocity_bounds"], fb, ("lower", "upper"), ("lower", "upper"))
        lower = vector(b["lower"], fb / "lower", n)
        upper = vector(b["upper"], fb / "upper", n)
        for i, (lo, hi) in enumerate(zip(lower, upper, strict=True)):
            if not lo < 0 < hi:
                raise (fb / "lower").fail(
                    f"lower < 0 < upper for joint {i} ({names[i]}), "
                    f"got lower={lo}, upper={hi}")
            if kind.velocity_limit is not None and max(-lo, hi) > kind.velocity_limit[i]:
                raise (fb / "upper").fail(
                    f"bounds within the velocity limit of joint {names[i]} of a "
                    f"{rtype} (+-{kind.velocity_limit[i]:.4g}), got lower={lo}, upper={hi}")
    return Robot(rtype, initial, lower, upper, kind.parse_params(d, f), tuple(names),
                 kind.position_lower, kind.position_upper)


def _parse_walls(v: Any, f: Field) -> tuple[str, ...]:
    if not isinstance(v, list | tuple) or any(w not in ("back", "left", "right") for w in v):
        raise f.fail("a list drawn from 'back', 'left', 'right'", v)
    return tuple(v)


def _parse_static(v: Any, f: Field) -> tuple[Shelf, tuple[StaticBox, ...]]:
    d = mapping(v if v is not None else {}, f, ("shelf", "obstacles"))
    pos, size, slab = (ranged(bounds.POSITION, "m"), ranged(bounds.SHELF_SIZE, "m"),
                       ranged(bounds.SLAB, "m"))
    shelf = parse_flat(Shelf, d.get("shelf"), f / "shelf", {
        "x_min": pos, "depth": size, "y_center": pos, "width": size, "surface_z": pos,
        "thickness": slab, "wall_height": ranged(bounds.WALL_HEIGHT, "m"),
        "wall_thickness": slab, "walls": _parse_walls,
    })
    obstacles = []
    raw = d.get("obstacles", [])
    if not isinstance(raw, list):
        raise (f / "obstacles").fail("a list", raw)
    for i, o in enumerate(raw):
        fo = f / "obstacles" / i
        od = mapping(o, fo, ("name", "pos", "half_extents", "yaw"),
                      ("name", "pos", "half_extents"))
        obstacles.append(StaticBox(string(od["name"], fo / "name"),
                                   vector3(od["pos"], fo / "pos", within=bounds.POSITION,
                                           unit="m"),
                                   vector3(od["half_extents"], fo / "half_extents",
                                           within=bounds.OBSTACLE_SIZE, unit="m"),
                                   number(od.get("yaw", 0.0), fo / "yaw",
                                          within=bounds.ANGLE, unit="rad")))
    return shelf, tuple(obstacles)


def _parse_noise(v: Any, f: Field) -> PoseNoise:
    d = mapping(v, f, ("position", "yaw"))
    base = PoseNoise()
    return PoseNoise(number(d.get("position", base.position), f / "position",
                            within=bounds.NOISE_POSITION, unit="m"),
                     number(d.get("yaw", base.yaw), f / "yaw", within=bounds.NOISE_YAW,
                            unit="rad"))


def _parse_uncertainty(v: Any, f: Field) -> Uncertainty:
    d = mapping(v if v is not None else {}, f,
                 ("pose", "per_object", "mass", "friction", "size_scale"))
    base = Uncertainty()
    per = d.get("per_object", {})
    if not isinstance(per, Mapping):
        raise (f / "per_object").fail("a mapping from object name to {position, yaw}", per)
    return Uncertainty(
        pose=_parse_noise(d["pose"], f / "pose") if "pose" in d else base.pose,
        per_object=tuple((str(k), _parse_noise(n, f / "per_object" / str(k)))
                         for k, n in per.items()),
        mass=interval(d["mass"], f / "mass", within=bounds.MASS, unit="kg")
        if "mass" in d else base.mass,
        friction=interval(d["friction"], f / "friction", within=bounds.FRICTION)
        if "friction" in d else base.friction,
        size_scale=interval(d["size_scale"], f / "size_scale", within=bounds.SIZE_SCALE)
        if "size_scale" in d else base.size_scale,
    )


TIMING_KEYS = ("timestep", "dt", "horizon")
"""The task section's fields every task type shares (besides ``type``)."""


def _parse_timing(d: dict[str, Any], f: Field, kind: str) -> TaskSpec:
    lo, hi = bounds.HORIZON
    base = TaskSpec()
    timestep = (number(d["timestep"], f / "timestep", within=bounds.TIMESTEP, unit="s")
                if "timestep" in d else base.timestep)
    dt = number(d["dt"], f / "dt", within=bounds.DT, unit="s") if "dt" in d else base.dt
    horizon = (integer(d["horizon"], f / "horizon", minimum=int(lo), maximum=int(hi))
               if "horizon" in d else base.horizon)
    task = TaskSpec(kind, timestep, dt, horizon)
    ratio = task.dt / task.timestep
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise (f / "dt").fail(
            f"expected a whole multiple of timestep={task.timestep}, got dt={task.dt} "
            f"(ratio {ratio:.4g})")
    steps = task.horizon * task.substeps
    if steps > bounds.MAX_PLAN_STEPS:
        raise (f / "horizon").fail(
            f"expected horizon x dt / timestep of at most {bounds.MAX_PLAN_STEPS} physics "
            f"steps per plan, got {task.horizon} x {task.substeps} = {steps}")
    return task


def _task_section(data: Mapping, f: Field, owners: SectionOwners) -> tuple[dict[str, Any], str]:
    """The task section as a mapping and its type (checked against the registry), with the
    top-level keys the type takes from files written before the section had a type (the
    reach task's ``target``) moved into it."""
    v = data.get("task")
    ft = f / "task"
    if v is None:
        v = {}
    if not isinstance(v, Mapping):
        raise ft.fail("a mapping (type, timestep, dt, horizon and the task type's fields)", v)
    d = dict(v)
    kind = d.get("type", owners.default_task)
    known = list(owners.task_names())
    if not isinstance(kind, str) or kind not in known:
        raise (ft / "type").fail(f"a registered task type ({', '.join(known)})", kind)
    task_type = owners.task_type(kind)
    own = ("type", *TIMING_KEYS, *task_type.fields)
    unknown = [k for k in d if k not in own]
    if unknown:
        raise (ft / str(unknown[0])).fail(
            f"unknown field of a {kind!r} task; valid fields here: {', '.join(own)}")
    for key in (k for k in data if k not in _TOP_KEYS):
        if key not in task_type.top_level:
            raise (f / str(key)).fail(f"unknown field; valid fields here: "
                                      f"{', '.join((*_TOP_KEYS, *task_type.top_level))}")
        if key in d and d[key] != data[key]:
            raise (f / str(key)).fail(f"the task's {key} ({d[key]!r}) or none", data[key])
        d[key] = data[key]
    return d, kind


_TOP_KEYS = ("name", "robot", "static", "objects", "uncertainty", "task", "planner")
"""Top-level keys, besides those the scene's task type takes there
(:attr:`ocl.tasks.base.TaskType.top_level`)."""


class RobotSection(Protocol):
    """What the scene needs of a robot type to read its ``robot:`` section
    (:class:`ocl.robots.base.RobotType` is one)."""

    @property
    def joint_names(self) -> tuple[str, ...]: ...
    @property
    def initial(self) -> tuple[float, ...]: ...
    @property
    def velocity_lower(self) -> tuple[float, ...]: ...
    @property
    def velocity_upper(self) -> tuple[float, ...]: ...
    @property
    def position_lower(self) -> tuple[float, ...] | None: ...
    @property
    def position_upper(self) -> tuple[float, ...] | None: ...
    @property
    def velocity_limit(self) -> tuple[float, ...] | None: ...
    @property
    def fields(self) -> tuple[str, ...]: ...
    @property
    def fields_hint(self) -> str: ...
    @property
    def parse_params(self) -> Callable[[dict[str, Any], Field], Any]: ...


class TaskSection(Protocol):
    """What the scene needs of a task type to read its ``task:`` section
    (:class:`ocl.tasks.base.TaskType` is one)."""

    @property
    def fields(self) -> tuple[str, ...]: ...
    @property
    def top_level(self) -> tuple[str, ...]: ...
    @property
    def parse_params(self) -> Callable[[dict[str, Any], Field, Scene], Any]: ...


class SectionOwners(Protocol):
    """The robot and task types a scene's sections may name (:mod:`ocl.catalog` gives the
    registries'): the types by name, and which one a section that names none is."""

    default_robot: str
    default_task: str

    def robot_names(self) -> Sequence[str]: ...
    def robot_type(self, name: str) -> RobotSection: ...
    def task_names(self) -> Sequence[str]: ...
    def task_type(self, name: str) -> TaskSection: ...


def from_dict(data: Any, owners: SectionOwners, source: str = "<scene>",
              base_dir: Path | None = None) -> Scene:
    """Build and validate a :class:`Scene` from plain data (as read from YAML/JSON), the
    robot and task sections read by their types in ``owners``."""
    f = Field(source)
    if not isinstance(data, Mapping):
        raise f.fail("a mapping", data)
    section, kind = _task_section(data, f, owners)
    d = dict(data)
    if "objects" not in d:
        raise (f / "objects").fail("missing required field")
    shelf, obstacles = _parse_static(d.get("static"), f / "static")
    raw_objects = d["objects"]
    if not isinstance(raw_objects, list) or not raw_objects:
        raise (f / "objects").fail("a non-empty list of objects", raw_objects)
    size = (bounds.OBJECT_SIZE_MIN, bounds.object_size_max(shelf.depth, shelf.width))
    objects = tuple(_parse_object(o, f / "objects" / i, base_dir, size)
                    for i, o in enumerate(raw_objects))
    names = [o.name for o in objects]
    for i, n in enumerate(names):
        if names.index(n) != i:
            raise (f / "objects" / i / "name").fail(f"unique object names ({n!r} repeats)")
    uncertainty = _parse_uncertainty(d.get("uncertainty"), f / "uncertainty")
    for name, _ in uncertainty.per_object:
        if name not in names:
            raise (f / "uncertainty" / "per_object" / name).fail(
                f"the name of an object ({', '.join(names)})")
    planner = d.get("planner", {}) or {}
    if not isinstance(planner, Mapping):
        raise (f / "planner").fail("a mapping of planner parameters", planner)
    for k in planner:
        if not isinstance(k, str):
            raise (f / "planner").fail("parameter names as strings", k)
    scene = Scene(
        name=string(d.get("name", Path(source).stem), f / "name"),
        robot=_parse_robot(d.get("robot"), f / "robot", owners),
        shelf=shelf,
        objects=objects,
        task=_parse_timing(section, f / "task", kind),
        obstacles=obstacles,
        uncertainty=uncertainty,
        planner=tuple(sorted(planner.items())),
        source=source,
    )
    own = {k: v for k, v in section.items() if k not in ("type", *TIMING_KEYS)}
    params = owners.task_type(kind).parse_params(own, f / "task", scene)
    scene = scene.replace(task=dataclasses.replace(scene.task, params=params))
    _check_layout(scene, f)
    return scene


def _check_layout(scene: Scene, f: Field) -> None:
    """Reject scenes that cannot be simulated: objects off the shelf or overlapping by more
    than :data:`~ocl.scene.footprint.CONTACT_TOLERANCE` (objects that touch are fine)."""
    sh = scene.shelf
    for i, o in enumerate(scene.objects):
        inside = (sh.x_min <= o.pose.x <= sh.x_max and sh.y_min <= o.pose.y <= sh.y_max)
        if not inside:
            raise (f / "objects" / i / "pose").fail(
                f"a position on the shelf surface (x in [{sh.x_min}, {sh.x_max}], "
                f"y in [{sh.y_min}, {sh.y_max}]), got ({o.pose.x}, {o.pose.y})")
        for j in range(i):
            p = scene.objects[j]
            if footprints_overlap(o, p, -CONTACT_TOLERANCE):
                raise (f / "objects" / i / "pose").fail(
                    f"objects {p.name!r} and {o.name!r} overlap at their initial poses (by "
                    f"more than the {1000 * CONTACT_TOLERANCE:g} mm allowed for contact)")


