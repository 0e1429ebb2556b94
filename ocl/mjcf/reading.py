"""Reading an MJCF world for :mod:`ocl.mjcf.importer`: the file parsed and compiled by
MuJoCo into a :class:`~ocl.mjcf.world.World`, checked before anything is mapped.

Every failure is one :class:`~ocl.errors.SceneError` line naming the file: MuJoCo's errors
with whatever it warned while failing (an include of a folder warns "File size over 2GB"
before it fails), names that are not UTF-8 (MuJoCo reads every file as UTF-8, whatever its
XML declaration says), a NaN anywhere in the world (MuJoCo warns "XML contains a 'NaN'"
and compiles it), non-finite numbers in what the import reads (an ``inf`` in a quaternion
compiles to NaN without a warning), and a malformed record of an OCL export. MuJoCo's
other warnings (an arena too small for the world's own contacts, say) do not change what
is read: they are kept as notes (:attr:`World.warnings`); its fatal errors while simulating
the world (a stack overflow in a small arena) are refusals (:func:`engine_failure`).
MuJoCo never prints them nor writes its log file (:mod:`ocl.mujoco_log`).
"""

from __future__ import annotations

import contextlib
import json
import math
import re
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ocl import mujoco_log
from ocl.errors import SceneError
from ocl.mjcf.export import TEXT_SCENE, TEXT_TARGET
from ocl.mjcf.world import World
from ocl.scene import bounds


def _first_line(e: Exception) -> str:
    """MuJoCo's error text as one line: its first line, and the element and line it
    names when it does."""
    lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
    if not lines:
        return type(e).__name__
    msg = re.sub(r"^(XML )?Error: ", "", lines[0]).rstrip(":")
    if len(lines) > 1 and lines[1].startswith(("Element", "Error=", "Object")):
        msg += f" ({lines[1]})"
    return msg


def load_world(path: Path) -> World:
    """Parse and compile ``path`` with MuJoCo (``mj_forward`` done); one-line errors."""
    import mujoco

    if not path.exists():
        raise SceneError(f"{path}: MJCF world not found")
    if not path.is_file():
        raise SceneError(f"{path}: not a file")
    if path.stat().st_size > bounds.FILE_BYTES:
        raise SceneError(f"{path}: larger than {bounds.FILE_BYTES // 2**20} MiB; not read")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise SceneError(f"{path}: not an XML file ({e})") from None
    except LookupError as e:  # an encoding Python does not know
        raise SceneError(f"{path}: not an XML file MuJoCo can read ({e}); MuJoCo reads "
                         f"MJCF files as UTF-8") from None
    except (OSError, RecursionError, ValueError) as e:
        raise SceneError(f"{path}: cannot read the file ({e})") from None
    if root.tag != "mujoco":
        kind = " (a URDF robot)" if root.tag == "robot" else ""
        raise SceneError(f"{path}: not an MJCF world: its root element is <{root.tag}>"
                         f"{kind}, not <mujoco>")
    with mujoco_log.captured() as said:
        try:
            spec = mujoco.MjSpec.from_file(str(path))
            model = spec.compile()
        except Exception as e:  # MuJoCo's parser and compiler report ValueError
            also = f" (MuJoCo warned: {mujoco_log.folded(said)})" if said else ""
            raise SceneError(f"{path}: MuJoCo cannot load the world: {_first_line(e)}"
                             f"{also}") from None
        _check_text(path, model)
        data = mujoco.MjData(model)
        with engine_failure(path, "on the world's first state"):
            mujoco.mj_forward(model, data)
    if any(NAN_WARNING in s for s in said):
        raise SceneError(_nan_message(path, root))
    _check_finite(path, model, data)
    world = World(path, model, data, spec)
    world.warnings = tuple(dict.fromkeys(said))
    return world


@contextlib.contextmanager
def engine_failure(path: Path, doing: str) -> Iterator[None]:
    """MuJoCo's fatal errors while simulating ``path`` as one :class:`SceneError` line (a
    stack overflow in a small arena is one, or a warning, by MuJoCo release)."""
    import mujoco

    try:
        yield
    except mujoco.FatalError as e:
        hint = ("; give the world more memory (<size memory=\"...\"/>)"
                if "out of memory" in str(e) else "")
        raise SceneError(f"{path}: MuJoCo fails {doing}: {_first_line(e)}{hint}") from None


