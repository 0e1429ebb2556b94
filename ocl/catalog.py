"""The catalog: every way to get a scene — a file, a shipped scene's name, a generator's
seed, a scene set — read and written with the registered robot and task types.

The scene layer (:mod:`ocl.scene`) validates plain data but knows no robot, task or
registry; this module gives it the registries as the owners of the ``robot:`` and ``task:``
sections (:class:`RegisteredTypes`), so that it sits above :mod:`ocl.robots` and
:mod:`ocl.tasks` and nothing below imports it (``docs/design.md``, "Layers"):

- :func:`load` (a file or a shipped scene's bare name), :func:`from_dict`, :func:`to_dict`,
  :func:`dumps`, :func:`save` (atomic);
- :func:`generate_scene` / :func:`generate`: a random scene of a task type from a seed, on
  the type's shipped base scene unless another is given;
- scene sets (:func:`parse_scene_set`): ``"20"`` — generated scenes of seeds 0..19;
  ``"100:150"`` — seeds 100..149; anything else is a scene file, a folder of scene files
  (``*.yaml``, ``*.yml``, ``*.json``) or a glob of them.
"""

from __future__ import annotations

import glob
import json
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml

from ocl import robots, tasks
from ocl.errors import ConfigError, SceneError
from ocl.fields import read_data_file
from ocl.scene import io, parse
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
    data = read_data_file(path, "scene file")
    return from_dict(data, source=str(path), base_dir=path.parent)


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


# -------------------------------------------------------------------------- generation


def generate(seed: int, *, task: str = tasks.DEFAULT, objects: int | None = None,
             difficulty: str = "medium", base: Scene | None = None) -> Any:
    """The task type's generator's result (its ``.scene`` and what its checks found), on
    ``base`` (default: the type's shipped base scene, :attr:`ocl.tasks.base.TaskType.base`)."""
    kind = tasks.task_type(task)
    if kind.generate is None:
        raise SceneError(f"task type {task!r} has no scene generator")
    if base is None:
        if kind.base is None:
            raise SceneError(f"task type {task!r} names no base scene for its generator; "
                             f"give one")
        base = load(kind.base)
    return kind.generate(seed, objects=objects, difficulty=difficulty, base=base)


def generate_scene(seed: int, *, task: str = tasks.DEFAULT, objects: int | None = None,
                   difficulty: str = "medium", base: Scene | None = None) -> Scene:
    """A random scene of task type ``task`` from ``seed`` (see :func:`generate`)."""
    scene: Scene = generate(seed, task=task, objects=objects, difficulty=difficulty,
                            base=base).scene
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
