"""Live progress displays (rich, on stderr), off for ``--json`` and when not a terminal."""

from __future__ import annotations

import sys
from types import TracebackType
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn


class PlanProgress:
    """One bar for a planning call: iterations done, current cost and metrics."""

    def __init__(self, title: str, total: int, *, enabled: bool = True) -> None:
        self.enabled = enabled and sys.stderr.isatty()
        self.console = Console(stderr=True)
        self._progress = Progress(TextColumn("{task.description}"), BarColumn(),
                                  TextColumn("{task.completed}/{task.total}"),
                                  TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                                  console=self.console, transient=True,
                                  disable=not self.enabled)
        self._task = self._progress.add_task(title, total=total, info="")

    def __enter__(self) -> PlanProgress:
        self._progress.__enter__()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._progress.__exit__(exc_type, exc, tb)

    def update(self, stats: Any) -> None:
        """Called with each :class:`ocl.planner.IterationStats`."""
        metrics = "" if stats.E_e != stats.E_e else f" E^r_e {stats.E_e:.3f}"
        info = f"cost {stats.cost:.3g}{metrics}{' feasible' if stats.feasible else ''}"
        self._progress.update(self._task, completed=stats.iteration, info=info)
