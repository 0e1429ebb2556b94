"""Scenes to MuJoCo worlds: ``ocl scene export SCENE --mjcf OUT.xml``.

:func:`export_mjcf` writes a scene as a self-contained MJCF file that MuJoCo's own viewer
(``python -m mujoco.viewer --mjcf OUT.xml``) opens and simulates. It is the world OCL's
MuJoCo backend builds in memory (:mod:`ocl.backends.mujoco`), written out with the
backend's numbers: the elliptic cone and ``implicitfast``, the scene's timestep, objects on
free joints with the analytic solid's inertia (or a mesh's mass properties), object geoms
of priority 1 so that their friction governs, the shelf and obstacles as static boxes, the
robot with its servos, and the mesh files copied beside the world. Why each choice:
``docs/design.md`` ("Scenes from and to MuJoCo worlds"). The robot is not written by this
module: the MuJoCo backend's own builder (:mod:`ocl.backends._mujoco_robot`, from the
robot's description) builds it into a spec, and MuJoCo writes that spec as it is written
(``savecompiled="false"``: every number exact), so the exported robot is the simulated one
whatever its type.

Two things differ from the in-memory world so that the file starts where the scene does on
its own: every robot joint's ``ref`` is its initial value (the model's reference
configuration *is* the start, so a reset in the viewer returns there), and each
integrated-velocity servo's bias is offset by ``kp × initial``, so that its activation starts
at 0, as MuJoCo's always do, while its force ``kp (initial + act − q)`` is the backend's.
Numbers are written with full precision (``repr`` here, MuJoCo's exact writer for the robot),
so :mod:`ocl.mjcf.importer` reads the scene back exactly, and a ``<custom>`` element records
the target and the sections MJCF has no place for (robot, uncertainty, task, planner, fixed
objects).

MJCF is MuJoCo's own file format, so this module imports ``mujoco`` and the MuJoCo
backend's robot builder (inside the functions that need them; the written file is compiled
once as a check); ``import ocl.scene`` stays free of any engine.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from ocl.errors import SceneError
from ocl.geometry import yaw_quaternion
from ocl.scene.model import Box, Cylinder, Mesh, Scene
from ocl.tasks import subject_of

TEXT_TARGET = "ocl_target"
"""Name of the ``<custom><text>`` element that records the scene's target."""
TEXT_SCENE = "ocl_scene"
"""Name of the ``<custom><text>`` element that records the rest of the scene (JSON)."""
FRICTION_TAIL = (0.005, 0.0001)
"""Torsional and rolling friction of every geom (MuJoCo's defaults, as the backend keeps)."""
STATIC_RGBA = (0.75, 0.62, 0.45, 1.0)
MESH_TIMECONST = 0.01
"""s: contact time constant of mesh part geoms (:data:`ocl.backends._mujoco_mesh.MESH_TIMECONST`;
a test keeps the two equal)."""
MESH_FOLDER = "meshes"
"""Mesh files go to this folder beside the world (``meshes/<object>/``, the robot's in
``meshes/<robot type>/``)."""


def _num(v: float) -> str:
    return repr(float(v))


def _sub(parent: ET.Element, tag: str, **attrs: Any) -> ET.Element:
    """A child element: floats and float sequences written with full precision, ints as
    ints, ``None`` values left out."""
    out = {}
    for k, v in attrs.items():
        if v is None:
            continue
        if isinstance(v, bool):
            out[k] = "true" if v else "false"
        elif isinstance(v, str):
            out[k] = v
        elif isinstance(v, int):  # MJCF's integer attributes (condim, contype, ...)
            out[k] = str(v)
        elif isinstance(v, float):
            out[k] = _num(v)
        else:
            out[k] = " ".join(_num(x) for x in v)  # every sequence holds floats
    return ET.SubElement(parent, tag, out)


def _axis_angle(axis: Sequence[float], angle: float) -> tuple[float, ...]:
    n = math.sqrt(sum(a * a for a in axis))
    s = math.sin(angle / 2) / n
    return (math.cos(angle / 2), axis[0] * s, axis[1] * s, axis[2] * s)


def _quat_mul(a: Sequence[float], b: Sequence[float]) -> tuple[float, ...]:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def _rotate(q: Sequence[float], v: Sequence[float]) -> tuple[float, ...]:
    """``v`` (3,) rotated by the unit quaternion ``q`` (w, x, y, z)."""
    w, x, y, z = q
    tx, ty, tz = 2 * (y * v[2] - z * v[1]), 2 * (z * v[0] - x * v[2]), 2 * (x * v[1] - y * v[0])
    return (v[0] + w * tx + y * tz - z * ty, v[1] + w * ty + z * tx - x * tz,
            v[2] + w * tz + x * ty - y * tx)


