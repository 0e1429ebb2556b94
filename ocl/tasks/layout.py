"""Random clutter on a shelf, for the task generators: placement rules, shapes, difficulty
levels and the physics checks a generated scene must pass.

A task's generator (:func:`ocl.tasks.reach.generate`, :func:`ocl.tasks.push.generate`)
places its own objects (what it manipulates, and a push's region) and the clutter
that makes the task hard, with a :class:`Layout`: no two footprints closer than the
difficulty's ``gap`` (never closer than :data:`MIN_GAP`), none within
:data:`ROBOT_CLEARANCE` of the robot's start footprint, every footprint :data:`EDGE` inside
the shelf. Then, in MuJoCo, every object must rest where it was put
(:func:`settle_displacements`) and the task's own check must hold (for reaching: the straight
reach moves another object than the one reached for more than 5 mm). A layout that fails is
redrawn from the same generator, so the whole process stays a function of the seed, up to
:data:`ATTEMPTS` times.

Difficulty (``objects`` counts the clutter besides the task's own objects; sizes, kinds and
yaws are drawn the same way at every level):

========  ========  ==========  ========  ====================
level     objects   gap (m)     blockers  share near the goal
========  ========  ==========  ========  ====================
easy      5         0.04        1         0
medium    8         0.02        1-2       0.3
hard      11        0.008       2-3       0.5
========  ========  ==========  ========  ====================

Values are rounded to 0.1 mm / 1e-4 rad so that files stay readable and ``save`` then
``load`` gives back an equal scene. The same ``(seed, objects, difficulty, base)`` gives an
equal scene with the same MuJoCo release (the checks are physics, and a layout on the edge
of a check could go the other way in another release; experiments therefore keep their
scene files).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ocl.errors import SceneError
from ocl.robots import robot_model
from ocl.scene import Box, Cylinder, Pose2D, Scene, SceneObject, footprints_overlap


@dataclass(frozen=True)
class Difficulty:
    """How crowded a generated scene is: default clutter count, the minimum clearance
    ``gap`` (m) between footprints, the inclusive range of blockers on the task's straight
    path, and the share of the other clutter drawn near the task's goal."""

    name: str
    objects: int
    gap: float
    blockers: tuple[int, int]
    near_goal: float


DIFFICULTIES: dict[str, Difficulty] = {
    "easy": Difficulty("easy", 5, 0.04, (1, 1), 0.0),
    "medium": Difficulty("medium", 8, 0.02, (1, 2), 0.3),
    "hard": Difficulty("hard", 11, 0.008, (2, 3), 0.5),
}

MIN_GAP = 0.005
"""m: the closest two generated footprints ever come (a few mm, so nothing starts in contact)."""
ROBOT_CLEARANCE = 0.02
"""m: clearance between any object and the robot's start footprint."""
EDGE = 0.01
"""m: how far inside the shelf's edges (and walls) every footprint stays."""
BLOCKER_LATERAL = 0.05
"""m: most sideways offset of a blocker's centre from the straight path; the planar
gripper's palm is 0.14 m wide, so it sweeps through every blocker."""
NEAR_GOAL = 0.15
"""m: radius of the disc around the goal where "near" clutter is drawn."""
REST_TOLERANCE = 0.003
"""m: most an object may move while the scene settles (it must rest where it was put)."""
BLOCKED_DISPLACEMENT = 0.005
"""m: an object moved more than this by the straight path makes the path "blocked"."""
ATTEMPTS = 25
"""Layouts drawn before giving up."""
PLACEMENT_TRIES = 300
"""Positions drawn per object within one layout before the layout is abandoned."""
MAX_OBJECTS = 20

PALETTE: tuple[tuple[float, float, float, float], ...] = (
    (0.85, 0.35, 0.2, 1.0), (0.2, 0.4, 0.85, 1.0), (0.9, 0.7, 0.15, 1.0),
    (0.6, 0.3, 0.7, 1.0), (0.5, 0.5, 0.55, 1.0), (0.3, 0.7, 0.75, 1.0),
    (0.8, 0.5, 0.6, 1.0), (0.45, 0.35, 0.25, 1.0), (0.95, 0.55, 0.1, 1.0),
    (0.25, 0.25, 0.45, 1.0),
)
GOAL_COLOR = (0.1, 0.75, 0.2, 1.0)
"""The task's own object (what it reaches for or pushes): green."""


@dataclass(frozen=True)
class GeneratedScene:
    """A generated scene with its check results: the blockers as placed, each other
    object's largest displacement (m) during the task's straight path, the layouts drawn,
    and ``check``, what the task's check found (one line)."""

    scene: Scene
    blockers: tuple[str, ...]
    displacements: dict[str, float]
    attempts: int
    check: str

    def summary(self) -> str:
        from ocl.tasks import task_of

        return (f"scene {self.scene.name!r}: {len(self.scene.objects)} objects, "
                f"{task_of(self.scene).describe()}; {self.check}")


