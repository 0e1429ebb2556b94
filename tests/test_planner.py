"""STO / RobustSTO / CP on real engines, on tiny scenes with small budgets."""

from __future__ import annotations

import numpy as np
import pytest
from _scenes import free_scene, reach_scene

from ocl.backend import PhysicsBackend
from ocl.config import PlannerConfig
from ocl.engines import available_backends, create_backend
from ocl.errors import PlanningError
from ocl.planning.planner import Planner
from ocl.tasks import task_of

BACKENDS = available_backends()


# The paper's search (greedy on the objective, one candidate): the properties below are
# Alg. 2's; the default search's parts are tested in test_search.py.
SMALL = PlannerConfig.from_preset("paper", n_c=2, n_w=2, s=3, i_max=3, seed=11)


class CountingBackend:
    """Wraps a backend and records every rollout batch it is handed."""

    def __init__(self, inner: PhysicsBackend) -> None:
        self.inner = inner
        self.batches = []

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def rollout(self, batch):
        self.batches.append(batch)
        return self.inner.rollout(batch)


@pytest.fixture(params=BACKENDS)
def backend(request):
    with create_backend(request.param, reach_scene(), workers=2) as be:
        be.settle()
        yield be


@pytest.mark.parametrize("world_nominal", ["per_world", "shared"])
def test_one_batch_per_iteration_of_the_stated_size(backend, world_nominal) -> None:
    c = SMALL.replace(world_nominal=world_nominal)
    counting = CountingBackend(backend)
    result = Planner(counting, c, "robust").plan(backend.observe())
    assert len(counting.batches) == len(result.iterations)
    # per_world (docs/design.md): every world has its own nominal; shared: the paper's count
    per_sample = ((1 + c.n_c) * (c.n_w + 1) if world_nominal == "per_world"
                  else 1 + c.n_c * (c.n_w + 1))
    assert counting.batches[0].size == per_sample
    for b in counting.batches[1:]:
        assert b.size == c.s * per_sample
        assert len(b.worlds) == c.n_w + 1
    # worlds are drawn once per planning call, not per iteration
    assert all(b.worlds == counting.batches[0].worlds for b in counting.batches)


def test_cp_ignores_randomised_worlds(backend) -> None:
    counting = CountingBackend(backend)
    Planner(counting, SMALL, "cp").plan(backend.observe())
    for b in counting.batches:
        assert b.worlds == (backend.params,)
        assert np.all(b.world_index == 0)
    assert counting.batches[-1].size == SMALL.s * (1 + SMALL.n_c)


def test_accepted_cost_never_increases_and_controls_in_bounds(backend) -> None:
    result = Planner(backend, SMALL.replace(i_max=4), "robust").plan(backend.observe())
    costs = [s.cost for s in result.iterations]
    assert all(b <= a for a, b in zip(costs, costs[1:], strict=False))
    lo, hi = backend.scene.robot.velocity_lower, backend.scene.robot.velocity_upper
    assert np.all(result.controls >= lo) and np.all(result.controls <= hi)
    for s in result.iterations[1:]:
        assert s.accepted == (s.best_sample_cost < costs[s.iteration - 1])


def test_same_seed_same_plan_bit_for_bit(backend) -> None:
    obs = backend.observe()
    a = Planner(backend, SMALL, "robust").plan(obs)
    b = Planner(backend, SMALL, "robust").plan(obs)
    c = Planner(backend, SMALL.replace(seed=12), "robust").plan(obs)
    assert np.array_equal(a.controls, b.controls)
    assert np.array_equal(a.segment_metrics, b.segment_metrics, equal_nan=True)
    # another seed draws other worlds and perturbations
    assert a.worlds != c.worlds
    assert not np.array_equal(a.perturbed.positions, c.perturbed.positions)


def test_planning_leaves_the_live_world_alone(backend) -> None:
    s0 = backend.get_state()
    Planner(backend, SMALL, "robust").plan(backend.observe())
    assert np.array_equal(backend.get_state(), s0)


@pytest.mark.parametrize("name", BACKENDS)
def test_free_space_target_gives_a_feasible_fully_robust_plan(name) -> None:
    with create_backend(name, free_scene()) as be:
        be.settle()
        result = Planner(be, SMALL, "robust").plan(be.observe())
    assert result.feasible and result.robust
    assert result.E_e == pytest.approx(1.0, abs=1e-3)
    assert [tuple(s) for s in result.segments()] == [(0, be.scene.task.horizon, True)]


def test_sto_plan_and_errors(backend) -> None:
    result = Planner(backend, SMALL, "sto").plan(backend.observe())
    assert result.segment_metrics is None and np.isnan(result.E_e)
    with pytest.raises(PlanningError, match="no divergence metrics"):
        result.segments()
    with pytest.raises(PlanningError, match="unknown planner kind"):
        Planner(backend, SMALL, "greedy")
    with pytest.raises(PlanningError, match="at least 1 step"):
        Planner(backend, SMALL, "sto").plan(backend.observe(), horizon=0)
    with pytest.raises(PlanningError, match=r"initial controls must have shape \(5, 3\)"):
        Planner(backend, SMALL, "sto").plan(backend.observe(), np.zeros((5, 2)))


def test_straight_candidate_reaches_the_target_in_free_space() -> None:
    scene = free_scene()
    with create_backend("mujoco", scene) as be:
        obs = be.observe()
        task = task_of(scene)
        (u,) = task.candidates(be, obs, scene.task.horizon)
        assert np.allclose(u, u[0]) and u[0, 0] > 0 and abs(u[0, 1]) < 1e-12
        for step in u:
            be.step(step)
        assert task.goal_cost(be.observe()) < 1.0


