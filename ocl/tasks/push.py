"""Pushing an object into a goal region (``task: {type: push, object: NAME, region: ...}``).

Push one object on the shelf into a disc-shaped goal region on the surface, through clutter,
without toppling or dropping anything or hitting a static obstacle; with ``region.yaw`` the
object must also end turned to that heading, within ``yaw_tolerance``.

- Goal cost ``L_N = alpha · max((d / r)², (Δψ / ψ_tol)²)``: ``d`` the distance (x-y) of the
  object's centre from the region's centre, ``r`` the region's radius, ``Δψ`` the object's
  heading error (a box is the same box turned half a turn, so modulo π; a cylinder has no
  heading to push to). ``L_N <= alpha`` is then exactly "inside the region, turned right":
  the planner's goal set and the execution world's success are one test. ``alpha`` is the
  task's ``goal_alpha`` (10 by default, as for reaching: the search's goal margin 0.5 then
  asks for ``d <= 0.71 r``).
- Running costs, events, success: :mod:`ocl.tasks.clutter`, except that the disturbance
  ``c_d`` leaves the pushed object out (it is meant to move).
- Candidates (through the robot's kinematics,
  :meth:`~ocl.robots.base.RobotModel.waypoint_candidate`): the gripper goes to a staging
  pose behind the object on the line from the region through it, then pushes it along that
  line until the object's centre reaches the region's; and the same without the staging
  pose. The planner adds its detours around the first.
- Generated scenes (:func:`generate`, ``ocl scene generate --task push``): the object, a
  region of 3-4 cm radius 0.18-0.28 m from it, blockers on the straight push's path and
  clutter, kept only if the straight push (the first candidate), rolled out in MuJoCo from
  the settled state, fails in the nominal model (obstructed: the object misses the region,
  or something topples or drops) or in one of four randomised worlds (open-loop pushing
  drifts).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ocl.backend import Observation, WorldParams, draw_world_params
from ocl.engines import create_backend
from ocl.fields import Field, mapping, number, string, vector
from ocl.geometry import yaw_of
from ocl.scene import Box, Cylinder, Pose2D, Scene, SceneObject, bounds
from ocl.scene.model import TaskSpec
from ocl.tasks import layout
from ocl.tasks.base import Marker, TaskType
from ocl.tasks.clutter import (
    CLUTTER_FIELDS,
    ClutterParams,
    ClutterTask,
    ClutterWeights,
    dump_clutter_fields,
    parse_clutter_fields,
)

if TYPE_CHECKING:
    from ocl.backend import PhysicsBackend

STAGING = 0.1
"""m from the object's edge back to G at the staging pose (room to turn the gripper)."""
REGION_COLOR = (0.1, 0.75, 0.2, 1.0)


@dataclass(frozen=True)
class PushWeights(ClutterWeights):
    """The push task's weights: the clutter task's."""

    task = "push"


@dataclass(frozen=True)
class Region:
    """A disc on the support surface: ``center`` (x, y) m, ``radius`` m, and optionally the
    heading ``yaw`` (rad) the object must end at, within ``yaw_tolerance`` (rad)."""

    center: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.04
    yaw: float | None = None
    yaw_tolerance: float = math.radians(20.0)


@dataclass(frozen=True)
class PushParams(ClutterParams):
    """The push task's scene fields: the ``object`` to push and its goal ``region``, and
    the clutter fields."""

    object: str = ""
    region: Region = dataclasses.field(default_factory=Region)