def rounded(v: float) -> float:
    return round(float(v), 4)


def with_robot(base: Scene, robot: str | None) -> Scene:
    """``base`` with robot type ``robot`` (``None`` or its own type: ``base`` as it is):
    the type's own robot section, task timing and planner section
    (:func:`ocl.robots.placement.home_sections`), standing where the type says in front of
    the shelf's open side, in line with its centre, moved back while its start overlaps a
    static box. The generators place their objects around it."""
    if robot is None or robot == base.robot.type:
        return base
    from ocl.robots.placement import clear_start, home_sections, placed
    from ocl.scene.io import to_dict
    from ocl.scene.parse import from_dict

    home = home_sections(robot)
    sh = base.shelf
    d = to_dict(base)
    d["robot"] = placed(robot, home["robot"], sh.x_min, sh.y_center, sh.surface_z, rounded)
    d["task"] = {**d["task"], **{k: home["task"][k] for k in ("timestep", "dt", "horizon")}}
    d["planner"] = home["planner"]
    where = f"<{base.name} with a {robot}>"
    d, _ = clear_start(d, where, rounded, objects=False)
    return from_dict(d, source=where).replace(source=base.source)


def generated_name(name: str, base: Scene, robot: str | None) -> str:
    """A generated scene's name: ``name``, and ``-<robot>`` when the robot is not the
    base scene's own."""
    return name if robot is None or robot == base.robot.type else f"{name}-{robot}"


def check_request(seed: object, objects: object, difficulty: str,
                  what: str = "scene generator") -> tuple[Difficulty, int]:
    """The difficulty and clutter count of a generator call, or a one-line error."""
    if difficulty not in DIFFICULTIES:
        raise SceneError(f"unknown difficulty {difficulty!r}; valid: "
                         f"{', '.join(DIFFICULTIES)}")
    level = DIFFICULTIES[difficulty]
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise SceneError(f"{what}: seed must be an integer >= 0, got {seed!r}")
    n = level.objects if objects is None else objects
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 1 <= n <= MAX_OBJECTS:
        raise SceneError(f"{what}: objects (besides the task's own) must be an integer "
                         f"in [1, {MAX_OBJECTS}], got {objects!r}")
    return level, int(n)


class Layout:
    """Objects placed so far and the rules every new one must satisfy."""

    def __init__(self, base: Scene, gap: float) -> None:
        self.base = base
        self.gap = gap
        self.robot = robot_model(base).footprint(np.array(base.robot.initial, dtype=float))
        self.objects: list[SceneObject] = []

    def fits(self, o: SceneObject) -> bool:
        sh, r = self.base.shelf, o.shape.footprint_radius + EDGE
        if not (sh.x_min + r <= o.pose.x <= sh.x_max - r
                and sh.y_min + r <= o.pose.y <= sh.y_max - r):
            return False
        if any(footprints_overlap(o, part, ROBOT_CLEARANCE) for part in self.robot):
            return False
        return not any(footprints_overlap(o, p, self.gap) for p in self.objects)

    def try_place(self, make: SceneObject, draw_xy: Callable[[], tuple[float, float]]) -> bool:
        """Put ``make`` at the first of :data:`PLACEMENT_TRIES` drawn positions that fits."""
        for _ in range(PLACEMENT_TRIES):
            x, y = draw_xy()
            o = SceneObject(make.name, make.shape, Pose2D(rounded(x), rounded(y), make.pose.yaw),
                            make.mass, make.friction, make.color)
            if self.fits(o):
                self.objects.append(o)
                return True
        return False


def draw_shape(rng: np.random.Generator) -> tuple[str, Box | Cylinder, float]:
    """A clutter object's kind, shape and yaw: half boxes, half upright cylinders."""
    if rng.uniform() < 0.5:
        hx, hy = rng.uniform(0.02, 0.04, size=2)
        return "box", Box((rounded(hx), rounded(hy), rounded(rng.uniform(0.045, 0.065)))), \
            rounded(rng.uniform(-math.pi / 2, math.pi / 2))
    return "cyl", Cylinder(rounded(rng.uniform(0.025, 0.04)),
                           rounded(rng.uniform(0.045, 0.065))), 0.0


