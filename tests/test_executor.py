"""Episodes end to end: every method in both directions, failure reasons, reports."""

from __future__ import annotations

import json

import pytest
from _scenes import free_scene, reach_scene

from ocl.catalog import from_dict, to_dict
from ocl.config import PlannerConfig
from ocl.conformance import tiny_scene
from ocl.errors import ExecutionError
from ocl.execution.episode import EpisodeReport
from ocl.execution.executor import run_episode
from ocl.methods import METHODS

TINY = PlannerConfig(n_c=2, n_w=1, s=2, i_max=2, sto_s=2, sto_i_max=2, mpc_iterations=2,
                     cc_step_budget=1.4)


@pytest.mark.parametrize("direction", [("mujoco", "pybullet"), ("pybullet", "mujoco")])
@pytest.mark.parametrize("method", METHODS)
def test_every_method_runs_in_both_directions(method, direction) -> None:
    plan, execute = direction
    r = run_episode(reach_scene(), method, plan_backend=plan, exec_backend=execute, seed=3,
                    config=TINY)
    assert r.method == method and (r.plan_backend, r.exec_backend) == direction
    assert r.actions >= 1 and len(r.executed_joints) == r.actions + 1
    assert r.execution_time == pytest.approx(r.motion_time + r.replanning_time)
    assert r.motion_time == pytest.approx(r.actions * 0.2)
    assert r.success == (not r.failures)
    if method in ("ol", "rol", "cp"):
        assert r.open_loop_fraction == 1.0 and r.replanning_time == 0.0
    if method == "cc":
        assert r.open_loop_actions == 0
    covered = [(a, b) for a, b, _ in r.segments]
    assert covered[0][0] == 0 and covered[-1][1] == 5
    assert all(b1 == a2 for (_, b1), (a2, _) in zip(covered, covered[1:], strict=False))


def test_all_robust_plan_executes_no_mpc_step() -> None:
    r = run_episode(free_scene(), "ocl", plan_backend="mujoco", exec_backend="mujoco",
                    seed=1, config=TINY)
    assert r.segments == ((0, 5, True),)
    assert r.open_loop_actions == r.actions == 5 and r.replanning_time == 0.0
    assert r.success, r.failures


def test_all_non_robust_plan_makes_ocl_behave_like_mpc() -> None:
    # A threshold below 1 makes even free-space motion (E = 1 exactly) non-robust.
    r = run_episode(free_scene(), "ocl", plan_backend="mujoco", exec_backend="mujoco",
                    seed=1, config=TINY.replace(threshold=0.5))
    assert r.segments == ((0, 5, False),)
    assert r.open_loop_actions == 0 and r.actions == 5 and r.replanning_time > 0


def _straight(scene, method="ol", **kw):
    """Execute the straight candidate unoptimised (no iterations, no detours beside it)."""
    return run_episode(scene, method, plan_backend="mujoco", exec_backend="mujoco", seed=0,
                       config=TINY.replace(i_max=0, sto_i_max=0, detours=0,
                                           obs_position_noise=0.0, obs_yaw_noise=0.0), **kw)


def test_driving_into_a_static_obstacle_is_a_collision() -> None:
    d = to_dict(free_scene())
    d["static"]["obstacles"] = [{"name": "post", "pos": [0.09, 0.0, 0.05],
                                 "half_extents": [0.015, 0.015, 0.05]}]
    r = _straight(from_dict(d))
    assert "robot hit a static obstacle" in r.failures and not r.success


def test_pushing_an_object_off_the_shelf_is_a_drop() -> None:
    d = to_dict(tiny_scene([
        {"name": "target", "shape": "cylinder", "radius": 0.03, "half_height": 0.05,
         "pose": [0.35, 0.0, 0.0]},
        # wider than the gripper's opening: the finger tips push it ahead of them
        {"name": "plank", "shape": "box", "half_extents": [0.03, 0.08, 0.05],
         "pose": [0.2, 0.0, 0.0]}], initial=(-0.05, 0.0, 0.0)))
    d["static"]["shelf"].update(depth=0.38, walls=["left", "right"])
    r = _straight(from_dict(d))
    assert "object dropped" in r.failures


def test_knocking_over_a_tall_thin_object_is_a_topple() -> None:
    d = to_dict(tiny_scene([
        {"name": "target", "shape": "cylinder", "radius": 0.03, "half_height": 0.05,
         "pose": [0.3, 0.0, 0.0]},
        {"name": "pole", "shape": "box", "half_extents": [0.015, 0.03, 0.12],
         "pose": [0.12, 0.0, 0.0]}], initial=(-0.05, 0.0, 0.0)))
    d["robot"]["gripper"]["clearance"] = 0.15  # the gripper passes over the target's height
    r = _straight(from_dict(d))
    assert "object toppled" in r.failures


