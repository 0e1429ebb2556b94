"""The live 3-D view: a :class:`~ocl.view.scene3d.View3D` served to the browser with viser.

:class:`ViewServer` puts every body, path and point cloud into viser's scene, adds a panel
(the episode's method, result, goal cost, segments and actions), a time slider over the
executed steps and a play/pause button, and moves the bodies when the slider moves. viser
ships its web client inside its wheel, so the page loads from this process alone, with no
other network access; the share button (which would open a tunnel to viser's servers) is
switched off.

:func:`add_to_scene` and :func:`show_frame` are shared with :mod:`ocl.view.export`;
those and :class:`Playback` (the time slider and its player) with the workbench
(:mod:`ocl.workbench`).
"""

from __future__ import annotations

import contextlib
import io
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ocl.view.scene3d import Body, View3D

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080


def _rgb255(color: tuple[float, float, float]) -> tuple[int, int, int]:
    return tuple(int(round(255 * c)) for c in color)  # type: ignore[return-value]


def _add_body(scene: Any, b: Body, name: str) -> Any:
    pos, quat = b.pose(0)
    g = b.geometry
    common = dict(color=_rgb255(b.color), position=tuple(pos), wxyz=tuple(quat),
                  opacity=None if b.opacity >= 1 else b.opacity)
    if b.opacity < 1:
        common["cast_shadow"] = False
    if g.kind == "box":
        return scene.add_box(name, dimensions=tuple(2 * h for h in g.half_extents), **common)
    if g.kind == "cylinder":
        return scene.add_cylinder(name, radius=g.radius, height=2 * g.half_height, **common)
    assert g.vertices is not None and g.faces is not None  # a mesh geometry carries both
    return scene.add_mesh_simple(name, g.vertices.astype(np.float32), g.faces,
                                 flat_shading=False, **common)


def _label_text(view: View3D) -> str:
    return "\n".join([view.title] + [f"{k}: {v}" for k, v in view.info[2:]])


def frame_view(server: Any, view: View3D) -> None:
    """Set up ``server``'s scene for ``view``: z up, lights, the camera framing it, the
    ground grid under it."""
    scene = server.scene
    scene.set_up_direction("+z")
    scene.configure_default_lights(True, cast_shadow=True)  # recorded in exports too
    f, e = view.focus, view.extent
    cam = server.initial_camera
    cam.look_at = tuple(f)
    cam.position = tuple(f + e * np.array([-0.62, -0.42, 0.5]))
    cam.up = (0.0, 0.0, 1.0)
    scene.add_grid("/ground", width=3 * e, height=3 * e, cell_size=0.1, section_size=0.5,
                   cell_color=(225, 225, 225), section_color=(190, 190, 190),
                   position=(f[0], f[1], view.floor - 1e-3))


def add_to_scene(server: Any, view: View3D, *, label: bool = False, prefix: str = "",
                 frame: bool = True) -> dict[str, Any]:
    """Add everything in ``view`` to ``server``'s scene (frame 0), each name under
    ``prefix`` (a scene-graph folder, e.g. ``/run``); the moving bodies' handles by their
    names in the view. ``frame``: first set the scene up for the view
    (:func:`frame_view`); ``label``: also write the panel's text into the scene (for
    exports, which keep no GUI)."""
    scene = server.scene
    if frame:
        frame_view(server, view)
    handles = {}
    for b in view.bodies:
        h = _add_body(scene, b, f"{prefix}/{b.name}")
        if b.moves:
            handles[b.name] = h
    for line in view.lines:
        pts = np.asarray(line.points, dtype=np.float32)
        if len(pts) >= 2:
            segs = np.stack([pts[:-1], pts[1:]], axis=1)
            scene.add_line_segments(f"{prefix}/{line.name}", segs, _rgb255(line.color),
                                    thickness=line.width, thickness_units="world")
    for p in view.points:
        scene.add_point_cloud(f"{prefix}/{p.name}", np.asarray(p.points, dtype=np.float32),
                              np.asarray(p.colors, dtype=np.float32), point_size=p.size,
                              point_shape="circle")
    if label:
        scene.add_label("/info", _label_text(view), position=tuple(view.label_at),
                        anchor="bottom-center")
    return handles


def show_frame(handles: dict[str, Any], view: View3D, frame: int) -> None:
    """Move every moving body to its pose in ``frame``."""
    for name, h in handles.items():
        pos, quat = view.body(name).pose(frame)
        h.position = tuple(pos)
        h.wxyz = tuple(quat)


def legend_html(legend: Sequence[tuple[str, tuple[float, float, float]]]) -> str:
    """A legend for the panel's markdown: a square in each colour, then its text."""
    return "".join(f"<span style='color:#{''.join(f'{c:02x}' for c in _rgb255(col))}'>"
                   f"&#9632;</span> {text}<br/>" for text, col in legend)


def _markdown(view: View3D) -> str:
    rows = "\n".join(f"| {k} | {v} |" for k, v in view.info)
    return f"**{view.title}**\n\n| | |\n|---|---|\n{rows}\n\n{legend_html(view.legend)}"


