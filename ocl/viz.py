"""Top-down figures of scenes (and, later, of plans and episodes), drawn with matplotlib.

Figures are drawn on the Agg backend (no display needed) and written atomically: a figure is
saved to a temporary name and renamed, so a crash never leaves a half-written PNG behind.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Circle, Polygon, Rectangle

from ocl.geometry import yaw_of
from ocl.robots import robot_model
from ocl.scene import Box, Cylinder, Scene
from ocl.tasks import task_of

if TYPE_CHECKING:
    from ocl.execution.episode import EpisodeReport

STATIC_COLOR = "#b89a72"


def draw_objects(ax: Axes, scene: Scene, positions: np.ndarray | None = None,
                 quaternions: np.ndarray | None = None, *, alpha: float = 1.0,
                 outline_only: bool = False, label: bool = True) -> None:
    """Draw every object's footprint at the scene poses or at observed ``positions`` (K, 3)
    and ``quaternions`` (K, 4); the task's own objects with a heavier outline."""
    key = set(task_of(scene).key_objects())
    for k, o in enumerate(scene.objects):
        if positions is None:
            x, y, yaw = o.pose.x, o.pose.y, o.pose.yaw
        else:
            x, y = positions[k, :2]
            yaw = float(yaw_of(quaternions[k])) if quaternions is not None else 0.0
        style: dict[str, Any] = dict(alpha=alpha, lw=1.2 if o.name in key else 0.8)
        if outline_only:
            style.update(fill=False, ec=o.color[:3])
        else:
            style.update(fc=o.color[:3], ec="black")
        if isinstance(o.shape, Box):
            hx, hy = o.shape.half_extents[:2]
            c, s = math.cos(yaw), math.sin(yaw)
            pts = [(x + c * px - s * py, y + s * px + c * py)
                   for px, py in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))]
            ax.add_patch(Polygon(pts, closed=True, **style))
        else:
            r = o.shape.radius if isinstance(o.shape, Cylinder) else o.shape.footprint_radius
            ax.add_patch(Circle((x, y), r, **style))
        if label and not outline_only:
            ax.annotate(o.name, (x, y), fontsize=6, ha="center", va="center", color="black")


def draw_static(ax: Axes, scene: Scene) -> None:
    """Shelf surface (light) and walls and obstacles (dark)."""
    sh = scene.shelf
    ax.add_patch(Rectangle((sh.x_min, sh.y_min), sh.depth, sh.width, fc="#efe6d8",
                           ec="#8a7355", lw=0.8, zorder=0))
    for b in scene.static_boxes[1:]:
        hx, hy = b.half_extents[:2]
        ax.add_patch(Rectangle((b.pos[0] - hx, b.pos[1] - hy), 2 * hx, 2 * hy,
                               angle=math.degrees(b.yaw), rotation_point="center",
                               fc=STATIC_COLOR, ec="#6b5535", lw=0.8))


def draw_robot(ax: Axes, scene: Scene, joints: np.ndarray, *, alpha: float = 1.0,
               color: str = "#444a55") -> None:
    """The robot's footprint boxes at joint values ``joints`` (the robot model's: palm and
    fingers of the planar gripper, the low links of an arm) and its gripper point G."""
    model = robot_model(scene)
    for part in model.footprint(np.asarray(joints, dtype=float)):
        hx, hy = part.shape.half_extents[:2]  # type: ignore[union-attr]
        c, s = math.cos(part.pose.yaw), math.sin(part.pose.yaw)
        corners = [(part.pose.x + c * px - s * py, part.pose.y + s * px + c * py)
                   for px, py in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))]
        if model.gripper_parts is None or part.name in model.gripper_parts:
            ax.add_patch(Polygon(corners, closed=True, fc=color, ec="black", lw=0.6,
                                 alpha=alpha))
        else:  # an arm's links: outlined, so that they hide no object
            ax.add_patch(Polygon(corners, closed=True, fill=False, ec=color, lw=0.6,
                                 alpha=alpha, ls="--"))
    g = model.frame_from_joints(np.asarray(joints, dtype=float)).point
    ax.plot(g[0], g[1], marker="+", color="white" if alpha > 0.5 else color, ms=5)


def _gripper_path(scene: Scene, joints: np.ndarray) -> np.ndarray:
    """G (T, 3) along joint values (T, n_q)."""
    return robot_model(scene).frame_from_joints(np.asarray(joints, dtype=float)).point


def setup_axes(ax: Axes, scene: Scene, title: str | None = None) -> None:
    sh = scene.shelf
    pad = 0.05
    x0 = min(sh.x_min, robot_model(scene).drawing_x_min()) - pad
    ax.set_xlim(x0, sh.x_max + sh.wall_thickness + pad)
    ax.set_ylim(sh.y_min - sh.wall_thickness - pad, sh.y_max + sh.wall_thickness + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m), into the shelf")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(title, fontsize=9)


