"""The catalog: every way to get a scene — a file, a shipped scene's name, a generator's
seed, a scene set — read and written with the registered robot and task types.

The scene layer (:mod:`ocl.scene`) validates plain data but knows no robot, task or
registry; this module gives it the registries as the owners of the ``robot:`` and ``task:``
sections (:class:`RegisteredTypes`), so that it sits above :mod:`ocl.robots` and
:mod:`ocl.tasks` and nothing below imports it (``docs/design.md``, "Layers"):

- :func:`load` (a file or a shipped scene's bare name), :func:`from_dict`, :func:`to_dict`,
  :func:`dumps`, :func:`save` (atomic);
- where a robot stands in the scenes OCL makes (:func:`placed`, :func:`clear_start`,
  :func:`with_robot`, :func:`home_sections`), for the MJCF importer and the generators;
- :func:`generate_scene` / :func:`generate`: a random scene of a task type from a seed, on
  the type's shipped base scene unless another is given, with any robot type;
- scene sets (:func:`parse_scene_set`): ``"20"`` — generated scenes of seeds 0..19;
  ``"100:150"`` — seeds 100..149; anything else is a scene file, a folder of scene files
  (``*.yaml``, ``*.yml``, ``*.json``) or a glob of them.
"""

from __future__ import annotations

import dataclasses
import glob
import json
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from ocl import robots, tasks
from ocl.errors import ConfigError, SceneError
from ocl.fields import read_data_file
from ocl.robots import robot_model, robot_type
from ocl.scene import io, parse
from ocl.scene.footprint import footprints_overlap
from ocl.scene.io import resolve, shipped_scenes_dir
from ocl.scene.model import Scene


class RegisteredTypes:
    """The robot and task registries as the owners of a scene's sections
    (:class:`ocl.scene.parse.SectionOwners`)."""

    default_robot = robots.DEFAULT
    default_task = tasks.DEFAULT

    def robot_names(self) -> Sequence[str]:
        return robots.available_robots()

    def robot_type(self, name: str) -> Any:
        return robots.robot_type(name)

    def task_names(self) -> Sequence[str]:
        return tasks.available_tasks()

    def task_type(self, name: str) -> Any:
        return tasks.task_type(name)


OWNERS = RegisteredTypes()


# ------------------------------------------------------------------------------- files


def from_dict(data: Any, source: str = "<scene>", base_dir: Path | None = None) -> Scene:
    """Build and validate a :class:`~ocl.scene.model.Scene` from plain data (as read from
    YAML/JSON); a bad value is one :class:`~ocl.errors.SceneError` naming the field."""
    return parse.from_dict(data, OWNERS, source, base_dir)


def load(name_or_path: str | Path) -> Scene:
    """Load and validate a scene from a YAML/JSON file or a shipped scene name."""
    path = resolve(name_or_path)
    _refuse_xml(path)
    data = read_data_file(path, "scene file")
    return from_dict(data, source=str(path), base_dir=path.parent)


def _refuse_xml(path: Path) -> None:
    """An MJCF world or a URDF given as a scene: say what to do with it."""
    try:
        with open(path, "rb") as f:
            head = f.read(4096).lstrip(b"\xef\xbb\xbf \t\r\n")
    except OSError:
        return  # read_data_file says why
    if head.startswith(b"<") and b"<mujoco" in head:
        raise SceneError(f"{path}: an MJCF world, not a scene file: make a scene of it with "
                         f"`ocl scene import-mjcf {path} --out SCENE.yaml --target BODY`")
    if head.startswith(b"<") and b"<robot" in head:
        raise SceneError(f"{path}: a URDF robot, not a scene file (a scene's robot.type "
                         f"names its robot: {', '.join(robots.available_robots())})")


def to_dict(scene: Scene, base_dir: str | Path | None = None) -> dict[str, Any]:
    """Plain data for :func:`save`; :func:`from_dict` of it equals ``scene``. Mesh files
    inside ``base_dir`` (the folder the scene file is written to) are written relative to
    it, so that a scene folder with its ``meshes/`` can be moved as a whole."""
    return io.to_dict(scene, robots.robot_type(scene.robot.type).dump_params,
                      tasks.task_type(scene.task.type).dump_params, base_dir)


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


# ------------------------------------------------------------------- where robots stand
# Each robot type says where it stands in the scenes OCL makes (imported MJCF worlds,
# generated scenes; :class:`~ocl.robots.base.RobotType`): ``scene``, the shipped scene whose
# robot section, task timing and planner section such a scene takes, ``place``, the robot
# fields that stand it in front of a shelf's open side, and ``retreat``, the field that
# moves it back. These functions apply that for any type; nothing tests a robot type.