class PushTask(ClutterTask):
    """Push an object into a goal region through clutter; see the module docstring."""

    type = "push"
    Weights = PushWeights
    params: PushParams
    goal_failure = "object not in the goal region"
    n_candidates = 2

    def __init__(self, scene: Scene, weights: Any = None) -> None:
        super().__init__(scene, weights)
        self.object = self.params.object
        self.index = scene.index(self.object)
        self.region = self.params.region
        self._center = np.array(self.region.center, dtype=float)
        shape = scene.objects[self.index].shape
        self._period = math.pi if isinstance(shape, Box) else 2 * math.pi
        self._others = self._movable.copy()
        self._others[self.index] = False

    @property
    def goal_description(self) -> str:
        return "goal region"

    def disturbed_mask(self) -> np.ndarray:
        return self._others

    def goal_cost(self, obs: Observation) -> np.ndarray:
        """``alpha · max((d / r)², (Δψ / ψ_tol)²)`` of observations (...,)."""
        p = obs.positions[..., self.index, :2]
        d2 = np.sum((p - self._center) ** 2, axis=-1) / self.region.radius**2
        if self.region.yaw is not None:
            yaw = yaw_of(obs.quaternions[..., self.index, :])
            half = self._period / 2
            err = np.mod(yaw - self.region.yaw + half, self._period) - half
            d2 = np.maximum(d2, (err / self.region.yaw_tolerance) ** 2)
        return self.alpha * d2

    def _push_line(self, obs: Observation) -> tuple[np.ndarray, np.ndarray, float]:
        """The object's observed centre (3,), the unit push direction (3,) from it toward the
        region's centre, and the push's length (m)."""
        p = np.asarray(obs.positions[self.index], dtype=float)
        goal = np.array([*self._center, p[2]])
        delta = goal - p
        length = float(np.linalg.norm(delta[:2]))
        direction = delta / length if length > 1e-9 else np.array([1.0, 0.0, 0.0])
        return p, direction, length

    def candidates(self, backend: PhysicsBackend, obs: Observation,
                   horizon: int) -> np.ndarray:
        p, d, _ = self._push_line(obs)
        r = self.scene.objects[self.index].shape.footprint_radius
        # G a little behind the object's centre, then a little ahead of the region's: the
        # object rides between the fingers, against the palm, onto the region's centre.
        contact = p - 0.5 * r * d
        end = np.array([*self._center, p[2]]) + 0.5 * r * d
        staging = p - (r + STAGING) * d
        staged = self.robot.waypoint_candidate(
            backend, obs, [(staging, d), (contact, d), (end, d)], horizon)
        direct = self.robot.waypoint_candidate(backend, obs, [(contact, d), (end, d)], horizon)
        return np.stack([staged, direct])

    def key_objects(self) -> tuple[str, ...]:
        return (self.object,)

    def markers(self) -> list[Marker]:
        x, y = self.region.center
        return [Marker("disc", (x, y, self.scene.shelf.surface_z), self.region.radius,
                       REGION_COLOR, "goal region")]

    def describe(self) -> str:
        x, y = self.region.center
        yaw = "" if self.region.yaw is None else \
            f", heading {self.region.yaw:.2f} ± {self.region.yaw_tolerance:.2f} rad"
        return (f"push: {self.object!r} into the region at ({x:.3f}, {y:.3f}), radius "
                f"{self.region.radius:g} m{yaw}")


# ----------------------------------------------------------------------------- scene fields

FIELDS = ("object", "region", *CLUTTER_FIELDS)
REGION_RADIUS: bounds.Range = (0.005, 1.0)
"""m: the range of a goal region's radius (at most half the shelf's size, checked too)."""


def _parse_params(d: dict[str, Any], f: Field, scene: Scene) -> PushParams:
    mapping(d, f, FIELDS)
    for key in ("object", "region"):
        if key not in d:
            raise (f / key).fail("missing required field of a push task")
    name = string(d["object"], f / "object")
    names = scene.object_names
    if name not in names:
        raise (f / "object").fail(f"the name of an object ({', '.join(names)})", name)
    obj = scene.object(name)
    if not obj.movable:
        raise (f / "object").fail(f"a movable object ({name!r} is fixed)")
    fr = f / "region"
    r = mapping(d["region"], fr, ("center", "radius", "yaw", "yaw_tolerance"),
                required=("center", "radius"))
    cx, cy = vector(r["center"], fr / "center", 2, within=bounds.POSITION, unit="m")
    sh = scene.shelf
    if not (sh.x_min <= cx <= sh.x_max and sh.y_min <= cy <= sh.y_max):
        raise (fr / "center").fail(f"a point on the shelf surface (x in [{sh.x_min}, "
                                   f"{sh.x_max}], y in [{sh.y_min}, {sh.y_max}])", [cx, cy])
    radius = number(r["radius"], fr / "radius", within=(REGION_RADIUS[0], min(
        REGION_RADIUS[1], max(sh.depth, sh.width) / 2)), unit="m")
    past = {"back": cx + radius - sh.x_max, "left": cy + radius - sh.y_max,
            "right": sh.y_min - (cy - radius)}
    crossed = [(w, past[w]) for w in sh.walls if past.get(w, 0.0) > 1e-9]
    if crossed:
        shown = " and ".join(f"the {w} wall by {1000 * d:.3g} mm" for w, d in crossed)
        raise fr.fail(f"a disc inside the shelf's walls: centred at ({cx:g}, {cy:g}) with "
                      f"radius {radius:g} m it reaches past {shown}; move its center or "
                      f"shrink its radius")
    if r.get("yaw") is None and r.get("yaw_tolerance") is not None:
        raise (fr / "yaw_tolerance").fail("given without region.yaw, the heading it "
                                          "bounds: give region.yaw too, or leave "
                                          "yaw_tolerance out")
    yaw = None
    if r.get("yaw") is not None:
        if isinstance(obj.shape, Cylinder):
            raise (fr / "yaw").fail(f"no heading: {name!r} is a cylinder, which has none to "
                                    f"push to")
        yaw = number(r["yaw"], fr / "yaw", within=bounds.ANGLE, unit="rad")
    tolerance = number(r.get("yaw_tolerance", Region().yaw_tolerance), fr / "yaw_tolerance",
                       within=(1e-3, math.pi), unit="rad")
    return PushParams(object=name, region=Region((cx, cy), radius, yaw, tolerance),
                      **parse_clutter_fields(d, f))


