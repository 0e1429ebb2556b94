"""Every method on one scene over several seeds: success, planning / execution time and
open-loop fraction per method, as a Markdown table plus JSON (not a test).

    python tools/eval_methods.py --scene default --seeds 5 --plan-backend mujoco
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from ocl import catalog as scenes
from ocl.bench import peak_memory_mib
from ocl.execution.executor import run_episode
from ocl.methods import METHODS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scene", default="default")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--plan-backend", default="mujoco")
    ap.add_argument("--exec-backend", default=None)
    ap.add_argument("--methods", default=",".join(METHODS))
    args = ap.parse_args()
    scene = scenes.load(args.scene)
    rows = {}
    t_all = time.perf_counter()
    for method in args.methods.split(","):
        reports = []
        for seed in range(args.seeds):
            t = time.perf_counter()
            r = run_episode(scene, method, plan_backend=args.plan_backend,
                            exec_backend=args.exec_backend, seed=seed)
            reports.append((r, time.perf_counter() - t))
        ok = [r.success for r, _ in reports]
        rows[method] = {
            "episodes": len(reports), "successes": int(sum(ok)),
            "success_rate": float(np.mean(ok)),
            "planning_time_s": float(np.mean([r.planning_time for r, _ in reports])),
            "execution_time_s": float(np.mean([r.execution_time for r, _ in reports])),
            "open_loop_fraction": float(np.mean([r.open_loop_fraction for r, _ in reports])),
            "episode_wall_s": float(np.mean([w for _, w in reports])),
            "failures": sorted({f for r, _ in reports for f in r.failures}),
            "E_e": [None if math.isnan(r.E_e) else round(r.E_e, 3) for r, _ in reports],
        }
    print("| method | success | planning time (s) | execution time (s) | open-loop | "
          "episode wall (s) |")
    print("|---|---|---|---|---|---|")
    for m, r in rows.items():
        print(f"| {m.upper()} | {r['successes']}/{r['episodes']} | {r['planning_time_s']:.2f} | "
              f"{r['execution_time_s']:.2f} | {100 * r['open_loop_fraction']:.0f}% | "
              f"{r['episode_wall_s']:.2f} |")
    print(json.dumps({"scene": args.scene, "plan_backend": args.plan_backend,
                      "exec_backend": args.exec_backend, "seeds": args.seeds,
                      "methods": rows, "total_wall_s": round(time.perf_counter() - t_all, 1),
                      "peak_memory_mib": round(peak_memory_mib(), 1)}, indent=1))


if __name__ == "__main__":
    main()
