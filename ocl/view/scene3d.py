"""What the 3-D view draws, as plain numpy: bodies with a pose per frame, lines, points, text.

:func:`build_view` turns a scene (and, optionally, an episode report) into a :class:`View3D`
that knows nothing of any viewer library: the shelf and static obstacles, every object with
its real geometry (boxes, cylinders, imported meshes read from the scene's files) at each
executed step, the objects' start poses faded, the robot at each executed step (the parts
its robot model gives, :meth:`~ocl.robots.base.RobotModel.visual_parts`: the planar
gripper's boxes, the Panda's links), the task's goal regions (a push's;
:meth:`~ocl.tasks.base.Task.markers`), the plan's gripper path coloured by segment (the PNG's
colours), the executed gripper path, the metric computation's sampled object positions and
the panel text. :mod:`ocl.view.server` shows it with viser; the tests
check it directly.

Frames are the episode's executed steps: frame ``k`` is the state after ``k`` actions, at
``k * dt`` seconds of motion. A scene without a report has one frame: the scene at rest.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ocl.errors import SceneError
from ocl.robots import robot_model
from ocl.scene import Box, Cylinder, Mesh, Scene, Shape
from ocl.tasks import task_of
from ocl.viz import NON_ROBUST_COLOR, ROBUST_COLOR, STATIC_COLOR

SURFACE_COLOR = "#efe6d8"
"""The shelf surface, as in the PNG figures (:func:`ocl.viz.draw_static`)."""
ROBOT_COLOR = "#444a55"
"""The gripper (the PNG's robot colour); an arm's other links are drawn lighter."""
ARM_COLOR = "#9aa0aa"
EXECUTED_PATH_COLOR = "#111111"
START_OPACITY = 0.25
"""Opacity of the objects' start poses (faded, as in the PNG)."""

Rgb = tuple[float, float, float]


def rgb(color: str | Sequence[float]) -> Rgb:
    """An ``#rrggbb`` string or an RGB(A) sequence in 0..1 as an RGB tuple in 0..1."""
    if isinstance(color, str):
        c = color.lstrip("#")
        return (int(c[0:2], 16) / 255, int(c[2:4], 16) / 255, int(c[4:6], 16) / 255)
    r, g, b = (float(v) for v in list(color)[:3])
    return (r, g, b)


@dataclass(frozen=True, eq=False)
class Geometry:
    """A body's shape in its own frame: a box (``half_extents``), an upright cylinder
    (``radius``, ``half_height``, axis z) or a triangle mesh (``vertices`` (n, 3) in metres,
    ``faces`` (m, 3))."""

    kind: Literal["box", "cylinder", "mesh"]
    half_extents: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 0.0
    half_height: float = 0.0
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class Body:
    """A solid drawn at ``positions[k]``, ``quaternions[k]`` (w, x, y, z) in frame ``k``;
    arrays with one row hold still. ``name`` is a path in the scene graph (``objects/x``)."""

    name: str
    geometry: Geometry
    color: Rgb
    positions: np.ndarray
    quaternions: np.ndarray
    opacity: float = 1.0

    @property
    def moves(self) -> bool:
        return len(self.positions) > 1

    def pose(self, frame: int) -> tuple[np.ndarray, np.ndarray]:
        k = min(max(frame, 0), len(self.positions) - 1)
        return self.positions[k], self.quaternions[k]


@dataclass(frozen=True, eq=False)
class Polyline:
    """A path through ``points`` (n, 3)."""

    name: str
    points: np.ndarray
    color: Rgb
    width: float = 0.008


@dataclass(frozen=True, eq=False)
class Points:
    """Dots at ``points`` (n, 3), each its own ``colors`` (n, 3) in 0..1."""

    name: str
    points: np.ndarray
    colors: np.ndarray
    size: float = 0.009


@dataclass(frozen=True, eq=False)
class View3D:
    """Everything the view draws (see the module docstring). ``times`` (T,) in seconds,
    one per frame; ``info`` the panel's rows; ``focus`` and ``extent`` frame the camera;
    ``floor`` is the lowest z drawn; ``label_at`` a spot above the shelf's back edge for
    text written into the scene."""

    title: str
    bodies: tuple[Body, ...]
    lines: tuple[Polyline, ...]
    points: tuple[Points, ...]
    times: np.ndarray
    info: tuple[tuple[str, str], ...]
    focus: np.ndarray
    extent: float
    floor: float
    label_at: np.ndarray
    legend: tuple[tuple[str, Rgb], ...] = field(default=())

    @property
    def frames(self) -> int:
        return len(self.times)

    def body(self, name: str) -> Body:
        for b in self.bodies:
            if b.name == name:
                return b
        raise KeyError(name)

    def frame_at(self, seconds: float) -> int:
        """The frame shown at ``seconds`` of motion (the nearest step, clipped)."""
        if self.frames < 2:
            return 0
        dt = float(self.times[1] - self.times[0])
        return int(min(max(round(seconds / dt), 0), self.frames - 1))


# ------------------------------------------------------------------------------ rotations


def yaw_quaternion(yaw: np.ndarray | float) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z) of turns by ``yaw`` about z."""
    yaw = np.asarray(yaw, dtype=float)
    out = np.zeros((*yaw.shape, 4))
    out[..., 0] = np.cos(yaw / 2)
    out[..., 3] = np.sin(yaw / 2)
    return out


# ------------------------------------------------------------------------------- geometry


def _load_mesh(path: str | Path, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (scaled) and triangle faces of a mesh file (any format trimesh reads)."""
    import trimesh

    try:
        mesh = trimesh.load(str(path), force="mesh", process=False)
    except Exception as e:  # noqa: BLE001 - trimesh raises many types for unreadable files
        raise SceneError(f"{path}: cannot read the mesh to draw it ({e})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise SceneError(f"{path}: the mesh file holds no triangles to draw")
    return np.asarray(mesh.vertices, dtype=float) * scale, np.asarray(mesh.faces, dtype=np.int32)


def shape_geometry(shape: Shape, size_scale: float = 1.0) -> Geometry:
    """A scene object's shape, grown by ``size_scale`` (the execution world's size draw)."""
    if size_scale != 1.0:
        shape = shape.scaled(size_scale)
    if isinstance(shape, Box):
        return Geometry("box", half_extents=tuple(shape.half_extents))  # type: ignore[arg-type]
    if isinstance(shape, Cylinder):
        return Geometry("cylinder", radius=shape.radius, half_height=shape.half_height)
    assert isinstance(shape, Mesh)
    if not Path(shape.file).is_file() and shape.parts:
        pieces = [_load_mesh(p, shape.scale) for p in shape.parts]
        offsets = np.cumsum([0] + [len(v) for v, _ in pieces[:-1]])
        v = np.concatenate([p[0] for p in pieces])
        f = np.concatenate([p[1] + o for p, o in zip(pieces, offsets, strict=True)])
        return Geometry("mesh", vertices=v, faces=f)
    v, f = _load_mesh(shape.file, shape.scale)
    return Geometry("mesh", vertices=v, faces=f)


def _still(pos: Sequence[float], quat: Sequence[float] | np.ndarray) -> tuple[np.ndarray,
                                                                            np.ndarray]:
    return np.asarray([pos], dtype=float), np.asarray([quat], dtype=float)


def _static_bodies(scene: Scene) -> list[Body]:
    out = []
    for i, b in enumerate(scene.static_boxes):
        color = SURFACE_COLOR if i == 0 else STATIC_COLOR
        pos, quat = _still(b.pos, yaw_quaternion(b.yaw))
        out.append(Body(f"static/{b.name}", Geometry("box", half_extents=b.half_extents),
                        rgb(color), pos, quat))
    return out


def _robot_bodies(scene: Scene, joints: np.ndarray) -> list[Body]:
    """The robot at joint values ``joints`` (T, n_q): one body per part of the robot model
    (:meth:`~ocl.robots.base.RobotModel.visual_parts`: the planar gripper's boxes, an arm's
    links)."""
    joints = np.atleast_2d(np.asarray(joints, dtype=float))
    out = []
    for part in robot_model(scene).visual_parts(joints):
        if part.meshes:
            verts, faces, n = [], [], 0
            for m in part.meshes:
                v, f = _load_mesh(m.path, 1.0)
                verts.append(v @ m.rotation.T + m.offset)
                faces.append(f + n)
                n += len(v)
            geometry = Geometry("mesh", vertices=np.concatenate(verts),
                                faces=np.concatenate(faces))
        else:
            geometry = Geometry("box", half_extents=part.half_extents)
        out.append(Body(f"robot/{part.name}", geometry,
                        rgb(ROBOT_COLOR if part.gripper else ARM_COLOR), part.positions,
                        part.quaternions))
    return out


def _gripper_path(scene: Scene, joints: Any) -> np.ndarray:
    return robot_model(scene).frame_from_joints(np.asarray(joints, dtype=float)).point


def _fmt(v: float, spec: str = ".3g") -> str:
    return "n/a" if v is None or not math.isfinite(v) else format(v, spec)


def _panel(scene: Scene, report: Any | None) -> list[tuple[str, str]]:
    rows = [("scene", f"{scene.name} ({len(scene.objects)} objects)"),
            ("task", task_of(scene).describe()),
            ("robot", scene.robot.type)]
    if report is None:
        rows.append(("episode", "none: the scene at rest"))
        return rows
    r = report
    segs = ", ".join(f"{a}-{b} {'open-loop' if robust else 'MPC'}"
                     for a, b, robust in r.segments) or "none"
    rows += [
        ("method", r.method.upper()),
        ("engines", f"{'planned in ' + r.plan_backend if r.planned else 'no plan'}, "
                    f"executed in {r.exec_backend}, seed {r.seed}"),
        *([("policy", str(r.policy))] if r.policy else []),
        ("result", "SUCCESS" if r.success else "FAILURE: " + "; ".join(r.failures)),
        ("goal cost", f"{_fmt(r.terminal_cost)} ({r.task['goal']}: <= {r.task['alpha']:g})"),
        ("segments", segs),
        ("actions", f"{r.actions} ({r.open_loop_actions} open-loop, "
                    f"{100 * r.open_loop_fraction:.0f}%)"),
        ("E^r_e / E^r_m", f"{_fmt(r.E_e, '.3f')} / {_fmt(r.E_m, '.3f')}"),
        ("time", f"planning {r.planning_time:.2f} s, execution {r.execution_time:.2f} s"),
    ]
    return rows


def sample_points(samples: Any, color: Rgb | None = None) -> list[Points]:
    """The metric computation's object positions ``samples`` (W, N_c, N+1, K, 3) of objects
    that moved in some sample, one cloud per world (``samples/world_w``), coloured as in the
    PNG (viridis by world), or all ``color``."""
    import matplotlib

    samples = np.asarray(samples, dtype=float)
    moved = np.linalg.norm(samples - samples[:, :, :1], axis=-1).max(axis=(0, 1, 2)) > 1e-3
    cmap = matplotlib.colormaps["viridis"].resampled(max(samples.shape[0], 1))
    out = []
    for w in range(samples.shape[0]):
        pts = samples[w][:, :, moved].reshape(-1, 3)
        if len(pts):
            c = np.array(color if color is not None else cmap(w)[:3])
            out.append(Points(f"samples/world_{w}", pts, np.tile(c, (len(pts), 1))))
    return out


def plan_lines(scene: Scene, joints: Any, segments: Sequence[tuple[int, int, bool]], *,
               colors: tuple[Rgb, Rgb] | None = None, width: float = 0.008) -> list[Polyline]:
    """The plan's gripper path through ``joints`` (N+1, n_q), one line per segment
    ``(start, end, robust)`` (``plan/segment_i_robust`` or ``_mpc``), in ``colors`` (robust,
    non-robust; default the PNG's red and blue); one robust-coloured ``plan/path`` when
    there are no segments."""
    robust_color, mpc_color = colors or (rgb(ROBUST_COLOR), rgb(NON_ROBUST_COLOR))
    g = _gripper_path(scene, joints)
    lines = [Polyline(f"plan/segment_{i}_{'robust' if robust else 'mpc'}", g[a:b + 1],
                      robust_color if robust else mpc_color, width)
             for i, (a, b, robust) in enumerate(segments)]
    return lines or [Polyline("plan/path", g, robust_color, width)]


def executed_line(scene: Scene, joints: Any, color: Rgb | None = None) -> Polyline:
    """The executed gripper path through ``joints`` (T, n_q), ``executed/path``."""
    return Polyline("executed/path", _gripper_path(scene, joints),
                    color or rgb(EXECUTED_PATH_COLOR), width=0.003)


LEGEND: tuple[tuple[str, Rgb], ...] = (
    ("plan: robust segment (open-loop)", rgb(ROBUST_COLOR)),
    ("plan: non-robust segment (MPC)", rgb(NON_ROBUST_COLOR)),
    ("executed gripper path (G)", rgb(EXECUTED_PATH_COLOR)))
"""What an episode's lines mean, in their colours."""
MARKER_OPACITY = 0.35


def _markers(scene: Scene) -> list[Body]:
    """The task's goal regions (:meth:`ocl.tasks.base.Task.markers` of kind ``disc``) as
    faint discs 1 mm thick on the surface; an object's outline ring is the PNG's cue and is
    left out here, where the object's own colour shows it."""
    out = []
    for i, m in enumerate(task_of(scene).markers()):
        if m.kind != "disc":
            continue
        x, y, _ = m.center
        pos, quat = _still((x, y, scene.shelf.surface_z + 0.001), (1.0, 0.0, 0.0, 0.0))
        out.append(Body(f"task/region_{i}", Geometry("cylinder", radius=m.radius,
                                                     half_height=0.001),
                        rgb(m.color[:3]), pos, quat, opacity=MARKER_OPACITY))
    return out


def build_view(scene: Scene, report: Any | None = None) -> View3D:
    """The view of ``scene`` at rest, or of the episode ``report`` (an
    :class:`~ocl.episode.EpisodeReport`) executed in it (see the module docstring)."""
    bodies = _static_bodies(scene) + _markers(scene)
    lines: list[Polyline] = []
    points: list[Points] = []
    legend: list[tuple[str, Rgb]] = []
    if report is None:
        for o in scene.objects:
            pos, quat = _still((o.pose.x, o.pose.y, scene.resting_z(o)),
                               yaw_quaternion(o.pose.yaw))
            bodies.append(Body(f"objects/{o.name}", shape_geometry(o.shape), rgb(o.color),
                               pos, quat))
        bodies += _robot_bodies(scene, np.array(scene.robot.initial))
        times: np.ndarray = np.zeros(1)
        title = f"scene {scene.name!r}"
    else:
        r = report
        pos = np.asarray(r.executed_positions, dtype=float)  # (T, K, 3)
        quat = np.asarray(r.executed_quaternions, dtype=float)  # (T, K, 4)
        if pos.ndim != 3 or pos.shape[1] != len(scene.objects):
            raise SceneError(f"the report has {pos.shape[1] if pos.ndim == 3 else 0} objects, "
                             f"scene {scene.name!r} has {len(scene.objects)}: not the scene "
                             f"of this episode")
        scales = (r.true_params or {}).get("size_scale") or [1.0] * len(scene.objects)
        for k, o in enumerate(scene.objects):
            geometry = shape_geometry(o.shape, float(scales[k]))
            bodies.append(Body(f"start/{o.name}", geometry, rgb(o.color), pos[:1, k],
                               quat[:1, k], opacity=START_OPACITY))
            bodies.append(Body(f"objects/{o.name}", geometry, rgb(o.color), pos[:, k],
                               quat[:, k]))
        bodies += _robot_bodies(scene, np.asarray(r.executed_joints, dtype=float))
        if r.planned:  # a controller's episode (policy) has no plan to draw
            lines += plan_lines(scene, r.plan_joints, r.segments)
        lines.append(executed_line(scene, r.executed_joints))
        if r.metric_samples is not None:
            points += sample_points(r.metric_samples)
        legend = list(LEGEND if r.planned else LEGEND[2:])
        times = np.arange(len(pos)) * scene.task.dt
        title = f"{r.method.upper()} on {r.scene!r}"
    sh = scene.shelf
    robot = np.array([b.positions[0] for b in bodies if b.name.startswith("robot/")])
    lo = np.min([[sh.x_min, sh.y_min, sh.surface_z], *robot], axis=0)
    hi = np.max([[sh.x_max, sh.y_max, sh.surface_z + sh.wall_height], *robot], axis=0)
    floor = min(sh.surface_z - sh.thickness, float(lo[2]))
    return View3D(title, tuple(bodies), tuple(lines), tuple(points), times,
                  tuple(_panel(scene, report)), (lo + hi) / 2,
                  float(np.linalg.norm(hi - lo)), floor,
                  np.array([sh.x_max, sh.y_center, sh.surface_z + sh.wall_height + 0.02]),
                  tuple(legend))
