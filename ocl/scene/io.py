"""Reading and writing scene files; the scenes shipped with OCL, found by bare name."""

from __future__ import annotations

import dataclasses
import importlib.resources
import json
from pathlib import Path
from typing import Any, Literal

import yaml

from ocl.errors import OCLError, SceneError
from ocl.robots import robot_type
from ocl.scene.bounds import FILE_BYTES
from ocl.scene.model import Box, Cylinder, Scene, Shape
from ocl.scene.parse import from_dict
from ocl.tasks import task_type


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


def read_data_file(path: Path, what: str, error: type[OCLError] = SceneError) -> Any:
    """Parse a YAML (or, for ``.json``, JSON) file; unreadable or malformed files raise
    ``error`` naming the file, the line and column where known, and what is wrong."""
    kind = "JSON" if path.suffix == ".json" else "YAML"
    try:
        with path.open("rb") as fh:
            raw = fh.read(FILE_BYTES + 1)
    except OSError as e:
        raise error(f"{path}: cannot read {what} ({e.strerror or e})") from None
    if len(raw) > FILE_BYTES:
        raise error(f"{path}: {what} larger than {FILE_BYTES // 2**20} MiB; not read")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise error(f"{path}: {what} is not UTF-8 text (byte {e.start}: "
                    f"{raw[e.start:e.start + 1]!r})") from None
    try:
        return json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    except (yaml.YAMLError, json.JSONDecodeError) as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        msg = getattr(e, "problem", None) or (str(e).splitlines() or [type(e).__name__])[0]
        raise error(f"{path}: malformed {kind}{where}: {msg}") from None
    except RecursionError:
        raise error(f"{path}: malformed {kind}: nested too deeply to read") from None
    except (ValueError, TypeError, OverflowError, MemoryError) as e:
        # e.g. an integer of more digits than Python converts, a timestamp out of range
        msg = (str(e).splitlines() or [type(e).__name__])[0][:120]
        raise error(f"{path}: malformed {kind}: {msg}") from None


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
                         f"names its robot: planar_gripper or panda)")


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
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            return {k: plain(x) for k, x in dataclasses.asdict(v).items()}
        if isinstance(v, tuple | list):
            return [plain(x) for x in v]
        return v

    r = scene.robot
    robot: dict[str, Any] = {"type": r.type, "initial": list(r.initial),
                             "velocity_bounds": {"lower": list(r.velocity_lower),
                                                 "upper": list(r.velocity_upper)}}
    robot.update(robot_type(r.type).dump_params(r.params))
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
                 **task_type(scene.task.type).dump_params(scene.task.params)},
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
