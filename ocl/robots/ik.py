"""Inverse kinematics of the gripper frame: damped least squares on an engine's Jacobians.

The engine computes the gripper frame and its Jacobians at given joint values
(:meth:`ocl.backend.PhysicsBackend.gripper_kinematics`: MuJoCo's ``mj_jacSite``, PyBullet's
``calculateJacobian``); this loop only combines them, the classic damped-least-squares step

    dq = Jᵀ (J Jᵀ + λ² I)⁻¹ e,   e = [p* − p ;  w_r · ½ Σ_i R[:, i] × R*[:, i]],

clipped to the joint limits, until the position error is below ``tol`` and the orientation
error below ``rot_tol``. Damping keeps the step bounded near singularities; ``w_r`` (m per
rad) weighs orientation against position.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ocl.backend import GripperKinematics


@dataclass(frozen=True)
class IKResult:
    """joints: (n,) the solution; position_error (m) and rotation_error (rad) it leaves;
    iterations used; converged: both errors within tolerance."""

    joints: np.ndarray
    position_error: float
    rotation_error: float
    iterations: int
    converged: bool


def rotation_error(rotation: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """(3,) small-angle orientation error that takes ``rotation`` to ``desired`` (both
    (3, 3), axes as columns): ``½ Σ_i R[:, i] × R*[:, i]``; its norm is sin of the angle."""
    return 0.5 * np.cross(rotation.T, desired.T).sum(axis=0)


def solve(kinematics: Callable[[np.ndarray], GripperKinematics], q0: np.ndarray,
          point: np.ndarray, rotation: np.ndarray, lower: np.ndarray, upper: np.ndarray, *,
          iterations: int = 200, damping: float = 0.05, rotation_weight: float = 0.2,
          tol: float = 1e-4, rot_tol: float = 1e-3, max_step: float = 0.2) -> IKResult:
    """Joint values (n,) that put the gripper frame at ``point`` (3,) with axes
    ``rotation`` (3, 3), starting from ``q0`` (n,) within ``[lower, upper]`` (n,).

    Never raises for an unreachable goal: the result says how close it got.
    """
    q = np.clip(np.asarray(q0, dtype=float), lower, upper)
    goal_r = np.asarray(rotation, dtype=float)
    pos_err = rot_err = np.inf
    for it in range(1, iterations + 1):
        k = kinematics(q)
        e_p = np.asarray(point, dtype=float) - k.point
        e_r = rotation_error(k.rotation, goal_r)
        pos_err, rot_err = float(np.linalg.norm(e_p)), float(np.linalg.norm(e_r))
        if pos_err < tol and rot_err < rot_tol:
            return IKResult(q, pos_err, rot_err, it - 1, True)
        jac = np.vstack([k.jac_point, rotation_weight * k.jac_rotation])  # (6, n)
        e = np.concatenate([e_p, rotation_weight * e_r])
        dq = jac.T @ np.linalg.solve(jac @ jac.T + damping**2 * np.eye(6), e)
        step = np.max(np.abs(dq))
        if step > max_step:  # a bounded step keeps the linearisation honest far away
            dq *= max_step / step
        q = np.clip(q + dq, lower, upper)
    k = kinematics(q)
    pos_err = float(np.linalg.norm(np.asarray(point) - k.point))
    rot_err = float(np.linalg.norm(rotation_error(k.rotation, goal_r)))
    return IKResult(q, pos_err, rot_err, iterations, pos_err < tol and rot_err < rot_tol)
