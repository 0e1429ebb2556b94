"""Where a plan's or an episode's time goes: a cProfile run, its time in buckets.

    python tools/profile_plan.py plan --backend mujoco --method rol [--scene default]
    python tools/profile_plan.py episode --backend pybullet --method cc --scene gen:hard:3

Everything runs in this process with one worker (PyBullet's rollouts then run here too, as
in an experiment's episode), so that every function is seen. Each function's own time
(cProfile's ``tottime``) goes to one bucket by where it lives:

- ``engine``: the engines' own code (``mujoco``'s rollout and stepping, ``pybullet``'s
  calls);
- ``wrappers``: OCL's adapters around them (``backends/``: batching, state packing,
  observations), but the state loads;
- ``state loads``: building a state from an observation and PyBullet's world rebuilds
  (``set_from_observation``, ``state_from_observation(s)``, ``set_state``, ``_build``);
- ``metrics``: the divergence metrics and the world combination (``ocl/planning/metrics``,
  ``risk``);
- ``task costs``: the task's costs and events (``ocl/tasks``);
- ``planner``: the search, the planner's bookkeeping, the executor (``ocl/planning``,
  ``ocl/execution``);
- ``numpy, python``: everything else (numpy's own functions, the interpreter).

A scene is a shipped name, a file, or ``gen:LEVEL:SEED`` (a generated reaching scene).
Prints one JSON object: wall time, physics steps and steps/s, and seconds and shares per
bucket.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import sys
import time
from typing import Any

BUCKETS = ("engine", "wrappers", "state loads", "metrics", "task costs", "planner",
           "numpy, python")
STATE_LOADS = ("set_from_observation", "state_from_observation", "states_from_observations",
               "set_state", "_build", "restore", "full_state_of")


def bucket(path: str, name: str) -> str:
    if "site-packages/mujoco" in path or path.startswith("~") and "mujoco" in name:
        return "engine"
    if "pybullet" in name and path.startswith("~"):
        return "engine"
    if "/backends/" in path or "/ocl/backends/" in path:
        return "state loads" if name in STATE_LOADS else "wrappers"
    if path.endswith("ocl/backend.py"):
        return "state loads" if name in STATE_LOADS else "wrappers"
    if "/ocl/planning/metrics.py" in path or "/ocl/planning/risk.py" in path:
        return "metrics"
    if "/ocl/tasks/" in path:
        return "task costs"
    if "/ocl/" in path:
        return "planner"
    return "numpy, python"


def _scene(spec: str) -> Any:
    from ocl.catalog import generate_scene, load

    if spec.startswith("gen:"):
        _, level, seed = spec.split(":")
        return generate_scene(int(seed), difficulty=level)
    return load(spec)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=["plan", "episode"])
    ap.add_argument("--backend", default="mujoco")
    ap.add_argument("--method", default="rol")
    ap.add_argument("--scene", default="default")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    args = ap.parse_args()
    from ocl.config import resolve_config
    from ocl.engines import create_backend, default_exec_backend
    from ocl.execution.executor import run_episode
    from ocl.execution.methods import method
    from ocl.planning.planner import Planner

    scene = _scene(args.scene)
    cfg = resolve_config(scene.planner_overrides(), None, args.set, task=scene.task.type,
                         seed=args.seed)
    profile = cProfile.Profile()
    if args.what == "plan":
        with create_backend(args.backend, scene, workers=1) as be:
            be.settle()
            obs = be.observe()
            kind = method(args.method).planner
            Planner(be, cfg.replace(i_max=1), kind).plan(obs)  # warm-up: models, caches
            t = time.perf_counter()
            profile.enable()
            plan = Planner(be, cfg, kind).plan(obs)
            profile.disable()
            wall = time.perf_counter() - t
        steps = plan.physics_steps
        extra: dict[str, Any] = {"iterations": len(plan.iterations)}
    else:
        t = time.perf_counter()
        profile.enable()
        report = run_episode(scene, args.method, plan_backend=args.backend,
                             exec_backend=default_exec_backend(args.backend), seed=args.seed,
                             config=cfg, workers=1)
        profile.disable()
        wall = time.perf_counter() - t
        steps = 0
        extra = {"actions": report.actions, "planning_s": round(report.planning_time, 2),
                 "replanning_s": round(report.replanning_time, 2),
                 "replanning_per_action_s": round(report.replanning_time
                                                  / max(report.actions, 1), 3),
                 "success": report.success}
    stats = pstats.Stats(profile)
    seconds = dict.fromkeys(BUCKETS, 0.0)
    for (path, _, name), (_, _, tottime, _, _) in stats.stats.items():  # type: ignore[attr-defined]
        seconds[bucket(path, name)] += tottime
    total = sum(seconds.values())
    out = {"what": args.what, "backend": args.backend, "method": args.method,
           "scene": scene.name, "wall_s": round(wall, 3), **extra}
    if steps:
        out.update(physics_steps=steps, steps_per_s=round(steps / wall))
    out["seconds"] = {k: round(v, 3) for k, v in seconds.items()}
    out["share"] = {k: round(v / total, 3) for k, v in seconds.items()}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
