"""The first batch of a search: the task's candidates and their detours.

A search starts from the task's own candidates (:meth:`ocl.tasks.base.Task.candidates`,
through the robot's kinematics) and, with ``detours > 0``, variants of the first that swing
out and back along each joint (``docs/design.md``, "Search"); a warm-started re-plan (MPC)
starts from the warm start alone.
"""

from __future__ import annotations

import numpy as np


def detour_count(horizon: int, joints: int, levels: int) -> int:
    """How many detours :func:`detour_candidates` makes: ``2 m levels`` (none for a
    horizon of one step, which has no room to swing out and back)."""
    return 0 if levels <= 0 or horizon < 2 else 2 * joints * levels


def detour_candidates(initial: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                      levels: int, scale: float) -> np.ndarray:
    """Variants of ``initial`` (N, m) that swing out and back along each joint: for every
    joint ``j``, sign ``±`` and level ``l = 1..levels``, add ``± l/levels · scale · b_j``
    times a one-period sine over the horizon (out in the first half, back in the second, so
    the joint ends where the initial candidate ends, up to clipping). For the planar
    gripper the y joint gives left and right detours around a blocker, the yaw joint
    swinging approaches. ``(2 m levels, N, m)``, clipped to ``[lower, upper]``."""
    n, m = initial.shape
    if detour_count(n, m, levels) == 0:
        return np.zeros((0, n, m))
    bound = np.maximum(upper, -lower)
    wave = np.sin(2 * np.pi * (np.arange(n) + 0.5) / n)  # sums to zero over the horizon
    out = []
    for j in range(m):
        for level in range(1, levels + 1):
            for sign in (1.0, -1.0):
                u = initial.copy()
                u[:, j] += sign * level / levels * scale * bound[j] * wave
                out.append(u)
    return np.clip(np.stack(out), lower, upper)
