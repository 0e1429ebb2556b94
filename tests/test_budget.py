"""The work estimate counts what a step costs in the scene (issue 27): contacts make a step
costlier, and a scene of hundreds of objects is refused or announced up front by what it
will really take, not by its step count alone."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from ocl import physics_cost
from ocl.catalog import load, save
from ocl.errors import ConfigError
from ocl.execution.budget import check_budget, describe, notice, step_cost

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("ocl_object_cost_tool",
                                               ROOT / "tools" / "object_cost.py")
assert _spec is not None and _spec.loader is not None
object_cost = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(object_cost)


def test_a_step_costs_more_with_more_objects() -> None:
    default = load("default")
    assert step_cost(default, "mujoco") == 1.0 == step_cost(default, "pybullet")
    big = object_cost.packed(500)
    assert step_cost(big, "pybullet") > step_cost(big, "mujoco") > 30
    assert step_cost(big, "some_engine") == step_cost(big)  # unmeasured: the costlier
    assert step_cost(default, "mujoco", objects=21) == pytest.approx(
        1 + 12 * physics_cost.OBJECT_COST["mujoco"])


def test_the_estimate_divides_by_the_cost() -> None:
    steps = 15_000 * 3600.0  # an hour of default-scene steps
    assert "about 1 h at 15000 steps/s)" in describe(steps)
    assert "about 1.67 days at 375 steps/s, a step costing 40x" in describe(steps, cost=40.0)
    assert check_budget(steps, cost=20.0) == pytest.approx(20 * 3600)
    with pytest.raises(ConfigError, match="more than 24 h"):
        check_budget(steps, cost=40.0)
    assert check_budget(steps, cost=40.0, yes=True) == pytest.approx(40 * 3600)
    assert notice(15_000 * 60.0) is None
    assert "Ctrl-C stops it" in (notice(15_000 * 60.0, cost=10.0) or "")


@pytest.fixture(scope="module")
def big_scene(tmp_path_factory: pytest.TempPathFactory) -> Path:
    scene = object_cost.packed(500)
    import dataclasses

    scene = scene.replace(robot=dataclasses.replace(scene.robot, initial=(
        -0.12, *scene.robot.initial[1:])))
    return save(scene, tmp_path_factory.mktemp("big") / "packed500.yaml")


def test_a_plan_among_500_objects_is_refused_by_what_it_costs(big_scene: Path) -> None:
    # 8e7 steps: 1.5 h at the default scene's rate, 5.2 days among 500 objects
    proc = subprocess.run([sys.executable, "-m", "ocl.cli", "plan", "--scene", str(big_scene),
                           "--method", "rol", "--set", "i_max=1000", "--set", "s=16"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "more than 24 h" in proc.stderr and "a step costing 84.5x" in proc.stderr


def test_a_long_episode_is_announced_on_a_terminal(big_scene: Path) -> None:
    # at worst about 48 min among 500 objects (17 s in the default scene): said before any
    # physics, on a terminal (a pipe keeps an interrupted command's one line the only one); the
    # episode is then killed (its cleanup is test_interrupts.py's)
    import os
    import pty
    import select
    import time

    main, other = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "ocl.cli", "--scene", str(big_scene),
                             "--method", "ol", "--json", "--exec-backend", "mujoco"],
                            stdout=subprocess.DEVNULL, stderr=other)
    os.close(other)
    try:
        text, deadline = b"", time.monotonic() + 120
        while b"\n" not in text and time.monotonic() < deadline:
            if select.select([main], [], [], 1.0)[0]:
                text += os.read(main, 1024)
    finally:
        proc.kill()
        proc.wait()
        os.close(main)
    line = (text.decode().splitlines() or [""])[0]
    # (the default search's worst case: STO's iterations, the portfolio's MPPI search, then
    # the longer horizons, 7 and 9 steps)
    assert line.startswith("ocl: note: this episode (ol) needs 5.07e+05 physics steps (about "
                           "47.6 min at 178 steps/s, a step costing 84.5x"), line
