"""Optimisers as plug-ins: the built-in ones, their parameters, and one from another
package (the README's "Adding an optimiser") through ``ocl``, ``ocl experiment`` and
``ocl view``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _scenes import reach_scene
from hypothesis import given, settings
from hypothesis import strategies as st

from ocl.catalog import to_dict
from ocl.config import PlannerConfig, resolve_config
from ocl.engines import create_backend
from ocl.errors import ConfigError
from ocl.optimizers import available_optimizers, optimizer_type, register_optimizer
from ocl.optimizers.base import Scores, Space
from ocl.optimizers.mppi import softmax_weights
from ocl.planning.planner import Planner

ROOT = Path(__file__).resolve().parent.parent
QUICK = dict(n_c=2, n_w=1, s=3, i_max=2, sto_s=4, sto_i_max=3, seed=5)


def test_the_built_in_optimisers_are_registered_with_their_parameters() -> None:
    assert available_optimizers()[:4] == ["greedy", "paper", "cem", "mppi"]
    assert PlannerConfig().optimizer == "greedy"
    assert PlannerConfig.from_preset("paper").optimizer == "paper"
    cem = resolve_config({}, None, ["optimizer=cem", "elites=2", "cem_smoothing=0.5"])
    assert (cem.elites, cem.cem_smoothing) == (2, 0.5)
    assert "elites" in cem.to_dict() and "noise_decay" not in cem.to_dict()
    assert PlannerConfig(optimizer="mppi", temperature=0.3).temperature == 0.3
    # another optimiser's parameter names the optimiser it belongs to
    with pytest.raises(ConfigError, match="elites belongs to optimizer cem, but the "
                                          "optimizer is 'greedy'"):
        resolve_config({}, None, ["elites=2"])
    with pytest.raises(ConfigError, match="planner parameter temperature: expected a number "
                                          r"in \(0, 1e\+06\]"):
        resolve_config({}, None, ["optimizer=mppi", "temperature=0"])
    with pytest.raises(ConfigError, match="optimizer: expected a registered optimiser"):
        resolve_config({}, None, ["optimizer=adam"])
    # changing the optimiser starts its parameters from their defaults
    assert PlannerConfig(optimizer="cem", elites=2).replace(optimizer="mppi").temperature == 0.1


def _space(m: int = 2, batch: int = 5) -> Space:
    return Space(-np.ones(m), np.ones(m), np.full(m, 0.2), batch)


def _scores(controls: np.ndarray, cost: np.ndarray, tier: np.ndarray | None = None) -> Scores:
    tier = np.zeros(len(cost), dtype=int) if tier is None else tier
    keys = tuple((float(t), float(c)) for t, c in zip(tier, cost, strict=True))
    order = np.array(sorted(range(len(cost)), key=lambda k: keys[k]))
    return Scores(controls, cost, tier, keys, order)


@pytest.mark.parametrize("name", ["greedy", "paper", "cem", "mppi"])
def test_each_optimiser_samples_batches_and_moves_toward_better_scores(name: str) -> None:
    cls = optimizer_type(name)
    opt = cls(cls.params_type(), _space())
    rng = np.random.default_rng(0)
    start = np.zeros((1, 4, 2))
    state = opt.init(_scores(start, np.array([10.0])))
    batch = opt.sample(state, rng)
    assert batch.shape == (5, 4, 2)
    # the sample nearest to +0.5 everywhere is the best
    target = np.full((4, 2), 0.5)
    cost = np.array([float(np.sum((u - target) ** 2)) for u in batch])
    before = float(np.sum((opt.sample(state, np.random.default_rng(1)).mean(axis=0)
                           - target) ** 2))
    state = opt.update(state, _scores(batch, cost))
    after = float(np.sum((opt.sample(state, np.random.default_rng(1)).mean(axis=0)
                          - target) ** 2))
    assert after < before
    # only the greedy updates race: only a sample that beats the incumbent changes them
    assert (opt.incumbent(state) is not None) == (name in ("greedy", "paper"))


@settings(max_examples=60, deadline=None)
@given(cost=st.lists(st.floats(0, 1e6), min_size=1, max_size=12),
       tiers=st.data(), temperature=st.floats(1e-3, 10.0))
def test_mppi_weights_are_a_distribution_over_the_best_tier(cost, tiers, temperature) -> None:
    c = np.array(cost)
    t = np.array(tiers.draw(st.lists(st.integers(0, 2), min_size=len(c), max_size=len(c))))
    w = softmax_weights(c, t, temperature)
    assert np.all(w >= 0) and w.sum() == pytest.approx(1.0)
    assert np.all(w[t != t.min()] == 0)
    best = np.flatnonzero(t == t.min())
    assert w[best[np.argmin(c[best])]] == pytest.approx(w.max())


def test_mppi_at_a_low_temperature_follows_the_best_sample() -> None:
    c = np.array([3.0, 1.0, 2.0])
    assert softmax_weights(c, np.zeros(3, int), 1e-3)[1] == pytest.approx(1.0)
    assert softmax_weights(np.array([np.inf, 2.0]), np.zeros(2, int), 0.1)[0] == 0.0


def test_the_paper_optimiser_is_the_greedy_update_without_options() -> None:
    paper = PlannerConfig.from_preset("paper", **QUICK)
    greedy = paper.replace(optimizer="greedy")
    with create_backend("mujoco", reach_scene()) as be:
        be.settle()
        obs = be.observe()
        a = Planner(be, paper, "robust").plan(obs)
        b = Planner(be, greedy, "robust").plan(obs)
    np.testing.assert_array_equal(a.controls, b.controls)
    assert [s.accepted for s in a.iterations] == [s.accepted for s in b.iterations]


@pytest.mark.parametrize("name", ["cem", "mppi"])
def test_optimisers_without_an_incumbent_score_every_sample(name: str) -> None:
    """CEM's elites and MPPI's weights need every sample's full score: their robust batches
    are not raced (the first batch, which only seeds them, may be). A goal margin no plan
    meets keeps the search from stopping at its first batch, whatever the engine's numbers
    (MuJoCo 4.0.1 finds this scene's first batch done)."""
    cfg = PlannerConfig(optimizer=name, **QUICK, goal_margin=1e-6)
    with create_backend("mujoco", reach_scene()) as be:
        be.settle()
        plan = Planner(be, cfg, "robust").plan(be.observe())
    main = [s for s in plan.iterations if s.stage == "main"]
    per = (cfg.n_w + 1) * (1 + cfg.n_c)
    assert len(main) > 1
    assert all(s.rollouts == cfg.s * per for s in main[1:])


# ------------------------------------------------------------------- from another package


def readme_optimizer() -> str:
    """The complete optimiser module of the README's "Adding an optimiser"."""
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Adding an optimiser"):]
    return section.split("```python\n", 1)[1].split("```", 1)[0]


@pytest.fixture
def shooting_package(tmp_path: Path) -> Path:
    """The README's module, installed the way an entry point is found."""
    pkg = tmp_path / "site"
    pkg.mkdir()
    (pkg / "shooting.py").write_text(readme_optimizer())
    info = pkg / "shooting_optimizer-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: shooting-optimizer\n"
                                   "Version: 0.1\n")
    (info / "entry_points.txt").write_text("[ocl.optimizers]\nshooting = shooting:Shooting\n")
    return pkg


