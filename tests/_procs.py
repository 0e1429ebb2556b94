"""Process trees of commands started by the tests (Linux ``/proc``), and what their
experiment stores hold."""

from __future__ import annotations

import sqlite3
from pathlib import Path


def descendants(pid: int) -> list[int]:
    """Every live descendant of process ``pid`` (children, their children, ...)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                kids = [int(k) for k in (task / "children").read_text().split()]
            except OSError:
                kids = []
            out += kids
            todo += kids
    return out


def stored_rows(out: Path, table: str = "episodes") -> int:
    """Rows in ``table`` of the experiment store in ``out`` (0 while it cannot be read)."""
    try:
        db = sqlite3.connect(out / "results.sqlite")
        try:
            return int(db.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0])
        finally:
            db.close()
    except sqlite3.Error:
        return 0
