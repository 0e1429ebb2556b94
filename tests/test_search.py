"""The default search's parts: detours, ranking, the pre-grasp cost, the STO stage, presets."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from _scenes import reach_scene
from hypothesis import given, settings
from hypothesis import strategies as st

from ocl.backend import Observation
from ocl.catalog import parse_scene_set
from ocl.config import PRESETS, PlannerConfig, resolve_config
from ocl.engines import create_backend
from ocl.errors import ConfigError
from ocl.execution.budget import plan_steps
from ocl.execution.methods import METHOD_OBJECTS
from ocl.optimizers.base import Space
from ocl.optimizers.greedy import Greedy, GreedyParams
from ocl.params import SearchParams
from ocl.planning.candidates import detour_candidates
from ocl.planning.planner import Planner, longer_horizons
from ocl.planning.scoring import Candidate, Evaluation
from ocl.planning.search import Ranking, search
from ocl.robots import robot_model
from ocl.scene.bounds import MAX_PLAN_STEPS
from ocl.tasks import task_of

QUICK = PlannerConfig(n_c=2, n_w=1, s=2, i_max=2, sto_s=4, sto_i_max=3, seed=3)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(2, 9), m=st.integers(1, 4), levels=st.integers(1, 3),
       scale=st.floats(0.05, 1.0), seed=st.integers(0, 2**16))
def test_detours_swing_out_and_back_within_bounds(n, m, levels, scale, seed) -> None:
    rng = np.random.default_rng(seed)
    upper = rng.uniform(0.5, 2.0, m)
    lower = -upper
    initial = rng.uniform(-0.2, 0.2, (n, m)) * upper  # well inside the bounds
    out = detour_candidates(initial, lower, upper, levels, scale)
    assert out.shape == (2 * m * levels, n, m)
    assert np.all(out >= lower - 1e-12) and np.all(out <= upper + 1e-12)
    for d in out:
        changed = np.flatnonzero(np.any(d != initial, axis=0))
        assert len(changed) <= 1  # one joint swings at a time
        if changed.size and np.all(np.abs(d) < upper):  # unclipped: ends where it would
            assert np.isclose(d.sum(axis=0)[changed[0]], initial.sum(axis=0)[changed[0]])


def _cand(cost: float, feasible: bool, terminal: float, e_e: float = 0.5) -> Candidate:
    nominal: Observation = None  # type: ignore[assignment]  # ranking never looks at it
    return Candidate(np.zeros((1, 1)), cost, cost, terminal, e_e, e_e, feasible, nominal, None,
                     None)


def _ranking(config: PlannerConfig, robust: bool = False) -> Ranking:
    s = config.search
    return Ranking(s.acceptance, s.goal_margin, 10.0, robust, config.graph.threshold)


def test_feasibility_first_ranking_and_the_paper_ranking() -> None:
    first = _ranking(PlannerConfig(goal_margin=0.5))
    paper = _ranking(PlannerConfig.from_preset("paper"))
    cheap_infeasible = _cand(5.0, False, 30.0)
    feasible_edge = _cand(20.0, True, 9.0)   # feasible, goal cost beyond the margin
    feasible_deep = _cand(25.0, True, 2.0)   # feasible, well inside the goal region
    assert first.key(feasible_deep) < first.key(feasible_edge) < first.key(cheap_infeasible)
    assert paper.key(cheap_infeasible) < paper.key(feasible_edge) < paper.key(feasible_deep)
    # the goal margin decides when the search may stop; robustness too for RobustSTO
    assert not first.done(feasible_edge) and first.done(feasible_deep)
    assert paper.done(feasible_edge)
    robust = _ranking(PlannerConfig(), robust=True)
    assert not robust.done(_cand(1.0, True, 1.0, e_e=3.0))
    assert robust.done(_cand(1.0, True, 1.0, e_e=0.9))


def _obs_with(scene, joints, positions) -> Observation:
    with create_backend("mujoco", scene) as be:
        obs = be.observe()
    return obs.replace(joints=np.asarray(joints, float), positions=np.asarray(positions, float))


def test_pregrasp_intrusion_sees_a_blocker_between_the_fingers() -> None:
    scene = reach_scene()
    task = task_of(scene)
    model = robot_model(scene)
    q = np.array([0.0, 0.0, 0.0])
    frame = model.frame_from_joints(q)
    inside = 0.5 * (frame.point + frame.palm)  # halfway from the palm point to G
    with create_backend("mujoco", scene) as be:
        obs = be.observe()
    pos = np.array(obs.positions)
    t = scene.index(scene.task.target)
    other = 1 - t
    pos[other, :2] = inside[:2]
    pos[t, :2] = [0.4, 0.2]
    got = task.intrusion(obs.replace(joints=q, positions=pos))
    assert got == pytest.approx(1.0, abs=1e-9)
    pos[other, :2] = inside[:2] + [0.0, 0.8 * model.grasp_half_width]  # off-centre
    assert 0.0 < task.intrusion(obs.replace(joints=q, positions=pos)) < 0.5
    pos[other, :2] = [0.4, -0.2]  # far away
    pos[t, :2] = inside[:2]       # the target itself belongs there: no cost
    assert task.intrusion(obs.replace(joints=q, positions=pos)) == 0.0


@pytest.mark.parametrize("backend_name", ["mujoco", "pybullet"])
def test_robust_plans_start_from_the_sto_stage_and_repeat(backend_name) -> None:
    with create_backend(backend_name, reach_scene(), workers=2) as be:
        be.settle()
        obs = be.observe()
        a = Planner(be, QUICK, "robust").plan(obs)
        b = Planner(be, QUICK, "robust").plan(obs)
        off = Planner(be, QUICK.replace(sto_stage=False), "robust").plan(obs)
    stages = [s.stage for s in a.iterations]
    assert stages[0] == "sto" and "main" in stages
    assert stages == sorted(stages, key=lambda s: s != "sto")  # the STO stage comes first
    # iteration 0 of STO holds the candidate and its 2 m detours
    assert a.iterations[0].rollouts == 1 + 2 * 3 * QUICK.detours
    assert all(s.stage == "main" for s in off.iterations)
    np.testing.assert_array_equal(a.controls, b.controls)  # same seed, same plan
    assert a.physics_steps == sum(s.physics_steps for s in a.iterations)


def test_presets_in_every_config_source(tmp_path) -> None:
    paper = PlannerConfig.from_preset("paper")
    for k, v in PRESETS["paper"].items():
        assert getattr(paper, k) == v
    assert paper.sto_samples == paper.s and paper.sto_iterations == paper.i_max
    f = tmp_path / "c.yaml"
    f.write_text("preset: paper\ns: 8\n")
    c = resolve_config({"i_max": 3}, f)
    assert (c.preset, c.s, c.i_max, c.sto_stage, c.sto_samples) == ("paper", 8, 3, False, 8)
    assert resolve_config({}, None, ["preset=default"]).sto_stage is True
    with pytest.raises(ConfigError, match="preset: expected one of default, paper"):
        resolve_config({}, None, ["preset=fast"])


def test_scene_sets() -> None:
    assert parse_scene_set("3").seeds == (0, 1, 2)
    assert parse_scene_set("100:103").seeds == (100, 101, 102)
    for bad, msg in (("0", "count >= 1"), ("5:5", "A < B"), ("/no/such/*.yaml", "no file")):
        with pytest.raises(ConfigError, match=msg):
            parse_scene_set(bad)


def test_bench_search_writes_its_json_and_anytime_figure(tmp_path, capsys) -> None:
    from _cli import run_cli

    out = tmp_path / "bench"
    argv = ["bench", "search", "--scenes", "1000:1001", "--variants", "paper,default",
            "--planners", "sto", "--budgets", "0.2", "--out", str(out)]
    assert run_cli(argv) == 0
    result = json.loads((out / "search.json").read_text())
    assert [(r["variant"], r["planner"], r["budget"]) for r in result["runs"]] == [
        ("paper", "sto", 0.2), ("default", "sto", 0.2)]
    assert all(r["scenes"] == 1 and 0 <= r["feasible_rate"] <= 1 for r in result["runs"])
    assert (out / "search.png").stat().st_size > 10_000
    capsys.readouterr()
    assert run_cli(["bench", "search", "--variants", "fastest", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown search variant 'fastest'" in err[0]


def test_an_experiment_on_a_folder_of_scene_files_resumes_on_them(tmp_path) -> None:
    from ocl.catalog import save
    from ocl.experiment.runner import run_experiment

    folder = tmp_path / "mine"
    folder.mkdir()
    save(reach_scene(), folder / "reach.yaml")
    out = tmp_path / "exp"
    tiny = QUICK.replace(sto_i_max=1, i_max=1, mpc_iterations=1)
    first = run_experiment(out, scenes=str(folder), methods=("ol",), plan_backend="mujoco",
                           exec_backend="mujoco", config=tiny)
    assert (first.total, first.ran) == (1, 1)
    again = run_experiment(out, resume=True)  # the stored scene set, not 20 generated scenes
    assert (again.total, again.ran, again.skipped) == (1, 0, 1)
    with pytest.raises(ConfigError, match="--scenes"):
        run_experiment(out, scenes="3", methods=("ol",), plan_backend="mujoco",
                       exec_backend="mujoco", config=tiny, resume=True)


class _Scripted:
    """A scorer whose k-th call scores its samples with the k-th list (feasible, goal cost
    beyond every margin, so no search is ever done by its goal)."""

    def __init__(self, costs_per_call: list[list[float]]) -> None:
        self.calls = iter(costs_per_call)

    def evaluate(self, u: np.ndarray, incumbent=None, *, among_itself: bool = False
                 ) -> Evaluation:
        cost = np.array(next(self.calls), dtype=float)
        s = len(u)
        nominal = Observation(*(np.zeros((s, 1)) for _ in Observation.FIELDS))
        return Evaluation(u, cost, cost, np.full(s, 1e3), cost, cost, np.ones(s, bool), nominal,
                          [None] * s, [None] * s, 0, s)


@pytest.mark.parametrize(("patience", "scores", "iterations_run"), [
    (0, [[9.0]] + [[10.0, 10.0]] * 6, 6),                  # never stalls out: all 6 run
    (2, [[9.0]] + [[10.0, 10.0]] * 6, 2),                  # two worse batches in a row: stop
    (2, [[9.0], [10.0, 10.0], [8.0, 10.0], [10.0, 10.0], [10.0, 10.0], [1.0, 1.0],
         [1.0, 1.0]], 4),                                  # a better plan resets the count
])
def test_patience_stops_a_search_that_stalls(patience, scores, iterations_run) -> None:
    space = Space(np.array([-1.0]), np.array([1.0]), np.array([0.1]), 2)
    result = search(Greedy(GreedyParams(), space), _Scripted(scores),  # type: ignore[arg-type]
                    _ranking(PlannerConfig()), np.zeros((1, 3, 1)), np.random.default_rng(0),
                    6, patience=patience)
    assert len(result.evaluations) == 1 + iterations_run
    assert result.best.cost == min(min(s) for s in scores[:1 + iterations_run])


# ------------------------------------------------------------------ longer horizons


@settings(max_examples=200, deadline=None)
@given(st.floats(0.1, 10.0), st.integers(1, 600), st.sampled_from([1, 8, 40, 200]))
def test_longer_horizons_grow_from_the_scenes_up_to_the_cap(extend, n, substeps) -> None:
    params = SearchParams(extend_horizon=extend)
    longer = longer_horizons(params, n, substeps)
    top = min(math.floor(extend * n + 1e-9), MAX_PLAN_STEPS // substeps)
    assert list(longer) == sorted(set(longer)) and all(h > n for h in longer)
    assert (longer == ()) == (top <= n)
    if longer:
        assert longer[-1] == top  # the cap is tried
        assert longer[0] == min(math.ceil(n * 1.4 - 1e-9), top)
        steps = np.diff((n, *longer))
        assert steps.max() <= max(1, math.ceil(0.4 * n))


def _short(horizon: int):
    """The reach scene with too few steps to get there (the target 0.3 m away, 0.1 m a
    step at most)."""
    scene = reach_scene()
    return dataclasses.replace(scene, task=dataclasses.replace(scene.task, horizon=horizon))


@pytest.mark.parametrize("kind", ["sto", "robust"])
def test_an_infeasible_first_plan_tries_longer_horizons_until_one_is_feasible(kind) -> None:
    scene = _short(2)
    on = QUICK.replace(extend_horizon=2.5)  # horizons 3, 4 and 5 after 2
    with create_backend("mujoco", scene) as be:
        be.settle()
        obs = be.observe()
        short = Planner(be, QUICK.replace(extend_horizon=1.0), kind).plan(obs)
        long, again = (Planner(be, on, kind).plan(obs) for _ in range(2))
    assert short.horizon == 2 and not short.feasible
    assert long.feasible and long.horizon in (3, 4, 5)
    stages = [s.stage for s in long.iterations]
    horizons = list(dict.fromkeys(s.horizon for s in long.iterations))
    assert horizons == list(range(2, long.horizon + 1))  # in turn, up to the first feasible
    for s in long.iterations:  # the longer searches' stage names say their horizon
        if s.stage != "main" or kind == "sto":
            assert (f"N={s.horizon}" in s.stage) == (s.horizon != 2)
    if kind == "robust":  # the robust search runs over the horizon the STO stage ended on
        assert stages[-1] == "main" and long.iterations[-1].horizon == long.horizon
        assert long.segment_metrics is not None
        assert long.segment_metrics.shape == (long.horizon + 1, long.horizon + 1)
    np.testing.assert_array_equal(long.controls, again.controls)  # same seed, same plan
    method = "ol" if kind == "sto" else "rol"
    assert long.physics_steps <= plan_steps(scene, on, method)
    # a plan feasible at the scene's horizon never tries a longer one
    with create_backend("mujoco", reach_scene()) as be:
        be.settle()
        plan = Planner(be, on, kind).plan(be.observe())
    assert plan.feasible and plan.horizon == 5
    assert not any("N=" in s.stage for s in plan.iterations)
    assert {s.horizon for s in plan.iterations} == {5}


@pytest.mark.parametrize("method", ["ol", "rol"])
def test_a_plan_that_tries_every_horizon_simulates_the_estimated_steps(method) -> None:
    """Too short to be feasible at 1 step or 2: every search runs in full, as counted."""
    scene = _short(1)
    cfg = QUICK.replace(extend_horizon=2.0, threshold=1e-9, goal_margin=1e-9, racing=False,
                        portfolio="none")
    with create_backend("mujoco", scene) as be:
        be.settle()
        plan = Planner(be, cfg, METHOD_OBJECTS[method].planner).plan(be.observe())
    assert not plan.feasible and plan.horizon == 2
    assert plan.physics_steps == plan_steps(scene, cfg, method)
    assert METHOD_OBJECTS[method].work(scene, cfg) == plan_steps(scene, cfg, method) + \
        2 * scene.task.substeps  # the longest plan, executed


def test_ocl_plan_says_which_longer_horizons_it_tried(tmp_path, capsys) -> None:
    """``ocl plan`` on a scene too short for its reach names the horizon it ended with and
    every longer one it tried; the paper's setting (none) says nothing of horizons."""
    from _cli import run_captured

    from ocl.catalog import dumps

    path = tmp_path / "short.yaml"
    path.write_text(dumps(_short(2)))
    base = ["plan", "--scene", str(path), "--method", "ol", "--set", "sto_s=4",
            "--set", "sto_i_max=3", "--set", "portfolio=none"]
    code, out, _ = run_captured([*base, "--set", "extend_horizon=2.5"], capsys)
    assert code == 0, out
    line = next(ln for ln in out.splitlines() if "horizon:" in ln)
    n = int(line.split("horizon:")[1].split()[0])
    assert n in (3, 4, 5)
    assert f"tried {', '.join(str(k) for k in range(3, n + 1))} in turn" in line
    code, out, _ = run_captured([*base, "--set", "extend_horizon=1"], capsys)
    assert code == 0 and "horizon:" not in out