NAN_WARNING = "XML contains a 'NaN'"
"""What MuJoCo warns (and then compiles) when a number in a file is NaN."""


def _nan_message(path: Path, root: ET.Element) -> str:
    """Where the NaN MuJoCo warned about is: the first attribute holding one in the file
    or the files it includes (as MuJoCo resolves them, against the main file's folder)."""
    todo, seen = [(path, root)], set()
    while todo:
        file, node = todo.pop(0)
        seen.add(file)
        found = _nan_attribute(node, None)
        if found is not None:
            where = "" if file == path else f" (in {file.name}, included)"
            return (f"{path}: {found}{where} holds NaN (MuJoCo warns and reads it on): "
                    f"give a finite number")
        for inc in node.iter("include"):
            name = path.parent / inc.get("file", "")
            if name.is_file() and name not in seen and \
                    name.stat().st_size <= bounds.FILE_BYTES:
                with contextlib.suppress(ET.ParseError, OSError, LookupError, ValueError,
                                         RecursionError):
                    todo.append((name, ET.parse(name).getroot()))
    return f"{path}: MuJoCo warned \"{NAN_WARNING}\": give a finite value"


def _nan_attribute(node: ET.Element, owner: str | None) -> str | None:
    """``geom 'table' in body 'a': friction="nan 0 0"``, for the first NaN under
    ``node``."""
    name = node.get("name")
    here = f"{node.tag} {name!r}" if name else f"a <{node.tag}>"
    for key, value in node.attrib.items():
        if any(_is_nan(tok) for tok in value.split()):
            shown = value if len(value) <= 40 else value[:37] + "..."
            return f"{here}{f' in {owner}' if owner and not name else ''}: {key}=\"{shown}\""
    inner = f"{node.tag} {name!r}" if name and node.tag in ("body", "default") else owner
    for child in node:
        found = _nan_attribute(child, inner)
        if found is not None:
            return found
    return None


def _is_nan(token: str) -> bool:
    try:
        return math.isnan(float(token))
    except ValueError:
        return False


FINITE = {"body": ("body_pos", "body_quat", "body_ipos", "body_iquat", "body_mass",
                   "body_inertia"),
          "geom": ("geom_size", "geom_pos", "geom_quat", "geom_friction", "geom_solref",
                   "geom_solimp", "geom_margin", "geom_gap", "geom_rgba"),
          "joint": ("jnt_pos", "jnt_axis", "jnt_range", "dof_damping", "dof_armature",
                    "dof_frictionloss")}
"""The compiled numbers the import reads, by element: each must be finite."""