def test_report_json_round_trip_and_same_seed_same_report() -> None:
    kw = dict(plan_backend="mujoco", exec_backend="pybullet", seed=4, config=TINY)
    a = run_episode(reach_scene(), "ocl", **kw)
    b = run_episode(reach_scene(), "ocl", **kw)
    again = EpisodeReport.from_json(a.to_json())
    assert again.to_dict() == a.to_dict()
    assert json.loads(a.to_json())["method"] == "ocl"
    assert a.without_wall_times() == b.without_wall_times()
    c = run_episode(reach_scene(), "ocl", **{**kw, "seed": 5})
    assert c.without_wall_times() != a.without_wall_times()


@pytest.mark.parametrize("method", ["ol", "ocl"])
def test_an_episodes_plan_alone_is_its_first_plan(method: str) -> None:
    """``Episode.plan`` (the workbench's plan) makes the plan ``Episode.run`` starts from:
    the same settled start, worlds and random stream."""
    import numpy as np

    from ocl.execution.executor import Episode
    from ocl.execution.progress_events import SegmentsPlanned

    seen: list[SegmentsPlanned] = []
    episode = Episode(reach_scene(), method, plan_backend="mujoco", exec_backend="mujoco",
                      seed=4, config=TINY,
                      progress=lambda e: seen.append(e) if isinstance(e, SegmentsPlanned)
                      else None)
    alone = episode.plan()
    episode.run()
    first = seen[0].plan
    np.testing.assert_array_equal(alone.controls, first.controls)
    assert (alone.J, alone.feasible) == (first.J, first.feasible)
    np.testing.assert_array_equal(alone.E_e, first.E_e)


def test_bad_input() -> None:
    with pytest.raises(ExecutionError, match="unknown method 'mpc'; valid: ol, rol"):
        run_episode(reach_scene(), "mpc")
    with pytest.raises(ExecutionError, match="the robot cannot start .* overlaps object 'box'"):
        run_episode(tiny_scene(initial=(0.12, 0.0, 0.0)), "ol")


@pytest.mark.parametrize("execute", ["pybullet", "mujoco"])
def test_video_of_the_execution_world(tmp_path, execute) -> None:
    from PIL import Image

    path = tmp_path / "run.gif"
    r = run_episode(free_scene(), "ol", plan_backend="mujoco", exec_backend=execute, seed=1,
                    config=TINY, video=str(path))
    with Image.open(path) as im:
        # 25 frames per simulated second plus the first one
        assert im.n_frames == round(r.motion_time * 25) + 1
        assert im.size == (320, 240)


def test_a_video_of_an_unknown_format_is_refused() -> None:
    with pytest.raises(ExecutionError, match=r"--video run.avi: expected a video file ending "
                                             r"in .gif, .mp4"):
        run_episode(free_scene(), "ol", video="run.avi")


def test_an_infeasible_plans_end_is_not_trusted_open_loop() -> None:
    from ocl.execution.methods import _distrust_the_end
    from ocl.planning.graph import Segment

    assert _distrust_the_end([Segment(0, 5, True)]) == [Segment(0, 5, False)]
    assert _distrust_the_end([Segment(0, 2, True), Segment(2, 4, False), Segment(4, 5, True)]
                             ) == [Segment(0, 2, True), Segment(2, 5, False)]
    assert _distrust_the_end([Segment(0, 3, True), Segment(3, 5, False)]) == [
        Segment(0, 3, True), Segment(3, 5, False)]


def test_ocl_recovery_stays_within_the_cc_budget() -> None:
    # An unreachable goal (I_max = 0 and a blocked straight reach): with recovery OCL keeps
    # re-planning up to CC's budget; without it, it stops after the plan's N actions.
    cfg = TINY.replace(i_max=0, cc_step_budget=1.6)
    on = run_episode(reach_scene(), "ocl", plan_backend="mujoco", exec_backend="mujoco",
                     seed=2, config=cfg)
    off = run_episode(reach_scene(), "ocl", plan_backend="mujoco", exec_backend="mujoco",
                      seed=2, config=cfg.replace(ocl_recovery=False))
    assert off.actions == 5
    assert 5 <= on.actions <= 8
    if not on.success:
        assert on.actions == 8  # kept going until the budget ran out


def _unreachable_scene():
    """The target beyond what one control step can reach: every first plan is infeasible."""
    d = to_dict(reach_scene())
    d["task"] = {**d["task"], "horizon": 1}
    return from_dict(d)