def make_server(host: str, port: int) -> Any:
    """A viser server bound to ``host``:``port`` (the next free port if that one is taken),
    without its banner and share button."""
    import viser

    with contextlib.redirect_stdout(io.StringIO()):  # its banner, printed even if not verbose
        server = viser.ViserServer(host=host, port=port, verbose=False)
    server.gui.configure_theme(show_share_button=False, control_width="large")
    server.gui.main_panel.dock_right()  # beside the canvas, not over the shelf
    return server


def server_url(server: Any, host: str) -> str:
    """The page's address: ``http://HOST:PORT/`` (an IPv6 host in brackets)."""
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{int(server.get_port())}/"


def serve_until(closed: threading.Event, close: Callable[[], None]) -> None:
    """Block until ``closed`` is set or Ctrl-C (KeyboardInterrupt, re-raised, which the main
    thread gets while it waits), then ``close()``."""
    try:
        while not closed.wait(0.5):
            pass
    finally:
        close()


def stop_server(server: Any) -> None:
    """Stop ``server`` quietly (viser prints a line when its thread ends)."""
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()


class Playback:
    """A time slider over ``view``'s executed steps, a play/pause button and a step label in
    ``server``'s panel (under the current GUI container), moving the bodies whose
    ``handles`` :func:`add_to_scene` returned; a thread plays the steps ``dt`` apart.
    :meth:`close` stops the thread; :meth:`remove` also takes the controls away."""

    def __init__(self, server: Any, view: View3D, handles: dict[str, Any], *,
                 frame: int = 0, order: float | None = None) -> None:
        self.server = server
        self.view = view
        self._handles = handles
        self._lock = threading.Lock()
        self._playing = threading.Event()
        self._closed = threading.Event()
        frame = min(max(frame, 0), view.frames - 1)
        gui = server.gui
        self.slider = gui.add_slider("step", min=0, max=max(view.frames - 1, 1), step=1,
                                     initial_value=frame, disabled=view.frames < 2,
                                     hint="executed step shown: the state after that many "
                                          "actions", order=order)
        self.play = gui.add_button("play", icon="player-play", disabled=view.frames < 2,
                                   order=None if order is None else order + 0.01)
        self.step_text = gui.add_markdown(self._step_label(frame),
                                          order=None if order is None else order + 0.02)
        self.frame = -1
        self.slider.on_update(lambda _: self._show(int(self.slider.value)))
        self.play.on_click(lambda _: self._toggle())
        self._show(frame)
        self._player = threading.Thread(target=self._run_player, daemon=True,
                                        name="ocl-view-player")
        self._player.start()

    def _step_label(self, frame: int) -> str:
        n = self.view.frames - 1
        return (f"step {frame} of {n}, t = {self.view.times[frame]:.2f} s of motion" if n
                else "the scene at rest")

    def _show(self, frame: int) -> None:
        with self._lock:
            if frame == self.frame or self._closed.is_set():
                return
            self.frame = frame
            with self.server.atomic():
                show_frame(self._handles, self.view, frame)
                self.step_text.content = self._step_label(frame)

    def set_frame(self, frame: int) -> None:
        """Show executed step ``frame`` (and move the slider there)."""
        frame = min(max(int(frame), 0), self.view.frames - 1)
        self.slider.value = frame
        self._show(frame)

    def _toggle(self) -> None:
        if self._playing.is_set():
            self._playing.clear()
            self.play.label, self.play.icon = "play", "player-play"
        else:
            if self.frame >= self.view.frames - 1:
                self.set_frame(0)
            self._playing.set()
            self.play.label, self.play.icon = "pause", "player-pause"

    def _run_player(self) -> None:
        dt = float(self.view.times[1] - self.view.times[0]) if self.view.frames > 1 else 1.0
        while not self._closed.is_set():
            if not self._playing.wait(0.2):
                continue
            time.sleep(dt)
            if not self._playing.is_set() or self._closed.is_set():
                continue
            if self.frame >= self.view.frames - 1:
                self._toggle()  # stop at the end
            else:
                self.set_frame(self.frame + 1)

    def close(self) -> None:
        """Stop playing and end the player thread."""
        self._closed.set()
        self._playing.clear()
        if self._player is not threading.current_thread():
            self._player.join()

    def remove(self) -> None:
        """:meth:`close`, and take the slider, the button and the label off the panel."""
        self.close()
        for h in (self.slider, self.play, self.step_text):
            h.remove()


class ViewServer:
    """The live view of one :class:`View3D`; see the module docstring."""

    def __init__(self, view: View3D, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
                 *, frame: int = 0) -> None:
        self.view = view
        self.server = make_server(host, port)
        self.host = host
        self._closed = threading.Event()
        handles = add_to_scene(self.server, view)
        self.server.gui.add_markdown(_markdown(view))
        self.playback = Playback(self.server, view, handles, frame=frame)

    @property
    def port(self) -> int:
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        return server_url(self.server, self.host)

    def set_frame(self, frame: int) -> None:
        """Show executed step ``frame`` (and move the slider there)."""
        self.playback.set_frame(frame)

    def serve_forever(self) -> None:
        """Block until Ctrl-C (KeyboardInterrupt, re-raised) or :meth:`close`."""
        serve_until(self._closed, self.close)

    def close(self) -> None:
        if not self._closed.is_set():
            self._closed.set()
            self.playback.close()
            stop_server(self.server)
