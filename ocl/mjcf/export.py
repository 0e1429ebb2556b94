"""Scenes to MuJoCo worlds: ``ocl scene export SCENE --mjcf OUT.xml``.

:func:`export_mjcf` writes a scene as a self-contained MJCF file that MuJoCo's own viewer
(``python -m mujoco.viewer --mjcf OUT.xml``) opens and simulates. It is the world OCL's
MuJoCo backend builds in memory (:mod:`ocl.backends.mujoco`), written out with the
backend's numbers: the elliptic cone and ``implicitfast``, the scene's timestep, objects on
free joints with the analytic solid's inertia (or a mesh's mass properties), object geoms
of priority 1 so that their friction governs, the shelf and obstacles as static boxes, the
robot with its servos (the planar gripper's slide-x / slide-y / hinge-yaw chain, or the
Panda's URDF as MuJoCo reads it), and the mesh files copied beside the world. Why each
choice: ``docs/design.md`` ("Scenes from and to MuJoCo worlds").

Two things differ from the in-memory world so that the file starts where the scene does on
its own: every robot joint's ``ref`` is its initial value (the model's reference
configuration *is* the start, so a reset in the viewer returns there), and each
integrated-velocity servo's bias is offset by ``kp × initial``, so that its activation starts
at 0, as MuJoCo's always do, while its force ``kp (initial + act − q)`` is the backend's.
Numbers are written with full precision (``repr``), so :mod:`ocl.mjcf.importer` reads the
scene back exactly, and a ``<custom>`` element records the target and the sections MJCF has
no place for (robot, uncertainty, task, planner, fixed objects).

MJCF is MuJoCo's own file format, so this module imports ``mujoco`` (inside the functions
that need it: the Panda's URDF is read by MuJoCo's parser, and the written file is compiled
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
PLANAR_RGBA = (0.3, 0.3, 0.35, 1.0)
PANDA_RGBA = (0.85, 0.85, 0.88, 1.0)
MESH_TIMECONST = 0.01
"""s: contact time constant of mesh part geoms (:data:`ocl.backends._mujoco_mesh.MESH_TIMECONST`;
a test keeps the two equal)."""
PANDA_PREFIX = "robot/"
"""Prefix of the Panda's element names, as the backend attaches it."""
MESH_FOLDER = "meshes"
"""Mesh files go to this folder beside the world (``meshes/<object>/``, ``meshes/panda/``)."""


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


# ----------------------------------------------------------------------------- the robots


def _servos(actuators: ET.Element, joints: Sequence[tuple[str, float, float, float]]) -> None:
    """For each ``(joint, initial, kp, kv)`` an integrated-velocity servo, its bias offset
    to the initial value (see the module docstring), then after all servos a velocity
    feed-forward: the backend's order (``ctrl[:n]`` servos, ``ctrl[n:]`` feed-forward, both
    given the joint-velocity command)."""
    for name, q0, kp, _ in joints:
        _sub(actuators, "general", name=f"servo_{name}", joint=name, dyntype="integrator",
             input="vel", gainprm=(kp,), biastype="affine", biasprm=(kp * q0, -kp, 0.0))
    for name, _, _, kv in joints:
        _sub(actuators, "general", name=f"feedforward_{name}", joint=name, input="vel",
             gainprm=(kv,), biastype="affine", biasprm=(0.0, 0.0, -kv))


