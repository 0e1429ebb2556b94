"""How a physics step's cost grows with the objects in a scene; ``python tools/object_cost.py``.

Builds scenes of ``k`` objects (the default scene's boxes and cylinders, packed on a square
grid of a shelf sized to hold them, 5 mm apart, all resting on the surface: each brings its
own contacts with the surface, and the gripper pushes into the first rows) and times, in
each engine,
one-worker batched rollouts of the default scene's horizon with the gripper driven into
the clutter. Prints steps/s and the cost of a step relative to the default scene's, the
numbers behind :data:`ocl.execution.budget.OBJECT_COST` (``docs/design.md``, "Bad input
and interrupts"). Timings are the best of ``--repeats``; compare them only within a run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time

import numpy as np

from ocl.backend import RolloutBatch, WorldParams
from ocl.catalog import load
from ocl.engines import create_backend
from ocl.scene import Box, Pose2D, SceneObject


def packed(k: int, touching: bool = False):
    """The default scene with ``k`` objects packed on a square grid of a shelf sized to
    hold them all (target first, at the front): the default scene's boxes and cylinders
    5 mm apart, or with ``touching`` 4 cm cubes 0.1 mm apart, each touching its neighbours
    as soon as anything moves (a dense shelf)."""
    base = load("default")
    pitch = 0.0401 if touching else 0.085  # the largest footprint (radius 0.04) plus 5 mm
    cols = max(3, math.ceil(math.sqrt(k)))
    rows = math.ceil(k / cols)
    shelf = dataclasses.replace(base.shelf, depth=round(rows * pitch + 0.04, 4),
                                width=round(cols * pitch + 0.04, 4))
    objects = []
    for i in range(k):
        row, col = divmod(i, cols)
        proto = base.objects[i % len(base.objects)]
        if touching:
            proto = dataclasses.replace(base.object("box_back_right"),
                                        shape=Box((0.02, 0.02, 0.02)))
        x = 0.02 + pitch / 2 + row * pitch
        y = shelf.y_center - shelf.width / 2 + 0.02 + pitch / 2 + col * pitch
        name = "target" if i == 0 else f"o{i}"
        objects.append(SceneObject(name, proto.shape, Pose2D(round(x, 4), round(y, 4), 0.0),
                                   proto.mass, proto.friction, proto.color))
    start = (-0.06, round(shelf.y_center - shelf.width / 2 + 0.02 + pitch / 2, 4), 0.0)
    return base.replace(name=f"packed-{k}", shelf=shelf, objects=tuple(objects),
                        uncertainty=dataclasses.replace(base.uncertainty, per_object=()),
                        robot=dataclasses.replace(base.robot, initial=start))


def rate(engine: str, k: int, rollouts: int, repeats: int, touching: bool = False) -> float:
    """Physics steps/s of one-worker batched rollouts in a ``k``-object scene."""
    scene = packed(k, touching)
    n = scene.task.horizon
    controls = np.tile(np.array([0.4, 0.0, 0.0]), (rollouts, n, 1))  # into the first rows
    with create_backend(engine, scene, workers=1) as be:
        be.settle(0.2)
        s0 = be.get_state()
        batch = RolloutBatch((WorldParams.nominal(scene),), np.zeros(rollouts, dtype=int),
                             np.tile(s0, (rollouts, 1)), controls)
        be.rollout(batch)  # warm-up
        best = math.inf
        for _ in range(repeats):
            t = time.perf_counter()
            be.rollout(batch)
            best = min(best, time.perf_counter() - t)
    return rollouts * n * scene.task.substeps / best


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--objects", default="9,50,100,200,400")
    p.add_argument("--engines", default="mujoco,pybullet")
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--touching", action="store_true",
                   help="4 cm cubes 0.1 mm apart instead of the default scene's objects 5 mm "
                        "apart")
    args = p.parse_args()
    counts = [int(v) for v in args.objects.split(",")]
    out: dict[str, list[dict[str, float]]] = {}
    for engine in args.engines.split(","):
        # the reference: the best of the 9-object scene's rate before the sweep and in it
        ref = rate(engine, 9, 8, args.repeats)
        rates = {k: rate(engine, k, 8 if k <= 100 else 2, args.repeats, args.touching)
                 for k in counts}
        ref = max(ref, rates.get(9, 0.0))
        rows = []
        for k in counts:
            r = rates[k]
            rows.append({"objects": k, "steps_per_s": round(r), "cost": round(ref / r, 2)})
            print(f"{engine:<9} {k:>4} objects: {r:9.0f} steps/s, a step costs "
                  f"{ref / r:6.2f} x the 9-object scene's", flush=True)
        out[engine] = rows
    print(json.dumps(out))


if __name__ == "__main__":
    main()
