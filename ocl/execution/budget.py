"""How much physics a command asks for, estimated before it starts; runaway work is refused.

Every planner search is a fixed number of batched rollouts of ``horizon × substeps``
physics steps each (the planner's configuration says how many), so the work of an episode
is known up front to within a small factor: :func:`episode_steps` counts it from above,
without running anything, with the planner's own batch sizes (each method counts its own:
:meth:`ocl.execution.methods.Method.work`). What a step costs depends on the scene: contacts
make it costlier, and a scene of 500 objects steps some 85 times slower than the default
scene (:func:`step_cost`, the model and its measurement in :mod:`ocl.physics_cost`). A
command whose estimate would take longer than :data:`RUNAWAY_S` at :data:`STEPS_PER_SECOND`
per worker, divided by that cost, is refused with one line that gives the estimate, unless
the user passes ``--yes``; one that would take over :data:`NOTICE_S` says so as it starts
(:func:`notice`). Together with the scene bounds (:data:`ocl.scene.bounds.MAX_PLAN_STEPS`)
and the planner's caps, this is what keeps a command the CLI accepted from running for ever.
"""

from __future__ import annotations

from ocl import physics_cost
from ocl.config import PlannerConfig
from ocl.errors import ConfigError
from ocl.scene import Scene

STEPS_PER_SECOND = physics_cost.REFERENCE_RATE
"""Physics steps per second per worker, for estimates, in the default scene: MuJoCo's
batched rollouts on one core of the 2-core reference machine (``ocl plan`` reports its
own)."""
RUNAWAY_S = 24 * 3600.0
"""An estimate above this many seconds is refused without ``--yes``."""
NOTICE_S = 180.0
"""An estimate above this many seconds is announced when the command starts."""


def step_cost(scene: Scene, engine: str | None = None, objects: int | None = None) -> float:
    """What a physics step of ``scene`` costs in ``engine``, in default-scene steps
    (:func:`ocl.physics_cost.step_cost`); ``objects``: count these instead of the scene's
    (a scene that stands in for generated ones)."""
    return physics_cost.step_cost(len(scene.objects) if objects is None else objects, engine)


def episode_steps(scene: Scene, cfg: PlannerConfig, method: str) -> int:
    """Physics steps of one episode of ``method`` in ``scene`` (planning and execution),
    counted from above by the method itself (:meth:`ocl.execution.methods.Method.work`)."""
    from ocl.execution.methods import method as method_of

    return method_of(method).work(scene, cfg)


def plan_steps(scene: Scene, cfg: PlannerConfig, method: str) -> int:
    """Physics steps of ``method``'s first plan in ``scene`` (``ocl plan``), counted from
    the planner's batch sizes (:func:`ocl.planning.planner.plan_steps`)."""
    from ocl.execution.methods import planner_kind
    from ocl.planning.planner import plan_steps as planner_steps

    return planner_steps(cfg, planner_kind(method), scene.robot.n_joints, scene.task.horizon,
                         scene.task.substeps, cfg.task_of(scene).n_candidates)


def seconds(steps: float, cost: float = 1.0, workers: int = 1) -> float:
    """The estimated wall time of ``steps`` physics steps that cost ``cost`` each."""
    return steps * cost / (STEPS_PER_SECOND * max(workers, 1))


def describe(steps: float, workers: int = 1, cost: float = 1.0) -> str:
    """``2.2e+05 physics steps (about 15 s at 15000 steps/s)``, and what a step costs when
    the scene makes it costlier."""
    t = seconds(steps, cost, workers)
    for unit, size in (("years", 365 * 86400.0), ("days", 86400.0), ("h", 3600.0),
                       ("min", 60.0), ("s", 1.0)):
        if t >= size or unit == "s":
            when = f"{t / size:.3g} {unit}"
            break
    rate = STEPS_PER_SECOND * max(workers, 1) / cost
    costlier = (f", a step costing {cost:.3g}x the default scene's, for its objects"
                if cost > 1.05 else "")
    return f"{steps:.3g} physics steps (about {when} at {rate:.0f} steps/s{costlier})"


def check_budget(steps: float, *, workers: int = 1, what: str = "this run",
                 yes: bool = False, cost: float = 1.0) -> float:
    """Refuse ``steps`` (of cost ``cost`` each) when they would take longer than
    :data:`RUNAWAY_S`, unless ``yes``; the estimated seconds."""
    t = seconds(steps, cost, workers)
    if yes or t <= RUNAWAY_S:
        return t
    raise ConfigError(f"{what} needs {describe(steps, workers, cost)}, more than "
                      f"{RUNAWAY_S / 3600:g} h; reduce it (scenes, methods, seeds, "
                      f"s, i_max, n_c, n_w, horizon, objects) or pass --yes to start it "
                      f"anyway")


def notice(steps: float, *, workers: int = 1, what: str = "this run",
           cost: float = 1.0) -> str | None:
    """A line announcing a run estimated to take longer than :data:`NOTICE_S`, else None."""
    if seconds(steps, cost, workers) <= NOTICE_S:
        return None
    return f"{what} needs {describe(steps, workers, cost)}; Ctrl-C stops it"
