"""MuJoCo's own warnings, kept off the user's terminal and out of the user's folder.

MuJoCo's default message handler prints every warning on the C-level stderr and appends it
to ``MUJOCO_LOG.TXT`` in the working folder: a stray line beside OCL's one-line errors, and
a file left where the user stands. :func:`route` installs, once per process, a handler
(MuJoCo's ``mju_user_warning`` hook, which replaces the default handler's printing and
file) that hands each warning to the innermost :func:`captured` block of any thread, for the
caller to fold into its own message (the MJCF import does), or else to the ``ocl.mujoco``
logger at debug level (a rollout that blows up warns from MuJoCo's threads; the backend
reports such rollouts itself). A hook someone else installed before is called instead of
the logger. The file is switched off as well where MuJoCo lets Python configure its
default handler (``MjLogConfig``).

``mujoco`` is imported inside the functions: importing this module loads no engine.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import warnings
from collections.abc import Callable, Iterator
from typing import Any

LOG = logging.getLogger("ocl.mujoco")

_lock = threading.Lock()
_captures: list[list[str]] = []
_previous: list[Callable[[str], Any]] = []
_installed = False


def _on_warning(message: Any) -> None:
    """MuJoCo's warning hook (called from any thread, MuJoCo's own included): it must
    never raise."""
    try:
        text = " ".join(str(message).split())
        with _lock:
            if _captures:
                _captures[-1].append(text)
                return
            previous = _previous[0] if _previous else None
        if previous is not None:
            previous(message)
        else:
            LOG.debug("MuJoCo: %s", text)
    except Exception:  # noqa: BLE001, S110 - a hook that raises would abort MuJoCo's caller
        pass


def route() -> None:
    """Install the handler (idempotent, once per process)."""
    global _installed
    with _lock:
        if _installed:
            return
        import mujoco

        with contextlib.suppress(AttributeError, TypeError):
            config = mujoco.MjLogConfig.get()
            config.logto_file = False
            config.set()
        getter = getattr(mujoco, "get_mju_user_warning", None)
        setter = getattr(mujoco, "set_mju_user_warning", None)
        if setter is not None:
            old = getter() if getter is not None else None
            if old is not None and old is not _on_warning:
                _previous.append(old)
            setter(_on_warning)
        _installed = True


@contextlib.contextmanager
def captured() -> Iterator[list[str]]:
    """Collect MuJoCo's warnings while the block runs (one list item each, whitespace
    folded, in order, repeats kept): those of its C hook, and those its Python bindings
    raise as Python warnings (the compiler's "Inertia matrix is too close to singular",
    say), which would otherwise print on stderr. Python's warning filters are not
    thread-safe: call it from one thread at a time (the CLI's main thread)."""
    route()
    said: list[str] = []

    def show(message: Any, *args: Any, **kwargs: Any) -> None:
        said.append(" ".join(str(message).split()))

    with _lock:
        _captures.append(said)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            warnings.showwarning = show
            yield said
    finally:
        with _lock:
            _captures.remove(said)


def folded(said: list[str]) -> str:
    """Warnings as one clause: distinct ones in order, joined by ``; ``."""
    return "; ".join(dict.fromkeys(s.rstrip(". ") for s in said if s))


__all__ = ["LOG", "captured", "folded", "route"]