def _nonzero(v: Any) -> Any:
    """A spec attribute (a number or array) as written, or None when it is all zero."""
    flat = [float(x) for x in (v if hasattr(v, "__len__") else [v])]
    if not any(flat):
        return None
    return flat[0] if len(flat) == 1 else tuple(flat)


def _add(a: Iterable[float], b: Iterable[float]) -> tuple[float, ...]:
    return tuple(x + y for x, y in zip(a, b, strict=True))


# ------------------------------------------------------------------------------ the robot


def _start_at_initial(spec: Any, joints: dict[str, float]) -> None:
    """Put each robot joint's start value ``joints[name]`` into its body's pose and make it
    the joint's ``ref`` (the reference configuration is then the scene's start; see the
    module docstring); a held joint's equality then holds it at 0 from there."""
    import mujoco

    for body in spec.bodies:
        pos = tuple(float(v) for v in body.pos)
        quat = tuple(float(v) for v in body.quat)
        moved = False
        for j in body.joints:
            if j.name not in joints:
                continue
            q0 = joints[j.name]
            axis = tuple(float(a) for a in j.axis)
            if j.type == mujoco.mjtJoint.mjJNT_HINGE:
                turn = _axis_angle(axis, q0)
                anchor = tuple(float(a) for a in j.pos)
                pos = _add(pos, _rotate(quat, _add(anchor, (-v for v in _rotate(turn, anchor)))))
                quat = _quat_mul(quat, turn)
            else:
                pos = _add(pos, _rotate(quat, tuple(q0 * a for a in axis)))
            j.ref = q0
            moved = True
        if moved:
            body.pos, body.quat = list(pos), list(quat)


def _robot(scene: Scene, mesh_dir: str) -> tuple[ET.Element, dict[str, Path]]:
    """The robot as the MuJoCo backend builds it (its own builder, :class:`~ocl.backends.
    _mujoco_robot.MuJoCoRobot`, into an empty spec) and as MuJoCo writes it
    (``MjSpec.to_xml`` of the spec as written, every number exact), started at the scene's
    start: joint refs at the initial values, each servo's bias offset by ``kp × initial``.
    Returns the written ``<mujoco>`` element, mesh files relative to ``mesh_dir``, and the
    mesh files to copy there (file name -> source)."""
    import mujoco

    from ocl.backends._mujoco_robot import MuJoCoRobot
    from ocl.backends.mujoco import GRIPPER_SITE

    robot = MuJoCoRobot(scene)
    spec = mujoco.MjSpec()
    spec.compiler.savecompiled = False
    robot.build(spec, GRIPPER_SITE)
    start = dict(zip(robot.joint_names(), scene.robot.initial, strict=True))
    held = robot.held_joints()
    _start_at_initial(spec, {**start, **held})
    for a in spec.actuators:
        if a.name.startswith("servo_") and a.target in start:  # kp (initial + act - q)
            a.biasprm[0] = a.gainprm[0] * start[a.target]
    for eq in spec.equalities:
        if eq.name1 in held:  # held at its ref
            eq.data[0] = eq.data[0] - held[eq.name1]
    root = ET.fromstring(spec.to_xml())
    files: dict[str, Path] = {}
    for m in root.iter("mesh"):
        src = Path(m.get("file", ""))
        name, k = src.name, 2
        while name in files and files[name] != src:  # two files of one name
            name, k = f"{src.stem}-{k}{src.suffix}", k + 1
        files[name] = src
        m.set("file", f"{mesh_dir}/{name}")
    return root, files


def _splice(robot: ET.Element, root: ET.Element, world: ET.Element) -> None:
    """The robot's elements into the document ``root``: its default classes, assets,
    bodies (into ``world``, after what is there), equalities, actuators, and any other
    section, each in the document's own section of that name."""
    sections = {el.tag: el for el in root}
    for section in robot:
        if section.tag in ("compiler", "size", "option", "statistic", "visual"):
            continue  # the document's own settings (a URDF sets none that the robot needs)
        target = world if section.tag == "worldbody" else sections.get(section.tag)
        if target is None:
            target = ET.SubElement(root, section.tag)
            sections[section.tag] = target
        target.extend(list(section))


