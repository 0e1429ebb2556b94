"""Why first plans fail: each scene's first plan, as an episode's first plan starts, taken
apart in the planning model.

    python tools/diagnose_plans.py --scenes 1000:1020 --difficulty hard --objects 20 \
        [--task reach] [--planners sto,robust] [--backend mujoco] [--set NAME=VALUE] \
        [--out diagnosis.json]

For every scene (a generated set, or scene files) and planner kind it plans once (settled
scene, the episode's planning stream of seed 0, the scene's default config), then rolls
the plan's controls out again in the nominal model and records:

- ``feasible`` and, when not, **why**: every failed condition of feasibility, from
  ``goal`` (``L_N > alpha``), ``static contact`` (the robot touched a static obstacle),
  ``topple`` / ``drop`` (an object tilted past the planner's margin or fell), ``cost``
  (``J >= beta`` with none of those: the disturbance or acceleration costs alone);
- the cost terms of ``J`` (``v_a c_a``, ``v_c c_c``, ``v_d c_d``, ``v_y c_y``, ``v_f L_N``);
- whether the search was **stuck** (no better plan accepted in the last half of its
  iterations) or **out of budget** (it still improved in the last half and ran all of
  them), and when it first held a feasible plan;
- which objects the plan moved more than 1 cm, and which of them the generator placed as
  blockers of the straight path.

Prints a table per planner kind and writes every row as JSON. Nothing here changes how OCL
plans; it is the measurement ``docs/design.md`` ("Dense clutter") reports.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

MOVED = 0.01
"""m: an object the plan moves more than this counts as moved."""


def _scenes(args: argparse.Namespace) -> list[tuple[Any, tuple[str, ...]]]:
    from ocl.catalog import generate, load, parse_scene_set

    spec = parse_scene_set(args.scenes)
    if spec.generated:
        out = []
        for seed in spec.seeds:
            g = generate(seed, task=args.task, objects=args.objects, difficulty=args.difficulty)
            out.append((g.scene, tuple(g.blockers)))
        return out
    return [(load(p), ()) for p in spec.files]


def diagnose(scene: Any, blockers: tuple[str, ...], kind: str, backend: str,
             assignments: list[str]) -> dict[str, Any]:
    from ocl.backend import RolloutBatch
    from ocl.config import resolve_config
    from ocl.engines import create_backend
    from ocl.planning.planner import Planner

    config = resolve_config(scene.planner_overrides(), None, assignments,
                            scene_source=scene.name, task=scene.task.type, seed=0)
    rng = np.random.default_rng(np.random.SeedSequence(0).spawn(3)[0])
    with create_backend(backend, scene) as be:
        be.settle(1.0)
        obs = be.observe()
        t = time.perf_counter()
        planner = Planner(be, config, kind)  # type: ignore[arg-type]
        plan = planner.plan(obs, rng=rng)
        wall = time.perf_counter() - t
        x0 = be.state_from_observation(obs)[None]
        res = be.rollout(RolloutBatch((be.params,), np.zeros(1, int), x0, plan.controls[None]))
    task = planner.task
    w = task.weights
    nominal = res.observations
    costs = task.evaluate(nominal, res.static_contact, res.blown_up, plan.controls[None],
                          np.asarray(obs.joint_velocities, float))
    terms = {name: float(np.sum(costs.terms[name][0])) for name in costs.terms}
    weighted = {f"v_{k[2:]} {k}": float(getattr(w, f"v_{k[2:]}", 1.0) * v)
                for k, v in terms.items()}
    weighted["v_f L_N"] = float(w.v_f * costs.terminal[0])
    upset = task.upset_objects(nominal)[0] if hasattr(task, "upset_objects") else None
    why = []
    if not costs.terminal[0] <= task.alpha:
        why.append("goal")
    if bool(np.any(res.static_contact[0])):
        why.append("static contact")
    if upset is not None and bool(upset.any()):
        tipped = np.any(upset, axis=0)
        why.append("topple/drop")
        upset_names = [scene.object_names[k] for k in np.flatnonzero(tipped)]
    else:
        upset_names = []
    if not why and not costs.J[0] < w.beta:
        why.append("cost")
    stats = plan.iterations
    main = [s for s in stats if s.stage == "main"]
    half = main[len(main) // 2:] if len(main) > 2 else main[1:]
    improved_late = any(s.accepted for s in half)
    budget = config.i_max if kind != "sto" else config.sto_iterations
    ran = len(main) - 1
    first_feasible = None
    elapsed = 0.0
    for s in stats:
        elapsed += s.wall_time
        if s.feasible and (kind == "sto" or s.stage == "main"):
            first_feasible = round(elapsed, 3)
            break
    moved = np.linalg.norm(nominal.positions[0] - nominal.positions[0, :1], axis=-1).max(axis=0)
    moved_names = [n for n, d in zip(scene.object_names, moved, strict=True) if d > MOVED]
    return {
        "scene": scene.name, "planner": kind, "feasible": bool(plan.feasible),
        "robust": bool(plan.robust), "why": why, "L_N": round(float(costs.terminal[0]), 3),
        "alpha": task.alpha, "J": round(float(costs.J[0]), 3), "beta": w.beta,
        "E_e": None if not np.isfinite(plan.E_e) else round(float(plan.E_e), 3),
        "cost_terms": {k: round(v, 3) for k, v in weighted.items()},
        "iterations_run": ran, "iteration_budget": budget,
        "search": ("feasible" if plan.feasible else
                   "out of budget" if improved_late else "stuck"),
        "first_feasible_s": first_feasible, "planning_time_s": round(wall, 3),
        "physics_steps": plan.physics_steps, "upset": upset_names, "moved": moved_names,
        "blockers": list(blockers), "moved_blockers": [n for n in moved_names if n in blockers],
    }


def summary(rows: list[dict[str, Any]]) -> str:
    lines = []
    for kind in dict.fromkeys(r["planner"] for r in rows):
        mine = [r for r in rows if r["planner"] == kind]
        n = len(mine)
        feasible = sum(r["feasible"] for r in mine)
        why = Counter(w for r in mine if not r["feasible"] for w in r["why"])
        search = Counter(r["search"] for r in mine if not r["feasible"])
        times = [r["planning_time_s"] for r in mine]
        lines.append(f"{kind}: feasible {feasible}/{n}; infeasible because "
                     + (", ".join(f"{k} {v}" for k, v in why.most_common()) or "-")
                     + "; the search " + (", ".join(f"{k} {v}" for k, v in search.items())
                                          or "-")
                     + f"; mean planning {np.mean(times):.1f} s")
        for r in mine:
            if not r["feasible"]:
                lines.append(f"  {r['scene']}: {'+'.join(r['why']) or '?'}, L_N {r['L_N']:g}"
                             f" (alpha {r['alpha']:g}), J {r['J']:g}, {r['search']} after "
                             f"{r['iterations_run']}/{r['iteration_budget']}; upset "
                             f"{r['upset'] or '-'}; moved {len(r['moved'])} "
                             f"({len(r['moved_blockers'])} of {len(r['blockers'])} blockers)")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="1000:1020")
    ap.add_argument("--task", default="reach")
    ap.add_argument("--difficulty", default="hard")
    ap.add_argument("--objects", type=int, default=20)
    ap.add_argument("--planners", default="sto,robust")
    ap.add_argument("--backend", default="mujoco")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--out", default="diagnosis.json")
    args = ap.parse_args()
    kinds = [k.strip() for k in args.planners.split(",") if k.strip()]
    rows = []
    for scene, blockers in _scenes(args):
        for kind in kinds:
            row = diagnose(scene, blockers, kind, args.backend, args.set)
            rows.append(row)
            print(json.dumps({k: row[k] for k in ("scene", "planner", "feasible", "why",
                                                  "search", "planning_time_s")}),
                  file=sys.stderr, flush=True)
    Path(args.out).write_text(json.dumps({"args": vars(args), "rows": rows}, indent=1))
    print(summary(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
