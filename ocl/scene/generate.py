"""Generated clutter scenes: the paper's "target placed behind other objects" (Sec. VII).

:func:`generate_scene` draws a reaching-in-clutter task from a seed on a base scene's shelf
(by default the shipped ``default`` scene: its shelf, robot, uncertainty bounds, task timing
and planner section are kept; only the objects are new):

1. a green target cylinder behind the clutter, at 50-75% of the shelf's depth;
2. *blockers*: objects on the straight line from the gripper point G to the target, at most
   :data:`BLOCKER_LATERAL` m to either side of it, so that the palm sweeps through them;
3. the remaining *clutter*, boxes and cylinders anywhere on the shelf, a difficulty-given
   share of them within :data:`NEAR_TARGET` m of the target (the paper surrounds its target);
4. checks, in MuJoCo: every object rests where it was put (settling moves none more than
   :data:`REST_TOLERANCE`), and the straight-line candidate
   (:func:`ocl.planning.planner.straight_candidate`), rolled out from the settled state
   exactly as the executor's first plan starts, moves at least one non-target object more than
   :data:`BLOCKED_DISPLACEMENT` = 5 mm. That is the definition of *blocked*: it is checked by
   physics, not by geometry.

A layout that fails a placement or a check is redrawn (from the same generator, so the whole
process stays a function of the seed), up to :data:`ATTEMPTS` times; then a
:class:`~ocl.errors.SceneError` says why. No two footprints come closer than the difficulty's
``gap`` (and never closer than :data:`MIN_GAP`), none comes within :data:`ROBOT_CLEARANCE` of
the gripper's start footprint, and every footprint lies :data:`EDGE` inside the shelf.

Difficulty (``objects`` counts the objects besides the target; sizes, kinds and yaws are
drawn the same way at every level):

========  ========  ==========  ========  ====================
level     objects   gap (m)     blockers  share near the target
========  ========  ==========  ========  ====================
easy      5         0.04        1         0
medium    8         0.02        1-2       0.3
hard      11        0.008       2-3       0.5
========  ========  ==========  ========  ====================

The same ``(seed, objects, difficulty, base)`` always gives an equal :class:`Scene` (with
the same MuJoCo version: the checks are physics, and a layout on the edge of a check could
go the other way in another version; experiments therefore keep their scene files), named
``gen-<difficulty>-<seed:04d>`` (with ``-k<objects>`` appended when ``objects`` is not the
level's default). Values are rounded to 0.1 mm / 1e-4 rad so that files stay readable and
``save`` then ``load`` gives back an equal scene.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ocl.errors import SceneError
from ocl.planning.uncertainty import robot_footprint_objects
from ocl.scene import Box, Cylinder, Pose2D, Scene, SceneObject, footprints_overlap, load


@dataclass(frozen=True)
class Difficulty:
    """How crowded a generated scene is: default clutter count (besides the target), the
    minimum clearance ``gap`` (m) between footprints, the inclusive range of blockers on the
    straight line, and the share of the other clutter drawn near the target."""

    name: str
    objects: int
    gap: float
    blockers: tuple[int, int]
    near_target: float


DIFFICULTIES: dict[str, Difficulty] = {
    "easy": Difficulty("easy", 5, 0.04, (1, 1), 0.0),
    "medium": Difficulty("medium", 8, 0.02, (1, 2), 0.3),
    "hard": Difficulty("hard", 11, 0.008, (2, 3), 0.5),
}

MIN_GAP = 0.005
"""m: the closest two generated footprints ever come (a few mm, so nothing starts in contact)."""
ROBOT_CLEARANCE = 0.02
"""m: clearance between any object and the gripper's start footprint."""
EDGE = 0.01
"""m: how far inside the shelf's edges (and walls) every footprint stays."""
BLOCKER_LATERAL = 0.05
"""m: most sideways offset of a blocker's centre from the line G -> target; the palm is
0.14 m wide, so it sweeps through every blocker."""
NEAR_TARGET = 0.15
"""m: radius of the disc around the target where "near target" clutter is drawn."""
REST_TOLERANCE = 0.003
"""m: most an object may move while the scene settles (it must rest where it was put)."""
BLOCKED_DISPLACEMENT = 0.005
"""m: a non-target object moved more than this by the straight reach makes it "blocked"."""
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
TARGET_COLOR = (0.1, 0.75, 0.2, 1.0)


