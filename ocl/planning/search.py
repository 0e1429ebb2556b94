"""The sampling search shared by STO and RobustSTO: scored batches, ranking, the update rule,
stopping, and the detour candidates of a first batch (see ``docs/design.md``, "Search")."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ocl.backend import Observation
from ocl.config import SearchParams


@dataclass(frozen=True)
class IterationStats:
    """One iteration of the optimiser. Iteration 0 evaluates the initial candidates."""

    iteration: int
    cost: float
    """The accepted cost after this iteration (J_R for RobustSTO/CP, J for STO)."""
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


def detour_count(horizon: int, joints: int, levels: int) -> int:
    """How many detours :func:`detour_candidates` makes: ``2 m levels`` (none for a
    horizon of one step, which has no room to swing out and back)."""
    return 0 if levels <= 0 or horizon < 2 else 2 * joints * levels


def detour_candidates(initial: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                      levels: int, scale: float) -> np.ndarray:
    """Variants of ``initial`` (N, m) that swing out and back along each joint: for every
    joint ``j``, sign ``±`` and level ``l = 1..levels``, add ``± l/levels · scale · b_j``
    times a one-period sine over the horizon (out in the first half, back in the second, so
    the joint ends where the initial candidate ends, up to clipping). For the planar
    gripper the y joint gives left and right detours around a blocker, the yaw joint
    swinging approaches. ``(2 m levels, N, m)``, clipped to ``[lower, upper]``."""
    n, m = initial.shape
    if detour_count(n, m, levels) == 0:
        return np.zeros((0, n, m))
    bound = np.maximum(upper, -lower)
    wave = np.sin(2 * np.pi * (np.arange(n) + 0.5) / n)  # sums to zero over the horizon
    out = []
    for j in range(m):
        for level in range(1, levels + 1):
            for sign in (1.0, -1.0):
                u = initial.copy()
                u[:, j] += sign * level / levels * scale * bound[j] * wave
                out.append(u)
    return np.clip(np.stack(out), lower, upper)


Progress = Callable[[IterationStats], None]
Evaluator = Callable[[np.ndarray, "Search", "tuple[float, ...] | None"], "Evaluation"]
"""``evaluate_batch(samples, search, incumbent)``: score samples (S, N, m); with an
``incumbent`` key, samples that cannot rank below it may be left unscored (cost ``inf``)."""


@dataclass(frozen=True, eq=False)
class Evaluation:
    """A scored batch of ``S`` control samples (S, N, m).

    cost: (S,) the objective (``J`` for STO, ``J_R`` for RobustSTO/CP); J, terminal (``L_N``),
    E_e, E_m (NaN for STO), feasible: (S,); nominal: Observation (S, N+1, ...);
    matrices: per sample ``(E^r_e, E^r_m)`` (N+1, N+1) or ``None``; samples: per sample the
    perturbed rollouts (W, N_c, N+1, ...) or ``None``.
    """

    controls: np.ndarray
    cost: np.ndarray
    J: np.ndarray
    terminal: np.ndarray
    E_e: np.ndarray
    E_m: np.ndarray
    feasible: np.ndarray
    nominal: Observation
    matrices: list[tuple[np.ndarray, np.ndarray] | None]
    samples: list[Observation | None]
    physics_steps: int
    rollouts: int
    sample_steps: np.ndarray | None = None
    """(S,) physics steps spent on each sample (racing spends less on losers)."""

    def __len__(self) -> int:
        return int(self.cost.shape[0])

    def pick(self, k: int) -> Candidate:
        return Candidate(
            controls=self.controls[k], cost=float(self.cost[k]), J=float(self.J[k]),
            terminal=float(self.terminal[k]), E_e=float(self.E_e[k]),
            E_m=float(self.E_m[k]), feasible=bool(self.feasible[k]),
            nominal=self.nominal[k], matrices=self.matrices[k], samples=self.samples[k])


@dataclass(frozen=True, eq=False)
class Candidate:
    """One scored plan: controls (N, m) and the scalars the search compares."""

    controls: np.ndarray
    cost: float
    J: float
    terminal: float
    E_e: float
    E_m: float
    feasible: bool
    nominal: Observation
    matrices: tuple[np.ndarray, np.ndarray] | None
    samples: Observation | None


class Search:
    """The sampling loop shared by STO and RobustSTO: ranking, update rule and stopping.

    ``acceptance="cost"`` ranks by the objective alone (the paper); ``"feasible_first"``
    ranks feasible plans whose goal cost is within ``goal_margin · α`` (``alpha``, the
    task's goal level) first, then other feasible plans, then the rest, each tier by the
    objective; a RobustSTO search stops only at a plan robust by ``threshold``.
    ``optimizer="greedy"`` samples around the best plan and keeps a better sample (the paper);
    ``"cem"`` samples around a mean that moves toward the ``elites`` best plans seen in the
    iteration (the best plan so far among them), with the noise set to their spread
    (never below ``noise_floor`` of the initial noise). The best plan found is returned.
    """

    def __init__(self, config: SearchParams, alpha: float, robust: bool, lower: np.ndarray,
                 upper: np.ndarray, nu: np.ndarray, samples: int,
                 threshold: float = 1.2) -> None:
        self.config = config
        self.alpha = alpha
        self.robust = robust
        self.lower, self.upper = lower, upper
        self.nu = nu
        self.samples = samples
        self.threshold = threshold

    def key(self, c: Candidate) -> tuple[float, ...]:
        return self.key_of(c.feasible, c.terminal, c.cost)

    def key_of(self, feasible: bool, terminal: float, cost: float) -> tuple[float, ...]:
        """The ranking key of a plan: smaller is better (see the class docstring)."""
        if self.config.acceptance == "cost":
            return (cost,)
        tier = 2.0
        if feasible:
            tier = 0.0 if terminal <= self.config.goal_margin * self.alpha else 1.0
        return (tier, cost)

    def done(self, c: Candidate) -> bool:
        if not c.feasible or c.terminal > self.config.goal_margin * self.alpha:
            return False
        return not self.robust or c.E_e <= self.threshold

    def run(self, evaluate_batch: Evaluator, starts: np.ndarray,
            rng: np.random.Generator, iterations: int, stage: str,
            stats: list[IterationStats], progress: Progress | None,
            patience: int = 0) -> tuple[Candidate, list]:
        """Evaluate ``starts`` (K, N, m), then search for ``iterations`` iterations (fewer
        once ``patience > 0`` iterations in a row found no better plan). Every iteration's
        batch is evaluated against the best plan so far (``evaluate_batch(samples, self,
        best_key)``, so that an evaluator may stop with samples that cannot beat it; the
        greedy update only needs the winner). Returns the best candidate and the list of
        every evaluation (for seeding)."""
        cfg = self.config
        t = time.perf_counter()
        ev = evaluate_batch(starts, self, None)
        evals = [ev]
        order = self._order(ev)
        best = ev.pick(order[0])
        self._record(stats, 0, best, best.cost, True, t, ev, stage, progress, order[0])
        mean = best.controls
        sigma = np.broadcast_to(self.nu, mean.shape).astype(float)
        floor = cfg.noise_floor * sigma
        n_elite = max(1, min(cfg.elites, self.samples))
        stalled = 0
        for it in range(1, iterations + 1):
            if self.done(best) or (patience > 0 and stalled >= patience):
                break
            t = time.perf_counter()
            noise = rng.normal(0.0, 1.0, size=(self.samples, *mean.shape)) * sigma
            centre = best.controls if cfg.optimizer == "greedy" else mean
            samples = np.clip(centre[None] + noise, self.lower, self.upper)
            # CEM moves toward every elite, so it needs every sample's full score.
            ev = evaluate_batch(samples, self, self.key(best) if cfg.optimizer == "greedy"
                                else None)
            evals.append(ev)
            order = self._order(ev)
            cand = ev.pick(order[0])
            accepted = self.key(cand) < self.key(best)
            if accepted:
                best = cand
            stalled = 0 if accepted else stalled + 1
            if cfg.optimizer == "cem":
                elite = ev.controls[order[:n_elite]]
                if not accepted:  # the best plan so far stays among the elites
                    elite = np.concatenate([elite[:-1], best.controls[None]]) \
                        if n_elite > 1 else best.controls[None]
                a = cfg.cem_smoothing
                mean = (1 - a) * mean + a * elite.mean(axis=0)
                spread = elite.std(axis=0) if len(elite) > 1 else sigma
                sigma = np.maximum((1 - a) * sigma + a * spread, floor)
            else:
                sigma = np.maximum(sigma * cfg.noise_decay, floor)
            self._record(stats, it, best, cand.cost, accepted, t, ev, stage, progress,
                         order[0] if accepted else None)
        return best, evals

    def _order(self, ev: Evaluation) -> list[int]:
        keys = [self.key(ev.pick(k)) for k in range(len(ev))]
        return sorted(range(len(ev)), key=lambda k: keys[k])

    @staticmethod
    def _record(stats: list[IterationStats], it: int, cur: Candidate, sample_cost: float,
                accepted: bool, t0: float, ev: Evaluation, stage: str,
                progress: Progress | None, kept: int | None) -> None:
        if kept is None:
            kept_steps = 0
        elif ev.sample_steps is not None:
            kept_steps = int(ev.sample_steps[kept])
        else:
            kept_steps = int(ev.physics_steps) // len(ev)
        stats.append(IterationStats(it, float(cur.cost), float(sample_cost), accepted,
                                    float(cur.J), float(cur.E_e), float(cur.E_m),
                                    bool(cur.feasible), time.perf_counter() - t0,
                                    int(ev.physics_steps), int(ev.rollouts), stage,
                                    kept_steps))
        if progress:
            progress(stats[-1])
