"""The static world of a MuJoCo world as OCL's shelf and obstacles (:mod:`ocl.mjcf.importer`).

- **Surface.** The static box (or plane) every object rests on: the highest top under its
  centre, at most :data:`REST_TOLERANCE` above its lowest point or :data:`DROP_HEIGHT` below
  (an object that hovers is put on it).
  Its top face is the shelf's surface, its footprint the shelf's extent, its height the
  shelf's thickness; a plane's extent is its own size or the objects' plus
  :data:`PLANE_MARGIN`.
- **Turn.** OCL's shelf is axis-aligned and reaches in along +x, so the world is turned
  about z: by the surface's yaw modulo 90°, and by a multiple of 90° so that the side the
  world's robot stands at (or, without one, the first open side, -x first) faces -x.
- **Walls.** Static boxes that are exactly the walls :meth:`ocl.scene.Shelf.boxes` builds on
  that surface (within :data:`WALL_TOLERANCE`, one height and thickness) are the shelf's
  walls; a real shelf's panels rarely are, and then they are obstacles, which are exact too.
- **Obstacles.** Every other static box standing on a face is an obstacle. A static plane
  or non-box geom wholly below the surface's top cannot touch an object on it and is left
  out (noted); one above it is not representable (with ``--approximate``: its bounding box).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ocl.mjcf.world import Geom, World, clean, count, rot_z, twist_yaw
from ocl.scene import bounds

REST_TOLERANCE = 0.005
"""m: an object whose lowest point is this far into a static top, or less, rests on it."""
DROP_HEIGHT = 0.1
"""m: an object whose lowest point is up to this far above a static top under its centre
falls onto it (is put on it): published worlds often start objects hovering and let them
drop, or place them at run time."""
WALL_TOLERANCE = 1e-6
"""m: how exactly a static box must match OCL's wall layout to be a shelf wall."""
PLANE_MARGIN = 0.2
"""m: an infinite floor plane becomes a surface this much larger than the objects' extent."""
SIDES = ("-x", "+x", "-y", "+y")
"""The surface's sides, in the order an open one is looked for when the world has no robot."""
SIDE_TURN = {"-x": 0.0, "+x": math.pi, "-y": -math.pi / 2, "+y": math.pi / 2}
"""The turn about z that brings each side to -x."""


@dataclass(frozen=True)
class Support:
    """Where the objects rest: the geom, its top ``z``, and (for a box) its upright pose."""

    geom: Geom
    z: float
    centre: np.ndarray | None = None
    half: np.ndarray | None = None
    yaw: float = 0.0


def supports(world: World, static: list[Geom], bottom: float, xy: np.ndarray) -> list[Support]:
    """The static boxes and planes an object with lowest point ``bottom`` and centre ``xy``
    may rest on, the one it rests on (the highest top) first."""
    out = []
    for g in static:
        if g.kind == "box":
            up = world.upright_box(g)
            if up is None:
                continue
            c, half, yaw = up
            top = float(c[2] + half[2])
            local = rot_z(yaw)[:2, :2].T @ (xy - c[:2])
            if -REST_TOLERANCE <= bottom - top <= DROP_HEIGHT \
                    and abs(local[0]) <= half[0] + 1e-9 and abs(local[1]) <= half[1] + 1e-9:
                out.append(Support(g, top, c, half, yaw))
        elif g.kind == "plane" and abs(g.rot[2, 2]) > 1 - 1e-9:
            local = g.rot[:2, :2].T @ (xy - g.pos[:2])
            finite = g.size[0] > 0 and g.size[1] > 0
            if -REST_TOLERANCE <= bottom - float(g.pos[2]) <= DROP_HEIGHT and (
                    not finite or (abs(local[0]) <= g.size[0] and abs(local[1]) <= g.size[1])):
                out.append(Support(g, float(g.pos[2])))
    return sorted(out, key=lambda sp: -sp.z)


def _side_walled(world: World, static: list[Geom], s: Support, side: str) -> bool:
    """Whether static geometry rises above the surface along ``side`` (within 5 cm of the
    edge, along at least half of it), in a frame turned by the surface's yaw."""
    assert s.centre is not None and s.half is not None
    yaw = s.yaw
    cx, cy = rot_z(-yaw)[:2, :2] @ s.centre[:2]
    hx, hy = s.half[:2]
    axis, sign = (0, -1) if side == "-x" else (0, 1) if side == "+x" else \
        (1, -1) if side == "-y" else (1, 1)
    edge = (cx, cy)[axis] + sign * (hx, hy)[axis]
    lo_along, hi_along = ((cy - hy, cy + hy) if axis == 0 else (cx - hx, cx + hx))
    for g in static:
        if g.id == s.geom.id:
            continue
        lo, hi = world.aabb([g], yaw)
        if hi[2] <= s.z + 0.005 or lo[2] >= s.z + 0.1:
            continue
        if lo[axis] > edge + 0.05 or hi[axis] < edge - 0.05:
            continue
        other = 1 - axis
        overlap = min(hi[other], hi_along) - max(lo[other], lo_along)
        if overlap >= 0.5 * (hi_along - lo_along):
            return True
    return False


