"""The result store of an experiment: one SQLite row per finished episode, kill-safe.

Why SQLite in WAL mode, and what it guarantees (no duplicates, one transaction per episode,
a torn write discarded on the next open), is in ``docs/design.md`` ("The result store").
Only the runner's parent process writes; workers return an :class:`EpisodeOutcome`.
"""

from __future__ import annotations

import contextlib
import json
import sqlite3
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ocl.errors import ConfigError

STORE = "results.sqlite"
SCHEMA = """
CREATE TABLE IF NOT EXISTS episodes (
    scene TEXT NOT NULL, method TEXT NOT NULL, seed INTEGER NOT NULL,
    status TEXT NOT NULL CHECK (status IN ('ok', 'error')),
    report TEXT, error TEXT, traceback TEXT,
    started_at REAL, finished_at REAL, recorded_at REAL NOT NULL, worker TEXT,
    UNIQUE (scene, method, seed));
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
"""

Key = tuple[str, str, int]
"""An episode's key: (scene name, method, seed)."""


@dataclass(frozen=True)
class EpisodeOutcome:
    """What a worker sends back: the report's JSON (status ``ok``) or the error."""

    scene: str
    method: str
    seed: int
    status: str
    report: str | None
    error: str | None
    traceback: str | None
    started_at: float
    finished_at: float
    worker: str

    @property
    def key(self) -> Key:
        return (self.scene, self.method, self.seed)



@dataclass(frozen=True)
class StoredEpisode:
    """One row of the store; ``report`` is the
    :class:`~ocl.execution.episode.EpisodeReport` dict."""

    scene: str
    method: str
    seed: int
    status: str
    report: dict[str, Any] | None
    error: str | None
    started_at: float | None
    finished_at: float | None


class ResultStore:
    """The SQLite result store of one experiment folder (see ``docs/design.md``, "The
    result store")."""

    def __init__(self, path: str | Path, *, create: bool = True) -> None:
        self.path = Path(path)
        if not create and not self.path.is_file():
            raise ConfigError(f"{self.path}: no result store (run `ocl experiment --out "
                              f"{self.path.parent}` first)")
        try:
            self._db = sqlite3.connect(self.path, timeout=30.0)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.executescript(SCHEMA)
        except (sqlite3.DatabaseError, UnicodeDecodeError) as e:
            with contextlib.suppress(Exception):
                self._db.close()
            raise ConfigError(f"{self.path}: not a readable result store ({e})") from None

    @contextlib.contextmanager
    def _reading(self) -> Iterator[None]:
        """A damaged store (truncated, overwritten, not a database) is one user error."""
        try:
            yield
        except (sqlite3.DatabaseError, ValueError, TypeError) as e:
            raise ConfigError(f"{self.path}: not a readable result store ({e}); move it "
                              f"aside and re-run, or restore it from a copy") from None

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def count(self) -> int:
        with self._reading():
            return int(self._db.execute("SELECT COUNT(*) FROM episodes").fetchone()[0])

    def meta(self) -> dict[str, Any]:
        with self._reading():
            meta = {k: json.loads(v)
                    for k, v in self._db.execute("SELECT key, value FROM meta")}
        return meta

    def set_meta(self, values: dict[str, Any]) -> None:
        with self._reading(), self._db:
            self._db.executemany("INSERT OR REPLACE INTO meta VALUES (?, ?)",
                                 [(k, json.dumps(v, sort_keys=True)) for k, v in values.items()])

    def keys(self, status: str | None = None) -> set[Key]:
        sql = "SELECT scene, method, seed FROM episodes"
        args: tuple[str, ...] = ()
        if status is not None:
            sql, args = sql + " WHERE status = ?", (status,)
        with self._reading():
            return {(s, m, int(n)) for s, m, n in self._db.execute(sql, args)}

    def record(self, o: EpisodeOutcome) -> bool:
        """Commit one outcome durably; an ``ok`` row is never replaced. True if written."""
        with self._reading(), self._db:
            cur = self._db.execute(
                "INSERT INTO episodes VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) "
                "ON CONFLICT (scene, method, seed) DO UPDATE SET status = excluded.status, "
                "report = excluded.report, error = excluded.error, "
                "traceback = excluded.traceback, started_at = excluded.started_at, "
                "finished_at = excluded.finished_at, recorded_at = excluded.recorded_at, "
                "worker = excluded.worker WHERE episodes.status = 'error'",
                (o.scene, o.method, o.seed, o.status, o.report, o.error, o.traceback,
                 o.started_at, o.finished_at, time.time(), o.worker))
        return cur.rowcount > 0

    def rows(self) -> list[StoredEpisode]:
        """Every stored episode, ordered by scene, method, seed."""
        with self._reading():
            cur = self._db.execute("SELECT scene, method, seed, status, report, error, "
                                   "started_at, finished_at FROM episodes "
                                   "ORDER BY scene, method, seed")
            return [StoredEpisode(s, m, int(n), st, json.loads(r) if r else None, e, a, b)
                    for s, m, n, st, r, e, a, b in cur]