def test_ocl_runs_cc_s_mpc_when_its_first_plan_is_infeasible() -> None:
    scene = _unreachable_scene()
    kw = dict(plan_backend="mujoco", exec_backend="mujoco", seed=2)
    ocl = run_episode(scene, "ocl", config=TINY, **kw)
    assert not ocl.plan_feasible and ocl.fell_back
    assert ocl.segments == ((0, 1, False),) and ocl.open_loop_actions == 0
    assert ocl.actions == 2  # CC's budget, 1.4 x N rounded up
    assert len(ocl.replan_steps) == len(ocl.replan_times) == ocl.actions - 1
    assert all(s > 0 for s in ocl.replan_steps)
    follows = run_episode(scene, "ocl", config=TINY.replace(ocl_fallback=False), **kw)
    assert not follows.fell_back


@pytest.mark.parametrize("fresh", [True, False])
def test_ocl_dropping_its_plan_during_execution_first_plans_as_cc_did(fresh) -> None:
    """After OCL drops its plan mid-episode, ``ocl_fallback_plan`` makes a first plan from
    the observed state (the full STO search: every iteration of every search, here where
    nothing is feasible) and runs CC's MPC from it; off, CC's MPC starts with an MPC-sized
    re-plan from the task's candidates. Either way it acts CC's budget of actions."""
    import numpy as np

    from ocl.engines import create_backend
    from ocl.execution.budget import plan_steps
    from ocl.execution.methods import Run
    from ocl.execution.world import ExecutionWorld

    scene = _unreachable_scene()
    cfg = TINY.replace(ocl_fallback_plan=fresh, sto_i_max=4, mpc_iterations=1,
                       cc_step_budget=3)
    with create_backend("mujoco", scene) as planning, create_backend("mujoco", scene) as eb:
        planning.settle()
        world = ExecutionWorld(eb, planning.observe(), np.random.default_rng(0), cfg)
        run = Run(planning, world, np.random.default_rng(1), cfg, cfg.task_of(scene), None,
                  lambda e: None)
        run.fell_back = True
        run.fall_back()
    first = plan_steps(scene, cfg, "ol")
    assert world.actions == 3 == len(run.replan_steps)
    if fresh:
        assert run.replan_steps[0] == first
    else:
        assert run.replan_steps[0] < first
    assert all(s < first for s in run.replan_steps[1:])


def test_a_deadline_stops_a_search_after_its_first_batch() -> None:
    from ocl.engines import create_backend
    from ocl.planning.planner import Planner

    cfg = TINY.replace(sto_i_max=6, sto_s=4)
    with create_backend("mujoco", _unreachable_scene()) as be:
        be.settle()
        obs = be.observe()
        free = Planner(be, cfg, "sto").plan(obs)
        spent = Planner(be, cfg, "sto").plan(obs, deadline=0.0)
    assert len(free.iterations) > 1
    assert len(spent.iterations) == 1  # the first batch, then no batch fits in no time
    assert spent.physics_steps == free.iterations[0].physics_steps


def test_mpc_with_a_deadline_keeps_every_re_plan_to_its_budget_of_batches() -> None:
    """With a deadline far below one batch, every re-plan scores its warm start and stops."""
    cfg = TINY.replace(mpc_deadline=1e-6, mpc_iterations=5, sto_s=4)
    r = run_episode(reach_scene(), "cc", plan_backend="mujoco", exec_backend="mujoco",
                    seed=1, config=cfg)
    per_rollout = 5 * 40  # N steps of dt / timestep physics steps
    assert r.replan_steps and all(s == per_rollout for s in r.replan_steps)


def test_a_segment_whose_planned_state_is_out_of_reach_drops_the_plan() -> None:
    """OCL's segment MPC aims at the plan's state at the segment's end; when its re-plan
    cannot come within alpha of that state (here: the plan says an object ends a metre
    away), OCL stops following the plan and says so, and the caller goes on with CC's MPC."""
    import dataclasses

    import numpy as np

    from ocl.engines import create_backend
    from ocl.execution.methods import Run
    from ocl.execution.world import ExecutionWorld
    from ocl.planning.graph import Segment
    from ocl.planning.planner import Planner

    scene = reach_scene()
    cfg = TINY.replace(mpc_iterations=1)
    with create_backend("mujoco", scene) as planning, create_backend("mujoco", scene) as eb:
        planning.settle()
        obs = planning.observe()
        first = Planner(planning, cfg, "robust").plan(obs)
        far = first.nominal.positions.copy()
        far[2:, 0, 0] += 1.0  # after step 2 the plan's first object is a metre away
        doctored = dataclasses.replace(first, nominal=first.nominal.replace(positions=far))
        world = ExecutionWorld(eb, obs, np.random.default_rng(0), cfg)
        run = Run(planning, world, np.random.default_rng(1), cfg, cfg.task_of(scene),
                  doctored, lambda e: None)
        run.segment_mpc(Segment(0, 2, False))
        assert run.fell_back and world.actions == 0  # nothing of the plan was acted on
        near = Run(planning, world, np.random.default_rng(1), cfg, cfg.task_of(scene), first,
                   lambda e: None)
        near.segment_mpc(Segment(0, 2, False))
        assert not near.fell_back and world.actions == 2


