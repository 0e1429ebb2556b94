"""Time the metric and graph core: ``segment_metrics`` and ``get_segments``.

A benchmark, not a test: it prints JSON and asserts nothing. The default sizes are the
planner's worst realistic case: horizon N = 50 (T+1 = 51 time points), N_c = 16 samples,
N_w = 16 randomised worlds plus the nominal model (17 worlds), d = 40 metric-state
components; and a robustness graph with N = 200. Each timing is the best of several runs.

Run: ``python tools/bench_metrics.py`` (with OCL installed, or ``PYTHONPATH=.``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable

import numpy as np

from ocl.planning.graph import get_segments
from ocl.planning.metrics import segment_metrics


def best_of(fn: Callable[[], object], repeats: int) -> float:
    """Best wall time of ``repeats`` calls, in milliseconds (after one warm-up call)."""
    fn()
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=int, default=50, help="N for segment_metrics")
    parser.add_argument("--samples", type=int, default=16, help="N_c")
    parser.add_argument("--worlds", type=int, default=16, help="N_w (plus the nominal model)")
    parser.add_argument("--dim", type=int, default=40, help="metric-state width d")
    parser.add_argument("--graph-n", type=int, default=200, help="N for get_segments")
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    rng = np.random.default_rng(args.seed)
    n_times, n_worlds = args.horizon + 1, args.worlds + 1
    worlds = [
        (rng.normal(size=(n_times, args.dim)), rng.normal(size=(args.samples, n_times, args.dim)))
        for _ in range(n_worlds)
    ]
    n_nodes = args.graph_n + 1
    # Segment ratios D(q) / D(p) of a slowly diverging random-walk profile: like real metrics
    # they telescope, and the lowest-cost path mixes robust and non-robust segments.
    profile = np.exp(np.cumsum(rng.normal(0.02, 0.15, size=n_nodes)))
    metrics = profile[None, :] / profile[:, None]
    segments = get_segments(metrics)

    result = {
        "segment_metrics": {
            "shape": {"T+1": n_times, "N_c": args.samples, "worlds": n_worlds, "d": args.dim},
            "expected_ms": best_of(lambda: segment_metrics(worlds), args.repeats),
            "maximal_ms": best_of(lambda: segment_metrics(worlds, kind="maximal"), args.repeats),
        },
        "get_segments": {
            "N": args.graph_n,
            "n_segments": len(segments),
            "ms": best_of(lambda: get_segments(metrics), args.repeats),
        },
        "repeats": args.repeats,
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "numpy": np.__version__,
        },
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
