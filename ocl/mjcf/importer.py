"""MuJoCo worlds to OCL scenes: ``ocl scene import-mjcf WORLD.xml --out SCENE.yaml``.

:func:`import_mjcf_file` reads an MJCF world with MuJoCo's own parser and compiler (includes,
defaults, ``childclass``, every orientation form, ``compiler angle``, ``meshdir``: whatever
MuJoCo makes of the file is what is read, from the compiled model and ``mj_forward``) and
writes the OCL scene it describes; :func:`import_mjcf` builds it in memory. The mapping:

- every top-level body with a free joint is an object (:mod:`ocl.mjcf.objects`: box,
  upright cylinder or mesh, its pose, its mass as MuJoCo compiled it, given or from density,
  its friction against the surface under MuJoCo's combination rule, its colour);
- the static geoms are the shelf's surface, its walls and obstacles
  (:mod:`ocl.mjcf.static`), the world turned about z if its shelf is not open at -x;
- every top-level subtree with hinge or slide joints is the world's robot: it is left out,
  with its actuators, tendons, equalities and contact pairs, and replaced by the scene's
  robot (``--robot``, any registered type, ``--base``, ``--initial``; by default the planar
  gripper), which stands where its type says in front of the shelf's open side, in line
  with the target (:func:`ocl.catalog.placed`), with its type's task and planner settings;
- anything else OCL cannot represent (flex, ball joints, tendons or equality constraints
  that touch objects, spheres, capsules, tilted bodies, ...) is one error naming the element;
  with ``approximate`` each such body becomes its bounding box or cylinder and the rest is
  left out, each change listed in :attr:`MjcfImport.approximated`.

A world written by :mod:`ocl.mjcf.export` carries its target and the sections MJCF has
no place for in ``<custom>`` texts; they are used when present (flags override them), so
export then import gives back the same scene. Every error is one :class:`SceneError` line
naming the world file and the element; nothing is written unless everything succeeded.

MJCF is MuJoCo's own format, so this module imports ``mujoco``, inside its functions: the
scene layer imports no engine at import time (``docs/design.md``, "Layers").
"""

from __future__ import annotations

import dataclasses
import math
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ocl import mujoco_log
from ocl.errors import SceneError
from ocl.mjcf.bodies import classify, elements, free_joint_notes, inertia_notes
from ocl.mjcf.objects import (
    Fit,
    Unrepresentable,
    bound,
    colour,
    describe,
    fit_mesh,
    fit_primitive,
    friction_against,
    lowest_geom,
)
from ocl.mjcf.reading import load_world, recorded
from ocl.mjcf.static import (
    DROP_HEIGHT,
    REST_TOLERANCE,
    Support,
    choose_turn,
    obstacles,
    shelf_surface,
    supports,
    walls,
)
from ocl.mjcf.world import Geom, World, clean, count, twist_yaw
from ocl.scene import bounds
from ocl.scene.model import Scene

SETTLE_HINT = "; --settle lets MuJoCo settle the objects into place first"
"""Said with the errors a world's objects settled by MuJoCo would not give (objects that
overlap, sink into their support or float above it)."""

@dataclass(frozen=True)
class MjcfImport:
    """An imported world: the ``scene``, ``notes`` on what was left out or changed by the
    mapping itself, and ``approximated``, what ``approximate`` bounded or dropped."""

    scene: Scene
    notes: tuple[str, ...]
    approximated: tuple[str, ...]


# ------------------------------------------------------------------------------ mapping