def save_figure(fig: plt.Figure, path: str | Path, dpi: int = 150) -> Path:
    """Save atomically (temporary name, then rename) and close the figure."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    try:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight")
        tmp.replace(path)
    finally:
        plt.close(fig)
        tmp.unlink(missing_ok=True)
    return path


def draw_markers(ax: Axes, scene: Scene, kinds: tuple[str, ...] = ("disc", "ring")) -> None:
    """The task's markers (:meth:`ocl.tasks.base.Task.markers`) of the given kinds: goal
    regions as faint discs, outlines as dashed rings."""
    for m in task_of(scene).markers():
        if m.kind not in kinds:
            continue
        x, y, _ = m.center
        if m.kind == "disc":
            ax.add_patch(Circle((x, y), m.radius, fc=m.color[:3], alpha=0.25, ec=m.color[:3],
                                lw=1.0, ls="--", zorder=0.5, label=m.label or None))
        else:
            ax.add_patch(Circle((x, y), m.radius, fill=False, ec=m.color[:3], ls="--", lw=1.0))


def scene_figure(scene: Scene, path: str | Path) -> Path:
    """A top-down PNG of ``scene``: shelf, walls, objects, robot and the task's markers (the
    outlines and goal regions)."""
    fig, ax = plt.subplots(figsize=(6, 7))
    draw_static(ax, scene)
    draw_markers(ax, scene)
    draw_objects(ax, scene)
    draw_robot(ax, scene, np.array(scene.robot.initial))
    setup_axes(ax, scene, f"scene {scene.name!r}: {len(scene.objects)} objects\n"
                          f"{task_of(scene).describe()}")
    return save_figure(fig, path)


ROBUST_COLOR = "#d62728"
"""Robust (open-loop) segments in red, non-robust (MPC) in blue, as in the paper's Fig. 3."""
NON_ROBUST_COLOR = "#1f77b4"


def episode_figure(scene: Scene, report: EpisodeReport, path: str | Path) -> Path:
    """Top-down figure of an episode: the plan's gripper path coloured by segment, the
    executed path, the sampled object positions of the metric computation, and the objects
    at the start (faded) and the end (solid) of execution."""
    r = report
    fig, ax = plt.subplots(figsize=(7, 7.5))
    draw_static(ax, scene)
    draw_markers(ax, scene, ("disc",))  # goal regions; an object's ring would hide its path
    pos = np.array(r.executed_positions)
    quat = np.array(r.executed_quaternions)
    draw_objects(ax, scene, pos[0], quat[0], alpha=0.25, label=False)
    if r.metric_samples is not None:
        samples = np.array(r.metric_samples)  # (W, N_c, N+1, K, 3)
        moved = np.linalg.norm(samples - samples[:, :, :1], axis=-1).max(axis=(0, 1, 2)) > 1e-3
        cmap = plt.get_cmap("viridis", samples.shape[0])
        for w in range(samples.shape[0]):
            pts = samples[w][:, :, moved].reshape(-1, 3)
            ax.scatter(pts[:, 0], pts[:, 1], s=3, color=cmap(w), alpha=0.6, zorder=3,
                       label="sampled object positions (metrics)" if w == 0 else None)
    draw_objects(ax, scene, pos[-1], quat[-1], alpha=0.95)
    if r.planned:  # a controller's episode (policy) has no plan to draw
        plan_g = _gripper_path(scene, np.array(r.plan_joints))
        for a, b, robust in r.segments:
            ax.plot(plan_g[a:b + 1, 0], plan_g[a:b + 1, 1], lw=3, zorder=4,
                    color=ROBUST_COLOR if robust else NON_ROBUST_COLOR,
                    solid_capstyle="round")
        ax.plot(plan_g[:, 0], plan_g[:, 1], "o", ms=3, color="black", zorder=5)
    exec_g = _gripper_path(scene, np.array(r.executed_joints))
    ax.plot(exec_g[:, 0], exec_g[:, 1], "--", color="black", lw=1.2, zorder=6,
            label="executed gripper path (G)")
    draw_robot(ax, scene, np.array(r.executed_joints[0]), alpha=0.3)
    draw_robot(ax, scene, np.array(r.executed_joints[-1]), alpha=0.9)
    if r.planned:
        ax.plot([], [], lw=3, color=ROBUST_COLOR, label="plan: robust segment (open-loop)")
        ax.plot([], [], lw=3, color=NON_ROBUST_COLOR, label="plan: non-robust segment (MPC)")
    outcome = "success" if r.success else "failure: " + "; ".join(r.failures)
    metric = f"E^r_e = {r.E_e:.2f}, " if math.isfinite(r.E_e) else ""  # OL, CC: no metrics
    how = (f"planned in {r.plan_backend}" if r.planned else f"controller {r.policy}")
    setup_axes(ax, scene, f"{r.method.upper()} on {r.scene!r}, {how}, "
                          f"executed in {r.exec_backend}, seed {r.seed}\n{outcome}; "
                          f"{metric}{r.open_loop_actions}/{r.actions} actions open-loop")
    ax.legend(loc="lower left", fontsize=7, framealpha=0.9)
    return save_figure(fig, path)