def _ocl(args: list[str], pkg: Path, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(pkg)}
    return subprocess.run([sys.executable, "-m", "ocl.cli", *args], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=600)


TINY = ["--set", "n_c=2", "--set", "n_w=1", "--set", "s=2", "--set", "i_max=1",
        "--set", "sto_s=3", "--set", "sto_i_max=2", "--set", "mpc_iterations=1"]


def test_an_optimiser_from_another_package_runs_through_ocl_experiment_and_view(
        tmp_path: Path, shooting_package: Path) -> None:
    out = _ocl(["optimizers"], shooting_package, tmp_path)
    assert out.returncode == 0, out.stderr
    assert "shooting" in out.stdout and "spread=1.0" in out.stdout
    scene = tmp_path / "reach.yaml"
    scene.write_text(json.dumps(to_dict(reach_scene())))
    mine = ["--set", "optimizer=shooting", "--set", "spread=0.5"]

    out = _ocl(["plan", "--scene", str(scene), "--method", "ol", "--json", *TINY, *mine],
               shooting_package, tmp_path)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["planner"] == "sto" and len(report["iterations"]) >= 1

    out = _ocl(["--scene", str(scene), "--method", "ocl", "--json", *TINY, *mine],
               shooting_package, tmp_path)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["config"]["optimizer"] == "shooting"

    out = _ocl(["experiment", "--scenes", str(scene), "--methods", "ol,cc", "--out",
                str(tmp_path / "exp"), "--workers", "2", "--no-progress", *TINY, *mine],
               shooting_package, tmp_path)
    assert out.returncode == 0, out.stderr
    assert "2 episodes (2 run now, 0 already stored, 0 errors now)" in out.stdout

    html = tmp_path / "view.html"
    out = _ocl(["view", str(tmp_path / "exp"), "--episode", f"{reach_scene().name}/cc/0",
                "--export", str(html)], shooting_package, tmp_path)
    assert out.returncode == 0, out.stderr
    assert html.stat().st_size > 10_000

    out = _ocl(["plan", "--scene", str(scene), "--method", "ol", *TINY,
                "--set", "optimizer=shooting", "--set", "spread=0"], shooting_package,
               tmp_path)
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        "ocl: error: --set: planner parameter spread: expected a number in (0, 10], got 0"]


