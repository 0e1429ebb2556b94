"""Reaching in clutter (``task: {type: reach, target: NAME}``): the paper's task.

Bring the gripper point G to the *pre-grasp pose* of a target object — G on the target's
centre, the gripper facing it — through clutter, without toppling or dropping anything or
hitting a static obstacle (paper Sec. VI-B, VII).

- Goal cost ``c_g = ||r_GO||² + w_φ φ²`` with ``r_GO`` in **cm** and ``φ`` in **degrees**
  (then ``alpha = 10`` means "within about 3 cm and 15°"; ``docs/design.md``, "Units").
  ``r_GO`` is measured in the robot's :attr:`~ocl.robots.base.RobotModel.goal_axes` (x-y for
  the planar gripper, which moves in a plane, x-y-z for an arm); ``φ`` is the angle between
  the forward axis and the direction from the palm point (behind G) to O: measured from G
  itself it would be undefined exactly at the goal, where G reaches O.
- Running costs, events and success: :mod:`ocl.tasks.clutter` (the goal failure is
  "target not in the pre-grasp region").
- First candidate: the robot's approach to the target's centre
  (:meth:`~ocl.robots.base.RobotModel.approach_candidate`; the planner adds its detours).
- Search penalty ``v_p`` (the default search, ``docs/design.md``): each non-target object
  whose centre lies between the palm and G at the plan's end adds up to 1 (falling to 0 at
  the robot's :attr:`~ocl.robots.base.RobotModel.grasp_half_width`) — the paper's failure
  mode, "a different object in its grippers". ``J`` and feasibility stay the paper's.
- Generated scenes (:func:`generate`, ``ocl scene generate``): the paper's "target placed
  behind other objects": a green target cylinder at 50-75% of the shelf's depth, *blockers*
  on the straight line from the finger tips to it, the rest of the clutter anywhere (a
  difficulty-given share near the target), and a scene is kept only if the straight reach
  (:func:`straight_reach_displacements`), rolled out in MuJoCo from the settled state,
  moves a non-target object more than 5 mm: *blocked* is checked by physics, not geometry.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ocl.fields import Field, mapping, param, string
from ocl.robots import robot_model
from ocl.scene import Cylinder, Pose2D, Scene, SceneObject
from ocl.scene.model import TaskSpec
from ocl.tasks import layout
from ocl.tasks.base import Marker, TaskType
from ocl.tasks.clutter import (
    CLUTTER_FIELDS,
    CM,
    ClutterParams,
    ClutterTask,
    ClutterWeights,
    dump_clutter_fields,
    parse_clutter_fields,
)

if TYPE_CHECKING:
    from ocl.backend import Observation, PhysicsBackend


@dataclass(frozen=True)
class ReachWeights(ClutterWeights):
    """The reach task's weights: the clutter task's, and ``v_p``, the search penalty on
    objects in the pre-grasp region (module docstring)."""

    task = "reach"
    v_p: float = param.number(20.0)


@dataclass(frozen=True)
class ReachParams(ClutterParams):
    """The reach task's scene fields: the ``target`` object, and the clutter fields."""

    target: str = ""


