"""Benchmarks (not tests): physics throughput and memory, printed as JSON by ``ocl bench``.

Numbers depend on the machine and its load (±15% on the 2-core reference machine); tests
never assert them. Each timing is the best of ``repeats`` runs after one warm-up.
"""

from __future__ import annotations

import math
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ocl.backend import RolloutBatch, WorldParams, draw_world_params
from ocl.catalog import load
from ocl.config import PlannerConfig
from ocl.engines import available_backends, backend_class, create_backend
from ocl.errors import ConfigError
from ocl.methods import PlannerKind
from ocl.planning.planner import Planner, PlanResult

BATCH = 84
"""Rollouts per batch: one RobustSTO iteration at Table I values, S (1 + N_c (N_w + 1))."""
WORLDS = 5
"""Worlds per batch: the nominal model and N_w = 4 randomised ones."""


def _rss_kib(pid: int, field: str) -> int:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
    except (OSError, ValueError):
        pass
    return 0


def _descendants(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            tasks = list(Path(f"/proc/{p}/task").iterdir())
        except OSError:
            continue
        for t in tasks:
            try:
                kids = [int(k) for k in (t / "children").read_text().split()]
            except (OSError, ValueError):
                kids = []
            out.extend(kids)
            todo.extend(kids)
    return out


def peak_memory_mib() -> float:
    """Peak resident memory (VmHWM) of this process plus its live descendants, in MiB.

    Call it before shutting worker processes down: a dead worker's peak is gone. Falls back
    to ``resource.getrusage`` where ``/proc`` is unavailable.
    """
    pid = os.getpid()
    total = _rss_kib(pid, "VmHWM")
    if total == 0:
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    total += sum(_rss_kib(c, "VmHWM") for c in _descendants(pid))
    return total / 1024


def _best(fn: Any, repeats: int) -> float:
    fn()  # warm-up: worker start, model compilation, thread pool
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def bench_backend(name: str, scene_name: str = "default", repeats: int = 3) -> dict[str, Any]:
    """Physics steps/s of a single-core stepping loop and of one batched rollout call (and
    of that call with bodies at rest asleep, where the engine can)."""
    scene = load(scene_name)
    rng = np.random.default_rng(0)
    worlds = (WorldParams.nominal(scene), *draw_world_params(scene, rng, WORLDS - 1))
    n, sub = scene.task.horizon, scene.task.substeps
    lo, hi = np.array(scene.robot.velocity_lower), np.array(scene.robot.velocity_upper)
    controls = rng.uniform(0.2 * lo, 0.8 * hi, size=(BATCH, n, len(lo)))

    with create_backend(name, scene, workers=1) as single:
        s0 = single.get_state()

        def loop() -> None:
            for i in range(4):
                single.set_state(s0)
                for u in controls[i]:
                    single.step(u)

        t_single = _best(loop, repeats)
        steps_single = 4 * n * sub

    with create_backend(name, scene, workers=1) as one:
        s0 = one.get_state()
        batch = RolloutBatch(worlds, np.arange(BATCH) % WORLDS, np.tile(s0, (BATCH, 1)),
                             controls)
        t_batch_one = _best(lambda: one.rollout(batch), repeats)

    with create_backend(name, scene) as batched:
        s0 = batched.get_state()
        batch = RolloutBatch(worlds, np.arange(BATCH) % WORLDS, np.tile(s0, (BATCH, 1)),
                             controls)
        t_batch = _best(lambda: batched.rollout(batch), repeats)
        steps_batch = BATCH * n * sub
        batched.set_sleep(True)  # bodies at rest asleep (the `sleep` setting), where it can
        t_sleep = _best(lambda: batched.rollout(batch), repeats) if batched.sleep else None
        batched.set_sleep(False)
        memory = peak_memory_mib()
        cores = batched.workers or os.cpu_count()

    single_rate = steps_single / t_single
    batch_rate = steps_batch / t_batch
    return {
        "engine": backend_class(name).engine_version(),
        "single_core_steps_per_s": round(single_rate),
        "batched_steps_per_s": round(batch_rate),
        "batched_over_single": round(batch_rate / single_rate, 3),
        "batched_one_worker_steps_per_s": round(steps_batch / t_batch_one),
        "batched_over_one_worker": round(t_batch_one / t_batch, 3),
        "batched_sleep_steps_per_s": None if t_sleep is None else round(steps_batch / t_sleep),
        "batch": {"rollouts": BATCH, "worlds": WORLDS, "control_steps": n,
                  "physics_steps_each": n * sub, "parallel": cores},
        "peak_memory_mib": round(memory, 1),
    }


class _Recorder:
    """A backend wrapper that keeps every batch the planner hands it."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.batches: list[RolloutBatch] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def rollout(self, batch: RolloutBatch) -> Any:
        self.batches.append(batch)
        return self.inner.rollout(batch)


REPLAY_ROUNDS = 3
"""Rounds of (plan, replay) behind the efficiency figure, the best of each kept: a call of a
second or two against a replay timed apart from it moved by 20% between runs minutes apart
on a shared 2-core machine; interleaved rounds see the same machine."""


def _robust_plan(name: str, scene: Any, config: PlannerConfig, workers: int | None,
                 method: PlannerKind = "robust", replay: bool = False
                 ) -> tuple[PlanResult, float, float, float]:
    """One planning call: (plan, wall s, peak memory MiB of the process tree, and with
    ``replay`` the wall time of the engine's own batched calls on exactly the same batches).
    With ``replay`` the call and its replay alternate :data:`REPLAY_ROUNDS` times (the same
    seed, so the same batches) and each time is the best of its rounds."""
    with create_backend(name, scene, workers=workers) as be:
        be.settle()
        obs = be.observe()
        Planner(be, config.replace(i_max=1), method).plan(obs)  # warm-up: pools, models
        wall = engine = math.inf
        for _ in range(REPLAY_ROUNDS if replay else 1):
            rec = _Recorder(be)
            t = time.perf_counter()
            plan = Planner(rec, config, method).plan(obs)  # type: ignore[arg-type]
            wall = min(wall, time.perf_counter() - t)
            if replay:
                t = time.perf_counter()
                for b in rec.batches:
                    be.rollout(b)
                engine = min(engine, time.perf_counter() - t)
        memory = peak_memory_mib()
    return plan, wall, memory, engine if replay else 0.0


Tick = Callable[[str], None]
"""A progress callback: one line of text per finished measurement."""


def _call(plan: PlanResult, wall: float) -> dict[str, Any]:
    """One planning call's figures: wall time, iterations, rollouts, physics steps and the
    share of them spent on samples the search rejected (not the plans it accepted)."""
    kept = sum(s.kept_steps for s in plan.iterations)
    return {"wall_s": round(wall, 3), "iterations": len(plan.iterations) - 1,
            "rollouts": sum(s.rollouts for s in plan.iterations),
            "physics_steps": plan.physics_steps,
            "rejected_share": round(1 - kept / plan.physics_steps, 3)
            if plan.physics_steps else 0.0}


def bench_planner(name: str, scene_name: str = "default", repeats: int = 1,
                  scaling: bool = False, progress: Tick | None = None) -> dict[str, Any]:
    """Planner efficiency against the engine's own batched limit, method times, memory;
    with ``scaling``, also the N_c x N_w x workers table of seconds per RobustSTO iteration.

    The limit is measured by replaying, straight through ``backend.rollout``, the very
    batches the RobustSTO call handed the engine (contact-rich samples cost more than
    free-space ones, so any other batch would measure a different workload). ``progress``
    gets one line per finished measurement (the scaling table has 18 rows).
    """
    tick = progress or (lambda line: None)
    scene = load(scene_name)
    base = PlannerConfig.for_scene(scene).replace(seed=0)
    # (b) a full RobustSTO call; the stop rule is off (threshold 0) so that it runs all
    # I_max iterations and measures a steady state. The STO stage is off here and in the
    # scaling table: they measure RobustSTO's own batches ((N_w + 1)(1 + N_c) rollouts per
    # sample); the default planning times below include the stage. Racing (the default)
    # and, for the saving, without it: the same plan, and how much of each call's physics
    # went to samples the search rejected.
    full = base.replace(threshold=1e-9, sto_stage=False)
    plan, wall, memory, engine = _robust_plan(name, scene, full, None, replay=True)
    effective = plan.physics_steps / wall
    limit = plan.physics_steps / engine
    tick(f"{name}: RobustSTO {len(plan.iterations) - 1} iterations in {wall:.2f} s, "
         f"efficiency {effective / limit:.3f}")
    unraced, wall_unraced, _, _ = _robust_plan(name, scene, full.replace(racing=False), None)
    tick(f"{name}: RobustSTO without racing in {wall_unraced:.2f} s")
    out: dict[str, Any] = {
        "engine": backend_class(name).engine_version(),
        "batched_limit_steps_per_s": round(limit),
        "planner_effective_steps_per_s": round(effective),
        "efficiency": round(effective / limit, 3),
        "robust_sto": _call(plan, wall),
        "robust_sto_without_racing": _call(unraced, wall_unraced),
        "racing_same_plan": bool(np.array_equal(plan.controls, unraced.controls)),
        "planning_time_s": {},
    }
    # (d) ol vs rol vs cp at the defaults (their own stop rules), best of ``repeats``.
    kinds: tuple[tuple[str, PlannerKind], ...] = (("ol", "sto"), ("rol", "robust"), ("cp", "cp"))
    for label, method in kinds:
        walls = [_robust_plan(name, scene, base, None, method)[1] for _ in range(repeats)]
        out["planning_time_s"][label] = round(min(walls), 3)
        tick(f"{name}: {label} plans in {min(walls):.2f} s")
    if scaling:
        out.update(_scaling(name, scene, base, tick))
    out["peak_memory_mib"] = round(max(memory, peak_memory_mib()), 1)
    return out


SCALING_GRID = (2, 4, 8)
"""The N_c and N_w values of the scaling table (each against each, 1 worker and all)."""


def _scaling(name: str, scene: Any, base: PlannerConfig, tick: Tick) -> dict[str, Any]:
    """(e) seconds per RobustSTO iteration over N_c, N_w and 1 vs all workers."""
    table: list[dict[str, Any]] = []
    # The stop rules are off (no plan is robust below a threshold of 1e-9), so that every
    # row runs its I_max iterations.
    short = base.replace(threshold=1e-9, i_max=2, sto_stage=False)
    rows = 2 * len(SCALING_GRID) ** 2
    for workers in (1, None):
        for n_c in SCALING_GRID:
            for n_w in SCALING_GRID:
                cfg = short.replace(n_c=n_c, n_w=n_w)
                p, w, mem, _ = _robust_plan(name, scene, cfg, workers)
                row = {"workers": workers or os.cpu_count(), "n_c": n_c, "n_w": n_w,
                       "rollouts_per_iteration": p.iterations[-1].rollouts,
                       "s_per_iteration": round(w / (len(p.iterations) - 0.75), 3),
                       "peak_memory_mib": round(mem, 1)}
                table.append(row)
                tick(f"{name}: scaling {len(table)}/{rows}: workers {row['workers']}, "
                     f"N_c {n_c}, N_w {n_w}: {row['s_per_iteration']:.3f} s per iteration")
    one = {(r["n_c"], r["n_w"]): r["s_per_iteration"] for r in table if r["workers"] == 1}
    two = {(r["n_c"], r["n_w"]): r["s_per_iteration"] for r in table if r["workers"] != 1}
    top = (SCALING_GRID[-1], SCALING_GRID[-1])
    return {"scaling": table,
            "speedup_all_workers_over_1": round(float(np.mean([one[k] / two[k] for k in one])),
                                                3),
            "peak_memory_mib_nc8_nw8": max(r["peak_memory_mib"] for r in table
                                           if (r["n_c"], r["n_w"]) == top)}


BENCHMARKS = ("backends", "planner")


def run(what: str, scene: str = "default", repeats: int | None = None,
        backends: list[str] | None = None, *, scaling: bool = False,
        progress: Tick | None = None) -> dict[str, Any]:
    """Run benchmark ``what`` (:data:`BENCHMARKS`) on every backend named (default: all).
    ``repeats``: timing repeats, the best kept (default 3 for ``backends``, 1 for ``planner``,
    whose planning calls take seconds each); ``scaling`` and ``progress`` are the planner
    benchmark's (:func:`bench_planner`)."""
    if repeats is not None and repeats < 1:
        raise ConfigError(f"--repeats must be >= 1, got {repeats}")
    if what not in BENCHMARKS:
        raise ConfigError(f"unknown benchmark {what!r}; available: {', '.join(BENCHMARKS)}")
    names = backends or available_backends()
    for n in names:
        backend_class(n)
    start = time.perf_counter()
    result: dict[str, Any] = {
        "benchmark": what, "scene": scene, "cpu_count": os.cpu_count(),
        "machine": platform.machine(), "python": platform.python_version(), "backends": {}}
    for name in names:
        result["backends"][name] = (
            bench_backend(name, scene, repeats or 3) if what == "backends"
            else bench_planner(name, scene, repeats or 1, scaling, progress))
    # The whole run's peak: worker processes are gone by now, so take the largest of the
    # per-backend peaks (measured while their workers were alive) and this process's own.
    result["peak_memory_mib"] = round(max([peak_memory_mib()] + [
        r.get("peak_memory_mib", 0.0) for r in result["backends"].values()]), 1)
    result["wall_s"] = round(time.perf_counter() - start, 1)
    return result


def format_result(result: dict[str, Any]) -> str:
    lines = [f"benchmark {result['benchmark']} on scene {result['scene']!r} "
             f"({result['cpu_count']} cores)"]
    if result["benchmark"] == "planner":
        for name, r in result["backends"].items():
            raced, unraced = r["robust_sto"], r["robust_sto_without_racing"]
            lines.append(f"  {name:<9} batched limit {r['batched_limit_steps_per_s']:>8} "
                         f"steps/s, RobustSTO {r['planner_effective_steps_per_s']:>8} steps/s, "
                         f"efficiency {r['efficiency']:.2f}; planning time "
                         + ", ".join(f"{k} {v:.2f} s" for k, v in r["planning_time_s"].items())
                         + f"; peak {r['peak_memory_mib']} MiB")
            lines.append(f"            RobustSTO, every iteration: {raced['physics_steps']} "
                         f"physics steps ({100 * raced['rejected_share']:.0f}% on rejected "
                         f"samples) in {raced['wall_s']:.2f} s; without racing "
                         f"{unraced['physics_steps']} ({100 * unraced['rejected_share']:.0f}%) "
                         f"in {unraced['wall_s']:.2f} s; same plan: {r['racing_same_plan']}")
            for row in r.get("scaling", []):
                lines.append(f"    workers {row['workers']}  N_c {row['n_c']}  N_w {row['n_w']}  "
                             f"{row['rollouts_per_iteration']:>4} rollouts  "
                             f"{row['s_per_iteration']:.3f} s per iteration")
            if "speedup_all_workers_over_1" in r:
                lines.append(f"    all workers over 1: x{r['speedup_all_workers_over_1']:.2f}")
        lines.append(f"  peak memory of the whole run: {result['peak_memory_mib']} MiB, "
                     f"{result['wall_s']:.0f} s")
        return "\n".join(lines)
    for name, r in result["backends"].items():
        lines.append(f"  {name:<9} single core {r['single_core_steps_per_s']:>8} steps/s   "
                     f"batched {r['batched_steps_per_s']:>8} steps/s   "
                     f"x{r['batched_over_single']:.2f}   peak {r['peak_memory_mib']} MiB")
        if r.get("batched_sleep_steps_per_s") is not None:
            lines.append(f"  {'':<9} batched with bodies at rest asleep (sleep) "
                         f"{r['batched_sleep_steps_per_s']:>8} steps/s   "
                         f"x{r['batched_sleep_steps_per_s'] / r['batched_steps_per_s']:.2f}")
    lines.append(f"  peak memory of the whole run: {result['peak_memory_mib']} MiB")
    return "\n".join(lines)
