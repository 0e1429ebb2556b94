"""Footprint geometry in the x-y plane: overlap tests of objects (and robot parts).

Boxes are tested exactly (separating axes), every other shape as the disc of its
``footprint_radius``. A positive ``margin`` asks for clearance; a negative one allows that
much penetration (the scene loader allows :data:`CONTACT_TOLERANCE`, so that objects that
touch at rest, as they do in real and imported worlds, are accepted).
"""

from __future__ import annotations

import math
from typing import Any

from ocl.scene.model import Box, SceneObject

CONTACT_TOLERANCE = 0.001
"""m: how far two objects' footprints may overlap at their initial poses and still count as
touching (objects resting against each other; MuJoCo's and PyBullet's contacts push 1 mm
apart within a step); a deeper overlap is rejected when a scene loads."""


def _footprint(o: SceneObject) -> Any:
    """Footprint polygon corners (box) or ``None`` (circle), for overlap tests."""
    if isinstance(o.shape, Box):
        hx, hy = o.shape.half_extents[:2]
        c, s = math.cos(o.pose.yaw), math.sin(o.pose.yaw)
        return [(o.pose.x + c * px - s * py, o.pose.y + s * px + c * py)
                for px, py in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))]
    return None


def footprints_overlap(a: SceneObject, b: SceneObject, margin: float = 0.0) -> bool:
    """Whether two footprints overlap (boxes exactly by separating axes, others as discs)
    by more than ``-margin``: ``margin`` > 0 demands that much clearance, < 0 allows that much
    penetration."""
    d = math.hypot(a.pose.x - b.pose.x, a.pose.y - b.pose.y)
    ra, rb = a.shape.footprint_radius, b.shape.footprint_radius
    if d >= ra + rb + margin:
        return False
    pa, pb = _footprint(a), _footprint(b)
    if pa is None and pb is None:
        return d < ra + rb + margin
    if pa is not None and pb is not None:
        return _polygons_overlap(pa, pb, margin)
    poly, (cx, cy, r) = (pa, (b.pose.x, b.pose.y, rb)) if pa else (pb, (a.pose.x, a.pose.y, ra))
    return _polygon_disc_distance(poly, cx, cy) < r + margin


def _polygons_overlap(pa: list, pb: list, margin: float) -> bool:
    for poly in (pa, pb):
        for k in range(len(poly)):
            (x1, y1), (x2, y2) = poly[k], poly[(k + 1) % len(poly)]
            nx, ny = y2 - y1, x1 - x2
            n = math.hypot(nx, ny)
            nx, ny = nx / n, ny / n
            a = [nx * x + ny * y for x, y in pa]
            b = [nx * x + ny * y for x, y in pb]
            if max(a) + margin <= min(b) or max(b) + margin <= min(a):
                return False
    return True


def _polygon_disc_distance(poly: list, cx: float, cy: float) -> float:
    """Distance from a point to a convex polygon (0 inside)."""
    inside = True
    best = math.inf
    for k in range(len(poly)):
        (x1, y1), (x2, y2) = poly[k], poly[(k + 1) % len(poly)]
        ex, ey = x2 - x1, y2 - y1
        if ex * (cy - y1) - ey * (cx - x1) < 0:
            inside = False
        t = max(0.0, min(1.0, ((cx - x1) * ex + (cy - y1) * ey) / (ex * ex + ey * ey)))
        best = min(best, math.hypot(cx - x1 - t * ex, cy - y1 - t * ey))
    return 0.0 if inside else best