def choose_turn(world: World, static: list[Geom], s: Support, robot_xy: np.ndarray | None,
                keep_sides: bool, middle: np.ndarray) -> tuple[float, str]:
    """The turn about z (rad) that aligns the surface and brings its open side to -x, and
    which side that was (``-x``, ``+x``, ...): the world robot's side, else the first open
    one. ``keep_sides``: only align (a world OCL wrote is already in OCL's frame);
    ``middle``: the objects' centre (the middle of a plane surface)."""
    if s.centre is None:  # a plane: no edges to align, only the robot's side to face
        if keep_sides or robot_xy is None:
            return 0.0, "-x"
        align, centre = 0.0, middle
    else:
        align = -math.remainder(s.yaw, math.pi / 2)
        if abs(align) < 1e-12:
            align = 0.0
        centre = s.centre[:2]
    if keep_sides:
        return align, "-x"
    if robot_xy is not None:
        d = rot_z(align)[:2, :2] @ (robot_xy - centre)
        side = ("-x" if d[0] < 0 else "+x") if abs(d[0]) >= abs(d[1]) else \
            ("-y" if d[1] < 0 else "+y")
    else:
        assert s.centre is not None
        aligned = World(world.path, world.model, world.data, world.spec, world.turn + align)
        geom = aligned.boxed(aligned.geoms[s.geom.id])
        up = aligned.upright_box(geom)
        assert up is not None
        s2 = Support(geom, s.z, up[0], up[1], up[2])
        others = [aligned.boxed(aligned.geoms[g.id]) for g in static]
        side = next((x for x in SIDES if not _side_walled(aligned, others, s2, x)), "-x")
    return math.remainder(align + SIDE_TURN[side], 2 * math.pi), side


def shelf_surface(world: World, s: Support, objects_xy: np.ndarray,
                  objects_r: np.ndarray) -> dict[str, Any]:
    """The shelf's surface fields (x_min, depth, y_center, width, surface_z, thickness) of
    the support ``s`` in the (turned) world."""
    if s.centre is None or s.half is None:  # a plane: its size or the objects' extent
        g = s.geom
        if g.size[0] > 0 and g.size[1] > 0:
            lo = g.pos[:2] - np.abs(g.rot[:2, :2]) @ g.size[:2]
            hi = g.pos[:2] + np.abs(g.rot[:2, :2]) @ g.size[:2]
        else:
            lo = (objects_xy - objects_r[:, None]).min(axis=0) - PLANE_MARGIN
            hi = (objects_xy + objects_r[:, None]).max(axis=0) + PLANE_MARGIN
        return {"x_min": clean(lo[0]), "depth": clean(hi[0] - lo[0]),
                "y_center": clean((lo[1] + hi[1]) / 2), "width": clean(hi[1] - lo[1]),
                "surface_z": clean(s.z), "thickness": 0.02}
    hx, hy, hz = (float(h) for h in s.half)
    if abs(math.remainder(s.yaw, math.pi)) > math.pi / 4:  # turned a quarter: swap
        hx, hy = hy, hx
    cx, cy, cz = (float(c) for c in s.centre)
    return {"x_min": clean(cx - hx), "depth": clean(2 * hx), "y_center": clean(cy),
            "width": clean(2 * hy), "surface_z": clean(cz + hz), "thickness": clean(2 * hz)}


def _wall(shelf: dict[str, Any], c: np.ndarray, half: np.ndarray,
          yaw: float) -> tuple[str, float, float] | None:
    """Which wall of OCL's layout this box is, with its height and thickness, if any."""
    if abs(math.remainder(yaw, math.pi / 2)) > 1e-9:
        return None
    hx, hy, hz = (float(h) for h in half)
    if abs(math.remainder(yaw, math.pi)) > math.pi / 4:
        hx, hy = hy, hx
    x0, d, yc, w, z = (shelf[k] for k in ("x_min", "depth", "y_center", "width", "surface_z"))
    cx = x0 + d / 2
    for side, t in (("back", 2 * hx), ("left", 2 * hy), ("right", 2 * hy)):
        h = 2 * hz
        want = {"back": ((x0 + d + t / 2, yc, z + h / 2), (t / 2, w / 2 + t, h / 2)),
                "left": ((cx, yc + w / 2 + t / 2, z + h / 2), (d / 2, t / 2, h / 2)),
                "right": ((cx, yc - w / 2 - t / 2, z + h / 2), (d / 2, t / 2, h / 2))}[side]
        got = ((float(c[0]), float(c[1]), float(c[2])), (hx, hy, hz))
        if all(abs(a - b) <= WALL_TOLERANCE for u, v in zip(want, got, strict=True)
               for a, b in zip(u, v, strict=True)):
            return side, h, t
    return None