START_GAP = 0.01
"""m: least clearance between a placed robot's start footprint and any object."""
BACK_OFF = (0.01, 0.5)
"""m: step and most distance a placed start moves back (-x) to reach that clearance."""


def home_sections(rtype: str) -> dict[str, Any]:
    """The ``robot``, ``task``, ``planner`` and ``uncertainty`` sections (as a scene file
    writes them) of robot type ``rtype``'s own scene; a type without one gets its defaults
    (``{"type": rtype}``) and the default robot's scene's other sections."""
    kind = robot_type(rtype)
    d = to_dict(load(kind.scene or robot_type(robots.DEFAULT).scene or "default"))
    robot = d["robot"] if kind.scene is not None else {"type": rtype}
    return {"robot": robot, "task": d["task"], "planner": d["planner"],
            "uncertainty": d["uncertainty"]}


def placed(rtype: str, robot: dict[str, Any], x_min: float, y: float, surface_z: float,
           rounding: Callable[[float], float]) -> dict[str, Any]:
    """``robot`` (a robot section) with the fields robot type ``rtype`` gives to stand in
    front of a shelf whose open front edge is at ``x_min``, in line with ``y``, its surface
    at ``surface_z`` (every number through ``rounding``); unchanged for a type that says
    nothing (``place`` is ``None``)."""
    kind = robot_type(rtype)
    if kind.place is None:
        return dict(robot)
    fields = kind.place(x_min, y, surface_z)
    return {**robot, **{k: [rounding(float(v)) for v in val] if isinstance(val, list | tuple)
                        else val for k, val in fields.items()}}


def clear_start(data: dict[str, Any], source: str, rounding: Callable[[float], float], *,
                objects: bool = True) -> tuple[dict[str, Any], float]:
    """Move the robot of scene ``data`` (a scene file's mapping) back along -x (the first
    value of its type's ``retreat`` field) in steps of :data:`BACK_OFF` until its start
    footprint passes the executor's start check (which counts every static box, a board
    above the objects too) and, with ``objects``, clears every object by
    :data:`START_GAP`; the data and how far it moved."""
    step, most = BACK_OFF
    moved = 0.0
    while True:
        scene = from_dict(data, source=source)
        model = robot_model(scene)
        parts = model.footprint(np.asarray(scene.robot.initial, dtype=float))
        clear = not model.start_overlaps(objects=objects) and not (objects and any(
            footprints_overlap(p, o, START_GAP) for p in parts for o in scene.objects))
        if clear or moved >= most - 1e-9:
            return data, moved
        shift = robot_type(scene.robot.type).retreat
        robot = dict(data["robot"])
        first = robot.get(shift, getattr(scene.robot, shift))
        robot[shift] = [rounding(float(first[0]) - step), *first[1:]]
        data = {**data, "robot": robot}
        moved += step


def _rounded(v: float) -> float:
    return round(float(v), 4)


def with_robot(base: Scene, robot: str | None) -> Scene:
    """``base`` with robot type ``robot`` (``None`` or its own type: ``base`` as it is):
    the type's own robot section, task timing and planner section
    (:func:`home_sections`), standing where the type says in front of
    the shelf's open side, in line with its centre, moved back while its start overlaps a
    static box. The generators place their objects around it."""
    if robot is None or robot == base.robot.type:
        return base
    home = home_sections(robot)
    sh = base.shelf
    d = to_dict(base)
    d["robot"] = placed(robot, home["robot"], sh.x_min, sh.y_center, sh.surface_z, _rounded)
    d["task"] = {**d["task"], **{k: home["task"][k] for k in ("timestep", "dt", "horizon")}}
    d["planner"] = home["planner"]
    where = f"<{base.name} with a {robot}>"
    d, _ = clear_start(d, where, _rounded, objects=False)
    return from_dict(d, source=where).replace(source=base.source)


def generated_name(name: str, base: Scene, robot: str | None) -> str:
    """A generated scene's name: ``name``, and ``-<robot>`` when the robot is not the
    base scene's own."""
    return name if robot is None or robot == base.robot.type else f"{name}-{robot}"


# -------------------------------------------------------------------------- generation


