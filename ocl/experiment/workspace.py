"""The experiment folder as one run holds it: an exclusive advisory lock (one runner per
folder; released on exit or kill), and what the run created in it, removed again when the
run ends, for whatever reason, before its first episode is stored.

So a run that fails before it has a result (the generator fails, Ray will not start, the
store cannot be written, Ctrl-C during the first episode) leaves the folder as it found
it: no ``.lock``, no ``scenes/``, no ``results.sqlite`` that a later run would take for an
experiment to resume. What was there before (a resumed experiment's store and scenes) is
never removed.
"""

from __future__ import annotations

import contextlib
import shutil
from pathlib import Path
from types import TracebackType
from typing import Any

from ocl.errors import ConfigError

LOCK = ".lock"


class Workspace:
    """``with Workspace(out_dir) as ws:`` (see the module docstring)."""

    def __init__(self, out_dir: Path) -> None:
        self.out_dir = out_dir
        self._handle: Any = None
        self._created: list[Path] = []
        self.kept = False

    def __enter__(self) -> Workspace:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.release()

    @property
    def locked(self) -> bool:
        return self._handle is not None

    def lock(self) -> None:
        """Create the folder if need be and hold its lock (idempotent)."""
        if self._handle is not None:
            return
        self.create_folder(self.out_dir)
        self.note(self.out_dir / LOCK)
        handle = open(self.out_dir / LOCK, "w")  # noqa: SIM115 - held for the whole run
        try:
            import fcntl

            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # no fcntl (Windows): run unlocked
            pass
        except OSError:
            handle.close()
            raise ConfigError(f"{self.out_dir}: another ocl experiment is running on this "
                              f"folder") from None
        self._handle = handle

    def create_folder(self, folder: Path) -> None:
        """``mkdir -p folder``, noting each folder created."""
        missing = []
        here = folder
        while not here.exists():
            missing.append(here)
            here = here.parent
        folder.mkdir(parents=True, exist_ok=True)
        self._created += reversed(missing)

    def note(self, path: Path, *companions: str) -> None:
        """Note that the run is about to create ``path`` (if it is not there yet), and the
        files named ``path`` + each of ``companions`` with it (SQLite's ``-wal``)."""
        if not path.exists():
            self._created.append(path)
            self._created += [path.with_name(path.name + c) for c in companions]

    def keep(self) -> None:
        """The run has a result: what it created stays."""
        self.kept = True

    def release(self) -> None:
        """Unlock; without :meth:`keep`, remove what the run created, newest first."""
        if not self.kept:
            for path in reversed(self._created):
                with contextlib.suppress(OSError):
                    if path.is_dir() and not path.is_symlink():
                        # a folder this run created holds only what it wrote (the lock
                        # keeps other runs out), temporary files of a write cut short too
                        shutil.rmtree(path)
                    else:
                        path.unlink(missing_ok=True)
        if self._handle is not None:
            self._handle.close()
            self._handle = None


__all__ = ["LOCK", "Workspace"]