def _planar(scene: Scene, world: ET.Element, actuators: ET.Element) -> None:
    """The planar gripper as the backend builds it: two massive, shapeless carriages
    sliding in x and y, and the gripper link (palm and fingers) turning about z."""
    from ocl.robots.planar import (
        CARRIAGE_INERTIA,
        CARRIAGE_MASS,
        SLIDE_FORCE_LIMIT,
        SLIDE_KP,
        SLIDE_KV,
        YAW_KP,
        YAW_KV,
        YAW_TORQUE_LIMIT,
        gripper_boxes,
        gripper_height,
        gripper_mass_properties,
        gripper_point_offset,
    )

    g = scene.robot.gripper
    x0, y0, yaw0 = scene.robot.initial
    carriage: dict[str, Any] = {"pos": (0.0, 0.0, 0.0), "mass": CARRIAGE_MASS,
                                "diaginertia": CARRIAGE_INERTIA}
    slide = {"type": "slide", "actuatorfrclimited": True,
             "actuatorfrcrange": (-SLIDE_FORCE_LIMIT, SLIDE_FORCE_LIMIT)}
    height = gripper_height(scene)
    bx = _sub(world, "body", name="robot_x", pos=(x0, 0.0, height))
    # The backend's x carriage leaves its inertial position unset, and MuJoCo then puts the
    # centre of mass at the body's own offset (0, 0, height): the same here, so that the
    # two worlds are the same to round-off (it only shifts a sliding carriage's mass).
    _sub(bx, "inertial", **{**carriage, "pos": (0.0, 0.0, height)})
    _sub(bx, "joint", name="joint_robot_x", axis=(1.0, 0.0, 0.0), ref=x0, **slide)
    by = _sub(bx, "body", name="robot_y", pos=(0.0, y0, 0.0))
    _sub(by, "inertial", **carriage)
    _sub(by, "joint", name="joint_robot_y", axis=(0.0, 1.0, 0.0), ref=y0, **slide)
    bg = _sub(by, "body", name="gripper", quat=yaw_quaternion(yaw0))
    mass, com, inertia = gripper_mass_properties(g)
    _sub(bg, "inertial", pos=tuple(com), mass=mass, diaginertia=tuple(inertia))
    _sub(bg, "joint", name="joint_gripper", type="hinge", axis=(0.0, 0.0, 1.0), ref=yaw0,
         actuatorfrclimited=True, actuatorfrcrange=(-YAW_TORQUE_LIMIT, YAW_TORQUE_LIMIT))
    # G's site: its z axis is the gripper's forward x (a turn of 90° about y), as the backend's
    _sub(bg, "site", name="gripper_point", pos=(gripper_point_offset(g), 0.0, 0.0),
         quat=(math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0))
    for b in gripper_boxes(g):
        _sub(bg, "geom", name=f"robot_{b.name}", type="box", pos=b.pos, size=b.half_extents,
             friction=(1.0, *FRICTION_TAIL), rgba=PLANAR_RGBA)
    _servos(actuators, [("joint_robot_x", x0, SLIDE_KP, SLIDE_KV),
                        ("joint_robot_y", y0, SLIDE_KP, SLIDE_KV),
                        ("joint_gripper", yaw0, YAW_KP, YAW_KV)])


