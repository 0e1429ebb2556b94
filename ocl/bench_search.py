"""The search benchmark (``ocl bench search``): how often each search variant finds a
feasible first plan in the planning model, and at what planning time.

Every (variant, planner kind, budget level) plans once on every scene exactly as an
episode's first plan starts (settled scene, the episode's planning stream for seed 0) and
records the plan's feasibility and goal cost ``L_N`` and the time at which the search first
held a feasible plan. The *anytime curve* of a run is the share of scenes with a feasible
plan found within ``t`` seconds; budget levels scale every iteration count. A variant is a
named preset with overrides (:data:`VARIANTS`), so each change to the paper's search can be
measured on its own and each default removed on its own, or the name of a registered
optimiser (``cem``, ``mppi``, a plug-in's): the default search with that optimiser.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from ocl.catalog import parse_scene_set
from ocl.config import PlannerConfig
from ocl.engines import backend_class, create_backend
from ocl.errors import ConfigError
from ocl.planning.planner import Planner, PlanResult

DEFAULT_SCENES = "1000:1010"
"""Generated medium scenes the defaults were chosen on (experiments use seeds 0..N-1)."""

VARIANTS: dict[str, dict[str, Any]] = {
    "paper": {"preset": "paper"},
    "default": {},
    # One change at a time on top of the paper's search.
    "paper+budget": {"preset": "paper", "sto_s": 16, "sto_i_max": 30},
    "paper+feasible_first": {"preset": "paper", "acceptance": "feasible_first"},
    "paper+goal_margin": {"preset": "paper", "acceptance": "feasible_first",
                          "goal_margin": 0.5},
    "paper+detours": {"preset": "paper", "detours": 1},
    "paper+v_p": {"preset": "paper", "v_p": 20.0},
    "paper+sto_stage": {"preset": "paper", "sto_stage": True},
    "paper+topple": {"preset": "paper", "topple_margin": 0.5, "v_r": 50.0},
    # The default without one of its changes.
    "default-budget": {"sto_s": None, "sto_i_max": None},
    "default-feasible_first": {"acceptance": "cost", "goal_margin": 1.0},
    "default-goal_margin": {"goal_margin": 1.0},
    "default-detours": {"detours": 0},
    "default-v_p": {"v_p": 0.0},
    "default-sto_stage": {"sto_stage": False},
    "default-topple": {"topple_margin": 1.0, "v_r": 0.0},
    # Dense clutter: what the search may add (docs/design.md, "Dense clutter").
    "default+extend2": {"extend_infeasible": 2.0},
    "default+extend3": {"extend_infeasible": 3.0},
    "mppi+extend2": {"optimizer": "mppi", "extend_infeasible": 2.0},
    "mppi-t0.03": {"optimizer": "mppi", "temperature": 0.03},
    "mppi-t0.3": {"optimizer": "mppi", "temperature": 0.3},
    "mixture-g0.75": {"optimizer": "mixture", "greedy_share": 0.75},
    "default+portfolio": {"portfolio": "mppi"},
    "default-portfolio": {"portfolio": "none"},
    "default+portfolio2": {"portfolio": "mppi,mixture"},
    "horizon1": {"extend_horizon": 1.0},
    "horizon1.4": {"extend_horizon": 1.4},
    "horizon1.8": {"extend_horizon": 1.8},
    "default+sleep": {"sleep": "first"},
}
"""Named variants; any registered optimiser's name is a variant too (the default search
with that optimiser)."""
PLANNER_KINDS = ("sto", "robust")
"""The planner kinds the benchmark runs (STO plans OL and CC, RobustSTO ROL and OCL)."""


def variant_config(name: str, budget: float = 1.0, task: str = "reach") -> PlannerConfig:
    """The config of a variant for task type ``task`` (a name of :data:`VARIANTS` or of a
    registered optimiser), every iteration count scaled by ``budget``."""
    from ocl.optimizers import available_optimizers

    if name in VARIANTS:
        values = dict(VARIANTS[name])
    elif name in available_optimizers():
        values = {"optimizer": name}
    else:
        raise ConfigError(f"unknown search variant {name!r}; available: {', '.join(VARIANTS)}, "
                          f"or an optimiser: {', '.join(available_optimizers())}")
    cfg = PlannerConfig.from_preset(values.pop("preset", "default"), task, **values)
    if budget != 1.0:
        def scale(n: int) -> int:
            return max(1, round(n * budget))

        cfg = cfg.replace(i_max=scale(cfg.i_max), sto_i_max=scale(cfg.sto_iterations),
                          mpc_iterations=scale(cfg.mpc_iterations))
    return cfg


def _first_feasible_time(plan: PlanResult, kind: str) -> float | None:
    """Seconds into the call at which the search first held a feasible plan (for
    RobustSTO: a feasible robust-stage plan), or ``None``."""
    t = 0.0
    for s in plan.iterations:
        t += s.wall_time
        if s.feasible and (kind == "sto" or s.stage == "main"):
            return t
    return None


def run_search(scenes: str = DEFAULT_SCENES, variants: tuple[str, ...] = ("paper", "default"),
               planners: tuple[str, ...] = PLANNER_KINDS, budgets: tuple[float, ...] = (1.0,),
               backend: str = "mujoco", progress: Any = None,
               task: str = "reach", difficulty: str = "medium",
               objects: int | None = None) -> dict[str, Any]:
    """Plan every scene with every variant, planner kind and budget; see the module docstring.
    A generated scene set is of task type ``task``, at ``difficulty`` with ``objects``
    objects (default: the level's)."""
    from ocl.catalog import generate_scene

    for v in variants:
        variant_config(v, task=task)
    bad = [m for m in planners if m not in PLANNER_KINDS]
    if bad or not planners:
        raise ConfigError(f"bench search: planners must be from {', '.join(PLANNER_KINDS)}, "
                          f"got {', '.join(planners) or 'none'}")
    if not budgets or any(not b > 0 for b in budgets):
        raise ConfigError(f"bench search: budgets must be positive, got {list(budgets)}")
    backend_class(backend)
    scene_set = parse_scene_set(scenes)
    scene_list = scene_set.load(lambda seed: generate_scene(
        seed, task=task, difficulty=difficulty, objects=objects))
    for v in variants:
        for kind in sorted({sc.task.type for sc in scene_list}):
            variant_config(v, task=kind)
    runs = []
    for variant in variants:
        for kind in planners:
            for budget in budgets:
                per_scene = []
                for scene in scene_list:
                    cfg = variant_config(variant, budget, scene.task.type)
                    rng = np.random.default_rng(np.random.SeedSequence(0).spawn(3)[0])
                    with create_backend(backend, scene) as be:
                        be.settle(1.0)  # as an episode does before its first plan
                        obs = be.observe()
                        t = time.perf_counter()
                        plan = Planner(be, cfg.replace(seed=0), kind).plan(  # type: ignore[arg-type]
                            obs, rng=rng)
                        wall = time.perf_counter() - t
                    row = {"scene": scene.name, "feasible": plan.feasible,
                           "robust": plan.robust, "goal_cost": _finite(plan.terminal_cost),
                           "J": _finite(plan.J), "E_e": _finite(plan.E_e),
                           "planning_time_s": round(wall, 3),
                           "first_feasible_s": _round(_first_feasible_time(plan, kind)),
                           "physics_steps": plan.physics_steps,
                           "iterations": len(plan.iterations)}
                    per_scene.append(row)
                    if progress is not None:
                        progress(variant, kind, budget, row)
                runs.append(_summarise(variant, kind, budget, per_scene))
    return {"benchmark": "search", "scenes": scene_set.spec, "task": task,
            "difficulty": difficulty, "objects": objects,
            "scene_names": [s.name for s in scene_list], "backend": backend,
            "engine": backend_class(backend).engine_version(), "cpu_count": os.cpu_count(),
            "runs": runs}


def _finite(v: float) -> float | None:
    return round(float(v), 4) if np.isfinite(v) else None


def _round(v: float | None) -> float | None:
    return None if v is None else round(v, 3)


def _summarise(variant: str, kind: str, budget: float,
               rows: list[dict[str, Any]]) -> dict[str, Any]:
    n = len(rows)
    times = np.array([r["planning_time_s"] for r in rows])
    goal = np.array([np.inf if r["goal_cost"] is None else r["goal_cost"] for r in rows])
    found = sorted(r["first_feasible_s"] for r in rows if r["first_feasible_s"] is not None)
    return {"variant": variant, "planner": kind, "budget": budget, "scenes": n,
            "feasible_rate": round(sum(r["feasible"] for r in rows) / n, 3),
            "robust_rate": round(sum(r["robust"] for r in rows) / n, 3),
            "median_goal_cost": round(float(np.median(goal)), 3),
            "mean_planning_time_s": round(float(times.mean()), 3),
            "median_planning_time_s": round(float(np.median(times)), 3),
            "mean_physics_steps": round(float(np.mean([r["physics_steps"] for r in rows]))),
            "anytime": [[t, round((i + 1) / n, 3)] for i, t in enumerate(found)],
            "per_scene": rows}


def format_search(result: dict[str, Any]) -> str:
    lines = [f"search benchmark on {len(result['scene_names'])} scenes ({result['scenes']}), "
             f"planning in {result['backend']}",
             f"  {'variant':<24}{'planner':<8}{'budget':>6}  {'feasible':>8}  {'robust':>6}  "
             f"{'median L_N':>10}  {'mean time':>9}"]
    for r in result["runs"]:
        lines.append(f"  {r['variant']:<24}{r['planner']:<8}{r['budget']:>6g}  "
                     f"{r['feasible_rate']:>8.0%}  {r['robust_rate']:>6.0%}  "
                     f"{r['median_goal_cost']:>10.2f}  {r['mean_planning_time_s']:>8.2f}s")
    return "\n".join(lines)


def search_figure(result: dict[str, Any], path: str | Path) -> Path:
    """The anytime curves: share of scenes with a feasible first plan against planning
    time, one panel per planner kind, one line per variant (and budget level)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kinds = list(dict.fromkeys(r["planner"] for r in result["runs"]))
    fig, axes = plt.subplots(1, len(kinds), figsize=(5.5 * len(kinds), 4.2), squeeze=False)
    titles = {"sto": "STO (OL, CC)", "robust": "RobustSTO (ROL, OCL)"}
    for ax, kind in zip(axes[0], kinds, strict=True):
        runs = [r for r in result["runs"] if r["planner"] == kind]
        for r in runs:
            pts = r["anytime"]
            xs = [0.0] + [p[0] for p in pts] + [max(r["mean_planning_time_s"],
                                                    pts[-1][0] if pts else 0.0)]
            ys = [0.0] + [p[1] for p in pts] + [pts[-1][1] if pts else 0.0]
            label = r["variant"] + ("" if r["budget"] == 1 else f" ×{r['budget']:g}")
            line, = ax.step(xs, ys, where="post", label=label)
            ax.plot([r["mean_planning_time_s"]], [r["feasible_rate"]], "o",
                    color=line.get_color())
        ax.set_title(titles.get(kind, kind))
        ax.set_xlabel("planning time (s)")
        ax.set_ylabel("scenes with a feasible plan")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    fig.suptitle(f"first-plan feasibility in the planning model\n"
                 f"{len(result['scene_names'])} scenes ({result['scenes']}), "
                 f"{result['backend']}; dot: mean planning time", fontsize=10)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp{out.suffix}")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(out)
    return out
