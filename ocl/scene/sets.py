"""Scene sets: which scenes an experiment or a benchmark runs on, from one string.

``"20"`` — generated scenes of seeds 0..19; ``"100:150"`` — seeds 100..149; anything else
is a scene file, a folder of scene files (``*.yaml``, ``*.yml``, ``*.json``) or a glob of
them (hand-made, generated or imported-mesh scenes alike).
"""

from __future__ import annotations

import glob
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ocl.errors import ConfigError
from ocl.scene.io import load
from ocl.scene.model import Scene

SCENE_SUFFIXES = (".yaml", ".yml", ".json")
MAX_SCENES = 100_000
"""The most scenes of one set (a count or a seed range)."""
MAX_SEED = 2**31 - 1
"""The largest generator seed."""


@dataclass(frozen=True)
class SceneSet:
    """A parsed scene-set string: generator ``seeds`` or scene ``files`` (one is empty)."""

    spec: str
    seeds: tuple[int, ...] = ()
    files: tuple[Path, ...] = ()

    @property
    def generated(self) -> bool:
        return not self.files

    def __len__(self) -> int:
        return len(self.seeds) if self.generated else len(self.files)

    def describe(self) -> str:
        if self.generated:
            return (f"{len(self.seeds)} generated scenes (seeds {self.seeds[0]}.."
                    f"{self.seeds[-1]})")
        return f"{len(self.files)} scene files from {self.spec}"

    def load(self, make: Callable[[int], Scene] | None = None) -> list[Scene]:
        """The scenes themselves: the files', or ``make(seed)`` for every seed of a
        generated set (a task's generator, :func:`ocl.tasks.generate_scene`)."""
        if not self.generated:
            return [load(p) for p in self.files]
        if make is None:
            raise ConfigError(f"{self.describe()}: a generated scene set needs a generator")
        return [make(s) for s in self.seeds]


def parse_scene_set(spec: str | int, what: str = "--scenes") -> SceneSet:
    """Parse a count, a seed range ``A:B`` or a file/folder/glob; one-line errors."""
    text = str(spec).strip()
    if re.fullmatch(r"\d+", text):
        n = int(text)
        if not 1 <= n <= MAX_SCENES:
            raise ConfigError(f"{what} {text}: expected a count >= 1 and at most {MAX_SCENES}")
        return SceneSet(text, seeds=tuple(range(n)))
    m = re.fullmatch(r"(\d+):(\d+)", text)
    if m:
        lo, hi = int(m[1]), int(m[2])
        if hi <= lo:
            raise ConfigError(f"{what} {text}: a seed range A:B needs A < B (seeds A..B-1)")
        if hi - lo > MAX_SCENES or hi - 1 > MAX_SEED:
            raise ConfigError(f"{what} {text}: expected at most {MAX_SCENES} seeds, each at "
                              f"most {MAX_SEED}")
        return SceneSet(text, seeds=tuple(range(lo, hi)))
    if not text:
        raise ConfigError(f"{what}: expected a count, a seed range A:B, or scene files")
    path = Path(text).expanduser()
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in SCENE_SUFFIXES)
        if not files:
            raise ConfigError(f"{what} {text}: the folder holds no scene files "
                              f"({', '.join(SCENE_SUFFIXES)})")
    elif path.is_file():
        files = [path]
    else:
        files = sorted(Path(p) for p in glob.glob(str(path)) if Path(p).is_file())
        if not files:
            raise ConfigError(f"{what} {text}: no such file or folder, and no file matches "
                              f"it as a pattern")
    return SceneSet(text, files=tuple(files))
