"""Output paths, checked before any work starts, and every path the command line takes
checked for what no file system can hold (``docs/design.md``, "Bad input and interrupts").

Every command that writes checks its output paths first, so that a bad one is one line and
exit 2 before any physics runs, never an exception after the work: a file where a folder
must be or a folder where a file must be, a suffix the writer cannot write (a figure's
format, ``.html``, a video's ``.gif``/``.mp4`` and the writer an MP4 needs, a scene's
``.yaml``/``.json``), or a folder that cannot be
created because a file stands in its way or its parent is not writable. Folders that do not
exist yet are created, as ``mkdir -p`` does, when the command writes (never on an error);
:attr:`Output.created` names them, for the command's "wrote" line.

Numpy-free and engine-free: the CLI and the experiment runner import it before any work.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ocl.errors import ConfigError

FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".svgz", ".jpg", ".jpeg", ".eps", ".ps", ".tif",
                   ".tiff", ".webp")
"""The figure formats OCL writes with matplotlib (a test checks matplotlib supports each)."""
SCENE_SUFFIXES = (".yaml", ".yml", ".json")


@dataclass(frozen=True)
class Output:
    """A checked output: the ``path`` (a file, or a folder when ``folder``) and the
    ``missing`` folders that writing it creates, outermost first."""

    path: Path
    folder: bool
    missing: tuple[Path, ...]

    @property
    def created(self) -> str:
        """`` (created folder a/b)`` when writing it created folders, else ``""``."""
        made = [p for p in self.missing if p.is_dir()]
        if not made:
            return ""
        return f" (created folder {made[0]}{' and below' if len(made) > 1 else ''})"

    def prepare(self) -> Path:
        """Create the missing folders (the output folder itself too); the path."""
        (self.path if self.folder else self.path.parent).mkdir(parents=True, exist_ok=True)
        return self.path


NAME_MAX = 255
"""Bytes in one file or folder name (Linux, macOS; the file system may allow fewer)."""
PATH_MAX = 4096
"""Bytes in a whole path."""


def check_path_text(text: str, option: str) -> None:
    """A path given on the command line (to read or to write) that no file system can
    hold: a NUL byte, a name over :data:`NAME_MAX` bytes, a path over :data:`PATH_MAX`.
    One line, before anything opens it (the operating system's own errors would be
    ``ValueError`` or ``OSError`` from wherever it is first touched)."""
    shown = text if len(text) <= 60 else text[:40] + "..." + text[-12:]
    if "\0" in text:
        raise ConfigError(f"{option} {shown!r}: a path cannot hold a NUL byte")
    raw = os.fsencode(text)
    if len(raw) > PATH_MAX:
        raise ConfigError(f"{option} {shown}: a path of {len(raw)} bytes; at most "
                          f"{PATH_MAX}")
    for part in Path(text).parts:
        if len(os.fsencode(part)) > NAME_MAX:
            raise ConfigError(f"{option} {shown}: a name of {len(os.fsencode(part))} bytes "
                              f"in it; a file or folder name has at most {NAME_MAX}")


def _missing(folder: Path, option: str, shown: Path) -> tuple[Path, ...]:
    """The folders from the nearest existing ancestor of ``folder`` down, which must be
    created; an error if a file is in the way or the ancestor cannot be written."""
    missing: list[Path] = []
    here = folder
    while not here.exists():
        if here.is_symlink():  # a dangling link: mkdir would fail on it
            raise ConfigError(f"{option} {shown}: {here} is a broken link")
        missing.append(here)
        if here.parent == here:
            break
        here = here.parent
    if here.exists() and not here.is_dir():
        raise ConfigError(f"{option} {shown}: {here} is a file, not a folder")
    if missing and not os.access(here, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {shown}: cannot create folder {missing[-1]}: {here} is "
                          f"not writable")
    if not missing and not os.access(here, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {shown}: folder {here} is not writable")
    return tuple(reversed(missing))


def output_file(path: str | Path, option: str, *, suffixes: Sequence[str] | None = None,
                what: str = "a file", beside: Sequence[str] = ()) -> Output:
    """A file the command will write (replaced if it exists): not a folder, one of
    ``suffixes`` (case-insensitive) when given, its folder there or creatable; ``beside``:
    names of folders the command also writes next to it (``meshes``), which must not be
    files."""
    check_path_text(str(path), option)
    p = Path(path)
    if str(path) == "" or p.name in ("", ".", ".."):
        raise ConfigError(f"{option} {str(path)!r}: expected {what}")
    if p.is_dir():
        raise ConfigError(f"{option} {p}: is a folder; expected {what}")
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise ConfigError(f"{option} {p}: expected {what} ending in {', '.join(suffixes)}")
    missing = _missing(p.parent, option, p)
    for name in beside:
        other = p.parent / name
        if other.exists() and not other.is_dir():
            raise ConfigError(f"{option} {p}: {other} is a file, where the {name}/ folder "
                              f"beside it is written")
    return Output(p, False, missing)


def output_video(path: str | Path, option: str) -> Output:
    """A video file the command will write: a suffix of :data:`ocl.video.FORMATS` (GIF,
    MP4), and for MP4 the optional writer installed (one line naming the extra)."""
    from ocl.video import FORMATS, missing_writer

    out = output_file(path, option, suffixes=tuple(FORMATS), what="a video file")
    reason = missing_writer(out.path.suffix)
    if reason is not None:
        raise ConfigError(f"{option} {out.path}: {reason}")
    return out


def output_folder(path: str | Path, option: str, *, files: Sequence[str] = (),
                  what: str = "a folder") -> Output:
    """A folder the command writes ``files`` into: not a file, there or creatable, and
    none of ``files`` a folder in it."""
    check_path_text(str(path), option)
    p = Path(path)
    if str(path) == "":
        raise ConfigError(f"{option} '': expected {what}")
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{option} {p}: is a file; expected {what} (to hold "
                          f"{', '.join(files) or 'the output'})")
    missing = _missing(p, option, p)
    for name in files:
        if (p / name).is_dir():
            raise ConfigError(f"{option} {p}: {p / name} is a folder, where the file {name} "
                              f"is written")
    return Output(p, True, missing)


__all__ = ["FIGURE_SUFFIXES", "NAME_MAX", "PATH_MAX", "SCENE_SUFFIXES", "Output",
           "check_path_text", "output_file", "output_folder", "output_video"]
