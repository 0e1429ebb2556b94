"""Videos of an episode: RGB frames written as an animated GIF or an MP4, the format chosen
by the file's suffix (:data:`FORMATS`).

GIF comes with the core install (Pillow). MP4 (H.264, yuv420p, which every player reads)
is written through imageio's PyAV plugin, and needs the optional ``video`` extra
(``pip install "ocl[video]"``: imageio and PyAV, whose wheel carries its own FFmpeg
libraries, so no system ffmpeg is needed; it encodes in this process, so an interrupt
leaves no encoder process behind). :func:`missing_writer` says, without importing
anything, whether the writer of a suffix is installed, so that ``--video`` is checked
before any work (:func:`ocl.outputs.output_video`).

Numpy-free at import: the CLI reads :data:`FORMATS` to check its arguments.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ocl.errors import ConfigError

if TYPE_CHECKING:
    import numpy as np

FORMATS: dict[str, tuple[str, ...]] = {".gif": (), ".mp4": ("imageio", "av")}
"""Every video suffix OCL writes, with the modules its writer needs beyond the core."""
INSTALL_HINT = 'pip install "ocl[video]"'


def missing_writer(suffix: str) -> str | None:
    """The one-line reason a video of ``suffix`` (``.mp4``) cannot be written here, or None
    when it can (found without importing the writer)."""
    suffix = suffix.lower()
    if suffix not in FORMATS:
        return f"expected a video file ending in {', '.join(FORMATS)}"
    missing = [m for m in FORMATS[suffix] if importlib.util.find_spec(m) is None]
    if missing:
        return (f"{suffix[1:].upper()} videos need the optional video writer "
                f"({', '.join(missing)} not installed): {INSTALL_HINT}")
    return None


def write_video(frames: Sequence[np.ndarray], path: str | Path, fps: float) -> Path:
    """Write RGB frames ``(H, W, 3)`` uint8, all of one size, as the video ``path`` (GIF or
    MP4 by its suffix) at ``fps`` frames per second, atomically: a temporary name in the
    same folder, then a rename. Returns the path."""
    target = Path(path)
    suffix = target.suffix.lower()
    reason = missing_writer(suffix)
    if reason is not None:
        raise ConfigError(f"{target}: {reason}")
    if not frames:
        raise ConfigError(f"{target}: no frames to write")
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.stem}.tmp{suffix}")
    try:
        if suffix == ".gif":
            _write_gif(frames, tmp, fps)
        else:
            _write_mp4(frames, tmp, fps)
        tmp.replace(target)
    finally:
        tmp.unlink(missing_ok=True)
    return target


def _write_gif(frames: Sequence[np.ndarray], path: Path, fps: float) -> None:
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    images[0].save(path, format="GIF", save_all=True, append_images=images[1:],
                   duration=round(1000 / fps), loop=0)


def _write_mp4(frames: Sequence[np.ndarray], path: Path, fps: float) -> None:
    import imageio.v3 as iio
    import numpy as np

    # H.264 in yuv420p wants even sizes: pad the last row or column once if odd.
    stack = np.stack([np.asarray(f, dtype=np.uint8) for f in frames])
    h, w = stack.shape[1:3]
    stack = np.pad(stack, ((0, 0), (0, h % 2), (0, w % 2), (0, 0)), mode="edge")
    # PyAV wants a whole frame rate; 1/Δt of a task (5 for Δt = 0.2 s) is one.
    iio.imwrite(path, stack, plugin="pyav", extension=".mp4", codec="libx264",
                fps=max(1, round(fps)), out_pixel_format="yuv420p")


__all__ = ["FORMATS", "INSTALL_HINT", "missing_writer", "write_video"]
