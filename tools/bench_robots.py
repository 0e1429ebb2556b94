"""Benchmark (not a test): the Panda's ``panda_shelf`` against the planar gripper's
``default`` scene, in each engine, in one run; prints JSON.

For every (scene, engine):

- ``physics``: :func:`ocl.bench.bench_backend` — raw physics steps/s of a single-core
  stepping loop and of one batched rollout call (84 rollouts over 5 worlds) on all cores;
- ``robust_sto``: one RobustSTO call from the settled scene with the scene's own planner
  parameters, its stop rule off (``threshold`` ~0) so that it runs exactly ``--iterations``
  sampling iterations: wall time of the call, mean seconds per sampling iteration (one
  batch of rollouts and its scoring), rollouts per iteration, physics steps and the
  planner's effective steps/s.

Usage: ``python tools/bench_robots.py [--iterations 3] [--repeats 1] [--backends mujoco
pybullet] [--scenes default panda_shelf]``. Timings depend on the machine and its load
(±15% on a quiet 2-core machine); tests never assert them.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from typing import Any

from ocl.bench import bench_backend
from ocl.catalog import load
from ocl.config import resolve_config
from ocl.engines import available_backends, backend_class, create_backend
from ocl.planning.planner import Planner


def bench_robust_sto(name: str, scene_name: str, iterations: int) -> dict[str, Any]:
    """One RobustSTO call of ``iterations`` sampling iterations (after a warm-up call)."""
    scene = load(scene_name)
    config = resolve_config(scene.planner_overrides(), scene_source=scene_name).replace(
        i_max=iterations, threshold=1e-9, seed=0)
    with create_backend(name, scene) as be:
        be.settle()
        obs = be.observe()
        Planner(be, config.replace(i_max=0), "robust").plan(obs)  # pools, models, workers
        t = time.perf_counter()
        plan = Planner(be, config, "robust").plan(obs)
        wall = time.perf_counter() - t
    rows = max(s.rollouts for s in plan.iterations)
    sampling = [s.wall_time for s in plan.iterations[1:]]  # iteration 0: the candidate only
    return {"wall_s": round(wall, 3), "iterations": len(sampling),
            "s_per_iteration": round(float(sum(sampling) / len(sampling)), 3),
            "rollouts_per_iteration": rows,
            "control_steps": scene.task.horizon, "physics_steps": plan.physics_steps,
            "effective_steps_per_s": round(plan.physics_steps / wall)}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--backends", nargs="+", default=None)
    ap.add_argument("--scenes", nargs="+", default=["default", "panda_shelf"])
    args = ap.parse_args(argv)
    names = args.backends or available_backends()
    out: dict[str, Any] = {"benchmark": "robots", "cpu_count": os.cpu_count(),
                           "machine": platform.machine(), "python": platform.python_version(),
                           "engines": {n: backend_class(n).engine_version() for n in names},
                           "scenes": {}}
    for scene_name in args.scenes:
        scene = load(scene_name)
        row: dict[str, Any] = {"robot": scene.robot.type, "joints": scene.robot.n_joints,
                               "objects": len(scene.objects), "horizon": scene.task.horizon,
                               "substeps": scene.task.substeps, "backends": {}}
        for name in names:
            physics = bench_backend(name, scene_name, args.repeats)
            row["backends"][name] = {
                "physics": {k: physics[k] for k in (
                    "single_core_steps_per_s", "batched_steps_per_s", "batched_over_single")},
                "robust_sto": bench_robust_sto(name, scene_name, args.iterations)}
        out["scenes"][scene_name] = row
    for name in names:  # the arm's cost relative to the planar gripper's, per engine
        if {"default", "panda_shelf"} <= set(out["scenes"]):
            d, p = (out["scenes"][s]["backends"][name] for s in ("default", "panda_shelf"))
            out.setdefault("panda_over_default", {})[name] = {
                "single_core_steps_per_s": round(p["physics"]["single_core_steps_per_s"]
                                                 / d["physics"]["single_core_steps_per_s"], 3),
                "robust_sto_s_per_iteration": round(p["robust_sto"]["s_per_iteration"]
                                                    / d["robust_sto"]["s_per_iteration"], 3)}
    print(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