@dataclass(frozen=True)
class GeneratedScene:
    """A generated scene with its check results: the blockers as placed, each non-target
    object's largest displacement (m) during the straight reach, and the layouts drawn."""

    scene: Scene
    blockers: tuple[str, ...]
    displacements: dict[str, float]
    attempts: int

    def summary(self) -> str:
        moved = {k: v for k, v in self.displacements.items() if v > BLOCKED_DISPLACEMENT}
        t = self.scene.object(self.scene.target)
        pushed = ", ".join(f"{k} {1000 * v:.0f} mm" for k, v in
                           sorted(moved.items(), key=lambda kv: -kv[1]))
        return (f"scene {self.scene.name!r}: {len(self.scene.objects)} objects, target "
                f"{t.name!r} at ({t.pose.x:.3f}, {t.pose.y:.3f}); straight reach blocked "
                f"(pushes {pushed})")


def _r(v: float) -> float:
    return round(float(v), 4)


class _Layout:
    """Objects placed so far and the rules every new one must satisfy."""

    def __init__(self, base: Scene, gap: float) -> None:
        self.base = base
        self.gap = gap
        self.robot = robot_footprint_objects(base, np.array(base.robot.initial))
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
            o = SceneObject(make.name, make.shape, Pose2D(_r(x), _r(y), make.pose.yaw),
                            make.mass, make.friction, make.color)
            if self.fits(o):
                self.objects.append(o)
                return True
        return False


def _draw_shape(rng: np.random.Generator) -> tuple[str, Box | Cylinder, float]:
    if rng.uniform() < 0.5:
        hx, hy = rng.uniform(0.02, 0.04, size=2)
        return "box", Box((_r(hx), _r(hy), _r(rng.uniform(0.045, 0.065)))), \
            _r(rng.uniform(-math.pi / 2, math.pi / 2))
    return "cyl", Cylinder(_r(rng.uniform(0.025, 0.04)), _r(rng.uniform(0.045, 0.065))), 0.0


def _draw_layout(base: Scene, level: Difficulty, objects: int,
                 rng: np.random.Generator) -> tuple[list[SceneObject], list[str]] | None:
    """One layout (target first) and the blockers' names, or None if a placement failed."""
    sh = base.shelf
    u = base.uncertainty
    mass, friction = _r(sum(u.mass) / 2), _r(sum(u.friction) / 2)
    layout = _Layout(base, max(level.gap, MIN_GAP))
    target = SceneObject("target", Cylinder(_r(rng.uniform(0.025, 0.035)),
                                            _r(rng.uniform(0.05, 0.065))),
                         Pose2D(0, 0), mass, friction, TARGET_COLOR)
    ok = layout.try_place(target, lambda: (
        # 50-75% of the depth: behind the clutter, yet close enough that the Table I
        # horizon (N = 5 steps of 0.2 s at <= 0.5 m/s) leaves slack for pushing a blocker
        # aside; at 60-88% most straight reaches could not even arrive in time.
        rng.uniform(sh.x_min + 0.5 * sh.depth, sh.x_min + 0.75 * sh.depth),
        rng.uniform(sh.y_center - 0.2 * sh.width, sh.y_center + 0.2 * sh.width)))
    if not ok:
        return None
    tx, ty = layout.objects[0].pose.x, layout.objects[0].pose.y
    # The straight line starts at G of the start pose; blockers sit between the finger tips
    # and the target, so the palm sweeps through them on the way.
    g = base.robot.gripper
    x0, y0, yaw0 = base.robot.initial[:3]
    reach = g.palm_half_extents[0] + g.finger_length
    sx, sy = x0 + reach * math.cos(yaw0), y0 + reach * math.sin(yaw0)
    length = math.hypot(tx - sx, ty - sy)
    ux, uy = (tx - sx) / length, (ty - sy) / length
    if length <= 0.05:  # the target sits at the finger tips: no room for a blocker
        return None
    n_block = min(objects, int(rng.integers(level.blockers[0], level.blockers[1] + 1)))
    colors = rng.permutation(len(PALETTE))
    names: list[str] = []
    for i in range(objects):
        kind, shape, yaw = _draw_shape(rng)
        blocker = i < n_block
        name = f"{'blocker_' if blocker else ''}{kind}_{i + 1}"
        proto = SceneObject(name, shape, Pose2D(0, 0, yaw), mass, friction,
                            PALETTE[int(colors[i % len(PALETTE)])])
        if blocker:
            def draw(shape: Box | Cylinder = shape) -> tuple[float, float]:
                s = rng.uniform(min(shape.footprint_radius, length), length)
                lat = rng.uniform(-BLOCKER_LATERAL, BLOCKER_LATERAL)
                return sx + s * ux - lat * uy, sy + s * uy + lat * ux
        elif rng.uniform() < level.near_target:
            def draw() -> tuple[float, float]:  # type: ignore[misc]
                r, a = NEAR_TARGET * math.sqrt(rng.uniform()), rng.uniform(-math.pi, math.pi)
                return tx + r * math.cos(a), ty + r * math.sin(a)
        else:
            def draw() -> tuple[float, float]:  # type: ignore[misc]
                return rng.uniform(sh.x_min, sh.x_max), rng.uniform(sh.y_min, sh.y_max)
        if not layout.try_place(proto, draw):
            return None
        if blocker:
            names.append(name)
    return layout.objects, names


