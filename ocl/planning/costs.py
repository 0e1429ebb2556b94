"""Costs of reaching in clutter (paper Sec. VI-B), vectorised over a batch of rollouts.

Running cost ``L_t = v_a c_a + v_c c_c + v_d c_d + v_y c_y`` for ``t = 0..N-1``:

- acceleration ``c_a = ||u_t - u_{t-1}||²`` (``u_{-1}``: the robot's velocity at the start);
- static collision ``c_c = 1`` if the robot touched a static obstacle during step t;
- disturbance ``c_d = Σ_k ||p^k_{t+1} - p^k_t||²`` over movable objects, positions in m;
- toppling ``c_y`` = number of movable objects toppled *or dropped* at ``t+1`` (a dropped
  object is as much a failure as a toppled one, and β must exclude both); for the planner
  an object counts as toppled once tilted past ``topple_margin`` × the task's topple angle
  (1 in the paper; 0.5 by default, a margin for the execution world).

Terminal cost ``L_N``: the goal cost ``c_g = ||r_GO||² + w_φ φ²`` with ``r_GO`` in **cm**
and ``φ`` in **degrees** (then Table I's α = 10 means "within about 3 cm and 15°"; see
``docs/design.md``, "Units"),
or, when a desired terminal state ``x^d`` is given, ``||x^d - x||²`` in the same units (see
:func:`desired_state_cost`). G, the forward axis and the palm point come from the robot
model (:meth:`ocl.robots.base.RobotModel.gripper_frame`), and ``r_GO`` is measured in its
:attr:`~ocl.robots.base.RobotModel.goal_axes`: x-y for the planar gripper, which moves in a
plane, x-y-z for an arm. ``φ`` is the angle between the gripper's forward axis and the
direction from the palm point (the palm centre / hand origin, behind G) to O: measured from
G itself it would be undefined exactly at the goal, where G reaches O.

``J = v_f L_N + Σ_t L_t``; ``J_R = v_e (E^r_e)² + v_m (E^r_m)² + v_j J``. A blown-up
rollout costs ``inf`` and is infeasible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocl.backend import Observation
from ocl.config import PlannerConfig
from ocl.planning.events import dropped, tilt
from ocl.robots import robot_model
from ocl.scene import Scene

CM = 100.0


@dataclass(frozen=True, eq=False)
class DesiredState:
    """A desired terminal state ``x^d``: robot joints (n_q,) and object positions (K, 3)."""

    joints: np.ndarray
    positions: np.ndarray

    @classmethod
    def of(cls, obs: Observation) -> DesiredState:
        return cls(np.array(obs.joints, dtype=float), np.array(obs.positions, dtype=float))


@dataclass(frozen=True, eq=False)
class Costs:
    """Cost terms of a batch of ``B`` nominal rollouts.

    running: (B, N) ``L_t``; terms: dict of (B, N) ``c_a, c_c, c_d, c_y`` (unweighted);
    terminal: (B,) ``L_N``; total: (B,) ``J``.
    """

    running: np.ndarray
    terms: dict[str, np.ndarray]
    terminal: np.ndarray
    total: np.ndarray


def goal_cost(scene: Scene, obs: Observation, config: PlannerConfig,
              target: np.ndarray | None = None) -> np.ndarray:
    """``c_g`` (cm² + w_φ deg²) of observations (...,) toward the target object's centre
    (or a given ``target`` position (..., 3))."""
    model = robot_model(scene)
    frame = model.gripper_frame(obs)
    ax = list(model.goal_axes)
    o = obs.positions[..., scene.target_index, :] if target is None else np.asarray(target)
    r = (o[..., ax] - frame.point[..., ax]) * CM
    from_palm = o[..., ax] - frame.palm[..., ax]
    norm = np.linalg.norm(from_palm, axis=-1)
    cos = np.einsum("...i,...i->...", frame.axis[..., ax], from_palm) / np.maximum(norm, 1e-12)
    phi = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return np.einsum("...i,...i->...", r, r) + config.w_phi * phi**2


def desired_state_cost(scene: Scene, obs: Observation, desired: DesiredState,
                       config: PlannerConfig) -> np.ndarray:
    """``||x^d - x||²``: the gripper point (cm²), the angle between the forward axes
    (w_φ deg²; for the planar gripper, its yaw) and every movable object's position (cm²)
    against the desired state. Same units as :func:`goal_cost`, so a state within α of
    ``x^d`` is as close as a goal within α of the target. The desired gripper frame comes
    from the desired joints (:meth:`ocl.robots.base.RobotModel.frame_from_joints`)."""
    model = robot_model(scene)
    ax = list(model.goal_axes)
    frame = model.gripper_frame(obs)
    want = model.frame_from_joints(np.asarray(desired.joints, dtype=float))
    dg = (frame.point[..., ax] - want.point[..., ax]) * CM
    a, b = frame.axis[..., ax], np.broadcast_to(want.axis[..., ax], frame.axis[..., ax].shape)
    sin = np.linalg.norm(np.cross(a, b), axis=-1) if len(ax) == 3 else \
        a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    dyaw = np.degrees(np.arctan2(np.abs(sin), np.einsum("...i,...i->...", a, b)))
    movable = np.array(scene.movable_mask)
    dp = (obs.positions[..., movable, :] - desired.positions[movable]) * CM
    return (np.einsum("...i,...i->...", dg, dg) + config.w_phi * dyaw**2
            + np.einsum("...ki,...ki->...", dp, dp))


def evaluate(scene: Scene, obs: Observation, static_contact: np.ndarray,
             blown_up: np.ndarray, controls: np.ndarray, u_prev: np.ndarray,
             config: PlannerConfig, desired: DesiredState | None = None) -> Costs:
    """Every cost term of ``B`` nominal rollouts.

    obs: arrays (B, N+1, ...); static_contact: (B, N); blown_up: (B,); controls: (B, N, m);
    u_prev: (m,) the joint velocities before the first control.
    """
    prev = np.concatenate([np.broadcast_to(u_prev, controls[:, :1].shape), controls[:, :-1]],
                          axis=1)
    c_a = np.sum((controls - prev) ** 2, axis=-1)
    c_c = static_contact.astype(float)
    movable = np.array(scene.movable_mask)
    step = np.diff(obs.positions[:, :, movable], axis=1)  # (B, N, K', 3)
    c_d = np.sum(step**2, axis=(-1, -2))
    c_y = _upset_objects(scene, obs, config).sum(axis=-1).astype(float)
    running = config.v_a * c_a + config.v_c * c_c + config.v_d * c_d + config.v_y * c_y
    final = obs[:, -1]
    terminal = (goal_cost(scene, final, config) if desired is None
                else desired_state_cost(scene, final, desired, config))
    total = config.v_f * terminal + running.sum(axis=1)
    blown = np.asarray(blown_up, dtype=bool)
    terminal = np.where(blown, np.inf, terminal)
    total = np.where(blown, np.inf, total)
    return Costs(running, {"c_a": c_a, "c_c": c_c, "c_d": c_d, "c_y": c_y}, terminal, total)


def pregrasp_intrusion(scene: Scene, obs: Observation) -> np.ndarray:
    """How far non-target movable objects sit inside the gripper's pre-grasp region, the
    space between the palm point and G where the target belongs (observations (...,)).

    Per object: ``max(0, 1 - l / w)`` if its centre projects onto the palm→G segment, where
    ``l`` is its distance from the segment and ``w`` the robot's
    :attr:`~ocl.robots.RobotModel.pregrasp_half_width`; summed over objects (...,). The
    paper's main failure mode — "a different object in its grippers" — scores 1 or near it.
    """
    model = robot_model(scene)
    ax = list(model.goal_axes)
    frame = model.gripper_frame(obs)
    palm, g = frame.palm[..., ax], frame.point[..., ax]
    seg = g - palm
    length = np.linalg.norm(seg, axis=-1, keepdims=True)
    axis = seg / np.maximum(length, 1e-12)
    others = np.array(scene.movable_mask)
    others[scene.target_index] = False
    p = obs.positions[..., others, :][..., ax] - palm[..., None, :]
    s = np.einsum("...ki,...i->...k", p, axis)
    lateral = np.linalg.norm(p - s[..., None] * axis[..., None, :], axis=-1)
    inside = (s >= 0) & (s <= length)
    depth = np.clip(1.0 - lateral / model.pregrasp_half_width, 0.0, 1.0)
    return np.sum(np.where(inside, depth, 0.0), axis=-1)


def _upset_objects(scene: Scene, obs: Observation, config: PlannerConfig) -> np.ndarray:
    """(..., N, K) bool: movable object k tilted past ``topple_margin × topple_angle`` (the
    planner's safety margin below the task's own angle) or dropped at step t+1, for
    observations (..., N+1, ...)."""
    limit = config.topple_margin * scene.task.topple_angle
    tipped = (tilt(obs.quaternions[..., 1:, :, :]) > limit) & np.array(scene.movable_mask)
    return tipped | dropped(scene, obs.positions[..., 1:, :, :])


def upset(scene: Scene, obs: Observation, config: PlannerConfig) -> np.ndarray:
    """(...,) bool: some object is upset (see ``c_y``) at some step of a rollout."""
    return np.any(_upset_objects(scene, obs, config), axis=(-1, -2))


def robust_objective(j: np.ndarray, e_e: np.ndarray, e_m: np.ndarray,
                     config: PlannerConfig) -> np.ndarray:
    """``J_R = v_e (E^r_e)² + v_m (E^r_m)² + v_j J``."""
    return config.v_e * np.square(e_e) + config.v_m * np.square(e_m) + config.v_j * j


def feasible(costs: Costs, controls: np.ndarray, lower: np.ndarray, upper: np.ndarray,
             config: PlannerConfig) -> np.ndarray:
    """(B,) bool: ``L_N <= alpha``, ``J < beta`` and every control within ``[b_l, b_u]``."""
    in_bounds = np.all((controls >= lower - 1e-12) & (controls <= upper + 1e-12), axis=(1, 2))
    return (costs.terminal <= config.alpha) & (costs.total < config.beta) & in_bounds
