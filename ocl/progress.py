"""Live progress displays (rich, on stderr), off for ``--json`` and when not a terminal."""

from __future__ import annotations

import sys
from types import TracebackType
from typing import Any, Self

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from ocl.execution.progress_events import ActionTaken, Event, PlanIteration, SegmentsPlanned


class _Display:
    """A transient rich progress display on stderr, off when disabled or not a terminal."""

    def __init__(self, *, enabled: bool) -> None:
        self.enabled = enabled and sys.stderr.isatty()
        self.console = Console(stderr=True)
        self._progress = Progress(TextColumn("{task.description}"), BarColumn(),
                                  TextColumn("{task.completed}/{task.total}"),
                                  TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                                  console=self.console, transient=True,
                                  disable=not self.enabled)

    def __enter__(self) -> Self:
        # A disabled display is never started: rich releases before 14.3 write a newline
        # to stderr when a disabled Progress stops, a stray line before an error message.
        if self.enabled:
            self._progress.__enter__()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self.enabled:
            self._progress.__exit__(exc_type, exc, tb)


class PlanProgress(_Display):
    """One bar for a planning call: iterations done, current cost and metrics."""

    def __init__(self, title: str, total: int, *, enabled: bool = True) -> None:
        super().__init__(enabled=enabled)
        self._task = self._progress.add_task(title, total=total, info="")

    def update(self, stats: Any) -> None:
        """Called with each :class:`ocl.planning.search.IterationStats`."""
        metrics = "" if stats.E_e != stats.E_e else f" E^r_e {stats.E_e:.3f}"
        info = f"cost {stats.cost:.3g}{metrics}{' feasible' if stats.feasible else ''}"
        self._progress.update(self._task, completed=stats.iteration, info=info)


class EpisodeProgress(_Display):
    """Planning iterations, then segments and actions of one episode."""

    def __init__(self, method: str, *, enabled: bool = True) -> None:
        super().__init__(enabled=enabled)
        self.method = method
        self._plan = self._progress.add_task(f"{method.upper()} planning", total=None, info="")
        self._act: Any = None

    def update(self, event: Event) -> None:
        """Called with each :mod:`progress event <ocl.execution.progress_events>`."""
        if isinstance(event, PlanIteration):
            if event.stage == "plan":
                s = event.stats
                metrics = "" if s.E_e != s.E_e else f" E^r_e {s.E_e:.3f}"
                self._progress.update(self._plan, completed=s.iteration,
                                      total=s.iteration if s.feasible else None,
                                      info=f"cost {s.cost:.3g}{metrics}")
        elif isinstance(event, SegmentsPlanned):
            segs = ", ".join(f"{a}-{b} {'open-loop' if r else 'MPC'}"
                             for a, b, r in event.segments)
            if self.enabled and segs:
                self.console.print(f"segments: {segs}")
            if event.plan is None:  # a controller's episode: nothing was planned
                self._progress.update(self._plan, total=0, info="plans nothing")
            self._act = self._progress.add_task("executing", total=None, info="")
        elif isinstance(event, ActionTaken) and self._act is not None:
            mode = event.by or ("open-loop" if event.open_loop else "MPC")
            self._progress.update(self._act, advance=1, info=f"step {event.k} ({mode})")