def _panda(scene: Scene, world: ET.Element, assets: ET.Element, actuators: ET.Element,
           equalities: ET.Element, mesh_dir: str) -> dict[str, Path]:
    """The Panda: the cleaned URDF read by MuJoCo's own URDF parser, as the backend reads it,
    its body tree written under a frame at the scene's base with the backend's changes
    (gravity compensation by the actuators, contact bits, servos, fingers held open).
    Returns the mesh files to copy into ``mesh_dir``: file name -> source."""
    import mujoco

    from ocl.robots.panda import (
        ARM_JOINTS,
        FINGER_JOINTS,
        GRIPPER_LINK,
        SERVO_KP,
        SERVO_KV,
        panda_urdf,
    )

    urdf = panda_urdf()
    child = mujoco.MjSpec.from_string(urdf.text())
    start = dict(zip(ARM_JOINTS, scene.robot.initial, strict=True))
    start.update(dict.fromkeys(FINGER_JOINTS, scene.robot.finger_opening / 2))
    files: dict[str, Path] = {}
    for m in child.meshes:
        src = Path(m.file)
        files[src.name] = src
        scale = tuple(float(s) for s in m.scale)
        _sub(assets, "mesh", name=PANDA_PREFIX + m.name, file=f"{mesh_dir}/{src.name}",
             scale=scale if scale != (1.0, 1.0, 1.0) else None)

    def body(sb: Any, parent: ET.Element) -> None:
        pos, quat = tuple(float(v) for v in sb.pos), tuple(float(v) for v in sb.quat)
        joints = list(sb.joints)
        # Each joint's start value goes into the body's pose and becomes the joint's ref:
        # the reference configuration is the scene's start (URDF links have one joint).
        for j in joints:
            q0 = start.get(j.name, 0.0)
            axis = tuple(float(a) for a in j.axis)
            if j.type == mujoco.mjtJoint.mjJNT_HINGE:
                turn = _axis_angle(axis, q0)
                anchor = tuple(float(a) for a in j.pos)
                pos = _add(pos, _rotate(quat, _add(anchor, (-v for v in _rotate(turn, anchor)))))
                quat = _quat_mul(quat, turn)
            else:
                pos = _add(pos, _rotate(quat, tuple(q0 * a for a in axis)))
        b = _sub(parent, "body", name=PANDA_PREFIX + sb.name, pos=pos, quat=quat, gravcomp=1.0)
        if sb.explicitinertial:
            full = tuple(float(v) for v in sb.fullinertia)
            inertia = ({"diaginertia": tuple(sb.inertia)} if math.isnan(full[0])
                       else {"fullinertia": full})
            _sub(b, "inertial", pos=tuple(sb.ipos), quat=tuple(sb.iquat), mass=sb.mass,
                 **inertia)
        for j in joints:
            effort = urdf.joint(j.name).effort
            _sub(b, "joint", name=PANDA_PREFIX + j.name,
                 type="hinge" if j.type == mujoco.mjtJoint.mjJNT_HINGE else "slide",
                 pos=tuple(j.pos), axis=tuple(j.axis), range=tuple(j.range),
                 ref=start.get(j.name, 0.0), damping=_nonzero(j.damping),
                 armature=_nonzero(j.armature), frictionloss=_nonzero(j.frictionloss),
                 actuatorfrclimited=True, actuatorfrcrange=(-effort, effort),
                 actuatorgravcomp=True if j.name in ARM_JOINTS else None)
        for k, g in enumerate(sb.geoms):
            # the robot meets every other geom (contype 1) but not itself (PyBullet's URDF
            # default): contype 2, conaffinity 1, as the backend sets them
            _sub(b, "geom", name=f"{PANDA_PREFIX}{sb.name}_{k}", type="mesh",
                 mesh=PANDA_PREFIX + g.meshname, pos=tuple(g.pos), quat=tuple(g.quat),
                 contype=2, conaffinity=1, condim=3, friction=(1.0, *FRICTION_TAIL),
                 rgba=PANDA_RGBA)
        if sb.name == GRIPPER_LINK:
            _sub(b, "site", name="gripper_point")
        for c in sb.bodies:
            body(c, b)

    x, y, z, yaw = scene.robot.base
    frame = _sub(world, "frame", pos=(x, y, z), quat=yaw_quaternion(yaw))
    for root in child.worldbody.bodies:
        body(root, frame)
    _servos(actuators, [(PANDA_PREFIX + n, q0, SERVO_KP, SERVO_KV)
                        for n, q0 in zip(ARM_JOINTS, scene.robot.initial, strict=True)])
    for n in FINGER_JOINTS:
        # held at the start value, its ref: y = y0 + 0 (the backend holds 0 + opening / 2)
        _sub(equalities, "joint", joint1=PANDA_PREFIX + n, polycoef=(0.0, 1.0, 0.0, 0.0, 0.0))
    return files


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


def mjcf_document(scene: Scene, base: Path, panda_dir: str = f"{MESH_FOLDER}/panda"
                  ) -> tuple[ET.ElementTree, dict[str, Path]]:
    """The MJCF document of ``scene`` (mesh files relative to the folder ``base``) and the
    Panda's mesh files to copy into ``base / panda_dir`` (none for the planar gripper)."""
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
    actuators = ET.Element("actuator")
    equalities = ET.Element("equality")
    files: dict[str, Path] = {}
    if scene.robot.type == "panda":
        files = _panda(scene, world, assets, actuators, equalities, panda_dir)
    elif scene.robot.type == "planar_gripper":
        _planar(scene, world, actuators)
    else:
        raise SceneError(f"scene export: robot type {scene.robot.type!r} has no MJCF model")
    _objects(scene, world, assets, base)
    for el in (actuators, equalities):
        if len(el):
            root.append(el)
    if not len(assets):
        root.remove(assets)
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
        panda_dir = f"{MESH_FOLDER}/panda"
        if placed.robot.type == "panda":
            _, files = mjcf_document(placed, base)
            name, folder = _copy_files(files, base / MESH_FOLDER, "panda")
            panda_dir = f"{MESH_FOLDER}/{name}"
            if folder is not None:
                created.append(folder)
        doc, _ = mjcf_document(placed, base, panda_dir)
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