def _dump_params(params: PushParams) -> dict[str, Any]:
    reg = params.region
    region: dict[str, Any] = {"center": list(reg.center), "radius": reg.radius}
    if reg.yaw is not None:
        region.update(yaw=reg.yaw, yaw_tolerance=reg.yaw_tolerance)
    return {"object": params.object, "region": region, **dump_clutter_fields(params)}


# -------------------------------------------------------------------------------- scenes

BASE = "push_default"
"""The shipped scene whose shelf, robot, bounds, timing and planner section generated push
scenes keep."""
REGION_DISTANCE = (0.18, 0.28)
"""m: how far the region's centre is drawn from the object's."""
REGION_RADIUS_DRAWN = (0.03, 0.04)
"""m: the radius of a generated region."""
WALL_CLEARANCE = 0.06
"""m between a generated region's edge and the shelf's edges (the fingers reach past the
pushed object)."""
DRIFT_WORLDS = 4
"""Randomised worlds the straight push is rolled out in for the drift check."""


def scene_name(seed: int, difficulty: str = "medium", objects: int | None = None) -> str:
    """``gen-push-<difficulty>-<seed:04d>``, plus ``-k<objects>`` for a non-default count."""
    default = layout.DIFFICULTIES[difficulty].objects
    suffix = "" if objects is None or objects == default else f"-k{objects}"
    return f"gen-push-{difficulty}-{seed:04d}{suffix}"


def _draw(base: Scene, level: layout.Difficulty, objects: int, rng: np.random.Generator
          ) -> tuple[list[SceneObject], list[str], Region] | None:
    """One layout (the pushed object first), its blockers and the region, or None."""
    sh = base.shelf
    u = base.uncertainty
    r = layout.rounded
    mass, friction = r(sum(u.mass) / 2), r(sum(u.friction) / 2)
    place = layout.Layout(base, max(level.gap, layout.MIN_GAP))
    if rng.uniform() < 0.5:
        shape: Box | Cylinder = Cylinder(r(rng.uniform(0.025, 0.035)), r(rng.uniform(0.045, 0.06)))
    else:
        hx = r(rng.uniform(0.02, 0.03))
        shape = Box((hx, hx, r(rng.uniform(0.045, 0.06))))
    pushed = SceneObject("object", shape, Pose2D(0, 0), mass, friction, layout.GOAL_COLOR)
    ok = place.try_place(pushed, lambda: (
        rng.uniform(sh.x_min + 0.3 * sh.depth, sh.x_min + 0.6 * sh.depth),
        rng.uniform(sh.y_center - 0.25 * sh.width, sh.y_center + 0.25 * sh.width)))
    if not ok:
        return None
    ox, oy = place.objects[0].pose.x, place.objects[0].pose.y
    radius = r(rng.uniform(*REGION_RADIUS_DRAWN))
    # The fingers reach past the pushed object: keep the region that far from the walls.
    margin = radius + layout.EDGE + WALL_CLEARANCE
    for _ in range(layout.PLACEMENT_TRIES):
        dist, angle = rng.uniform(*REGION_DISTANCE), rng.uniform(-math.pi, math.pi)
        cx, cy = r(ox + dist * math.cos(angle)), r(oy + dist * math.sin(angle))
        # Inside the shelf, and pushed away from the open front: the staging pose behind
        # the object must be reachable, so the push heads deeper into the shelf or sideways.
        if (sh.x_min + margin <= cx <= sh.x_max - margin and
                sh.y_min + margin <= cy <= sh.y_max - margin and cx >= ox - 0.02):
            break
    else:
        return None
    region = Region((cx, cy), radius)
    # The region is kept free while the clutter is placed: a stand-in disc occupies it.
    keep_out = SceneObject("region", Cylinder(radius, 0.001), Pose2D(cx, cy))
    place.objects.append(keep_out)
    names = layout.place_clutter(place, level, objects, rng, (ox, oy), (cx, cy), (cx, cy))
    place.objects.remove(keep_out)
    if names is None:
        return None
    return place.objects, names, region


