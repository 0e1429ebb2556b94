"""The scenes an experiment runs on: the stored ones on a resume, the given ones, scene
files, or generated scenes of its task type; and the scene that stands in for scenes not
generated yet when the work is estimated.

Generated scenes are made in memory, before the runner creates anything (a generator that
fails leaves the folder as it was), and written to ``out_dir/scenes`` with the rest; a
resume re-uses the ones stored there.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ocl.catalog import SceneSet, load, parse_scene_set
from ocl.errors import ConfigError
from ocl.experiment.request import Request
from ocl.experiment.resume import Settings, Stored
from ocl.scene import Scene

DEFAULT_SCENES = 20
"""Generated scenes of a new experiment that names none (the paper's 20)."""


@dataclass(frozen=True)
class SceneChoice:
    """The scenes themselves (``scenes``), or the generated set still to be made
    (``generate``, when ``scenes`` is None)."""

    scenes: list[Scene] | None
    generate: SceneSet | None

    def __len__(self) -> int:
        if self.scenes is not None:
            return len(self.scenes)
        return len(self.generate or ())


def choose_scenes(request: Request, old: Stored, settings: Settings) -> SceneChoice:
    """The run's scenes (see the module docstring), checked: distinct names, one task type,
    and on a resume the stored experiment's own."""
    out_dir, meta = request.out_dir, old.meta
    given = request.scenes
    if given is None and meta.get("scenes"):
        choice = SceneChoice(stored_scenes(out_dir, meta["scenes"]), None)
    elif request.scene_set is not None and request.scene_set.generated:
        choice = SceneChoice(None, request.scene_set)
    elif request.scene_set is not None:
        choice = SceneChoice(request.scene_set.load(), None)
    elif given is None:
        choice = SceneChoice(None, parse_scene_set(DEFAULT_SCENES))
    else:
        choice = SceneChoice(list(given), None)  # type: ignore[arg-type]
    if choice.scenes is not None:
        check_scenes(choice.scenes, settings.task, meta, out_dir)
    return choice


def check_scenes(scenes: Sequence[Scene], kind: str, meta: dict, out_dir: Path) -> None:
    names = [x.name for x in scenes]
    if len(set(names)) != len(names):
        raise ConfigError(f"experiment: scene names must be distinct, got {names}")
    others = sorted({x.task.type for x in scenes} - {kind})
    if others:
        raise ConfigError(f"experiment: every scene must be a {kind!r} task (--task), got "
                          f"{', '.join(map(repr, others))} scenes")
    if meta.get("scenes") and sorted(meta["scenes"]) != sorted(names):
        old = meta["scenes"]
        raise ConfigError(f"{out_dir} was run on scenes {', '.join(old[:3])}"
                          f"{', ...' if len(old) > 3 else ''}; these are "
                          f"{', '.join(names[:3])}{', ...' if len(names) > 3 else ''}"
                          f"; resume with the same scenes, or choose another --out")


def stored_scenes(out_dir: Path, names: Sequence[str]) -> list[Scene]:
    """The scenes a stored experiment ran on, from its ``scenes/`` folder."""
    missing = [n for n in names if not (out_dir / "scenes" / f"{n}.yaml").is_file()]
    if missing:
        raise ConfigError(f"{out_dir}/scenes: the stored experiment's scene files are missing "
                          f"({', '.join(missing[:3])}{', ...' if len(missing) > 3 else ''})")
    return [load(out_dir / "scenes" / f"{n}.yaml") for n in names]


def generated(out_dir: Path, seeds: Sequence[int], task: str, difficulty: str,
              objects: int | None, *, reuse: bool) -> list[Scene]:
    """Generated scenes of task type ``task`` for ``seeds``, in memory; with ``reuse`` (a
    resume), those already in ``out_dir/scenes`` are read from there."""
    from ocl.catalog import generate_scene
    from ocl.tasks import task_type

    name = task_type(task).scene_name
    out = []
    for seed in seeds:
        path = out_dir / "scenes" / f"{name(seed, difficulty, objects)}.yaml" if name else None
        if reuse and path is not None and path.is_file():
            out.append(load(path))
        else:
            out.append(generate_scene(seed, task=task, objects=objects, difficulty=difficulty))
    return out


def proxy_scene(task: str) -> Scene:
    """A scene of task type ``task`` that stands in for scenes not generated yet when the
    work is estimated: the type's first shipped scene, else the default scene."""
    from ocl.scene.io import shipped_scenes_dir

    for path in sorted(shipped_scenes_dir().glob("*.yaml")):
        scene = load(path)
        if scene.task.type == task:
            return scene
    return load("default")


__all__ = ["DEFAULT_SCENES", "SceneChoice", "check_scenes", "choose_scenes", "generated",
           "proxy_scene", "stored_scenes"]
