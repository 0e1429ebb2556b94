"""Benchmark the experiment runner: episodes per hour and peak memory, 1 vs 2 workers.

A benchmark, not a test: it prints JSON and asserts nothing. Each worker count runs the same
small experiment (default: 4 generated medium scenes × the 5 methods × 1 seed, the default
planner config — Table I —, planned in MuJoCo and executed in PyBullet) in a fresh child
process, so that one run's peak memory cannot leak into the other's. Throughput is counted
from the moment the scenes are ready to the last stored episode; peak memory is the largest
sum, over the run, of VmHWM of the child and its live worker processes
(:func:`ocl.bench.peak_memory_mib`), sampled every 0.2 s. Targets (issue 6): 2 workers at
least 1.7x the throughput of 1, peak memory under 3 GiB. The machine's load average before
and after is printed too: other work on the machine disturbs the ratio.

Run: ``python tools/bench_experiment.py [--scenes 4] [--workers 1,2] [--set i_max=4 ...]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any


def child(args: argparse.Namespace) -> dict[str, Any]:
    """Run one experiment with ``args.workers`` workers; return its numbers."""
    from ocl.bench import peak_memory_mib
    from ocl.config import resolve_config
    from ocl.experiment.runner import run_experiment
    from ocl.experiment.store import ResultStore

    config = resolve_config({}, None, args.set) if args.set else None
    peak = [0.0]
    stop = threading.Event()

    def sample() -> None:
        while not stop.wait(0.2):
            peak[0] = max(peak[0], peak_memory_mib())

    first: list[float] = []

    def on_tick(tick: Any) -> None:
        if not first:  # the first tick comes once the scenes are ready, before any episode
            first.append(time.perf_counter())

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    result = run_experiment(
        args.out, scenes=args.scenes, methods=args.methods.split(","), seeds=1,
        plan_backend=args.plan_backend, exec_backend=args.exec_backend, workers=args.workers,
        config=config, progress=on_tick)
    end = time.perf_counter()
    stop.set()
    sampler.join()
    peak[0] = max(peak[0], peak_memory_mib())
    wall = end - first[0]
    with ResultStore(result.store) as store:
        busy = sum(r.finished_at - r.started_at for r in store.rows())
    # busy / (wall x workers) < 1 means idle workers (a long last episode) or start-up cost;
    # busy itself growing with workers means the episodes contend for the machine.
    return {"workers": args.workers, "episodes": result.ran, "errors": result.errors,
            "wall_s": round(wall, 2), "episodes_per_hour": round(3600 * result.ran / wall, 1),
            "episode_seconds_sum": round(busy, 2),
            "worker_utilisation": round(busy / (wall * args.workers), 3),
            "peak_memory_mib": round(peak[0], 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=4)
    parser.add_argument("--methods", default="ol,rol,cp,cc,ocl")
    parser.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    parser.add_argument("--plan-backend", default="mujoco")
    parser.add_argument("--exec-backend", default="pybullet")
    parser.add_argument("--set", action="append", metavar="NAME=VALUE",
                        help="planner parameter override (default: Table I values)")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--out", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        args.workers = int(args.workers)
        print(json.dumps(child(args)))
        return

    load_before = os.getloadavg()
    runs = {}
    with tempfile.TemporaryDirectory(prefix="ocl-bench-") as tmp:
        for n in (int(w) for w in args.workers.split(",")):
            cmd = [sys.executable, __file__, "--child", "--workers", str(n),
                   "--out", str(Path(tmp) / f"w{n}"), "--scenes", str(args.scenes),
                   "--methods", args.methods, "--plan-backend", args.plan_backend,
                   "--exec-backend", args.exec_backend]
            for s in args.set or []:
                cmd += ["--set", s]
            done = subprocess.run(cmd, capture_output=True, text=True, check=True)
            runs[str(n)] = json.loads(done.stdout.strip().splitlines()[-1])
    result: dict[str, Any] = {
        "benchmark": "experiment", "scenes": args.scenes, "methods": args.methods.split(","),
        "episodes": args.scenes * len(args.methods.split(",")),
        "backends": f"{args.plan_backend}->{args.exec_backend}",
        "planner_config": "Table I defaults" if not args.set else args.set,
        "cpu_count": os.cpu_count(), "machine": platform.machine(),
        "python": platform.python_version(),
        "load_average_before": [round(x, 2) for x in load_before],
        "load_average_after": [round(x, 2) for x in os.getloadavg()], "runs": runs}
    if "1" in runs and "2" in runs:
        speedup = runs["2"]["episodes_per_hour"] / runs["1"]["episodes_per_hour"]
        result["speedup_2_over_1"] = round(speedup, 3)
        result["targets"] = {
            "speedup_at_least_1.7": speedup >= 1.7,
            "peak_memory_under_3_gib": max(r["peak_memory_mib"] for r in runs.values()) < 3072}
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