def _check_finite(path: Path, model: Any, data: Any) -> None:
    """One error for the first element whose compiled numbers (or whose pose after
    ``mj_forward``) are not finite: an ``inf`` in a quaternion becomes NaN in the compile,
    without a warning."""
    import numpy as np

    for what, value in (("option timestep", model.opt.timestep),
                        ("option gravity", model.opt.gravity)):
        if not np.all(np.isfinite(value)):
            raise SceneError(f"{path}: {what} is not finite ({value})")
    for kind, fields in FINITE.items():
        for name in fields:
            array = np.asarray(getattr(model, name))
            if array.size == 0:
                continue
            if kind == "joint" and name.startswith("dof_"):
                rows = np.asarray(model.dof_jntid)
            else:
                rows = np.arange(len(array))
            bad = ~np.all(np.isfinite(array.reshape(len(array), -1)), axis=1)
            if bad.any():
                i = int(rows[int(np.argmax(bad))])
                label = getattr(model, kind)(i).name or f"#{i}"
                field = name.split("_", 1)[1]
                shown = " ".join(f"{v:g}" for v in array[int(np.argmax(bad))].ravel())
                raise SceneError(f"{path}: {kind} {label!r}: {field} is not finite "
                                 f"({shown}); give finite numbers")
    bad = ~np.all(np.isfinite(np.hstack([data.xpos, data.xquat])), axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise SceneError(f"{path}: body {model.body(i).name or f'#{i}'!r}: its pose is not "
                         f"finite in the compiled world; give finite numbers")


def _check_text(path: Path, model: Any) -> None:
    """Every name, path and text of the compiled world must be UTF-8: MuJoCo reads each
    MJCF file's bytes as UTF-8 whatever its XML declaration says, so a Latin-1 ``café``
    arrives as bytes no reader of the model can decode."""
    for what, raw in (("name", model.names), ("file name", model.paths),
                      ("custom text", model.text_data)):
        for item in bytes(raw).split(b"\0"):
            try:
                item.decode("utf-8")
            except UnicodeDecodeError:
                shown = item.decode("utf-8", errors="backslashreplace")
                found = re.search(rb"""<\?xml[^>]*encoding\s*=\s*["']([^"']+)["']""",
                                  path.read_bytes()[:200])
                declared = found.group(1).decode("ascii", "replace") if found else None
                fix = (f"save it as UTF-8 (e.g. iconv -f {declared or 'latin-1'} -t utf-8) "
                       f"and declare encoding=\"utf-8\"")
                if declared and declared.lower().replace("-", "") not in ("utf8", "ascii",
                                                                           "usascii"):
                    raise SceneError(f"{path}: declares encoding {declared!r}, but MuJoCo "
                                     f"reads every MJCF file as UTF-8 and the {what} "
                                     f"'{shown}' is not UTF-8: {fix}") from None
                raise SceneError(f"{path}: the {what} '{shown}' (in it or in a file it "
                                 f"includes) is not UTF-8, as MuJoCo reads every MJCF file: "
                                 f"{fix}") from None


RECORD_FIELDS: dict[str, tuple[type, str]] = {
    "format": (int, "an integer"), "name": (str, "a name"), "robot": (dict, "a mapping"),
    "uncertainty": (dict, "a mapping"), "task": (dict, "a mapping"),
    "planner": (dict, "a mapping"), "fixed": (list, "a list of object names")}
"""The fields of the record an OCL export writes (:data:`TEXT_SCENE`), and their types."""


def recorded(world: World) -> tuple[str | None, dict[str, Any] | None]:
    """The target and the scene sections an OCL export recorded, if any, their shape
    checked (the values are the scene parser's to check, which names the file)."""
    texts = {t.name: t.data for t in world.spec.texts}
    record = None
    where = f"{world.path}: custom text {TEXT_SCENE!r}"
    if TEXT_SCENE in texts:
        try:
            record = json.loads(texts[TEXT_SCENE])
        except RecursionError:
            raise SceneError(f"{where} is nested too deeply; not the JSON an OCL export "
                             f"writes") from None
        except ValueError:
            raise SceneError(f"{where} is not the JSON an OCL export writes") from None
        if not isinstance(record, dict):
            raise SceneError(f"{where} is not a JSON object")
        _check_record(record, where)
    target = texts.get(TEXT_TARGET)
    return target or None, record


def _check_record(record: dict[str, Any], where: str) -> None:
    """One error naming the field of a malformed record (a hand-edited export)."""
    from ocl.tasks import available_tasks

    def bad(field: str, expected: str, value: Any) -> SceneError:
        shown = json.dumps(value)
        shown = shown if len(shown) <= 40 else shown[:37] + "..."
        return SceneError(f"{where}: {field}: expected {expected}, got {shown}")

    for key, (kind, expected) in RECORD_FIELDS.items():
        value = record.get(key)
        if value is not None and (not isinstance(value, kind) or isinstance(value, bool)):
            raise bad(key, expected, value)
    for key in ("robot", "task"):
        name = (record.get(key) or {}).get("type")
        if name is not None and not isinstance(name, str):
            raise bad(f"{key}.type", f"a {key} type's name", name)
    name = (record.get("task") or {}).get("type")
    if name is not None and name not in available_tasks():
        raise bad("task.type", f"a registered task type ({', '.join(available_tasks())})",
                  name)
    if not all(isinstance(n, str) for n in record.get("fixed") or ()):
        raise bad("fixed", RECORD_FIELDS["fixed"][1], record["fixed"])


__all__ = ["RECORD_FIELDS", "load_world", "recorded"]