def test_ocl_falls_back_from_the_plan_cc_would_start_from() -> None:
    """RobustSTO keeps its STO stage's best plan and the stream after it; OCL, whose robust
    plan is not feasible, starts CC's MPC from that plan: its first action is that plan's
    first control (here the robust plan is doctored infeasible)."""
    import dataclasses

    import numpy as np

    from ocl.engines import create_backend
    from ocl.execution.methods import Interleaved, Run
    from ocl.execution.world import ExecutionWorld
    from ocl.planning.planner import Planner

    scene = reach_scene()
    cfg = TINY.replace(mpc_iterations=1)
    with create_backend("mujoco", scene) as planning, create_backend("mujoco", scene) as eb:
        planning.settle()
        obs = planning.observe()
        first = Planner(planning, cfg, "robust").plan(obs)
        assert first.sto_controls is not None and first.sto_stream is not None
        assert first.sto_controls.shape == first.controls.shape
        if first.nominal_feasible is not None:  # kept only where the STO stage is feasible
            np.testing.assert_array_equal(first.nominal_feasible, first.sto_controls)
        sto_only = Planner(planning, cfg.replace(sto_stage=False), "robust").plan(obs)
        assert sto_only.sto_controls is None  # no STO stage, nothing to fall back on
        nominal = first.sto_controls.copy()
        nominal[0] = 0.5 * np.asarray(scene.robot.velocity_upper)  # tell the two apart
        doctored = dataclasses.replace(first, feasible=False, sto_controls=nominal)
        world = ExecutionWorld(eb, obs, np.random.default_rng(0), cfg)
        run = Run(planning, world, np.random.default_rng(1), cfg, cfg.task_of(scene),
                  doctored, lambda e: None)
        acted: list[np.ndarray] = []
        act = world.act
        world.act = lambda u: (acted.append(np.asarray(u, dtype=float)), act(u))[1]
        method = Interleaved()
        method.execute(run, method.segments(doctored, cfg))
        assert run.fell_back
        np.testing.assert_allclose(acted[0], nominal[0])


def test_the_sto_stage_is_the_sto_planners_first_plan() -> None:
    """RobustSTO's STO stage runs before any robust draw: from the same stream it finds the
    STO planner's plan exactly, and leaves the stream where the STO planner leaves it."""
    import numpy as np

    from ocl.engines import create_backend
    from ocl.planning.planner import Planner

    with create_backend("mujoco", reach_scene()) as planning:
        planning.settle()
        obs = planning.observe()
        for seed in (0, 7):
            rng = np.random.default_rng(seed)
            sto = Planner(planning, TINY, "sto").plan(obs, rng=rng)
            robust = Planner(planning, TINY, "robust").plan(obs, rng=np.random.default_rng(seed))
            assert robust.sto_controls is not None and robust.sto_stream is not None
            np.testing.assert_array_equal(robust.sto_controls, sto.controls)
            assert robust.sto_stream.random() == rng.random()


@pytest.mark.parametrize("execute", ["mujoco", "pybullet"])
def test_ocl_whose_robust_plan_is_infeasible_is_ccs_episode(execute) -> None:
    """A scene no plan solves in its horizon (the reach needs more than one step): OCL's
    robust plan is infeasible, so OCL runs CC's episode, action for action, with the same
    seed (its report differs only in the plan it made)."""
    import dataclasses

    base = reach_scene()
    scene = dataclasses.replace(base, task=dataclasses.replace(base.task, horizon=1))
    cfg = TINY.replace(cc_step_budget=4)
    cc = run_episode(scene, "cc", plan_backend="mujoco", exec_backend=execute, seed=4,
                     config=cfg)
    ocl = run_episode(scene, "ocl", plan_backend="mujoco", exec_backend=execute, seed=4,
                      config=cfg)
    assert not ocl.plan_feasible and ocl.fell_back and not cc.plan_feasible
    assert ocl.actions == cc.actions >= 3
    assert ocl.executed_joints == cc.executed_joints
    assert ocl.executed_positions == cc.executed_positions
    assert (ocl.success, ocl.failures, ocl.terminal_cost) == \
        (cc.success, cc.failures, cc.terminal_cost)
    assert ocl.replan_steps == cc.replan_steps
