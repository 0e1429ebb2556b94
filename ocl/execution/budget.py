"""How much physics a command asks for, estimated before it starts; runaway work is refused.

Every planner search is a fixed number of batched rollouts of ``horizon × substeps``
physics steps each (the planner's configuration says how many), so the work of an episode
is known up front to within a small factor: :func:`episode_steps` counts it from above,
without running anything, with the planner's own batch sizes (each method counts its own:
:meth:`ocl.execution.methods.Method.work`). A command whose estimate would take longer than
:data:`RUNAWAY_S` at :data:`STEPS_PER_SECOND` per worker is refused with one line that
gives the estimate, unless the user passes ``--yes``. Together with the scene bounds
(:data:`ocl.scene.bounds.MAX_PLAN_STEPS`) and the planner's caps, this is what keeps a
command the CLI accepted from running for ever.
"""

from __future__ import annotations

from ocl.config import PlannerConfig
from ocl.errors import ConfigError
from ocl.scene import Scene

STEPS_PER_SECOND = 15_000.0
"""Physics steps per second per worker, for estimates: MuJoCo's batched rollouts of the
default scene on one core of the 2-core reference machine (``ocl plan`` reports its own)."""
RUNAWAY_S = 24 * 3600.0
"""An estimate above this many seconds is refused without ``--yes``."""


def episode_steps(scene: Scene, cfg: PlannerConfig, method: str) -> int:
    """Physics steps of one episode of ``method`` in ``scene`` (planning and execution),
    counted from above by the method itself (:meth:`ocl.execution.methods.Method.work`)."""
    from ocl.execution.methods import method as method_of

    return method_of(method).work(scene, cfg)


def plan_steps(scene: Scene, cfg: PlannerConfig, method: str) -> int:
    """Physics steps of ``method``'s first plan in ``scene`` (``ocl plan``), counted from
    the planner's batch sizes (:func:`ocl.planning.planner.plan_rollouts`)."""
    from ocl.execution.methods import method as method_of
    from ocl.planning.planner import plan_rollouts

    n = scene.task.horizon
    rollouts = plan_rollouts(cfg, method_of(method).planner, scene.robot.n_joints, n,
                             cfg.task_of(scene).n_candidates)
    return rollouts * n * scene.task.substeps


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
