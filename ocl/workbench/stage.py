"""What the workbench's 3-D scene shows: the world and the runs' lines and points.

:class:`Stage` keeps viser's scene graph for one scene: ``/world`` holds the bodies (the
scene at rest, or the latest run's executed episode, moved by a time slider and a play
button, :class:`ocl.view.server.Playback`), ``/latest`` and ``/kept`` the runs' overlays
(:func:`ocl.workbench.runs.overlays`: the plan's path by segment, the executed path, the
sampled positions under ``…/samples``), each shown or hidden as a whole. A kept run lies
:data:`KEPT_BELOW` lower, so that the latest run's path shows on top of it where the two
agree. Everything is drawn with :mod:`ocl.view`'s own helpers.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from ocl.scene import Scene
from ocl.view.scene3d import View3D, build_view
from ocl.view.server import Playback, add_to_scene, frame_view
from ocl.workbench.runs import KEPT, LATEST, Run, overlays

KEPT_BELOW = 0.01
"""m: how much lower a kept run's lines and points are drawn than the latest run's."""
PLAYBACK_ORDER = 10
"""Where in the panel an executed run's time slider goes."""
_UNDRAWN = object()


class Stage:
    """The scene graph of ``server`` for one scene at a time (see the module docstring)."""

    def __init__(self, server: Any) -> None:
        self.server = server
        self.playback: Playback | None = None
        self._playback_folder: Any = None
        self._rest: View3D | None = None
        self._world: Any = None
        self._world_report: Any = _UNDRAWN
        self.frames: dict[str, Any] = {}
        self.shown = {"/latest": True, "/kept": True, "samples": True}

    def set_scene(self, scene: Scene) -> None:
        """Frame the camera on ``scene`` and show it at rest, with no run."""
        self.scene = scene
        self._rest = build_view(scene)
        frame_view(self.server, self._rest)
        self._world_report = _UNDRAWN
        self.draw(None, None)

    def draw(self, latest: Run | None, kept: Run | None) -> None:
        """Show the world of ``latest`` (its episode once executed, else the scene at
        rest) and both runs' overlays."""
        assert self._rest is not None  # set_scene first
        report = latest.report if latest is not None else None
        if report is not self._world_report:
            self._draw_world(report)
        scene = self.server.scene
        with self.server.atomic():
            for name in ("/kept", "/latest"):  # and what is under them
                if name in self.frames:
                    self.frames[name].remove()
            self.frames = {}
            for name, run, palette in (("/kept", kept, KEPT), ("/latest", latest, LATEST)):
                if run is None:
                    continue
                lines, points = overlays(run, palette)
                self.frames[name] = scene.add_frame(name, show_axes=False, position=(
                    0.0, 0.0, -KEPT_BELOW if name == "/kept" else 0.0))
                self.frames[f"{name}/samples"] = scene.add_frame(f"{name}/samples",
                                                                 show_axes=False)
                add_to_scene(self.server, dataclasses.replace(
                    self._rest, bodies=(), lines=tuple(lines), points=tuple(points)),
                    prefix=name, frame=False)
            self.show()

    def show(self, **shown: bool) -> None:
        """Show or hide the runs (``latest``, ``kept``) and the sampled positions
        (``samples``)."""
        self.shown.update({k if k == "samples" else f"/{k}": v for k, v in shown.items()})
        for name, h in self.frames.items():
            h.visible = self.shown.get(name, self.shown["samples"])

    def _draw_world(self, report: Any) -> None:
        self._stop_playback()
        if self._world is not None:
            self._world.remove()
        view = build_view(self.scene, report) if report is not None else self._rest
        assert view is not None
        self._world = self.server.scene.add_frame("/world", show_axes=False)
        handles = add_to_scene(self.server, dataclasses.replace(view, lines=(), points=()),
                               prefix="/world", frame=False)
        self._world_report = report
        if report is not None:
            self._playback_folder = self.server.gui.add_folder("playback (latest run)",
                                                               order=PLAYBACK_ORDER)
            with self._playback_folder:
                self.playback = Playback(self.server, view, handles)

    def _stop_playback(self) -> None:
        if self.playback is not None:
            self.playback.remove()
            self._playback_folder.remove()
            self.playback = None

    def close(self) -> None:
        """End the player thread."""
        if self.playback is not None:
            self.playback.close()