# ------------------------------------------------------------------------- the world


def _relative(path: str | Path, base: Path) -> str:
    return Path(os.path.relpath(Path(path).absolute(), base.absolute())).as_posix()


def _objects(scene: Scene, world: ET.Element, assets: ET.Element, base: Path) -> None:
    for o in scene.objects:
        b = _sub(world, "body", name=o.name, pos=(o.pose.x, o.pose.y, scene.resting_z(o)),
                 quat=yaw_quaternion(o.pose.yaw))
        if o.movable:
            _sub(b, "freejoint", name=f"free_{o.name}")
        surface = {"rgba": o.color, "condim": 3, "priority": 1,
                   "friction": (o.friction, *FRICTION_TAIL)}
        shape = o.shape
        if isinstance(shape, Box | Cylinder):
            _sub(b, "inertial", pos=(0.0, 0.0, 0.0), mass=o.mass,
                 diaginertia=shape.solid_inertia(o.mass))
            if isinstance(shape, Box):
                _sub(b, "geom", name=o.name, type="box", size=shape.half_extents, **surface)
            else:
                _sub(b, "geom", name=o.name, type="cylinder",
                     size=(shape.radius, shape.half_height), **surface)
            continue
        mp = shape.mass_properties
        if mp is None or not shape.parts:
            raise SceneError(f"scene export: object {o.name!r}: mesh {shape.file} has no "
                             f"convex parts or mass properties; make them with 'ocl scene "
                             f"import'")
        norm = math.sqrt(sum(q * q for q in mp.frame))
        _sub(b, "inertial", pos=mp.com, quat=tuple(q / norm for q in mp.frame), mass=o.mass,
             diaginertia=tuple(o.mass * i for i in mp.inertia))
        scale = (shape.scale,) * 3
        for k, part in enumerate(shape.parts):
            # the backend's mesh parts: convex inertia mode (only so that MuJoCo accepts thin
            # parts; the body's inertia is explicit), a stiffer contact (docs/design.md)
            _sub(assets, "mesh", name=f"{o.name}_part{k}", file=_relative(part, base),
                 scale=scale, inertia="convex")
            _sub(b, "geom", name=f"{o.name}_part{k}", type="mesh", mesh=f"{o.name}_part{k}",
                 solref=(MESH_TIMECONST, 1.0), **surface)
        _sub(assets, "mesh", name=f"{o.name}_visual", file=_relative(shape.file, base),
             scale=scale, inertia="convex")
        _sub(b, "geom", name=f"{o.name}_visual", type="mesh", mesh=f"{o.name}_visual",
             contype=0, conaffinity=0, group=1, rgba=o.color)


def _static(scene: Scene, world: ET.Element) -> None:
    body = _sub(world, "body", name="static")
    taken: set[str] = set()
    for b in scene.static_boxes:
        name, k = b.name, 2
        while name in taken:  # obstacle names need not be unique in a scene; geom names must
            name, k = f"{b.name}_{k}", k + 1
        taken.add(name)
        _sub(body, "geom", name=name, type="box", pos=b.pos, size=b.half_extents,
             quat=yaw_quaternion(b.yaw), friction=(1.0, *FRICTION_TAIL), rgba=STATIC_RGBA)


def _record(scene: Scene) -> str:
    """The sections MJCF has no place for, as JSON (read back by :mod:`ocl.mjcf.importer`)."""
    from ocl.catalog import to_dict

    d = to_dict(scene)
    return json.dumps({"format": 1, "name": scene.name, "robot": d["robot"],
                       "uncertainty": d["uncertainty"], "task": d["task"],
                       "planner": d["planner"],
                       "fixed": [o.name for o in scene.objects if not o.movable]})


