"""What tasks among movable objects on a support surface share: the paper's running costs,
topple and drop events, the desired-state cost, and success (paper Sec. VI-B).

Running cost ``L_t = v_a c_a + v_c c_c + v_d c_d + v_y c_y`` for ``t = 0..N-1``, vectorised
over a batch of rollouts and time:

- acceleration ``c_a = ||u_t - u_{t-1}||²`` (``u_{-1}``: the robot's velocity at the start);
- static collision ``c_c = 1`` if the robot touched a static obstacle during step t;
- disturbance ``c_d = Σ_k ||p^k_{t+1} - p^k_t||²`` over the task's disturbed objects
  (:meth:`ClutterTask.disturbed_mask`), positions in m;
- toppling ``c_y`` = number of movable objects toppled *or dropped* at ``t+1`` (a dropped
  object is as much a failure as a toppled one, and β must exclude both); for the planner
  an object counts as toppled once tilted past ``topple_margin`` × the task's topple angle
  (1 in the paper; 0.5 by default, a margin for the execution world).

``J = v_f L_N + Σ_t L_t`` with the task's terminal cost ``L_N`` (:meth:`Task.goal_cost`, or
:meth:`ClutterTask.state_cost` toward a desired state). A blown-up rollout costs ``inf``.
An episode fails if the task's goal does not hold at its end, if an object toppled (past
the task's own angle) or dropped, if the robot hit a static obstacle, or if the simulation
blew up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ocl.fields import Field, param, ranged
from ocl.geometry import tilt
from ocl.params import TaskWeights
from ocl.scene import bounds
from ocl.scene.model import Shelf
from ocl.tasks.base import Costs, DesiredState, Task

if TYPE_CHECKING:
    from ocl.backend import Observation

CM = 100.0
"""Goal and desired-state costs are in cm² (and w_φ deg²): docs/design.md, "Units"."""


@dataclass(frozen=True)
class ClutterWeights(TaskWeights):
    """Weights of the running costs (``v_a, v_c, v_d, v_y``), of an angle in the goal and
    desired-state costs (``w_phi``, per deg² against cm²), of the terminal cost (``v_f``;
    Table I lists it without a value: with 1, a goal cost at the edge of the terminal set,
    ``alpha = 10``, uses a fifth of ``beta = 50``), and the planner's ``topple_margin``
    (an object counts as toppled once it tilts past this share of the task's
    ``topple_angle``: a safety margin for the execution world, 1 in the paper)."""

    v_a: float = param.number(0.001)
    v_c: float = param.number(200.0)
    v_d: float = param.number(1000.0)
    v_y: float = param.number(200.0)
    w_phi: float = param.number(0.019)
    v_f: float = param.number(1.0)
    topple_margin: float = param.number(0.5, fraction=True)


@dataclass(frozen=True)
class ClutterParams:
    """A clutter task's own scene fields besides what it manipulates: the goal set's level
    ``goal_alpha`` (in the task's goal-cost units), the tilt ``topple_angle`` (rad) past
    which an object counts as toppled, and ``drop_margin``, how far (m) past the surface's
    edge or below its top an object must be to count as dropped."""

    goal_alpha: float = 10.0
    topple_angle: float = math.radians(45.0)
    drop_margin: float = 0.02


CLUTTER_FIELDS = ("goal_alpha", "topple_angle", "drop_margin")


def parse_clutter_fields(d: dict[str, Any], f: Field) -> dict[str, float]:
    """The :class:`ClutterParams` fields present in a task section, validated."""
    parsers = {"goal_alpha": ranged(bounds.GOAL_ALPHA),
               "topple_angle": ranged(bounds.TOPPLE_ANGLE, "rad"),
               "drop_margin": ranged(bounds.DROP_MARGIN, "m")}
    return {k: parsers[k](d[k], f / k) for k in CLUTTER_FIELDS if k in d}


def dump_clutter_fields(params: ClutterParams) -> dict[str, float]:
    return {k: getattr(params, k) for k in CLUTTER_FIELDS}


# ---------------------------------------------------------------------------------- events


def toppled(quaternions: np.ndarray, movable: np.ndarray, angle: float) -> np.ndarray:
    """(..., K) bool: a movable object's up axis is tilted past ``angle`` (rad)."""
    return (tilt(quaternions) > angle) & movable


def dropped(positions: np.ndarray, shelf: Shelf, margin: float,
            movable: np.ndarray) -> np.ndarray:
    """(..., K) bool: a movable object fell off the support surface: its centre is more
    than ``margin`` past the surface's edge, or ``margin`` below its top."""
    p = np.asarray(positions, dtype=float)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    off = ((x < shelf.x_min - margin) | (x > shelf.x_max + margin)
           | (y < shelf.y_min - margin) | (y > shelf.y_max + margin)
           | (z < shelf.surface_z - margin))
    return off & movable


# ------------------------------------------------------------------------------------ task


class ClutterTask(Task):
    """A task among movable objects on the scene's support surface; subclasses give the
    goal cost, the candidates and the presentation (see the module docstring)."""

    Weights = ClutterWeights
    weights: ClutterWeights

    def __init__(self, scene: Any, weights: TaskWeights | None = None) -> None:
        super().__init__(scene, weights)
        self._movable = np.array(scene.movable_mask)

    def disturbed_mask(self) -> np.ndarray:
        """(K,) bool: the objects whose motion ``c_d`` charges (default: every movable)."""
        return self._movable

    def upset_objects(self, obs: Observation) -> np.ndarray:
        """(..., N, K) bool: object k tilted past ``topple_margin × topple_angle`` (the
        planner's margin below the task's own angle) or dropped at step t+1, for
        observations (..., N+1, ...)."""
        limit = self.weights.topple_margin * self.params.topple_angle
        tipped = (tilt(obs.quaternions[..., 1:, :, :]) > limit) & self._movable
        return tipped | dropped(obs.positions[..., 1:, :, :], self.scene.shelf,
                                self.params.drop_margin, self._movable)

    def upset(self, obs: Observation) -> np.ndarray:
        return np.any(self.upset_objects(obs), axis=(-1, -2))

    def evaluate(self, obs: Observation, static_contact: np.ndarray, blown_up: np.ndarray,
                 controls: np.ndarray, u_prev: np.ndarray,
                 desired: DesiredState | None = None) -> Costs:
        w = self.weights
        prev = np.concatenate([np.broadcast_to(u_prev, controls[:, :1].shape),
                               controls[:, :-1]], axis=1)
        c_a = np.sum((controls - prev) ** 2, axis=-1)
        c_c = static_contact.astype(float)
        step = np.diff(obs.positions[:, :, self.disturbed_mask()], axis=1)  # (B, N, K', 3)
        c_d = np.sum(step**2, axis=(-1, -2))
        c_y = self.upset_objects(obs).sum(axis=-1).astype(float)
        running = w.v_a * c_a + w.v_c * c_c + w.v_d * c_d + w.v_y * c_y
        final = obs[:, -1]
        terminal = (self.goal_cost(final) if desired is None
                    else self.state_cost(final, desired))
        cost = w.v_f * terminal + running.sum(axis=1)
        blown = np.asarray(blown_up, dtype=bool)
        terminal = np.where(blown, np.inf, terminal)
        cost = np.where(blown, np.inf, cost)
        return Costs(running, {"c_a": c_a, "c_c": c_c, "c_d": c_d, "c_y": c_y}, terminal,
                     cost)

    def state_cost(self, obs: Observation, desired: DesiredState) -> np.ndarray:
        """``||x^d - x||²``: the gripper point (cm²), the angle between the forward axes
        (w_φ deg²; for the planar gripper, its yaw) and every movable object's position
        (cm²) against the desired state, so that a state within α of ``x^d`` is as close as
        a goal within α. The desired gripper frame comes from the desired joints
        (:meth:`ocl.robots.base.RobotModel.frame_from_joints`)."""
        model = self.robot
        ax = list(model.goal_axes)
        frame = model.gripper_frame(obs)
        want = model.frame_from_joints(np.asarray(desired.joints, dtype=float))
        dg = (frame.point[..., ax] - want.point[..., ax]) * CM
        a = frame.axis[..., ax]
        b = np.broadcast_to(want.axis[..., ax], a.shape)
        sin = np.linalg.norm(np.cross(a, b), axis=-1) if len(ax) == 3 else \
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
        dyaw = np.degrees(np.arctan2(np.abs(sin), np.einsum("...i,...i->...", a, b)))
        dp = (obs.positions[..., self._movable, :] - desired.positions[self._movable]) * CM
        return (np.einsum("...i,...i->...", dg, dg) + self.weights.w_phi * dyaw**2
                + np.einsum("...ki,...ki->...", dp, dp))

    def failures(self, trajectory: Observation, static_contact: bool,
                 blown_up: bool) -> tuple[str, ...]:
        out = []
        if not bool(self.in_goal(trajectory[-1])):
            out.append(self.goal_failure)
        if toppled(trajectory.quaternions, self._movable, self.params.topple_angle).any():
            out.append("object toppled")
        if dropped(trajectory.positions, self.scene.shelf, self.params.drop_margin,
                   self._movable).any():
            out.append("object dropped")
        if static_contact:
            out.append("robot hit a static obstacle")
        if blown_up:
            out.append("simulation blew up")
        return tuple(out)