class ReachTask(ClutterTask):
    """Reach the pre-grasp pose of the target through clutter; see the module docstring."""

    type = "reach"
    Weights = ReachWeights
    weights: ReachWeights
    params: ReachParams
    goal_failure = "target not in the pre-grasp region"

    def __init__(self, scene: Scene, weights: Any = None) -> None:
        super().__init__(scene, weights)
        self.target = self.params.target
        self.target_index = scene.index(self.target)

    @property
    def goal_description(self) -> str:
        return "pre-grasp region"

    def goal_cost(self, obs: Observation) -> np.ndarray:
        """``c_g`` (cm² + w_φ deg²) of observations (...,) toward the target's centre."""
        model = self.robot
        frame = model.gripper_frame(obs)
        ax = list(model.goal_axes)
        o = obs.positions[..., self.target_index, :]
        r = (o[..., ax] - frame.point[..., ax]) * CM
        from_palm = o[..., ax] - frame.palm[..., ax]
        norm = np.linalg.norm(from_palm, axis=-1)
        cos = np.einsum("...i,...i->...", frame.axis[..., ax], from_palm) / \
            np.maximum(norm, 1e-12)
        phi = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
        return np.einsum("...i,...i->...", r, r) + self.weights.w_phi * phi**2

    def intrusion(self, obs: Observation) -> np.ndarray:
        """How far non-target movable objects sit inside the pre-grasp region, the space
        between the palm point and G where the target belongs (observations (...,)): per
        object ``max(0, 1 - l / w)`` if its centre projects onto the palm→G segment, ``l``
        its distance from the segment and ``w`` the robot's grasp half width; summed."""
        model = self.robot
        ax = list(model.goal_axes)
        frame = model.gripper_frame(obs)
        palm, g = frame.palm[..., ax], frame.point[..., ax]
        seg = g - palm
        length = np.linalg.norm(seg, axis=-1, keepdims=True)
        axis = seg / np.maximum(length, 1e-12)
        others = np.array(self.scene.movable_mask)
        others[self.target_index] = False
        p = obs.positions[..., others, :][..., ax] - palm[..., None, :]
        s = np.einsum("...ki,...i->...k", p, axis)
        lateral = np.linalg.norm(p - s[..., None] * axis[..., None, :], axis=-1)
        inside = (s >= 0) & (s <= length)
        depth = np.clip(1.0 - lateral / model.grasp_half_width, 0.0, 1.0)
        return np.sum(np.where(inside, depth, 0.0), axis=-1)

    def search_penalty(self, final: Observation) -> np.ndarray | None:
        if self.weights.v_p > 0:
            return self.weights.v_p * self.intrusion(final)
        return None

    def candidates(self, backend: PhysicsBackend, obs: Observation,
                   horizon: int) -> np.ndarray:
        point = np.asarray(obs.positions[self.target_index], dtype=float)
        return self.robot.approach_candidate(backend, obs, point, horizon)[None]

    def key_objects(self) -> tuple[str, ...]:
        return (self.target,)

    def markers(self) -> list[Marker]:
        t = self.scene.objects[self.target_index]
        return [Marker("ring", (t.pose.x, t.pose.y, self.scene.resting_z(t)),
                       t.shape.footprint_radius + 0.012, (0.1, 0.6, 0.2, 1.0),
                       f"target {self.target!r}")]

    def describe(self) -> str:
        return f"reach: target {self.target!r} (pre-grasp region: goal cost <= {self.alpha:g})"


# ----------------------------------------------------------------------------- scene fields


def _parse_params(d: dict[str, Any], f: Field, scene: Scene) -> ReachParams:
    mapping(d, f, (*FIELDS,))
    if "target" not in d:
        raise (f / "target").fail("missing required field (the object to reach)")
    target = string(d["target"], f / "target")
    names = scene.object_names
    if target not in names:
        raise (f / "target").fail(f"the name of an object ({', '.join(names)})", target)
    return ReachParams(target=target, **parse_clutter_fields(d, f))


def _dump_params(params: ReachParams) -> dict[str, Any]:
    return {"target": params.target, **dump_clutter_fields(params)}


FIELDS = ("target", *CLUTTER_FIELDS)


# -------------------------------------------------------------------------------- scenes


def straight_reach_displacements(scene: Scene, backend: str = "mujoco") -> dict[str, float]:
    """Each object's largest displacement (m) while the straight reach (the robot's approach
    to the target's centre) is rolled out from the settled scene, as the executor's first
    plan starts; the target included."""
    task = ReachTask(scene)

    def straight(be: Any, obs: Any) -> np.ndarray:
        return task.candidates(be, obs, scene.task.horizon)[0]

    return layout.rollout_displacements(scene, straight, backend)


def scene_name(seed: int, difficulty: str = "medium", objects: int | None = None) -> str:
    """``gen-<difficulty>-<seed:04d>``, plus ``-k<objects>`` for a non-default count."""
    default = layout.DIFFICULTIES[difficulty].objects
    suffix = "" if objects is None or objects == default else f"-k{objects}"
    return f"gen-{difficulty}-{seed:04d}{suffix}"