def walls(world: World, static: list[Geom], shelf: dict[str, Any],
          surface: Geom) -> tuple[dict[str, Any], set[int]]:
    """The shelf's wall fields (``walls``, ``wall_height``, ``wall_thickness``) and the ids
    of the geoms that are those walls (the largest set of one height and thickness)."""
    found: dict[tuple[float, float], dict[str, int]] = {}
    for g in static:
        if g.id == surface.id or g.kind != "box":
            continue
        up = world.upright_box(g)
        w = _wall(shelf, *up) if up is not None else None
        if w is not None:
            side, h, t = w
            found.setdefault((clean(h), clean(t)), {}).setdefault(side, g.id)
    if not found:
        return {"walls": []}, set()
    (h, t), sides = max(found.items(), key=lambda kv: len(kv[1]))
    order = [s for s in ("back", "left", "right") if s in sides]
    if not (bounds.WALL_HEIGHT[0] <= h <= bounds.WALL_HEIGHT[1]
            and bounds.SLAB[0] <= t <= bounds.SLAB[1]):
        return {"walls": []}, set()
    return ({"walls": order, "wall_height": h, "wall_thickness": t},
            {sides[s] for s in order})


def obstacles(unsupported: Callable[[str, str, str, str], None], world: World,
              static: list[Geom], surface: Geom, walls_ids: set[int], surface_z: float
              ) -> tuple[list[dict[str, Any]], list[str]]:
    """Every static geom that is not the surface or a wall as an obstacle box; a plane or
    non-box wholly below the surface's top (which no object on it can touch) left out; the
    rest handed to ``unsupported(element, why, action, done)`` (which refuses it, or records
    that it was bounded, or a plane left out); and the notes of what was left out."""
    up = np.array([0.0, 0.0, 1.0])
    out: list[dict[str, Any]] = []
    below: list[str] = []
    notes: list[str] = []
    for g in static:
        if g.id == surface.id or g.id in walls_ids:
            continue
        if g.kind == "plane":
            if float(g.pos[2]) <= surface_z + 1e-9 and abs(g.rot[2, 2]) > 1 - 1e-9:
                below.append(g.name)  # a floor under the shelf
            else:
                unsupported(f"geom {g.name!r}", "a static plane above the surface or tilted",
                            "leaves it out", "left out")
            continue
        top = world.interval(g, up)[1]
        box = world.upright_box(g) if g.kind == "box" else None
        if box is not None:
            c, half, yaw = box
            if top <= surface_z + 1e-9 and float(max(half)) > bounds.OBSTACLE_SIZE[1]:
                below.append(g.name)  # a floor slab too large for an obstacle
                continue
            out.append({"name": g.name, "pos": [clean(v) for v in c],
                        "half_extents": [clean(h) for h in half], "yaw": clean(yaw)})
            continue
        if top <= surface_z + 1e-9:
            below.append(g.name)
            continue
        why = (f"a static box tilted {world.tilt(g):.1f}° from standing on a face"
               if g.kind == "box" else f"a static {g.kind} (OCL's obstacles are boxes)")
        yaw = twist_yaw(g.quat) if g.kind != "box" and abs(g.rot[2, 2]) > 0.999 else 0.0
        lo, hi = world.aabb([g], yaw)
        centre = rot_z(yaw) @ ((lo + hi) / 2)
        half = (hi - lo) / 2
        unsupported(f"geom {g.name!r}", why, "bounds it with a box",
                    f"bounded by a box {' x '.join(f'{200 * h:.3g}' for h in half)} cm")
        out.append({"name": g.name, "pos": [clean(v) for v in centre],
                    "half_extents": [clean(h) for h in half], "yaw": clean(yaw)})
    if below:
        shown = ", ".join(map(repr, below[:4])) + (" ..." if len(below) > 4 else "")
        notes.append(f"left out {count(len(below), 'static geom')} below the surface, which no "
                     f"object on it can touch (nor the robot in OCL): {shown}")
    return out, notes


__all__ = ["DROP_HEIGHT", "PLANE_MARGIN", "REST_TOLERANCE", "SIDES", "WALL_TOLERANCE", "Support",
           "choose_turn", "obstacles", "shelf_surface", "supports", "walls"]
