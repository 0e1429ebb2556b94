"""State uncertainty: perturbed initial observations, noisy observations, resting heights.

Every function takes an explicit ``numpy.random.Generator``; the draw order is fixed, so
the same generator state gives the same perturbations.
"""

from __future__ import annotations

import math

import numpy as np

from ocl.backend import Observation, WorldParams
from ocl.geometry import tilt, turn_about_z, yaw_of
from ocl.robots import robot_model
from ocl.scene import Pose2D, Scene, SceneObject, footprints_overlap

REDRAWS = 20
"""Draws tried per object before it keeps its observed pose (every draw overlapped)."""
UPRIGHT = math.radians(5.0)
"""Objects tilted less than this count as upright (their resting height is recomputed)."""


def _placed(scene: Scene, k: int, pos: np.ndarray, quat: np.ndarray,
            scale: float = 1.0) -> SceneObject:
    o = scene.objects[k]
    return SceneObject(o.name, o.shape.scaled(scale),
                       Pose2D(float(pos[0]), float(pos[1]), float(yaw_of(quat))))


def robot_footprint_objects(scene: Scene, joints: np.ndarray) -> list[SceneObject]:
    """The robot's boxes at ``joints`` as footprints, for overlap checks (the robot model's
    :meth:`~ocl.robots.base.RobotModel.footprint`; for the planar gripper: palm and fingers)."""
    return robot_model(scene).footprint(np.asarray(joints, dtype=float))


def perturb(scene: Scene, obs: Observation, rng: np.random.Generator, n: int,
            *, position: float | None = None, yaw: float | None = None) -> list[Observation]:
    """``n`` copies of ``obs`` with every movable object moved within the state uncertainty.

    Each object's position moves uniformly within a disc of the scene's (per-object)
    position bound and its heading by a uniform angle within the yaw bound; velocities are
    zeroed (perturbed states are objects at rest). A draw whose footprint would overlap
    another object or the gripper is redrawn (up to :data:`REDRAWS` times, then the object
    keeps its observed pose), so no perturbed state starts in penetration. ``position`` and
    ``yaw`` override the scene's bounds for every object (observation noise uses this).
    """
    base = obs.at_rest()
    robot = robot_footprint_objects(scene, base.joints)
    out = []
    for _ in range(n):
        pos, quat = base.positions.copy(), base.quaternions.copy()
        for k, o in enumerate(scene.objects):
            if not o.movable:
                continue
            bound = scene.uncertainty.pose_noise(o.name)
            r_max = bound.position if position is None else position
            y_max = bound.yaw if yaw is None else yaw
            for _try in range(REDRAWS):
                r = r_max * math.sqrt(rng.uniform())
                a = rng.uniform(-math.pi, math.pi)
                dyaw = rng.uniform(-y_max, y_max) if y_max > 0 else 0.0
                p = pos[k].copy()
                p[:2] += (r * math.cos(a), r * math.sin(a))
                q = turn_about_z(quat[k], dyaw)
                me = _placed(scene, k, p, q)
                others = [_placed(scene, j, pos[j], quat[j])
                          for j in range(len(scene.objects)) if j != k]
                if not any(footprints_overlap(me, other) for other in others + robot):
                    pos[k], quat[k] = p, q
                    break
        out.append(base.replace(positions=pos, quaternions=quat))
    return out


def _upright_movable(scene: Scene, obs: Observation) -> list[tuple[int, SceneObject]]:
    """The movable objects standing upright in ``obs`` (index, object): the ones whose
    resting height a world's sizes decide."""
    upright = tilt(obs.quaternions) < UPRIGHT
    return [(k, o) for k, o in enumerate(scene.objects) if upright[k] and o.movable]


def rest_in_world(scene: Scene, obs: Observation, params: WorldParams) -> Observation:
    """``obs`` with each upright object's height set to rest on the surface in a world whose
    sizes are ``params.size_scale`` (an observation made at nominal sizes would otherwise
    sink a scaled-up object into the shelf or float a scaled-down one)."""
    pos = obs.positions.copy()
    for k, o in _upright_movable(scene, obs):
        pos[k, 2] = scene.resting_z(o, params.size_scale[k])
    return obs.replace(positions=pos)


def scaled_in_world(scene: Scene, obs: Observation, params: WorldParams) -> Observation:
    """``obs`` with each upright movable object raised (or lowered) by the change of its
    half-height in a world whose sizes are ``params.size_scale``, so that it rests on the
    surface as deep as it was observed to (the engine's own contact depth): in a world of
    nominal sizes, ``obs`` itself. The planner's rollouts start from these, so that a
    robust sample's nominal rollout is the STO scorer's rollout of the same controls
    (:func:`rest_in_world` instead puts every object exactly on the surface, for a world
    in another engine)."""
    pos = obs.positions.copy()
    for k, o in _upright_movable(scene, obs):
        pos[k, 2] += o.shape.half_height * (float(params.size_scale[k]) - 1.0)
    return obs.replace(positions=pos)
