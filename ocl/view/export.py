"""A static, shareable export of the 3-D view: one self-contained HTML file.

viser records the messages that build its scene (a ``.viser`` recording) and can embed the
recording, with its whole web client, in a single HTML page. :func:`export_html` records
the view's scene, then each executed step's poses ``dt`` apart, and writes that page: it
opens in a browser with no Python process and no network (from disk or from any static web
host), and plays the episode with the client's own timeline (play/pause and a scrubber).
The panel's text is written into the scene as a label, since recordings keep no GUI.
"""

from __future__ import annotations

import socket
from pathlib import Path

from ocl.view.scene3d import View3D
from ocl.view.server import DEFAULT_HOST, add_to_scene, make_server, show_frame, stop_server


def _free_port(host: str) -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def export_html(view: View3D, path: str | Path) -> Path:
    """Write the view of every frame to ``path`` (an HTML file, written atomically)."""
    path = Path(path)
    server = make_server(DEFAULT_HOST, _free_port(DEFAULT_HOST))
    try:
        handles = add_to_scene(server, view, label=True)
        recording = server.get_scene_serializer()
        for k in range(view.frames):
            if k:
                recording.insert_sleep(float(view.times[k] - view.times[k - 1]))
                show_frame(handles, view, k)
        # Hold the last step a moment before the timeline loops.
        recording.insert_sleep(1.0)
        html = recording.as_html()
    finally:
        stop_server(server)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(html)
    tmp.replace(path)
    return path
