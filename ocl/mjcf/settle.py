"""Settling a world's objects before they are read (``ocl scene import-mjcf --settle``).

Published worlds approximate soft objects (sponges) by rigid boxes that overlap their
neighbours by a few millimetres to a centimetre, or sink into the floor; OCL's layout check
refuses both. :func:`settle` simulates the world in MuJoCo, as the file describes it (its
own timestep, contacts and solver), with the world's robot left out (its geoms collide with
nothing, and equality constraints are off), until every object rests (:data:`REST_SPEED`
for :data:`REST_S`, after at least :data:`MIN_S`), for at most :data:`SETTLE_S` of simulated
time; objects OCL fixes stay where they are. The rested poses are then read as the world's:
each object at its rested position, turned by the yaw it turned and otherwise as upright as
it was written (a tilt of less than :data:`TOPPLE` is undone; OCL's objects stand upright).
Objects that toppled, fell off their support (below its top, or :data:`FALL` lower when
nothing was under them) or are still moving are one :class:`~ocl.errors.SceneError` naming
them.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from ocl.errors import SceneError
from ocl.geometry import quat_mul
from ocl.mjcf.bodies import Bodies
from ocl.mjcf.objects import lowest_geom
from ocl.mjcf.reading import engine_failure
from ocl.mjcf.static import REST_TOLERANCE, supports
from ocl.mjcf.world import World, count, quat_matrix, twist_yaw

SETTLE_S = 5.0
"""s of simulated time the objects get to come to rest."""
REST_SPEED = (0.002, 0.02)
"""m/s and rad/s below which an object counts as at rest."""
REST_S = 0.5
"""s every object must stay at rest for the world to count as settled."""
MIN_S = 1.0
"""s simulated at least (an object on a slight slope starts slowly)."""
TOPPLE = 0.1
"""rad: an object whose up axis turned by more than this toppled (or leans on another)."""
MOVED = 0.001
"""m: objects that moved less than this are not listed."""
SUNK = 0.02
"""m: how deep into its support an object may start for its support to be found."""
FALL = 0.02
"""m: an object with no support under it at the start fell if it ends this much lower."""


@dataclass(frozen=True)
class Settled:
    """The world with its objects at rest, how long that took (simulated s), and how far
    each object moved (m), largest first."""

    world: World
    seconds: float
    moved: tuple[tuple[str, float], ...]

    def describe(self) -> str:
        """One note: which objects moved and how far."""
        shown = [(n, d) for n, d in self.moved if d >= MOVED]
        if not shown:
            return (f"settled in {self.seconds:.2g} s of simulated time: no object moved "
                    f"{1000 * MOVED:g} mm or more")
        listed = ", ".join(f"{n!r} {1000 * d:.3g} mm" for n, d in shown[:8])
        more = f" and {len(shown) - 8} more" if len(shown) > 8 else ""
        rest = len(self.moved) - len(shown)
        return (f"settled in {self.seconds:.2g} s of simulated time: "
                f"{count(len(shown), 'object')} moved ({listed}{more})"
                + (f"; {count(rest, 'other')} less than {1000 * MOVED:g} mm" if rest else ""))


def settle(world: World, bodies: Bodies) -> Settled:
    """Simulate ``world`` until its objects rest (see the module docstring)."""
    import mujoco

    m0 = world.model
    model = copy.copy(m0)
    quiet = bodies.robot_bodies | bodies.mocap
    for g in range(model.ngeom):
        if int(model.geom_bodyid[g]) in quiet:
            model.geom_contype[g] = 0
            model.geom_conaffinity[g] = 0
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_EQUALITY)
    data = mujoco.MjData(model)
    data.qpos[:] = world.data.qpos
    mujoco.mj_forward(model, data)

    roots = {t: movable for t, (_, movable) in bodies.objects.items()}
    free = {t: (int(model.jnt_qposadr[model.body_jntadr[t]]),
                int(model.jnt_dofadr[model.body_jntadr[t]])) for t in roots}
    held = [(t, a, d) for t, (a, d) in free.items() if not roots[t]]
    moving = [(t, d) for t, (_, d) in free.items() if roots[t]]
    start_q = {t: data.qpos[a:a + 7].copy() for t, (a, _) in free.items()}
    start_floor = _support_levels(world, bodies)

    steps = max(1, math.ceil(SETTLE_S / model.opt.timestep))
    least = math.ceil(MIN_S / model.opt.timestep)
    window = max(1, math.ceil(REST_S / model.opt.timestep))
    still = done = 0
    with engine_failure(world.path, "while settling the objects"):
        while done < steps and (still < window or done < least):
            mujoco.mj_step(model, data)
            done += 1
            for t, a, d in held:  # OCL fixes these: they stay where they are
                data.qpos[a:a + 7] = start_q[t]
                data.qvel[d:d + 6] = 0.0
            still = still + 1 if _at_rest(data, moving) else 0
    mujoco.mj_forward(model, data)
    seconds = done * float(model.opt.timestep)

    moved_to = World(world.path, model, data, world.spec)  # as they ended, tilts and all
    fallen, toppled, restless = [], [], []
    rested = mujoco.MjData(m0)
    rested.qpos[:] = world.data.qpos
    for t, d in moving:
        a = free[t][0]
        q0, q1 = start_q[t][3:7], data.qpos[a + 3:a + 7]
        level, bottom = start_floor.get(t, (None, 0.0))
        geoms = [g for g in moved_to.geoms if g.body in bodies.objects[t][0] and g.collides]
        end = lowest_geom(moved_to, geoms)[0] if geoms else bottom
        up0 = quat_matrix(q0).T @ np.array([0.0, 0.0, 1.0])
        up1 = quat_matrix(q1).T @ np.array([0.0, 0.0, 1.0])
        tilt = math.acos(float(np.clip(up0 @ up1, -1.0, 1.0)))
        name = repr(world.body_name(t))
        if end < (level - REST_TOLERANCE if level is not None else bottom - FALL):
            fallen.append(f"{name} ({_length(bottom - end)} down)")
        elif tilt > TOPPLE:
            toppled.append(f"{name} ({math.degrees(tilt):.0f}°)")
        elif not _at_rest(data, [(t, d)]):
            restless.append(name)
        turn = twist_yaw(quat_mul(q1, _conjugate(q0)))
        rested.qpos[a:a + 3] = data.qpos[a:a + 3]
        rested.qpos[a + 3:a + 7] = quat_mul(np.array([math.cos(turn / 2), 0.0, 0.0,
                                                      math.sin(turn / 2)]), q0)
    mujoco.mj_forward(m0, rested)
    out = World(world.path, m0, rested, world.spec, warnings=world.warnings)
    problems = []
    if fallen:
        problems.append(f"fell off their support: {', '.join(fallen)}")
    if toppled:
        problems.append(f"toppled: {', '.join(toppled)}")
    if restless:
        problems.append(f"still moving after {SETTLE_S:g} s: {', '.join(restless)}")
    if problems:
        raise SceneError(f"{world.path}: --settle: the objects do not come to rest standing "
                         f"where they were: {'; '.join(problems)}")
    moved = sorted(((world.body_name(t), float(np.linalg.norm(
        rested.qpos[a:a + 3] - start_q[t][:3]))) for t, (a, _) in free.items() if roots[t]),
        key=lambda item: -item[1])
    return Settled(out, seconds, tuple(moved))


def _length(d: float) -> str:
    return f"{1000 * d:.3g} mm" if d < 1 else f"{d:.3g} m"


def _at_rest(data: object, moving: list[tuple[int, int]]) -> bool:
    v = data.qvel  # type: ignore[attr-defined]
    return all(float(np.linalg.norm(v[d:d + 3])) < REST_SPEED[0]
               and float(np.linalg.norm(v[d + 3:d + 6])) < REST_SPEED[1] for _, d in moving)


def _conjugate(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def _support_levels(world: World, bodies: Bodies) -> dict[int, tuple[float | None, float]]:
    """The top of the static geom each movable object starts on (None: on none), and its
    lowest point."""
    static = [world.boxed(g) for g in world.geoms if g.body in bodies.static and g.collides]
    out: dict[int, tuple[float | None, float]] = {}
    for t, (group, movable) in bodies.objects.items():
        geoms = [g for g in world.geoms if g.body in group and g.collides]
        if not movable or not geoms:
            continue
        bottom, _ = lowest_geom(world, geoms)
        lo, hi = world.aabb(geoms)
        xy = (lo[:2] + hi[:2]) / 2
        # (an object sunk deeper than supports() allows is looked up from 2 cm higher)
        options = supports(world, static, bottom, xy) or \
            supports(world, static, bottom + SUNK, xy)
        out[t] = (options[0].z if options else None, bottom)
    return out


__all__ = ["Settled", "settle"]
