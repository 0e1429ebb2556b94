"""How much physics a command asks for, estimated before it starts; runaway work is refused.

Every planner search is a fixed number of batched rollouts of ``horizon × substeps``
physics steps each (the planner's configuration says how many), so the work of an episode
is known up front to within a small factor: :func:`episode_steps` counts it from above,
without running anything. A command whose estimate would take longer than
:data:`RUNAWAY_S` at :data:`STEPS_PER_SECOND` per worker is refused with one line that
gives the estimate, unless the user passes ``--yes``. Together with the scene bounds
(:data:`ocl.scene.bounds.MAX_PLAN_STEPS`) and the planner's caps, this is what keeps a
command the CLI accepted from running for ever.
"""

from __future__ import annotations

import math

from ocl.config import PlannerConfig
from ocl.errors import ConfigError
from ocl.scene import Scene

STEPS_PER_SECOND = 15_000.0
"""Physics steps per second per worker, for estimates: MuJoCo's batched rollouts of the
default scene on one core of the 2-core reference machine (``ocl plan`` reports its own)."""
RUNAWAY_S = 24 * 3600.0
"""An estimate above this many seconds is refused without ``--yes``."""


def _rollouts_sto(samples: int, iterations: int) -> int:
    return samples * (iterations + 1)


def _rollouts_robust(cfg: PlannerConfig, n_w: int) -> int:
    per_sample = ((n_w + 1) * (1 + cfg.n_c) if cfg.world_nominal == "per_world"
                  else 1 + cfg.n_c * (n_w + 1))
    candidates = 1 + cfg.detours
    return (cfg.s * (cfg.i_max + 1) + candidates) * per_sample


def plan_rollouts(cfg: PlannerConfig, method: str) -> int:
    """Rollouts of one plan by ``method`` (``ol``: STO; ``rol``/``ocl``: RobustSTO; ``cp``:
    RobustSTO on the nominal model only), counted from above."""
    sto = _rollouts_sto(cfg.sto_samples, cfg.sto_iterations) * (1 + cfg.detours)
    if method == "ol":
        return sto
    robust = _rollouts_robust(cfg, 0 if method == "cp" else cfg.n_w)
    return robust + (sto if cfg.sto_stage else 0)


def episode_steps(scene: Scene, cfg: PlannerConfig, method: str) -> int:
    """Physics steps of one episode of ``method`` in ``scene`` (planning and execution),
    counted from above."""
    n = scene.task.horizon
    plan = n * scene.task.substeps
    mpc_step = cfg.sto_samples * (cfg.mpc_iterations + 1) * plan
    cc_steps = math.ceil(cfg.cc_step_budget * n)
    if method == "cc":
        return cc_steps * (mpc_step + scene.task.substeps)
    steps = plan_rollouts(cfg, "rol" if method == "ocl" else method) * plan + plan
    if method == "ocl":
        steps += (n + (cc_steps if cfg.ocl_recovery else 0)) * mpc_step
    return steps


def describe(steps: float, workers: int = 1) -> str:
    """``2.2e+05 physics steps (about 15 s at 15000 steps/s)``."""
    seconds = steps / (STEPS_PER_SECOND * max(workers, 1))
    for unit, size in (("years", 365 * 86400.0), ("days", 86400.0), ("h", 3600.0),
                       ("min", 60.0), ("s", 1.0)):
        if seconds >= size or unit == "s":
            when = f"{seconds / size:.3g} {unit}"
            break
    per = f"{STEPS_PER_SECOND * max(workers, 1):.0f} steps/s"
    return f"{steps:.3g} physics steps (about {when} at {per})"


def check_budget(steps: float, *, workers: int = 1, what: str = "this run",
                 yes: bool = False) -> None:
    """Refuse ``steps`` when they would take longer than :data:`RUNAWAY_S`, unless ``yes``."""
    if yes or steps / (STEPS_PER_SECOND * max(workers, 1)) <= RUNAWAY_S:
        return
    raise ConfigError(f"{what} needs {describe(steps, workers)}, more than "
                      f"{RUNAWAY_S / 3600:g} h; reduce it (scenes, methods, seeds, "
                      f"s, i_max, n_c, n_w, horizon) or pass --yes to start it anyway")