def test_detours_start_first_plans_only() -> None:
    # A first plan's first batch holds the candidate and its 2 x 3 detours; a warm-started
    # plan (every MPC re-plan but the recovery's first) holds the warm start alone.
    cfg = PlannerConfig(sto_s=2, sto_i_max=0, detours=1, seed=2)
    with create_backend("mujoco", reach_scene()) as be:
        be.settle()
        obs = be.observe()
        sizes = []
        for kwargs in ({}, {"initial": task_of(be.scene).candidates(
                be, obs, be.scene.task.horizon)[0]}):
            counting = CountingBackend(be)
            Planner(counting, cfg, "sto").plan(obs, **kwargs)
            sizes.append(counting.batches[0].size)
    assert sizes == [7, 1]


@pytest.mark.parametrize("name", BACKENDS)
def test_sleep_plans_are_reproducible_and_leave_the_backend_as_it_was(name) -> None:
    """``sleep``: the same seed gives the same plan, the backend's setting and live world are
    as before, and an engine without sleeping plans exactly as with it off."""
    on = SMALL.replace(sleep="first")
    with create_backend(name, reach_scene(), workers=2) as be:
        be.settle()
        obs, s0 = be.observe(), be.get_state()
        a = Planner(be, on, "robust").plan(obs)
        b = Planner(be, on, "robust").plan(obs)
        off = Planner(be, SMALL, "robust").plan(obs)
        assert not be.sleep
        assert np.array_equal(be.get_state(), s0)
        supported = be.supports_sleep
    assert np.array_equal(a.controls, b.controls)
    assert np.array_equal(a.segment_metrics, b.segment_metrics, equal_nan=True)
    if not supported:
        assert np.array_equal(a.controls, off.controls)
        assert np.array_equal(a.segment_metrics, off.segment_metrics, equal_nan=True)


def test_mujoco_sleep_freezes_a_body_at_rest_and_moves_a_pushed_one() -> None:
    from ocl.backend import RolloutBatch

    with create_backend("mujoco", free_scene(), workers=2) as be:
        be.settle()
        s0 = be.get_state()
        be.set_sleep(True)
        assert be.sleep
        batch = RolloutBatch((be.params,), np.zeros(2, dtype=int), np.tile(s0, (2, 1)),
                             np.tile([0.3, 0.0, 0.0], (2, 4, 1)))
        obs = be.rollout(batch).observations
    far = be.scene.objects.index(next(o for o in be.scene.objects if o.name == "far"))
    target = 1 - far
    # the bystander sleeps after a few steps: exactly still (awake, it creeps ~1e-10 m/s)
    assert np.all(obs.linear_velocities[:, -1, far] == 0.0)
    assert np.abs(obs.positions[:, -1, far] - obs.positions[:, 0, far]).max() < 1e-9
    # the gripper pushes the target: awake bodies still move
    assert np.abs(obs.positions[:, -1, target] - obs.positions[:, 0, target]).max() > 0.01


def test_a_robust_samples_nominal_rollout_is_the_sto_scorers(backend) -> None:
    """RobustSTO's nominal row starts from the observed state itself (not re-placed on the
    surface), so the STO stage's plans keep their scores in the robust search: the same
    controls give the same nominal rollout, ``L_N`` and ``J`` in both scorers; randomised
    worlds move each upright object by the change of its half-height only."""
    from ocl.planning.scoring import Layout, Scorer

    cfg = SMALL.replace(racing=False)
    obs = backend.observe()
    planner = Planner(backend, cfg, "robust")
    worlds = planner._worlds(np.random.default_rng(3))
    robust = Layout.robust(backend, cfg, obs, worlds, np.random.default_rng(4))
    nominal = Layout.nominal(backend, obs, backend.params)
    np.testing.assert_array_equal(robust.states[0], nominal.states[0])
    u_prev = np.asarray(obs.joint_velocities, dtype=float)
    controls = planner._starts(obs, None, backend.scene.task.horizon)
    scores = []
    for layout, ws, rob in ((nominal, (backend.params,), False), (robust, worlds, True)):
        ranking = planner.ranking(rob)
        scorer = Scorer(backend, cfg, planner.task, planner.model, layout, ws, u_prev, None,
                        robust=rob, key_of=ranking.key_of)
        scores.append(scorer.evaluate(controls))
    np.testing.assert_array_equal(scores[0].terminal, scores[1].terminal)
    np.testing.assert_array_equal(scores[0].J, scores[1].J)
    np.testing.assert_array_equal(scores[0].feasible, scores[1].feasible)
    # a randomised world's start: the observation, each upright object moved by its
    # change of half-height (the observed contact depth kept); the nominal world's: itself
    from ocl.planning.uncertainty import scaled_in_world

    scene = backend.scene
    assert scaled_in_world(scene, obs, backend.params).positions.tolist() == \
        obs.positions.tolist()
    for w in worlds[1:]:
        moved = scaled_in_world(scene, obs, w).positions
        for k, o in enumerate(scene.objects):
            want = obs.positions[k, 2] + (o.shape.half_height * (w.size_scale[k] - 1.0)
                                          if o.movable else 0.0)
            assert moved[k, 2] == pytest.approx(want, abs=1e-12)
            assert moved[k, :2].tolist() == obs.positions[k, :2].tolist()
