"""What the conformance modules share: values, tiny scenes, rollout helpers.

The suite's modules (:mod:`~ocl.conformance.engine`, :mod:`~ocl.conformance.mesh`,
:mod:`~ocl.conformance.robots`) import only this module of the suite, never each other;
:func:`ocl.conformance.check_backend` runs them all.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ocl.backend import Observation, PhysicsBackend, RolloutBatch, WorldParams, draw_world_params
from ocl.catalog import from_dict
from ocl.robots import DEFAULT
from ocl.scene import Scene

Factory = Callable[..., PhysicsBackend]
"""Builds the backend under test: ``make(scene, params=None, **constructor_kwargs)``."""
Check = Callable[[Factory], tuple[float, str]]
"""A measured check: ``(measured deviation, detail)``."""


@dataclass(frozen=True)
class Tolerance:
    value: float
    reason: str


@dataclass(frozen=True)
class CheckResult:
    name: str
    passed: bool
    measured: float
    tolerance: float
    detail: str


@dataclass(frozen=True)
class Report:
    backend: str
    results: tuple[CheckResult, ...] = field(default_factory=tuple)
    robot: str = DEFAULT

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.results)

    def __str__(self) -> str:
        lines = [f"conformance of backend {self.backend!r} ({self.robot}): "
                 f"{sum(r.passed for r in self.results)}/{len(self.results)} passed"]
        for r in self.results:
            mark = "ok  " if r.passed else "FAIL"
            lines.append(f"  {mark} {r.name:<26} measured {r.measured:.3g} "
                         f"(tolerance {r.tolerance:.3g}) {r.detail}")
        return "\n".join(lines)


def tiny_scene(objects: list[dict[str, Any]] | None = None, *,
               initial: tuple[float, ...] = (-0.12, 0.0, 0.0),
               **task: Any) -> Scene:
    """A small shelf (0.4 x 0.6 m, walls) for checks; ``objects`` as in a scene file."""
    objects = objects if objects is not None else [
        {"name": "box", "shape": "box", "half_extents": [0.03, 0.03, 0.04],
         "pose": [0.15, 0.0, 0.0], "mass": 0.6, "friction": 0.3}]
    return from_dict({
        "name": "conformance",
        "robot": {"initial": list(initial)},
        "static": {"shelf": {"x_min": 0.0, "depth": 0.4, "width": 0.6}},
        "objects": objects,
        "task": {"type": "reach", "target": objects[0]["name"], "timestep": 0.005, "dt": 0.2,
                 "horizon": 5, **task},
    }, source="<conformance scene>")



def roll(be: PhysicsBackend, controls: np.ndarray) -> list[Observation]:
    out = [be.observe()]
    for u in controls:
        be.step(u)
        out.append(be.observe())
    return out


def obs_diff(a: Observation, b: Observation) -> float:
    """Largest absolute difference over every field both carry (G and axis included)."""
    fa, fb = a.fields(), b.fields()
    return max(float(np.max(np.abs(fa[f] - fb[f]))) if fa[f].size else 0.0
               for f in fa if f in fb)


def replay_mid_push(be: PhysicsBackend) -> tuple[float, list[Observation]]:
    """Push for one step (contacts live), save the state, replay 3 steps from it twice:
    the largest difference between the replays, and the first replay."""
    be.step([0.4, 0.0, 0.0])
    s = be.get_state()
    u = np.array([[0.4, 0.05, 0.2]] * 3)
    be.set_state(s)
    first = roll(be, u)
    be.set_state(s)
    second = roll(be, u)
    return max(obs_diff(a, b) for a, b in zip(first, second, strict=True)), first


def batch_vs_sequential(be: PhysicsBackend, seed: int, b: int, lower: list[float],
                        upper: list[float], *, contacts: bool = True) -> float:
    """Largest difference between ``be``'s parallel rollout of ``b`` random control
    sequences over 3 worlds and the sequential reference; inf if their events differ."""
    rng = np.random.default_rng(seed)
    worlds = (WorldParams.nominal(be.scene), *draw_world_params(be.scene, rng, 2))
    s0 = be.get_state()
    controls = rng.uniform(lower, upper, size=(b, 3, len(lower)))
    batch = RolloutBatch(worlds, np.arange(b) % len(worlds), np.tile(s0, (b, 1)), controls)
    fast = be.rollout(batch)
    slow = PhysicsBackend._rollout(be, batch)
    same = np.array_equal(fast.blown_up, slow.blown_up) and (
        not contacts or np.array_equal(fast.static_contact, slow.static_contact))
    return obs_diff(fast.observations, slow.observations) if same else math.inf


def blow_up_check(be: PhysicsBackend) -> tuple[bool, str]:
    """Roll out a sane state and one with an absurd object velocity in one batch: only the
    second is marked blown up, and the first is reported untouched."""
    s0 = be.get_state()
    obs = be.observe()
    lin = obs.linear_velocities.copy()
    lin[0] = [1e6, 0, 0]
    bad = be.state_from_observation(obs.replace(linear_velocities=lin))
    batch = RolloutBatch((be.params,), np.zeros(2, dtype=int), np.stack([s0, bad]),
                         np.zeros((2, 2, be.scene.robot.n_joints)))
    res = be.rollout(batch)
    finite = bool(np.all(res.observations[0].is_finite()))
    return (bool(res.blown_up[1]) and not bool(res.blown_up[0]) and finite,
            f"blown_up {res.blown_up.tolist()}, sane rollout untouched: {finite}")


