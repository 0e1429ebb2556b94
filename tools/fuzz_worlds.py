"""The fuzz cases of ``tools/fuzz.py`` for MJCF worlds, task sections, output paths and
experiment arguments (issue 27's second round).

- ``mjcf``: ``ocl scene import-mjcf`` on mutations of the worlds OCL exports of its shipped
  scenes and of the test worlds (``tests/data/mjcf``: the benchmark, with includes, and the
  sponge bay, which needs ``--settle``):
  numbers made NaN, infinite, huge, negative or text, elements removed or duplicated, the
  embedded ``ocl_scene`` record mutated as data or replaced by garbage, the recorded target
  changed, the file re-encoded (Latin-1 with a non-ASCII name, UTF-16, a byte-order mark, an
  unknown encoding), includes added (missing, a folder, the world itself, an empty file, a
  file with a NaN), and damaged text; with a random ``--target``, ``--robot``,
  ``--approximate``, ``--settle`` and ``--initial`` (values starting with a minus). Besides
  the common property, MuJoCo must not print nor write ``MUJOCO_LOG.TXT``; an import that
  works is stepped in both engines.
- ``task``: the ``task:`` section of a scene of every registered task type mutated on its
  own (fields removed, wrong, extreme, another type's, the subject renamed; a push region at
  the shelf's corners and edges, ``yaw_tolerance`` without ``yaw``), via ``ocl scene show``.
- ``output``: every command that writes, given an output path of a random shape (a file
  where a folder must be, a folder where a file must be, a wrong suffix, missing folders,
  a name too long for the file system, a NUL byte, ``.``, a broken link): on exit 2 nothing
  new appears.
- ``arguments``: ``ocl experiment`` with random arguments (counts, ranges, files, methods,
  seeds, objects, difficulty, workers, executor, task, engines, ``--resume``) on a fresh,
  an existing or a stored experiment's folder: on exit 2 the folder is as it was.
"""

from __future__ import annotations

import json
import random
import re
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from fuzz_core import (
    EXTREME,
    WRONG,
    Outcome,
    experiment_template,
    mutate_scene,
    nested,
    run_cli,
    simulate,
)

ROOT = Path(__file__).resolve().parents[1]
BENCHMARK = ROOT / "tests" / "data" / "mjcf" / "benchmark"
SPONGES = ROOT / "tests" / "data" / "mjcf" / "sponges" / "sponge_bay.xml"
TINY = ["--set", "n_c=1", "--set", "n_w=0", "--set", "s=1", "--set", "i_max=0", "--set",
        "sto_s=1", "--set", "sto_i_max=0", "--set", "mpc_iterations=1"]
"""Planner settings that make an accepted episode quick."""
NUMBERS = ["nan", "NaN", "-nan", "inf", "-inf", "1e400", "-1", "0", "1e30", "1e-30", "",
           "x", "0x10", "1,2"]
NUMERIC = ("pos", "size", "quat", "euler", "axisangle", "mass", "density", "friction",
           "fromto", "rgba", "timestep", "gravity", "diaginertia", "margin", "solref")