def test_an_optimiser_registered_at_run_time_reaches_worker_processes(
        tmp_path: Path, shooting_package: Path) -> None:
    from ocl.experiment.runner import run_experiment

    sys.path.insert(0, str(shooting_package))
    try:
        register_optimizer("shooting_rt", "shooting:Shooting")
        cfg = PlannerConfig(optimizer="shooting_rt", spread=0.5, n_c=2, n_w=1, s=2, i_max=1,
                            sto_s=2, sto_i_max=1, mpc_iterations=1)
        r = run_experiment(tmp_path / "exp", scenes=[reach_scene()], methods=("ol", "cp"),
                           workers=2, plan_backend="mujoco", exec_backend="mujoco",
                           config=cfg)
        assert (r.ran, r.errors) == (2, 0)
    finally:
        sys.path.remove(str(shooting_package))


def _unreachable():
    """A target beyond what one control step can reach: every first plan is infeasible."""
    d = to_dict(reach_scene())
    d["task"] = {**d["task"], "horizon": 1}
    from ocl.catalog import from_dict

    return from_dict(d)


@pytest.mark.parametrize("kind", ["sto", "robust"])
def test_a_portfolio_is_tried_while_the_first_plan_is_infeasible(kind: str) -> None:
    from ocl.execution.budget import plan_steps

    cfg = PlannerConfig(**QUICK, portfolio="mppi,mixture", racing=False)
    scene = _unreachable()
    with create_backend("mujoco", scene) as be:
        be.settle()
        obs = be.observe()
        plan = Planner(be, cfg, kind).plan(obs)  # type: ignore[arg-type]
        warm = Planner(be, cfg, kind).plan(obs, plan.controls, iterations=1)
    first = "main" if kind == "sto" else "sto"
    stages = list(dict.fromkeys(s.stage for s in plan.iterations))
    assert stages[:3] == [first, f"{first}:mppi", f"{first}:mixture"]
    assert not plan.feasible
    method = "ol" if kind == "sto" else "rol"
    assert plan.physics_steps == plan_steps(scene, cfg, method)  # every search ran out
    assert all(":" not in s.stage for s in warm.iterations)  # re-plans never try more
    with create_backend("mujoco", reach_scene()) as be:
        be.settle()
        easy = Planner(be, cfg, kind).plan(be.observe())  # type: ignore[arg-type]
    assert easy.feasible and all(":" not in s.stage for s in easy.iterations)


@pytest.mark.parametrize("text", ["none", "", " None "])
def test_no_portfolio(text: str) -> None:
    """``portfolio = none`` (what ``--set`` can say) and nothing both switch it off; the
    default tries MPPI; an unknown name is refused."""
    assert PlannerConfig(portfolio=text).search.portfolio_names == ()
    assert PlannerConfig().search.portfolio_names == ("mppi",)
    assert PlannerConfig.from_preset("paper").search.portfolio_names == ()
    with pytest.raises(ConfigError, match="portfolio"):
        PlannerConfig(portfolio="mppi,nope")