def straight_reach_displacements(scene: Scene, backend: str = "mujoco") -> dict[str, float]:
    """Each object's largest displacement (m) while the straight-line candidate is rolled
    out from the settled scene, as the executor's first plan starts; the target included."""
    from ocl.backend import create_backend
    from ocl.planning.planner import straight_candidate

    with create_backend(backend, scene, workers=1) as be:
        be.settle()
        obs = be.observe()
        start = obs.positions.copy()
        moved = np.zeros(len(scene.objects))
        for u in straight_candidate(scene, obs, scene.task.horizon):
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


def scene_name(seed: int, difficulty: str = "medium", objects: int | None = None) -> str:
    """``gen-<difficulty>-<seed:04d>``, plus ``-k<objects>`` for a non-default count."""
    default = DIFFICULTIES[difficulty].objects
    suffix = "" if objects is None or objects == default else f"-k{objects}"
    return f"gen-{difficulty}-{seed:04d}{suffix}"


def generate(seed: int, *, objects: int | None = None, difficulty: str = "medium",
             base: Scene | None = None) -> GeneratedScene:
    """Draw a blocked clutter scene from ``seed``; see the module docstring."""
    if difficulty not in DIFFICULTIES:
        raise SceneError(f"unknown difficulty {difficulty!r}; valid: "
                         f"{', '.join(DIFFICULTIES)}")
    level = DIFFICULTIES[difficulty]
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise SceneError(f"scene generator: seed must be an integer >= 0, got {seed!r}")
    n = level.objects if objects is None else objects
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 1 <= n <= MAX_OBJECTS:
        raise SceneError(f"scene generator: objects (besides the target) must be an integer "
                         f"in [1, {MAX_OBJECTS}], got {objects!r}")
    base = base if base is not None else load("default")
    if base.robot.type != "planar_gripper":
        raise SceneError(f"scene generator: the base scene's robot must be the planar "
                         f"gripper (its straight reach defines 'blocked'), got "
                         f"{base.robot.type!r}")
    name = scene_name(int(seed), difficulty, int(n))
    rng = np.random.default_rng(int(seed))
    reason = "no layout drawn"
    for attempt in range(1, ATTEMPTS + 1):
        drawn = _draw_layout(base, level, int(n), rng)
        if drawn is None:
            reason = f"{n} objects do not fit with a {level.gap:g} m gap"
            continue
        placed, blockers = drawn
        scene = Scene(name=name, robot=base.robot, shelf=base.shelf, objects=tuple(placed),
                      target="target", obstacles=base.obstacles,
                      # Per-object noise bounds name the base's objects, not these.
                      uncertainty=dataclasses.replace(base.uncertainty, per_object=()),
                      task=base.task, planner=base.planner, source=None)
        unsettled = {k: v for k, v in settle_displacements(scene).items()
                     if v > REST_TOLERANCE}
        if unsettled:
            reason = f"objects did not rest: {', '.join(sorted(unsettled))}"
            continue
        moved = straight_reach_displacements(scene)
        if max(v for k, v in moved.items() if k != scene.target) > BLOCKED_DISPLACEMENT:
            return GeneratedScene(scene, tuple(blockers),
                                  {k: v for k, v in moved.items() if k != scene.target},
                                  attempt)
        reason = "the straight reach moved no object more than 5 mm"
    raise SceneError(f"scene generator: no blocked {difficulty} scene with {n} objects from "
                     f"seed {seed} after {ATTEMPTS} layouts (last: {reason})")


def generate_scene(seed: int, *, objects: int | None = None, difficulty: str = "medium",
                   base: Scene | None = None) -> Scene:
    """The scene of :func:`generate`: random clutter, the target blocked, from ``seed``."""
    return generate(seed, objects=objects, difficulty=difficulty, base=base).scene
