"""The sampling search every optimiser runs in: ranking, the loop, stopping and statistics
(see ``docs/design.md``, "Search").

The loop is the same whatever proposes the samples: the first batch (the task's candidates,
or a warm start) is scored, the optimiser (:mod:`ocl.optimizers`) is initialised from it,
and each iteration it proposes a batch (clipped to the velocity bounds), the scorer
(:class:`~ocl.planning.scoring.Scorer`) rolls it out and scores it — racing it when the
optimiser exposes an incumbent — and the optimiser learns from the scores. The search keeps
the best plan it has seen by the :class:`Ranking` and stops once that plan is done (feasible
well inside the goal set, and robust for a robust search), after ``iterations``, after
``patience`` iterations in a row without a better plan, or at a wall-clock ``deadline``
(MPC in real time): a batch that could not be finished in the time left is cut to the
samples that can (at the pace of the batches before it), and none is started once none can.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ocl.optimizers.base import Key, Optimizer
from ocl.planning.scoring import Candidate, Evaluation, Scorer


@dataclass(frozen=True)
class IterationStats:
    """One iteration of a search. Iteration 0 evaluates the first batch."""

    iteration: int
    cost: float
    """The best plan's cost after this iteration (J_R for RobustSTO/CP, J for STO)."""
    best_sample_cost: float
    accepted: bool
    J: float
    E_e: float
    E_m: float
    feasible: bool
    wall_time: float
    physics_steps: int
    rollouts: int
    stage: str = "main"
    """``sto`` for the STO stage of a RobustSTO plan, else ``main``."""
    kept_steps: int = 0
    """Physics steps spent on the sample this iteration accepted (iteration 0: the plan it
    starts from); the rest went to samples the search rejected (not in reports)."""
    horizon: int = 0
    """The control steps of the plans this iteration scored (not in reports, whose stage
    names say it where it is not the scene's: ``sto:N=7``)."""


Progress = Callable[[IterationStats], None]


@dataclass(frozen=True)
class Ranking:
    """How plans compare: ``acceptance="cost"`` ranks by the objective alone (the paper);
    ``"feasible_first"`` ranks feasible plans whose goal cost is within ``goal_margin · α``
    (``alpha``, the task's goal level) first, then other feasible plans, then the rest, each
    tier by the objective. A search is done with a plan in the first tier (feasible within
    the margin, for the paper's ranking: feasible), and, when ``robust``, robust by
    ``threshold``."""

    acceptance: str
    goal_margin: float
    alpha: float
    robust: bool
    threshold: float = 1.2

    def key_of(self, feasible: bool, terminal: float, cost: float) -> Key:
        """The ranking key of a plan: smaller is better."""
        if self.acceptance == "cost":
            return (cost,)
        tier = 2.0
        if feasible:
            tier = 0.0 if terminal <= self.goal_margin * self.alpha else 1.0
        return (tier, cost)

    def key(self, c: Candidate) -> Key:
        return self.key_of(c.feasible, c.terminal, c.cost)

    @staticmethod
    def tier_of(key: Key) -> int:
        """The tier of a key (0 for the paper's ranking, which has none)."""
        return int(key[0]) if len(key) > 1 else 0

    def done(self, c: Candidate) -> bool:
        if not c.feasible or c.terminal > self.goal_margin * self.alpha:
            return False
        return not self.robust or c.E_e <= self.threshold


@dataclass(frozen=True, eq=False)
class SearchResult:
    """A search's best plan, every batch it scored (for seeding a later stage) and one
    :class:`IterationStats` per iteration."""

    best: Candidate
    evaluations: tuple[Evaluation, ...]
    stats: tuple[IterationStats, ...]

    def seeds(self, ranking: Ranking, count: int) -> np.ndarray:
        """The ``count`` best distinct plans scored, best first (K <= count, N, m)."""
        pool = [(ranking.key(ev.pick(k)), i, k) for i, ev in enumerate(self.evaluations)
                for k in range(len(ev))]
        pool.sort(key=lambda p: (p[0], p[1], p[2]))
        out: list[np.ndarray] = []
        for _, i, k in pool:
            u = self.evaluations[i].controls[k]
            if not any(np.array_equal(u, v) for v in out):
                out.append(u)
            if len(out) == count:
                break
        return np.stack(out)


def search(optimizer: Optimizer, scorer: Scorer, ranking: Ranking, starts: np.ndarray,
           rng: np.random.Generator, iterations: int, *, stage: str = "main",
           patience: int = 0, progress: Progress | None = None,
           deadline: float | None = None, extend: float = 1.0) -> SearchResult:
    """Score ``starts`` (K, N, m), then run ``optimizer`` for at most ``iterations``
    iterations (see the module docstring); ``rng`` is the planning call's stream;
    ``deadline``: a :func:`time.perf_counter` time after which no batch is rolled out;
    ``extend``: while the best plan is infeasible, keep going up to ``extend × iterations``
    iterations in all."""
    space = optimizer.space
    stats: list[IterationStats] = []
    t = time.perf_counter()
    ev = scorer.evaluate(starts, None, among_itself=True)
    per_sample = (time.perf_counter() - t) / len(starts)
    evals = [ev]
    scores = ev.scores(ranking.key_of, ranking.tier_of)
    best = ev.pick(scores.best)
    stats.append(_stats(0, best, best.cost, True, t, ev, stage, scores.best))
    if progress:
        progress(stats[-1])
    state = optimizer.init(scores)
    stalled = 0
    cap = max(iterations, int(round(extend * iterations)))
    for it in range(1, cap + 1):
        if ranking.done(best) or (patience > 0 and stalled >= patience):
            break
        if it > iterations and best.feasible:
            break  # the extension is for infeasible plans only
        t = time.perf_counter()
        controls = np.clip(optimizer.sample(state, rng), space.lower, space.upper)
        if deadline is not None:
            affordable = int((deadline - t) / max(per_sample, 1e-9))
            if affordable < 1:
                break
            controls = controls[:affordable]
        ev = scorer.evaluate(controls, optimizer.incumbent(state))
        per_sample = (time.perf_counter() - t) / len(controls)
        evals.append(ev)
        scores = ev.scores(ranking.key_of, ranking.tier_of)
        cand = ev.pick(scores.best)
        accepted = scores.keys[scores.best] < ranking.key(best)
        if accepted:
            best = cand
        stalled = 0 if accepted else stalled + 1
        state = optimizer.update(state, scores)
        stats.append(_stats(it, best, cand.cost, accepted, t, ev, stage,
                            scores.best if accepted else None))
        if progress:
            progress(stats[-1])
    return SearchResult(best, tuple(evals), tuple(stats))


def _stats(it: int, cur: Candidate, sample_cost: float, accepted: bool, t0: float,
           ev: Evaluation, stage: str, kept: int | None) -> IterationStats:
    if kept is None:
        kept_steps = 0
    elif ev.sample_steps is not None:
        kept_steps = int(ev.sample_steps[kept])
    else:
        kept_steps = int(ev.physics_steps) // len(ev)
    return IterationStats(it, float(cur.cost), float(sample_cost), accepted, float(cur.J),
                          float(cur.E_e), float(cur.E_m), bool(cur.feasible),
                          time.perf_counter() - t0, int(ev.physics_steps), int(ev.rollouts),
                          stage, kept_steps, int(cur.controls.shape[0]))