def _straight_push_checks(scene: Scene, rng: np.random.Generator
                          ) -> tuple[tuple[str, ...], int, dict[str, float]]:
    """The straight push rolled out in MuJoCo from the settled scene: why it fails in the
    nominal model (no reason: it succeeds), in how many of :data:`DRIFT_WORLDS` randomised
    worlds it fails, and every other object's largest displacement (m)."""
    task = PushTask(scene)
    nominal, moved = _straight_push(scene, WorldParams.nominal(scene), task)
    misses = sum(bool(_straight_push(scene, w, task)[0])
                 for w in draw_world_params(scene, rng, DRIFT_WORLDS))
    return nominal, misses, {k: v for k, v in moved.items() if k != task.object}


def _straight_push(scene: Scene, world: WorldParams, task: PushTask
                   ) -> tuple[tuple[str, ...], dict[str, float]]:
    """The straight push in ``world``: its failures and each object's displacement (m)."""
    with create_backend("mujoco", scene, world, workers=1) as be:
        be.settle()
        obs = be.observe()
        traj, contact = [obs], False
        for u in task.candidates(be, obs, scene.task.horizon)[0]:
            contact |= be.step(u).static_contact
            traj.append(be.observe())
        stacked = Observation.stack(traj)
        moved = np.linalg.norm(stacked.positions - obs.positions, axis=-1).max(axis=0)
        return (task.failures(stacked, contact, False),
                dict(zip(scene.object_names, map(float, moved), strict=True)))


def generate(seed: int, *, base: Scene, objects: int | None = None,
             difficulty: str = "medium") -> layout.GeneratedScene:
    """Draw a push scene from ``seed`` on ``base``'s shelf (:func:`ocl.catalog.generate`
    gives the shipped ``push_default``, with another robot when one is asked for); see the
    module docstring."""
    level, n = layout.check_request(seed, objects, difficulty)
    name = scene_name(int(seed), difficulty, n)
    rng = np.random.default_rng(int(seed))
    own = base.task.params if base.task.type == "push" else PushParams()

    def draw() -> tuple[Scene, list[str]] | str:
        drawn = _draw(base, level, n, rng)
        if drawn is None:
            return f"{n} objects and a region do not fit with a {level.gap:g} m gap"
        placed, blockers, region = drawn
        params = dataclasses.replace(own, object="object", region=region)
        task = TaskSpec("push", base.task.timestep, base.task.dt, base.task.horizon, params)
        return Scene(name=name, robot=base.robot, shelf=base.shelf, objects=tuple(placed),
                     task=task, obstacles=base.obstacles,
                     uncertainty=dataclasses.replace(base.uncertainty, per_object=()),
                     planner=base.planner, source=None), blockers

    def check(scene: Scene) -> tuple[str | None, dict[str, float], str]:
        failed, misses, moved = _straight_push_checks(scene, rng)
        if not failed and misses == 0:
            return None, moved, ("the straight push succeeds in the nominal model and every "
                                 "randomised world")
        why = (f"fails ({'; '.join(failed)})" if failed else
               f"drifts (fails in {misses} of {DRIFT_WORLDS} randomised worlds)")
        return f"straight push {why}", moved, ""

    return layout.first_passing(draw, check, refusal=f"push scene generator: no {difficulty} "
                                f"scene with {n} objects from seed {seed}")


TASK_TYPE = TaskType(
    name="push", description="push an object into a goal region on the surface through "
                             "clutter",
    fields=FIELDS, parse_params=_parse_params, dump_params=_dump_params, task=PushTask,
    generate=generate, base=BASE, scene_name=scene_name, subject="object")
