"""The workbench's runs: a plan, and once executed its episode, with what the panel and the
scene show of it.

:func:`plan_run` makes an episode's first plan (:meth:`ocl.execution.executor.Episode.plan`:
the same planning world, settled start and random stream as the episode) and
:func:`execute_run` runs the whole episode (:meth:`Episode.run`: it plans again, exactly as
``ocl`` does, and may re-plan with MPC); both report progress through the episode's
events. A :class:`Run` keeps the plan (controls, metrics, the perturbed rollouts), the
method's segments and the report; :func:`rows` are its numbers for the panel and
:func:`overlays` its lines and points for the 3-D scene, drawn with
:mod:`ocl.view.scene3d`'s helpers in a :class:`Palette` (the latest run in the episode
figure's colours, a kept one faded).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ocl.config import PlannerConfig
from ocl.execution.budget import check_budget, episode_steps, plan_steps
from ocl.execution.episode import EpisodeReport
from ocl.execution.executor import Episode
from ocl.execution.progress_events import Event, Progress, SegmentsPlanned
from ocl.planning.graph import Segment
from ocl.planning.planner import PlanResult
from ocl.scene import Scene
from ocl.view.scene3d import (
    EXECUTED_PATH_COLOR,
    LEGEND,
    Points,
    Polyline,
    Rgb,
    executed_line,
    plan_lines,
    rgb,
    sample_points,
)
from ocl.view.server import legend_html
from ocl.viz import NON_ROBUST_COLOR, ROBUST_COLOR
from ocl.workbench.settings import differences


@dataclass(frozen=True)
class Job:
    """What one plan or execution runs: the scene, the method, the engines and the config
    (its ``seed`` is the episode's)."""

    scene: Scene
    method: str
    plan_backend: str
    exec_backend: str
    config: PlannerConfig

    def episode(self, progress: Progress) -> Episode:
        return Episode(self.scene, self.method, plan_backend=self.plan_backend,
                       exec_backend=self.exec_backend, seed=self.config.seed,
                       config=self.config, progress=progress)


@dataclass(frozen=True, eq=False)
class Run:
    """A finished job: its first ``plan``, the method's ``segments`` of it and, when it was
    executed, the episode's ``report``."""

    job: Job
    plan: PlanResult
    segments: tuple[Segment, ...]
    report: EpisodeReport | None = None


def plan_run(job: Job, progress: Progress, *, yes: bool = False) -> Run:
    """Plan ``job``'s first plan (refused, as ``ocl plan`` refuses it, when its physics
    would take more than a day, unless ``yes``)."""
    check_budget(plan_steps(job.scene, job.config, job.method), yes=yes,
                 what=f"this plan ({job.method})")
    episode = job.episode(progress)
    plan = episode.plan()
    return Run(job, plan, tuple(episode.method.segments(plan, episode.config)))


def execute_run(job: Job, progress: Progress, *, yes: bool = False) -> Run:
    """Run ``job``'s episode (refused as ``ocl`` refuses a runaway one, unless ``yes``)."""
    check_budget(episode_steps(job.scene, job.config, job.method), yes=yes,
                 what=f"this episode ({job.method})")
    planned: list[SegmentsPlanned] = []

    def report(event: Event) -> None:
        if isinstance(event, SegmentsPlanned):
            planned.append(event)
        progress(event)

    result = job.episode(report).run()
    first = planned[0]
    assert first.plan is not None  # the workbench offers the paper's methods, which all plan
    return Run(job, first.plan, tuple(first.segments), result)


# ----------------------------------------------------------------------------- the panel


def _num(v: float, spec: str = ".4g") -> str:
    return format(v, spec) if math.isfinite(v) else "n/a"


def describe_segments(segments: tuple[Segment, ...]) -> str:
    return ", ".join(f"{s.start}-{s.end} {'open-loop' if s.robust else 'MPC'}"
                     for s in segments) or "none"


def rows(run: Run) -> list[tuple[str, str]]:
    """The numbers of ``run`` for the panel: the plan's divergence values and costs, its
    segments and search, and the episode's outcome once executed."""
    p, job = run.plan, run.job
    out = [
        ("method", f"{job.method.upper()} ({p.kind}), seed {job.config.seed}"),
        ("engines", f"plan {job.plan_backend}, execute {job.exec_backend}"),
        ("E^r_e", _num(p.E_e)), ("E^r_m", _num(p.E_m)), ("J", _num(p.J)),
        ("J_R", _num(p.J_R)), ("goal cost L_N", _num(p.terminal_cost)),
        ("feasible", "yes" if p.feasible else "no"), ("robust", "yes" if p.robust else "no"),
        ("segments", describe_segments(run.segments)),
        ("search", f"{len(p.iterations) - 1} iterations, {p.physics_steps:,} physics "
                   f"steps, {p.planning_time:.2f} s"),
    ]
    r = run.report
    if r is not None:
        out += [("episode", "SUCCESS" if r.success else "FAILURE: " + "; ".join(r.failures)),
                ("actions", f"{r.actions} ({r.open_loop_actions} open-loop)"),
                ("final goal cost", _num(r.terminal_cost))]
    return out


# ----------------------------------------------------------------------------- the scene


@dataclass(frozen=True)
class Palette:
    """How a run's lines and points are drawn: the plan's ``robust`` and ``mpc`` segment
    colours and ``width``, the ``executed`` path's colour, the samples' (``None``: the
    PNG's viridis by world)."""

    robust: Rgb
    mpc: Rgb
    executed: Rgb
    samples: Rgb | None
    width: float


def _faded(color: Rgb, share: float = 0.55) -> Rgb:
    r, g, b = (c + (1 - c) * share for c in color)
    return (r, g, b)


LATEST = Palette(rgb(ROBUST_COLOR), rgb(NON_ROBUST_COLOR), rgb(EXECUTED_PATH_COLOR), None,
                 0.008)
"""The latest run: the episode figure's and ``ocl view``'s colours."""
KEPT = Palette(_faded(rgb(ROBUST_COLOR)), _faded(rgb(NON_ROBUST_COLOR)),
               _faded(rgb(EXECUTED_PATH_COLOR)), (0.62, 0.62, 0.62), 0.016)
"""A kept run: the same colours faded, its path wider, so that the latest one shows on top
of it where the two agree."""


def overlays(run: Run, palette: Palette) -> tuple[list[Polyline], list[Points]]:
    """The plan's gripper path by segment, the executed path once executed, and the sampled
    object positions of the plan's perturbed rollouts (``PlanResult.perturbed``)."""
    scene = run.job.scene
    lines = plan_lines(scene, run.plan.nominal.joints, run.segments,
                       colors=(palette.robust, palette.mpc), width=palette.width)
    if run.report is not None:
        lines.append(executed_line(scene, np.asarray(run.report.executed_joints),
                                   palette.executed))
    points = []
    if run.plan.perturbed is not None:
        points = sample_points(run.plan.perturbed.positions, palette.samples)
    return lines, points


def compare(kept: Run | None, latest: Run | None) -> str:
    """The panel's markdown of the runs: their :func:`rows` side by side (A, the kept run;
    B, the latest), what B changed, and the legend of the scene's colours."""
    runs = [(label, run) for label, run in (("A (kept)", kept), ("B (latest)", latest))
            if run is not None]
    if not runs:
        return ""
    names = list(dict.fromkeys(k for _, run in runs for k, _ in rows(run)))
    table = {label: dict(rows(run)) for label, run in runs}
    head = "| | " + " | ".join(label for label, _ in runs) + " |\n|---|" + "---|" * len(runs)
    body = "\n".join(f"| {n} | " + " | ".join(table[label].get(n, "") for label, _ in runs)
                     + " |" for n in names)
    text = f"{head}\n{body}"
    if kept is not None and latest is not None:
        a, b = kept.job, latest.job
        diff = [f"{k} {x} → {y}" for k, x, y in differences(a.config, b.config)]
        diff += [f"{what} {x} → {y}" for what, x, y in (
            ("method", a.method, b.method), ("plan engine", a.plan_backend, b.plan_backend),
            ("execute engine", a.exec_backend, b.exec_backend)) if x != y]
        text += "\n\nB differs from A: " + ("; ".join(diff) or "nothing (the same run)")
    legend = [*LEGEND, ("kept run A: the same colours, faded, its path wider and lower",
                        KEPT.robust)]
    return (f"{text}\n\n{legend_html(legend)}dots: the plan's sampled object positions "
            f"(B by world, A grey)")