def generate(seed: int, *, task: str = tasks.DEFAULT, objects: int | None = None,
             difficulty: str = "medium", base: Scene | None = None,
             robot: str | None = None) -> Any:
    """The task type's generator's result (its ``.scene`` and what its checks found), on
    ``base`` (default: the type's shipped base scene, :attr:`ocl.tasks.base.TaskType.base`)
    with robot type ``robot`` placed in it if given (:func:`with_robot`; the scene's name
    then ends in ``-<robot>``)."""
    kind = tasks.task_type(task)
    if kind.generate is None:
        raise SceneError(f"task type {task!r} has no scene generator")
    if base is None:
        if kind.base is None:
            raise SceneError(f"task type {task!r} names no base scene for its generator; "
                             f"give one")
        base = load(kind.base)
    if robot is not None:
        robots.robot_type(robot)  # an unknown type is one line naming the registered ones
    given = base
    result = kind.generate(seed, objects=objects, difficulty=difficulty,
                           base=with_robot(base, robot))
    name = generated_name(result.scene.name, given, robot)
    if name != result.scene.name:
        result = dataclasses.replace(result, scene=result.scene.replace(name=name))
    return result


def generate_scene(seed: int, *, task: str = tasks.DEFAULT, objects: int | None = None,
                   difficulty: str = "medium", base: Scene | None = None,
                   robot: str | None = None) -> Scene:
    """A random scene of task type ``task`` from ``seed`` (see :func:`generate`)."""
    scene: Scene = generate(seed, task=task, objects=objects, difficulty=difficulty,
                            base=base, robot=robot).scene
    return scene


# -------------------------------------------------------------------------- scene sets

SCENE_SUFFIXES = (".yaml", ".yml", ".json")
MAX_SCENES = 100_000
"""The most scenes of one set (a count or a seed range)."""
MAX_SEED = 2**31 - 1
"""The largest generator seed."""


@dataclass(frozen=True)
class SceneSet:
    """A parsed scene-set string: generator ``seeds`` or scene ``files`` (one is empty)."""

    spec: str
    seeds: tuple[int, ...] = ()
    files: tuple[Path, ...] = ()

    @property
    def generated(self) -> bool:
        return not self.files

    def __len__(self) -> int:
        return len(self.seeds) if self.generated else len(self.files)

    def describe(self) -> str:
        if self.generated:
            return (f"{len(self.seeds)} generated scenes (seeds {self.seeds[0]}.."
                    f"{self.seeds[-1]})")
        return f"{len(self.files)} scene files from {self.spec}"

    def load(self, make: Callable[[int], Scene] | None = None) -> list[Scene]:
        """The scenes themselves: the files', or ``make(seed)`` for every seed of a
        generated set (a task's generator, :func:`generate_scene`)."""
        if not self.generated:
            return [load(p) for p in self.files]
        if make is None:
            raise ConfigError(f"{self.describe()}: a generated scene set needs a generator")
        return [make(s) for s in self.seeds]


def parse_scene_set(spec: str | int, what: str = "--scenes") -> SceneSet:
    """Parse a count, a seed range ``A:B`` or a file/folder/glob; one-line errors."""
    text = str(spec).strip()
    if re.fullmatch(r"\d+", text):
        n = int(text)
        if not 1 <= n <= MAX_SCENES:
            raise ConfigError(f"{what} {text}: expected a count >= 1 and at most {MAX_SCENES}")
        return SceneSet(text, seeds=tuple(range(n)))
    m = re.fullmatch(r"(\d+):(\d+)", text)
    if m:
        lo, hi = int(m[1]), int(m[2])
        if hi <= lo:
            raise ConfigError(f"{what} {text}: a seed range A:B needs A < B (seeds A..B-1)")
        if hi - lo > MAX_SCENES or hi - 1 > MAX_SEED:
            raise ConfigError(f"{what} {text}: expected at most {MAX_SCENES} seeds, each at "
                              f"most {MAX_SEED}")
        return SceneSet(text, seeds=tuple(range(lo, hi)))
    if not text:
        raise ConfigError(f"{what}: expected a count, a seed range A:B, or scene files")
    path = Path(text).expanduser()
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in SCENE_SUFFIXES)
        if not files:
            raise ConfigError(f"{what} {text}: the folder holds no scene files "
                              f"({', '.join(SCENE_SUFFIXES)})")
    elif path.is_file():
        files = [path]
    else:
        files = sorted(Path(p) for p in glob.glob(str(path)) if Path(p).is_file())
        if not files:
            raise ConfigError(f"{what} {text}: no such file or folder, and no file matches "
                              f"it as a pattern")
    return SceneSet(text, files=tuple(files))


__all__ = ["MAX_SCENES", "MAX_SEED", "OWNERS", "SCENE_SUFFIXES", "RegisteredTypes", "SceneSet",
           "dumps", "from_dict", "generate", "generate_scene", "load", "parse_scene_set",
           "resolve", "save", "shipped_scenes_dir", "to_dict"]
