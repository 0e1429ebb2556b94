"""Where scene files are: the scenes shipped with OCL, found by bare name; and a scene as
plain data for writing (its robot and task sections written by their types' ``dump_params``,
given by the caller: :mod:`ocl.catalog` reads and writes scene files with the registries)."""

from __future__ import annotations

import dataclasses
import importlib.resources
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ocl.errors import SceneError
from ocl.scene.model import Box, Cylinder, Scene, Shape

Dump = Callable[[Any], dict[str, Any]]
"""A type's ``dump_params``: its section's own fields as plain data."""


def shipped_scenes_dir() -> Path:
    """Folder of the scenes shipped with OCL (``default.yaml``, ...), found by bare name.

    The repository's top-level ``scenes/`` is installed as the package ``ocl.scenes``.
    """
    return Path(str(importlib.resources.files("ocl.scenes")))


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


def to_dict(scene: Scene, robot_dump: Dump, task_dump: Dump,
            base_dir: str | Path | None = None) -> dict[str, Any]:
    """Plain data of ``scene``, its robot's and task's own fields written by ``robot_dump``
    and ``task_dump``; parsing it again gives ``scene``.

    Mesh files inside ``base_dir`` (the folder the scene file is written to) are written
    relative to it, so that a scene folder with its ``meshes/`` can be moved as a whole;
    parsing with the same ``base_dir`` resolves them back.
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
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            return {k: plain(x) for k, x in dataclasses.asdict(v).items()}
        if isinstance(v, tuple | list):
            return [plain(x) for x in v]
        return v

    r = scene.robot
    robot: dict[str, Any] = {"type": r.type, "initial": list(r.initial),
                             "velocity_bounds": {"lower": list(r.velocity_lower),
                                                 "upper": list(r.velocity_upper)}}
    robot.update(robot_dump(r.params))
    return {
        "name": scene.name,
        "robot": robot,
        "static": {"shelf": plain(scene.shelf),
                   "obstacles": [plain(o) for o in scene.obstacles]},
        "objects": [{"name": o.name, **shape(o.shape), "pose": [o.pose.x, o.pose.y, o.pose.yaw],
                     "mass": o.mass, "friction": o.friction, "color": list(o.color),
                     "movable": o.movable} for o in scene.objects],
        "uncertainty": {"pose": plain(scene.uncertainty.pose),
                        "per_object": {k: plain(v) for k, v in scene.uncertainty.per_object},
                        "mass": list(scene.uncertainty.mass),
                        "friction": list(scene.uncertainty.friction),
                        "size_scale": list(scene.uncertainty.size_scale)},
        "task": {"type": scene.task.type, "timestep": scene.task.timestep,
                 "dt": scene.task.dt, "horizon": scene.task.horizon,
                 **task_dump(scene.task.params)},
        "planner": {k: plain(v) for k, v in scene.planner},
    }