class _Import:
    """One import's state: the world, what it noted and approximated."""

    def __init__(self, path: Path, approximate: bool, staging: Path,
                 settled: bool = False) -> None:
        self.path, self.approximate, self.staging = path, approximate, staging
        self.hint = "" if settled else SETTLE_HINT
        self.notes: list[str] = []
        self.approximated: list[str] = []
        self._friction_notes: list[str] = []

    def unsupported(self, element: str, why: str, action: str, done: str) -> None:
        """Refuse ``element`` (one line), or with ``approximate`` record what was done."""
        if not self.approximate:
            raise SceneError(f"{self.path}: {element}: {why}; OCL cannot represent it "
                             f"(--approximate {action})")
        self.approximated.append(f"{element} ({why}): {done}")

    # -- the surface ---------------------------------------------------------------------

    def surface(self, world: World, static: list[Geom],
                objects: dict[str, list[Geom]]) -> Support:
        """The one static geom every object rests on (see :mod:`ocl.mjcf.static`)."""
        up = np.array([0.0, 0.0, 1.0])
        spans = {n: world.aabb(gs) for n, gs in objects.items()}
        tops = {n: max(world.interval(g, up)[1] for g in gs) for n, gs in objects.items()}
        found: dict[str, Support] = {}
        for name, geoms in objects.items():
            bottom, _ = lowest_geom(world, geoms)
            lo, hi = spans[name]
            options = supports(world, static, bottom, (lo[:2] + hi[:2]) / 2)
            floor = options[0].z if options else -math.inf
            for other in objects:  # another object between it and the floor
                olo, ohi = spans[other]
                top = tops[other]
                if other != name and floor + REST_TOLERANCE < top <= bottom + REST_TOLERANCE \
                        and np.all(lo[:2] < ohi[:2]) and np.all(hi[:2] > olo[:2]):
                    raise SceneError(f"{self.path}: body {name!r}: rests on body {other!r}; "
                                     f"OCL stands every object on the shelf's surface")
            if not options:
                raise SceneError(
                    f"{self.path}: body {name!r}: does not rest on a static box or plane: no "
                    f"static top under its centre is within {1000 * REST_TOLERANCE:g} mm above "
                    f"or {100 * DROP_HEIGHT:g} cm below its lowest point (z = {bottom:.4g} m)"
                    f"{self.hint}")
            found[name] = options[0]
        ids = {s.geom.id for s in found.values()}
        if len(ids) > 1:
            by: dict[str, list[str]] = {}
            for name, sp in found.items():
                by.setdefault(sp.geom.name, []).append(name)
            listed = "; ".join(f"{', '.join(map(repr, ns[:3]))}{' ...' if len(ns) > 3 else ''} "
                               f"on {g!r}" for g, ns in by.items())
            raise SceneError(f"{self.path}: the objects rest on different static geoms ({listed}):"
                             f" OCL's shelf has one surface")
        return next(iter(found.values()))

    # -- objects -------------------------------------------------------------------------

    def fit(self, world: World, root: int, bodies: list[int], why: str | None) -> Fit | None:
        """The object of top-level body ``root`` (its welded ``bodies``); ``why``: it is
        already known to be unrepresentable (joints inside it), so only a bound will do."""
        name = world.body_name(root)
        geoms = [g for g in world.geoms if g.body in bodies]
        collide = [g for g in geoms if g.collides]
        if not collide:
            self.notes.append(f"body {name!r} has no colliding geom: left out")
            return None
        try:
            if why is not None:
                raise Unrepresentable(why)
            fit = fit_primitive(world, collide)
            if fit is None:
                fit, notes = fit_mesh(world, bodies, collide, [g for g in geoms if not
                                                               g.collides],
                                      self.staging / re.sub(r"[^A-Za-z0-9_-]+", "_", name))
                self.notes += [f"body {name!r}: {n}" for n in notes]
            return fit
        except Unrepresentable as e:
            yaw = twist_yaw(world.body_quat(root))
            shape, centre = bound(world, collide, yaw)
            self.unsupported(f"body {name!r}", str(e), "bounds it with a box or cylinder",
                             f"bounded by a {describe(shape)}")
            bottom, low = lowest_geom(world, collide)
            x, y = float(centre[0]), float(centre[1])
            return Fit(shape, (clean(x), clean(y), clean(yaw)), bottom, low)

    def object_entry(self, world: World, root: int, bodies: list[int], fit: Fit,
                     surface: Support, movable: bool) -> dict[str, Any]:
        m = world.model
        name = world.body_name(root)
        geoms = [g for g in world.geoms if g.body in bodies]
        drawn = [g for g in geoms if not g.collides] or [g for g in geoms if g.collides]
        mass = float(sum(m.body_mass[b] for b in bodies))
        friction = friction_against(world, fit.contact, surface.geom)
        if friction != float(m.geom_friction[fit.contact.id][0]):
            self._friction_notes.append(name)
        return {"name": name, **fit.shape, "pose": list(fit.pose), "mass": clean(mass),
                "friction": clean(friction), "color": colour(world, drawn),
                "movable": movable}


