"""``ocl bench planner``: what its quick default run reports (not how fast: never timed)."""

from __future__ import annotations

import dataclasses

import pytest
from _cli import run_cli
from _scenes import reach_scene

from ocl import bench
from ocl.catalog import save
from ocl.engines import available_backends


@pytest.mark.parametrize("engine", available_backends())
def test_planner_benchmark_default_run(tmp_path, engine: str) -> None:
    scene = reach_scene()
    scene = scene.replace(task=dataclasses.replace(scene.task, horizon=2))
    path = save(scene, tmp_path / "tiny.yaml")
    lines: list[str] = []
    result = bench.run("planner", scene=str(path), backends=[engine], progress=lines.append)
    r = result["backends"][engine]
    # A full RobustSTO call without racing evaluates its first batch (the candidate and its
    # 2 m detours), then runs I_max iterations of S samples, each sample (N_w + 1)(1 + N_c)
    # rollouts of N x substeps physics steps, and the benchmark counts exactly those; racing
    # takes the same plan for fewer, and rejects less.
    raced, full = r["robust_sto"], r["robust_sto_without_racing"]
    per_rollout = scene.task.horizon * scene.task.substeps
    per_sample = (4 + 1) * (1 + 4)
    assert raced["iterations"] == full["iterations"] == 10
    assert full["rollouts"] == ((1 + 2 * 3) + 10 * 4) * per_sample
    assert full["physics_steps"] == full["rollouts"] * per_rollout
    assert r["racing_same_plan"] and raced["physics_steps"] < full["physics_steps"]
    assert 0 < raced["rejected_share"] < full["rejected_share"] < 1
    assert set(r["planning_time_s"]) == {"ol", "rol", "cp"}
    assert r["efficiency"] > 0 and r["batched_limit_steps_per_s"] > 0
    assert r["peak_memory_mib"] > 0 and result["peak_memory_mib"] >= r["peak_memory_mib"]
    assert "scaling" not in r  # the N_c x N_w x workers table is behind --scaling
    assert len(lines) == 5 and lines[0].startswith(f"{engine}: RobustSTO 10 iterations")


def test_scaling_belongs_to_the_planner_benchmark(capsys) -> None:
    assert run_cli(["bench", "backends", "--scaling"]) == 2
    assert "--scaling belongs to 'ocl bench planner'" in capsys.readouterr().err