def _snapshot(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")} if folder.exists() else set()


def _new_paths(folder: Path, before: set[str]) -> list[str]:
    return sorted(_snapshot(folder) - before)


# ---------------------------------------------------------------------------- MJCF worlds

_WORLDS: dict[str, Path] = {}


def world_templates(root: Path) -> dict[str, Path]:
    """The worlds mutated: OCL's exports of its shipped scenes and the benchmark world
    (copied with its includes), made once."""
    if _WORLDS:
        return _WORLDS
    from ocl.catalog import load
    from ocl.mjcf.export import export_mjcf

    base = root / "worlds"
    for name in ("default", "panda_shelf", "push_default"):
        _WORLDS[name] = export_mjcf(load(name), base / name / "world.xml")
    shutil.copytree(BENCHMARK, base / "benchmark")
    _WORLDS["benchmark"] = base / "benchmark" / "shelf_clutter.xml"
    shutil.copytree(SPONGES.parent, base / "sponges")
    _WORLDS["sponges"] = base / "sponges" / SPONGES.name
    return _WORLDS


def _mutate_record(node: ET.Element, rng: random.Random) -> None:
    """The ocl_scene record (or target) of an export, mutated as data or as text."""
    for text in node.iter("text"):
        if text.get("name") == "ocl_scene" and rng.random() < 0.8:
            raw = text.get("data", "")
            try:
                record = json.loads(raw)
            except ValueError:
                record = {}
            roll = rng.random()
            if roll < 0.7 and isinstance(record, dict):
                data = mutate_scene(record, rng)
                text.set("data", json.dumps(data, default=str))
            elif roll < 0.85:
                text.set("data", rng.choice(["", "{", "[]", "null", "1e400", '"x"',
                                             nested(3000, True), '{"task": 7}']))
            else:
                text.set("data", raw[:rng.randrange(len(raw) + 1)])
        elif text.get("name") == "ocl_target":
            text.set("data", rng.choice(["", "nope", "world", "target", "é", " "]))


def _mutate_tree(root: ET.Element, rng: random.Random) -> None:
    elements = [e for e in root.iter() if e is not root]
    for _ in range(rng.choice((1, 1, 2, 3))):
        op = rng.choice(("number", "number", "number", "remove", "duplicate", "record"))
        if op == "record":
            _mutate_record(root, rng)
            continue
        if not elements:
            return
        el = rng.choice(elements)
        if op == "number":
            keys = [k for k in el.attrib if k in NUMERIC]
            if keys:
                key = rng.choice(keys)
                tokens = el.attrib[key].split() or ["0"]
                tokens[rng.randrange(len(tokens))] = rng.choice(NUMBERS)
                el.set(key, " ".join(tokens))
        else:
            parent = next((p for p in root.iter() if el in list(p)), None)
            if parent is None:
                continue
            if op == "remove":
                parent.remove(el)
            else:
                parent.append(ET.fromstring(ET.tostring(el)))


def _include(folder: Path, rng: random.Random, world: Path) -> str:
    """An include element of a kind that breaks worlds (and the files it names)."""
    kind = rng.randrange(6)
    if kind == 0:
        return '<include file="missing.xml"/>'
    if kind == 1:
        return '<include file="."/>'
    if kind == 2:
        return f'<include file="{world.name}"/>'
    name = f"part{kind}.xml"
    body = {3: "", 4: '<mujoco><worldbody><geom name="nan_wall" type="box" pos="0.6 0 0.1" '
                      'size="0.02 0.4 0.1" friction="nan 0 0"/></worldbody></mujoco>',
            5: '<mujoco><worldbody><body name="extra" pos="0.1 0.1 0.05"><freejoint/>'
               '<geom type="box" size="0.02 0.02 0.05"/></body></worldbody></mujoco>'}[kind]
    (folder / name).write_text(body)
    return f'<include file="{name}"/>'


def world_bytes(template: Path, rng: random.Random, folder: Path) -> bytes:
    """One mutated world, written next to the files its includes name."""
    text = template.read_text()
    roll = rng.random()
    if roll < 0.08:
        raw = text.encode()
        choice = rng.randrange(3)
        if choice == 0:
            return raw[:rng.randrange(len(raw))]
        if choice == 1:
            return bytes(rng.randrange(256) for _ in range(rng.randint(1, 400)))
        i = rng.randrange(len(raw))
        return raw[:i] + bytes([rng.randrange(256)]) + raw[i + 1:]
    try:
        root = ET.fromstring(text)
    except ET.ParseError:
        return text.encode()
    _mutate_tree(root, rng)
    out = ET.tostring(root, encoding="unicode")
    if rng.random() < 0.15:
        out = out.replace("<worldbody>", _include(folder, rng, folder / "world.xml")
                          + "<worldbody>", 1)
    if rng.random() < 0.15:  # another encoding, with a non-ASCII name in it
        body = re.sub(r'name="([A-Za-z_]+)"', r'name="\1é"', out, count=1)
        enc = rng.choice(["latin-1", "utf-16", "bom", "klingon", "utf-8"])
        if enc == "utf-16":
            return body.encode("utf-16")
        if enc == "bom":
            return b"\xef\xbb\xbf" + body.encode()
        declared = f'<?xml version="1.0" encoding="{enc}"?>\n{body}'
        return declared.encode("latin-1" if enc != "utf-8" else "utf-8", "replace")
    return out.encode()


def case_mjcf(seed: int, tmp: Path, sim: bool = True) -> Outcome:
    rng = random.Random(seed)
    templates = world_templates(tmp.parent)
    name = rng.choice(sorted(templates))
    folder = tmp / "mjcf"
    if folder.exists():
        shutil.rmtree(folder)
    shutil.copytree(templates[name].parent, folder)
    world = folder / "world.xml"
    world.write_bytes(world_bytes(templates[name], rng, folder))
    out = tmp / "imported" / "scene.yaml"
    if out.parent.exists():
        shutil.rmtree(out.parent)
    argv = ["scene", "import-mjcf", str(world), "--out", str(out)]
    if name in ("benchmark", "sponges") or rng.random() < 0.3:
        bodies = re.findall(rb'<body name="([^"]+)"', world.read_bytes()) or [b"goal"]
        argv += ["--target", rng.choice([*bodies, b"nope"]).decode("utf-8", "replace")]
    if rng.random() < 0.3:
        argv.append("--approximate")
    if rng.random() < (0.7 if name == "sponges" else 0.15):
        argv.append("--settle")
    if rng.random() < 0.2:
        argv += ["--robot", rng.choice(["planar_gripper", "panda", "panda", "ufo"])]
    if rng.random() < 0.15:
        argv += ["--initial", rng.choice(["-0.1,0,0", "-0.9,0.6,0", "-0.2,-0.1,0.3", "1"])]
    code, lines, secs, defect = run_cli(argv, [out, out.parent / "meshes"])
    o = Outcome("mjcf", seed, code, lines, secs, defect=defect)
    if code == 0 and defect is None and sim and rng.random() < 0.3:
        from ocl.catalog import load

        done, blown, o.defect = simulate(load(out), rng)
        o.simulated = done
    return o


# -------------------------------------------------------------------------- task sections


def _task_values(rng: random.Random, names: list[str]) -> Any:
    return rng.choice([*EXTREME, *WRONG, *names, "nope", [0.0, 0.0], [0.5, 0.4], [-1.0, 9.0],
                       {"center": [0.0, 0.0], "radius": 0.05},
                       {"center": [0.5, 0.4], "radius": 0.045},
                       {"center": [0.02, -0.39], "radius": 0.03, "yaw_tolerance": 0.2},
                       {"center": [0.3, 0.0], "radius": 0.04, "yaw": 0.3},
                       {"center": [0.3, 0.0], "radius": 1e-9}])


def case_task(seed: int, tmp: Path) -> Outcome:
    """The task section of a scene of each registered task type, mutated on its own."""
    import yaml

    from ocl.scene import shipped_scenes_dir
    from ocl.tasks import available_tasks, task_type

    rng = random.Random(seed)
    kinds = available_tasks()
    kind = rng.choice(kinds)
    scenes = {p.stem: yaml.safe_load(p.read_text())
              for p in sorted(shipped_scenes_dir().glob("*.yaml"))}
    own = [d for d in scenes.values() if (d.get("task") or {}).get("type", "reach") == kind]
    data = rng.choice(own or [scenes["default"]])
    task = dict(data.get("task") or {})
    task["type"] = kind
    names = [o["name"] for o in data["objects"]]
    fields = list(task_type(kind).fields) + ["timestep", "dt", "horizon", "type"]
    for _ in range(rng.choice((1, 1, 2, 3))):
        roll = rng.random()
        key = rng.choice(fields)
        if roll < 0.2:
            task.pop(key, None)
        elif roll < 0.3:
            task["type"] = rng.choice([*kinds, "juggle", 7, None])
        elif roll < 0.4:
            task["zz_unknown"] = 1
        elif roll < 0.7:
            task[key] = _task_values(rng, names)
        else:
            task = mutate_scene({"task": task}, rng).get("task", task)
            if not isinstance(task, dict):
                break
    data = {**data, "task": task}
    data.pop("target", None) if rng.random() < 0.5 else None
    path = tmp / "task.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    png = tmp / "task.png"
    png.unlink(missing_ok=True)
    code, lines, secs, defect = run_cli(["scene", "show", str(path), "--out", str(png)], [png])
    o = Outcome("task", seed, code, lines, secs, defect=defect)
    if code == 0 and defect is None and rng.random() < 0.3:
        from ocl.catalog import load

        done, blown, o.defect = simulate(load(path), rng)
        o.simulated = done
    return o


# ---------------------------------------------------------------------------- output paths

WRITERS = {
    "scene show": (["scene", "show", "default", "--out", "{p}"], ".png"),
    "scene export": (["scene", "export", "default", "--mjcf", "{p}"], ".xml"),
    "scene generate": (["scene", "generate", "--seed", "3", "--difficulty", "easy", "--out",
                        "{p}"], ".yaml"),
    "scene import-mjcf": (["scene", "import-mjcf", "{world}", "--out", "{p}"], ".yaml"),
    "view --export": (["view", "default", "--export", "{p}"], ".html"),
    "main job --out": (["--scene", "nowhere", "--out", "{p}"], ""),
    "main job --video": (["--scene", "nowhere", "--video", "{p}"], ".gif"),
    "experiment --out": (["experiment", "--scenes", "nowhere.yaml", "--out", "{p}"], ""),
    "report": (["report", "{p}"], ""),
    "bench search --out": (["bench", "search", "--scenes", "nowhere.yaml", "--out", "{p}"],
                           ""),
}


def _output_path(area: Path, rng: random.Random, suffix: str) -> str:
    (area / "afile").write_text("a file")
    (area / "adir").mkdir(exist_ok=True)
    link = area / "broken"
    if not link.is_symlink():
        link.symlink_to(area / "nowhere-at-all")
    good = f"out{suffix}"
    return rng.choice([
        str(area / good), str(area / "new" / "deeper" / good), str(area / "afile" / good),
        str(area / "afile"), str(area / "adir"), str(area / "adir") + "/",
        str(area / "x.wrong"), str(area / "x"), str(area / ("n" * 300 + suffix)),
        str(area / "bad\x00name") + suffix, ".", "..", "", str(area / "broken" / good),
        str(area / "broken"), str(area / "sp ace é" / good), str(area / "adir" / "meshes"),
    ])


def case_output(seed: int, tmp: Path) -> Outcome:
    rng = random.Random(seed)
    area = tmp / "outputs"
    if area.exists():
        shutil.rmtree(area)
    area.mkdir()
    command = rng.choice(sorted(WRITERS))
    argv, suffix = WRITERS[command]
    path = _output_path(area, rng, suffix)
    world = world_templates(tmp.parent)["default"]
    if command == "report" and rng.random() < 0.5:
        path = str(area / "adir")
    before = _snapshot(area)
    code, lines, secs, defect = run_cli([a.format(p=path, world=world) for a in argv])
    new = _new_paths(area, before)
    if defect is None and code == 2 and new:
        defect = f"exit 2 but created {new[:3]}"
    return Outcome("output", seed, code, lines, secs, defect=defect)


# ---------------------------------------------------------------------- experiment arguments


def case_arguments(seed: int, tmp: Path) -> Outcome:
    """``ocl experiment`` with random arguments; accepted runs are one tiny episode."""
    rng = random.Random(seed)
    out = tmp / "E"
    if out.exists():
        shutil.rmtree(out) if out.is_dir() else out.unlink()
    state = rng.choice(["fresh", "fresh", "fresh", "empty", "stored", "stored", "file"])
    if state == "empty":
        out.mkdir()
    elif state == "stored":
        shutil.copytree(experiment_template(tmp.parent), out,
                        ignore=shutil.ignore_patterns(".lock", "*.png", "*.pdf"))
    elif state == "file":
        out.write_text("not a folder")
    scene_file = tmp / "tiny.yaml"
    if not scene_file.exists():
        from ocl.catalog import save
        from ocl.conformance import tiny_scene

        save(tiny_scene().replace(name="tiny"), scene_file)
    argv = ["experiment", "--out", str(out), "--no-progress"]
    pick = rng.random

    def one(good: list[str], bad: list[str]) -> str:
        return rng.choice(good if pick() < 0.75 else bad)

    resume = pick() < 0.3
    # (no --scenes on a fresh folder would start the default 20-scene experiment)
    if state != "stored" and not resume or pick() < 0.5:
        argv += ["--scenes", one(["1", "0:1", str(scene_file)],
                                 ["0", "-1", "2:1", "x", str(tmp / "none*.yaml"), "",
                                  "1:100000000"])]
    if pick() < 0.9:
        argv += ["--methods", one(["ol", "OL"], ["ol,ol", "xx", "", ",", "ol,cc"])]
    if pick() < 0.3:
        argv += ["--seeds", one(["1"], ["0", "-1", "x", "2"])]
    if pick() < 0.3:
        argv.append(one(["--objects=1", "--objects=2"],
                        ["--objects=-1", "--objects=0", "--objects=21", "--objects=x"]))
    if pick() < 0.2:
        argv += ["--difficulty", one(["easy", "hard"], ["nope"])]
    if pick() < 0.2:
        argv += ["--workers", one(["1"], ["0", "-2", "x"])]
    if pick() < 0.15:
        argv += ["--executor", one(["local"], ["ray", "slurm"])]
    if pick() < 0.15:
        argv += ["--task", one(["reach", "push"], ["juggle"])]
    if resume:
        argv.append("--resume")
    if pick() < 0.1:
        argv.append("--retry-errors")
    engine = ["--plan-backend", "mujoco", "--exec-backend", "mujoco"]
    if pick() < 0.1:
        engine = ["--plan-backend", rng.choice(["havok", "pybullet"]), "--exec-backend",
                  "mujoco"]
    if state != "stored" or pick() < 0.3:
        argv += [*engine, *TINY]
    if pick() < 0.05:
        argv += ["--set", rng.choice(["n_c=", "zz=1", "i_max=1e9"])]
    before = _snapshot(tmp) if state != "fresh" else None
    code, lines, secs, defect = run_cli(argv, [out] if state == "fresh" else [])
    if defect is None and code == 2 and before is not None:
        changed = _new_paths(tmp, before)
        if changed:
            defect = f"exit 2 but created {changed[:3]}"
    return Outcome("arguments", seed, code, lines, secs, defect=defect)


__all__ = ["case_arguments", "case_mjcf", "case_output", "case_task", "world_templates"]