def _draw(base: Scene, level: layout.Difficulty, objects: int,
          rng: np.random.Generator) -> tuple[list[SceneObject], list[str]] | None:
    """One layout (target first) and the blockers' names, or None if a placement failed."""
    sh = base.shelf
    u = base.uncertainty
    mass, friction = layout.rounded(sum(u.mass) / 2), layout.rounded(sum(u.friction) / 2)
    place = layout.Layout(base, max(level.gap, layout.MIN_GAP))
    r = layout.rounded
    target = SceneObject("target", Cylinder(r(rng.uniform(0.025, 0.035)),
                                            r(rng.uniform(0.05, 0.065))),
                         Pose2D(0, 0), mass, friction, layout.GOAL_COLOR)
    ok = place.try_place(target, lambda: (
        # 50-75% of the depth: behind the clutter, yet close enough that the Table I
        # horizon (N = 5 steps of 0.2 s at <= 0.5 m/s) leaves slack for pushing a blocker
        # aside; at 60-88% most straight reaches could not even arrive in time.
        rng.uniform(sh.x_min + 0.5 * sh.depth, sh.x_min + 0.75 * sh.depth),
        rng.uniform(sh.y_center - 0.2 * sh.width, sh.y_center + 0.2 * sh.width)))
    if not ok:
        return None
    tx, ty = place.objects[0].pose.x, place.objects[0].pose.y
    # The straight line starts at the robot's front (the planar gripper's finger tips, an
    # arm's G) at its start; blockers sit between it and the target, in its way.
    start = robot_model(base).reach_start()
    names = layout.place_clutter(place, level, objects, rng, start, (tx, ty), (tx, ty))
    if names is None:
        return None
    return place.objects, names


def generate(seed: int, *, base: Scene, objects: int | None = None,
             difficulty: str = "medium") -> layout.GeneratedScene:
    """Draw a blocked reaching scene from ``seed`` on ``base``'s shelf (its shelf, robot,
    uncertainty bounds, task timing and planner section are kept; only the objects are new;
    :func:`ocl.catalog.generate` gives the shipped ``default`` scene, with another robot
    when one is asked for); see the module docstring."""
    level, n = layout.check_request(seed, objects, difficulty)
    name = scene_name(int(seed), difficulty, n)
    rng = np.random.default_rng(int(seed))
    own = base.task.params if base.task.type == "reach" else ReachParams()

    def draw() -> tuple[Scene, list[str]] | str:
        drawn = _draw(base, level, n, rng)
        if drawn is None:
            return f"{n} objects do not fit with a {level.gap:g} m gap"
        placed, blockers = drawn
        task = TaskSpec("reach", base.task.timestep, base.task.dt, base.task.horizon,
                        dataclasses.replace(own, target="target"))
        return Scene(name=name, robot=base.robot, shelf=base.shelf, objects=tuple(placed),
                     task=task, obstacles=base.obstacles,
                     # Per-object noise bounds name the base's objects, not these.
                     uncertainty=dataclasses.replace(base.uncertainty, per_object=()),
                     planner=base.planner, source=None), blockers

    def check(scene: Scene) -> tuple[str | None, dict[str, float], str]:
        moved = {k: v for k, v in straight_reach_displacements(scene).items() if k != "target"}
        if max(moved.values()) <= layout.BLOCKED_DISPLACEMENT:
            return None, moved, "the straight reach moved no object more than 5 mm"
        pushed = ", ".join(f"{k} {1000 * v:.0f} mm" for k, v in
                           sorted(moved.items(), key=lambda kv: -kv[1])
                           if v > layout.BLOCKED_DISPLACEMENT)
        return f"straight reach blocked (pushes {pushed})", moved, ""

    return layout.first_passing(draw, check, refusal=f"scene generator: no blocked "
                                f"{difficulty} scene with {n} objects from seed {seed}")


TASK_TYPE = TaskType(
    name="reach", description="reach the pre-grasp pose of a target object through clutter "
                              "(the paper's task)",
    fields=FIELDS, parse_params=_parse_params, dump_params=_dump_params, task=ReachTask,
    generate=generate, base="default", scene_name=scene_name, top_level=("target",),
    subject="target")