def mjcf_document(scene: Scene, base: Path, robot_dir: str | None = None
                  ) -> tuple[ET.ElementTree, dict[str, Path]]:
    """The MJCF document of ``scene`` (mesh files relative to the folder ``base``) and the
    robot's mesh files to copy into ``base / robot_dir`` (default ``meshes/<robot type>``;
    none for a robot of primitives)."""
    sh = scene.shelf
    root = ET.Element("mujoco", {"model": scene.name})
    _sub(root, "compiler", angle="radian", autolimits=True)
    option = _sub(root, "option", timestep=scene.task.timestep, gravity=(0.0, 0.0, -9.81),
                  cone="elliptic", integrator="implicitfast")
    if any(isinstance(o.shape, Mesh) for o in scene.objects):
        # the legacy convex pipeline for mesh scenes, as the backend (see _mujoco_mesh)
        _sub(option, "flag", nativeccd="disable")
    _sub(root, "statistic", center=(sh.x_min + sh.depth / 2, sh.y_center, sh.surface_z),
         extent=max(sh.depth, sh.width) * 1.5)
    visual = _sub(root, "visual")
    _sub(visual, "global", azimuth=0.0, elevation=-45.0)  # from behind the robot, along +x
    custom = _sub(root, "custom")
    _sub(custom, "text", name=TEXT_TARGET, data=subject_of(scene) or "")
    _sub(custom, "text", name=TEXT_SCENE, data=_record(scene))
    assets = _sub(root, "asset")
    world = _sub(root, "worldbody")
    _sub(world, "light", name="key", pos=(-0.6, 0.0, 1.5), dir=(0.5, 0.0, -1.0),
         diffuse=(0.8, 0.8, 0.8))
    _sub(world, "light", name="fill", pos=(0.3, 0.0, 2.0), dir=(0.0, 0.0, -1.0),
         diffuse=(0.4, 0.4, 0.4))
    _static(scene, world)
    robot, files = _robot(scene, robot_dir or f"{MESH_FOLDER}/{scene.robot.type}")
    _splice(robot, root, world)
    _objects(scene, world, assets, base)
    for el in list(root):
        if el.tag in ("asset", "default", "actuator", "equality") and not len(el):
            root.remove(el)
    ET.indent(root)
    return ET.ElementTree(root), files


def _copy_files(files: dict[str, Path], root: Path, name: str) -> tuple[str, Path | None]:
    """Copy ``files`` into ``root/name`` (or ``name-2``, ... when a folder of that name holds
    other files); returns the folder's name and the folder if this call created it."""
    folder, k = root / name, 2
    while folder.exists() and not all((folder / f).is_file()
                                      and (folder / f).read_bytes() == src.read_bytes()
                                      for f, src in files.items()):
        folder, k = root / f"{name}-{k}", k + 1
    if folder.exists():
        return folder.name, None
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".ocl-staging-", dir=root))
    try:
        for f, src in files.items():
            shutil.copyfile(src, tmp / f)
        os.rename(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder.name, folder


def export_mjcf(scene: Scene, out: str | Path) -> Path:
    """Write ``scene`` as the MJCF world ``out`` with its mesh files in ``meshes/`` beside
    it (see the module docstring). The world is compiled by MuJoCo before it is renamed
    into place; on any failure nothing is left behind (mesh folders this call created are
    removed). Raises :class:`~ocl.errors.SceneError` naming the file."""
    import mujoco

    from ocl.meshes.importer import place_meshes

    out = Path(out)
    if out.suffix.lower() != ".xml":
        raise SceneError(f"{out}: an MJCF world's file name must end in .xml")
    if out.is_dir():
        raise SceneError(f"{out}: is a folder")
    base = out.parent
    created: list[Path] = []
    tmp = base / f".{out.name}.tmp.xml"
    done = False
    try:
        if not base.exists():
            base.mkdir(parents=True)
            created.append(base)
        placed, created = (place_meshes(scene, base)
                           if any(isinstance(o.shape, Mesh) for o in scene.objects)
                           else (scene, []))
        robot_dir = None
        _, files = mjcf_document(placed, base)
        if files:
            name, folder = _copy_files(files, base / MESH_FOLDER, placed.robot.type)
            robot_dir = f"{MESH_FOLDER}/{name}"
            if folder is not None:
                created.append(folder)
        doc, _ = mjcf_document(placed, base, robot_dir)
        doc.write(tmp, encoding="utf-8", xml_declaration=True)
        try:
            mujoco.MjModel.from_xml_path(str(tmp))
        except ValueError as e:  # a scene MuJoCo cannot build (or a bug of the exporter)
            first = next((ln.strip() for ln in str(e).splitlines() if ln.strip()), "")
            raise SceneError(f"{out}: MuJoCo cannot compile the exported world: {first}") \
                from None
        tmp.replace(out)
        done = True
    except OSError as e:
        raise SceneError(f"{out}: cannot write the world ({e.strerror or e})") from None
    finally:
        tmp.unlink(missing_ok=True)
        if not done:
            for folder in reversed(created):
                shutil.rmtree(folder, ignore_errors=True)
    return out


__all__ = ["MESH_FOLDER", "TEXT_SCENE", "TEXT_TARGET", "export_mjcf", "mjcf_document"]