# -------------------------------------------------------------------------- the robot


def _settings(rtype: str, record: dict[str, Any] | None) -> tuple[dict[str, Any], bool]:
    """The robot, uncertainty, task and planner sections: an OCL export's own when it
    recorded this robot type, else those of the robot type's own scene
    (:func:`ocl.catalog.home_sections`); and whether the robot section is the
    recorded one."""
    from ocl.catalog import home_sections

    base = home_sections(rtype)
    own = record is not None and isinstance(record.get("robot"), dict) \
        and record["robot"].get("type") == rtype
    src = record if own and record is not None else base
    out = {k: src.get(k, base[k]) for k in ("robot", "task", "planner")}
    out["uncertainty"] = (record or {}).get("uncertainty", base["uncertainty"])
    return out, own


def _with_subject(task: dict[str, Any], name: str) -> dict[str, Any]:
    """A task section whose task is about object ``name`` (the field its type names for
    that: the reach task's ``target``, the push task's ``object``)."""
    from ocl.tasks import DEFAULT, task_type

    field = task_type(str(task.get("type", DEFAULT))).subject
    return {**task, field: name} if field is not None else dict(task)


MASS_SPREAD = (0.5 / 0.65, 0.8 / 0.65)
"""Factors from an imported world's lightest and heaviest object to the uncertainty's mass
bounds: how OCL's shipped scenes spread their 0.65 kg (Table I: 0.5-0.8 kg)."""
FRICTION_SPREAD = (0.2 / 0.3, 0.4 / 0.3)
"""The same for friction (their 0.3 within Table I's 0.2-0.4)."""


def _model_bounds(uncertainty: dict[str, Any], entries: list[dict[str, Any]]
                  ) -> dict[str, Any]:
    """The uncertainty section with mass and friction bounds around the imported objects'
    values: randomised worlds draw each object's parameters within them (absolute bounds,
    see :func:`ocl.backend.draw_world_params`), so the shipped scene's 0.5-0.8 kg would
    replace a world's 1 kg cans."""

    def spread(values: list[float], factors: tuple[float, float], within: Any) -> list[float]:
        lo, hi = min(values) * factors[0], max(values) * factors[1]
        return [max(within[0], float(f"{lo:.3g}")), min(within[1], float(f"{hi:.3g}"))]

    return {**uncertainty,
            "mass": spread([e["mass"] for e in entries], MASS_SPREAD, bounds.MASS),
            "friction": spread([e["friction"] for e in entries], FRICTION_SPREAD,
                               bounds.FRICTION)}


def _annotate(e: SceneError, entries: list[dict[str, Any]], obstacles: list[dict[str, Any]],
              hint: str = "") -> SceneError:
    """A scene-layer error, with the body or geom its ``objects[i]`` / ``obstacles[j]`` is,
    and ``hint`` when objects overlap."""
    text = str(e)
    if "overlap at their initial poses" in text:
        text += hint
    text = re.sub(r"objects\[(\d+)\]", lambda mt: f"{mt.group(0)} (body "
                  f"{entries[int(mt.group(1))]['name']!r})" if int(mt.group(1)) < len(entries)
                  else mt.group(0), text, count=1)
    text = re.sub(r"obstacles\[(\d+)\]", lambda mt: f"{mt.group(0)} (geom "
                  f"{obstacles[int(mt.group(1))]['name']!r})" if int(mt.group(1)) <
                  len(obstacles) else mt.group(0), text, count=1)
    return SceneError(text)


# ---------------------------------------------------------------------------- the import