def place_clutter(layout: Layout, level: Difficulty, objects: int, rng: np.random.Generator,
                  start: tuple[float, float], end: tuple[float, float],
                  near: tuple[float, float]) -> list[str] | None:
    """Place ``objects`` clutter objects: the first 1-3 (the level's ``blockers``) on the
    straight path ``start -> end`` (their centres at most :data:`BLOCKER_LATERAL` to its
    side), a level-given share of the rest within :data:`NEAR_GOAL` of ``near``, the
    others anywhere. Returns the blockers' names, or ``None`` if a placement failed."""
    sh = layout.base.shelf
    u = layout.base.uncertainty
    mass, friction = rounded(sum(u.mass) / 2), rounded(sum(u.friction) / 2)
    sx, sy = start
    tx, ty = end
    length = math.hypot(tx - sx, ty - sy)
    if length <= 0.05:  # the goal sits at the finger tips: no room for a blocker
        return None
    ux, uy = (tx - sx) / length, (ty - sy) / length
    n_block = min(objects, int(rng.integers(level.blockers[0], level.blockers[1] + 1)))
    colors = rng.permutation(len(PALETTE))
    names: list[str] = []
    for i in range(objects):
        kind, shape, yaw = draw_shape(rng)
        blocker = i < n_block
        name = f"{'blocker_' if blocker else ''}{kind}_{i + 1}"
        proto = SceneObject(name, shape, Pose2D(0, 0, yaw), mass, friction,
                            PALETTE[int(colors[i % len(PALETTE)])])
        if blocker:
            def draw(shape: Box | Cylinder = shape) -> tuple[float, float]:
                s = rng.uniform(min(shape.footprint_radius, length), length)
                lat = rng.uniform(-BLOCKER_LATERAL, BLOCKER_LATERAL)
                return sx + s * ux - lat * uy, sy + s * uy + lat * ux
        elif rng.uniform() < level.near_goal:
            def draw() -> tuple[float, float]:  # type: ignore[misc]
                r, a = NEAR_GOAL * math.sqrt(rng.uniform()), rng.uniform(-math.pi, math.pi)
                return near[0] + r * math.cos(a), near[1] + r * math.sin(a)
        else:
            def draw() -> tuple[float, float]:  # type: ignore[misc]
                return rng.uniform(sh.x_min, sh.x_max), rng.uniform(sh.y_min, sh.y_max)
        if not layout.try_place(proto, draw):
            return None
        if blocker:
            names.append(name)
    return names


def rollout_displacements(scene: Scene, controls: Callable[[Any, Any], np.ndarray],
                          backend: str = "mujoco") -> dict[str, float]:
    """Each object's largest displacement (m) while ``controls(backend, observation)``
    (N, m) is stepped from the settled scene, as the executor's first plan starts."""
    from ocl.backend import create_backend

    with create_backend(backend, scene, workers=1) as be:
        be.settle()
        obs = be.observe()
        start = obs.positions.copy()
        moved = np.zeros(len(scene.objects))
        for u in controls(be, obs):
            be.step(u)
            moved = np.maximum(moved, np.linalg.norm(be.observe().positions - start, axis=-1))
    return {name: float(m) for name, m in zip(scene.object_names, moved, strict=True)}


def settle_displacements(scene: Scene, backend: str = "mujoco") -> dict[str, float]:
    """How far (m, in x-y) each object moves while the scene settles: ~0 when it rests."""
    from ocl.backend import create_backend

    with create_backend(backend, scene, workers=1) as be:
        be.settle()
        pos = be.observe().positions
    return {o.name: math.hypot(pos[k, 0] - o.pose.x, pos[k, 1] - o.pose.y)
            for k, o in enumerate(scene.objects)}


Check = Callable[[Scene], "tuple[str | None, dict[str, float], str]"]
"""A task's check of a drawn scene: (what it found when the scene is kept, else None; each
other object's displacement (m); why it was not kept)."""


def first_passing(draw: Callable[[], tuple[Scene, list[str]] | str], check: Check, *,
                  refusal: str) -> GeneratedScene:
    """Draw layouts (``draw``: a scene and its blockers, or why it could not be placed)
    until one rests where it was put and passes the task's ``check``, at most
    :data:`ATTEMPTS` times; then a one-line error, ``refusal`` plus the last reason."""
    reason = "no layout drawn"
    for attempt in range(1, ATTEMPTS + 1):
        drawn = draw()
        if isinstance(drawn, str):
            reason = drawn
            continue
        scene, blockers = drawn
        still = unsettled(scene)
        if still:
            reason = f"objects did not rest: {', '.join(still)}"
            continue
        found, moved, why = check(scene)
        if found is not None:
            return GeneratedScene(scene, tuple(blockers), moved, attempt, found)
        reason = why
    raise SceneError(f"{refusal} after {ATTEMPTS} layouts (last: {reason})")


def unsettled(scene: Scene) -> list[str]:
    """The objects that do not rest where they were put (settling moves them more than
    :data:`REST_TOLERANCE`)."""
    return sorted(k for k, v in settle_displacements(scene).items() if v > REST_TOLERANCE)