def import_mjcf(path: str | Path, *, target: str | None = None, robot: str | None = None,
                base: tuple[float, float, float, float] | None = None,
                initial: tuple[float, ...] | None = None, approximate: bool = False,
                staging: str | Path | None = None, name: str | None = None,
                settle: bool = False) -> MjcfImport:
    """The scene of the MJCF world ``path`` (see the module docstring).

    ``target``: the target's body name (default: what an OCL export recorded); ``robot``:
    a registered robot type (default: the recorded one, else the planar gripper); ``base``
    (an arm's x, y, z, yaw) and ``initial`` (joint values) override the default start in
    front of the shelf's open side; ``approximate``: bound what OCL cannot
    represent instead of refusing it; ``staging``: where mesh objects' files are written
    (default: a new temporary folder); ``name``: the scene's name (default: the file's
    stem); ``settle``: simulate the world's objects until they rest and read them there
    (:mod:`ocl.mjcf.settle`). Raises :class:`~ocl.errors.SceneError` (one line) for every
    bad input.
    """
    from ocl.catalog import clear_start, from_dict, placed
    from ocl.robots import DEFAULT, available_robots, robot_type

    path = Path(path)
    if robot is not None and robot not in available_robots():
        raise SceneError(f"{path}: robot {robot!r}: expected a registered robot type "
                         f"({', '.join(available_robots())}; ocl robots lists them)")
    world0 = load_world(path)
    recorded_target, record = recorded(world0)
    fixed = set((record or {}).get("fixed") or ())  # immovable objects an export recorded
    bodies = classify(world0, fixed)
    folder = Path(staging) if staging is not None else Path(tempfile.mkdtemp(prefix="ocl-mjcf-"))
    imp = _Import(path, approximate, folder, settle)
    if settle:
        from ocl.mjcf.settle import settle as settle_world

        settled = settle_world(world0, bodies)
        world0 = settled.world
        imp.notes.append(settled.describe())
    if world0.warnings:
        imp.notes.append(f"MuJoCo warned while loading the world, about the world's own "
                         f"settings, which the scene does not keep: "
                         f"{mujoco_log.folded(list(world0.warnings))}")
    roots: dict[int, tuple[list[int], bool, str | None]] = {
        t: (group, movable, None) for t, (group, movable) in bodies.objects.items()}
    for element, why, subtree in bodies.unsupported:
        if element.startswith("flex"):
            imp.unsupported(element, why, "leaves it out", "left out")
            continue
        roots[subtree[0]] = (subtree, True, why)
    names = {world0.body_name(t): t for t in roots}
    if not names:
        raise SceneError(f"{path}: no free bodies (a body with a free joint is an object): "
                         f"nothing to put on the shelf")
    chosen = target if target is not None else recorded_target
    if chosen is None:
        raise SceneError(f"{path}: no target: pass --target BODY (free bodies: "
                         f"{', '.join(sorted(names))})")
    if chosen not in names:
        known = {world0.body_name(b) for b in range(world0.model.nbody)}
        what = "is not a free body" if chosen in known else "names no body in the world"
        raise SceneError(f"{path}: --target {chosen!r} {what} (free bodies: "
                         f"{', '.join(sorted(names))})")
    object_bodies = {b for group, _, _ in roots.values() for b in group}
    for element, why in elements(world0, bodies.robot_bodies | bodies.mocap | {0},
                                 object_bodies):
        imp.unsupported(element, why, "leaves it out", "left out")
    imp.notes += bodies.left_out

    # The surface, found in the world as it is, decides the turn; then everything again.
    static0 = [world0.boxed(g) for g in world0.geoms if g.body in bodies.static and g.collides]
    colliding = {world0.body_name(t): [g for g in world0.geoms if g.body in group and g.collides]
                 for t, (group, _, _) in roots.items()}
    colliding = {n: gs for n, gs in colliding.items() if gs}
    if chosen not in colliding:
        raise SceneError(f"{path}: target body {chosen!r} has no colliding geom")
    s0 = imp.surface(world0, static0, colliding)
    robot_xy = world0.body_pos(bodies.robots[0])[:2] if bodies.robots else None
    spans = [world0.aabb(gs) for gs in colliding.values()]
    middle = np.mean([(lo[:2] + hi[:2]) / 2 for lo, hi in spans], axis=0)
    turn, side = choose_turn(world0, static0, s0, robot_xy, keep_sides=record is not None,
                             middle=middle)
    world = World(path, world0.model, world0.data, world0.spec, turn) if turn else world0
    if turn:
        why = ("the world's robot stood at its " if robot_xy is not None
               else "the open side was ") + side
        imp.notes.append(f"turned the world by {math.degrees(turn):.4g}° about z so that the "
                         f"shelf is axis-aligned and open at -x ({why}), as OCL reaches in "
                         f"along +x")
    static = [world.boxed(world.geoms[g.id]) for g in static0]
    surface_geom = next(g for g in static if g.id == s0.geom.id)
    up = world.upright_box(surface_geom) if s0.centre is not None else None
    surface = Support(surface_geom, s0.z, *(up or (None, None, 0.0)))

    fits: list[tuple[int, list[int], Fit, bool]] = []
    for t, (group, movable, bad) in roots.items():
        fit = imp.fit(world, t, group, bad)
        if fit is not None:
            fits.append((t, group, fit, movable))
    off = [f.bottom - surface.z for _, _, f, _ in fits]
    for (t, _, _, _), d in zip(fits, off, strict=True):
        if not -REST_TOLERANCE <= d <= DROP_HEIGHT:  # a bounded body may reach lower
            raise SceneError(f"{path}: body {world.body_name(t)!r}: its lowest point is "
                             f"{1000 * d:.3g} mm from the surface (z = {surface.z:.4g} m); OCL "
                             f"stands every object on it{imp.hint}")
    moved = [abs(d) for d in off if abs(d) > 1e-6]
    if moved:
        imp.notes.append(f"{count(len(moved), 'object')} started up to {1000 * max(moved):.2g} "
                         f"mm above or below the surface: put on it")
    entries = [imp.object_entry(world, t, group, f, surface, movable)
               for t, group, f, movable in fits]
    if imp._friction_notes:
        shown = ", ".join(map(repr, imp._friction_notes[:4]))
        k = len(imp._friction_notes)
        imp.notes.append(f"{count(k, 'object')} got the surface's friction, as MuJoCo "
                         f"combines them (the geom of higher priority, else the larger): "
                         f"{shown}{' ...' if k > 4 else ''}")
    imp.notes += free_joint_notes(world, [t for t, _, _, m in fits if m])
    imp.notes += inertia_notes(world, [(t, g, e) for (t, g, _, _), e in
                                        zip(fits, entries, strict=True)])

    # The static world.
    xy = np.array([[e["pose"][0], e["pose"][1]] for e in entries])
    radii = np.array([float(np.hypot(*e["half_extents"][:2])) if e["shape"] == "box"
                      else e.get("radius", e.get("footprint_radius", 0.0)) for e in entries])
    shelf = shelf_surface(world, surface, xy, radii)
    wall_fields, wall_ids = (walls(world, static, shelf, surface.geom)
                             if surface.centre is not None else ({"walls": []}, set()))
    shelf.update(wall_fields)
    boxes, notes = obstacles(imp.unsupported, world, static, surface.geom, wall_ids,
                             shelf["surface_z"])
    imp.notes += notes

    # The robot and the sections MJCF has no place for.
    rtype = robot or ((record or {}).get("robot") or {}).get("type") or DEFAULT
    if rtype not in available_robots():
        raise SceneError(f"{path}: recorded robot type {rtype!r} is not a registered robot "
                         f"type ({', '.join(available_robots())})")
    kind = robot_type(rtype)
    sections, own = _settings(rtype, record)
    if bodies.robots:
        r0 = bodies.robots[0]
        where = ",".join(f"{clean(v):.4g}" for v in (*world.body_pos(r0),
                                                     twist_yaw(world.body_quat(r0))))
        imp.notes.append(f"left out the world's robot ({count(len(bodies.robot_bodies), 'body')}"
                         f" from {', '.join(repr(world.body_name(r)) for r in bodies.robots)}, "
                         f"its base at {where} in the scene's frame, with its actuators and "
                         f"constraints): the scene's robot is the {rtype}")
    robot_section = dict(sections["robot"])
    if base is not None:
        if "base" not in kind.fields:
            raise SceneError(f"{path}: --base is a robot's base pose; robot type {rtype!r} "
                             f"has none (its start is --initial)")
        robot_section["base"] = [float(v) for v in base]
    if initial is not None:
        robot_section["initial"] = [float(v) for v in initial]
    target_entry = next(e for e in entries if e["name"] == chosen) \
        if any(e["name"] == chosen for e in entries) else None
    if target_entry is None:
        raise SceneError(f"{path}: target body {chosen!r} was left out")
    default_start = not own and base is None and initial is None
    if default_start:  # in front of the open side, facing the target
        ty = min(max(target_entry["pose"][1], shelf["y_center"] - shelf["width"] / 2),
                 shelf["y_center"] + shelf["width"] / 2)
        robot_section = placed(rtype, robot_section, shelf["x_min"], ty, shelf["surface_z"],
                               clean)
    uncertainty = sections["uncertainty"]  # (a recorded one is validated by from_dict)
    if record is None:
        uncertainty = _model_bounds(uncertainty, entries)
        u = uncertainty
        imp.notes.append(f"randomised worlds draw masses in {u['mass']} kg and frictions in "
                         f"{u['friction']}: the world's objects' values, spread as OCL's "
                         f"{kind.scene or 'default'} scene spreads its own")
    per = uncertainty.get("per_object") if isinstance(uncertainty, dict) else None
    if isinstance(per, dict):  # an object edited out of the world takes its noise along
        kept = {e["name"] for e in entries}
        uncertainty = {**uncertainty, "per_object": {k: v for k, v in per.items()
                                                     if k in kept}}
    data = {"name": name or (record or {}).get("name") or path.stem, "robot": robot_section,
            "static": {"shelf": shelf, "obstacles": boxes}, "objects": entries,
            "uncertainty": uncertainty, "task": _with_subject(sections["task"], chosen),
            "planner": sections["planner"]}
    try:
        if default_start:
            data, back = clear_start(data, str(path), clean)
            if back:
                imp.notes.append(f"the {rtype}'s start moved back {100 * back:.0f} cm to "
                                 f"clear the objects and obstacles")
        scene = from_dict(data, source=str(path))
    except SceneError as e:
        raise _annotate(e, entries, boxes, imp.hint) from None
    if record is None and abs(float(world.model.opt.timestep) - scene.task.timestep) > 1e-12:
        imp.notes.append(f"the world's timestep {float(world.model.opt.timestep):g} s is not "
                         f"kept: the scene steps at {scene.task.timestep:g} s (task.timestep), "
                         f"as OCL's {kind.scene or 'default'} scene")
    if world.model.nkey:
        imp.notes.append(f"{count(int(world.model.nkey), 'keyframe')} not read: the objects are "
                         f"where the world's bodies are defined")
    g = np.asarray(world.model.opt.gravity, dtype=float)
    if not np.allclose(g, [0.0, 0.0, -9.81], atol=1e-6):
        imp.notes.append(f"the world's gravity {g.tolist()} is not kept: OCL's is 9.81 m/s² "
                         f"down")
    return MjcfImport(scene, tuple(imp.notes), tuple(imp.approximated))


def import_mjcf_file(world: str | Path, out: str | Path, **kwargs: Any) -> MjcfImport:
    """:func:`import_mjcf`, then write the scene to ``out`` (YAML, or JSON for ``.json``)
    with mesh objects' files in ``meshes/`` beside it, all at once at the end (nothing is
    written on any error). Returns the import with the scene as saved."""
    from ocl.catalog import load
    from ocl.meshes.importer import save_scene

    out = Path(out)
    if out.suffix not in (".yaml", ".yml", ".json"):
        raise SceneError(f"{out}: the scene file must end in .yaml, .yml or .json")
    if out.is_dir():
        raise SceneError(f"{out}: is a folder")
    with tempfile.TemporaryDirectory(prefix="ocl-mjcf-") as staging:
        result = import_mjcf(world, staging=staging, name=kwargs.pop("name", None) or out.stem,
                             **kwargs)
        scene = result.scene.replace(source=str(out))
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            save_scene(scene, out)
        except OSError as e:
            raise SceneError(f"{out}: cannot write the scene ({e.strerror or e})") from None
    return dataclasses.replace(result, scene=load(out))


__all__ = ["MjcfImport", "import_mjcf", "import_mjcf_file", "load_world"]
