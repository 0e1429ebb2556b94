"""Convex decomposition for mesh import: its parameters, V-HACD 4 (``vhacdx``) and the
on-disk cache that makes a second import of the same mesh instant."""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.metadata
import json
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ocl.errors import SceneError

CACHE_VERSION = 1
"""Bumped whenever the decomposition's inputs or outputs change meaning."""

@dataclass(frozen=True, eq=False)
class Part:
    """A triangle mesh: vertices (n, 3) in metres, faces (m, 3) vertex indices."""

    vertices: np.ndarray
    faces: np.ndarray


@dataclass(frozen=True)
class Decomposition:
    """V-HACD 4 parameters (``vhacdx.compute_vhacd``); part of the cache key.

    ``max_parts`` convex hulls at most, each with at most ``max_part_vertices`` vertices
    (fewer vertices make every contact query cheaper), voxelised at ``resolution`` voxels,
    split until the volume error is below ``volume_error_percent`` or ``max_depth``.
    """

    max_parts: int = 16
    resolution: int = 100_000
    max_part_vertices: int = 32
    volume_error_percent: float = 1.0
    max_depth: int = 10

    def __post_init__(self) -> None:
        for name in ("max_parts", "resolution", "max_part_vertices", "max_depth"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise SceneError(f"decomposition: {name} must be an integer >= 1, got {v!r}")
        if self.max_part_vertices < 4 or self.resolution < 10_000:
            raise SceneError(f"decomposition: max_part_vertices must be >= 4 and resolution "
                             f">= 10000, got {self.max_part_vertices}, {self.resolution}")
        if not 0 < self.volume_error_percent <= 100:
            raise SceneError(f"decomposition: volume_error_percent must be in (0, 100], got "
                             f"{self.volume_error_percent}")


# ------------------------------------------------------------------------------ cache


def default_cache_dir() -> Path:
    """``$OCL_CACHE_DIR``, else ``$XDG_CACHE_HOME/ocl/meshes``, else ``~/.cache/ocl/meshes``."""
    if os.environ.get("OCL_CACHE_DIR"):
        return Path(os.environ["OCL_CACHE_DIR"])
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "ocl" / "meshes"


class DecompositionCache:
    """Convex decompositions on disk, one ``.npz`` per key; counts its hits and misses.

    The key is the SHA-256 of the geometry handed to the decomposer (the repaired mesh, in
    the file's units and orientation, as float64 vertices and int64 faces), the
    :class:`Decomposition` parameters and the ``vhacdx`` version, so a changed mesh, a
    changed parameter or a new decomposer never reuses a stale entry. Entries are written
    atomically; an unreadable entry is recomputed; an unwritable folder only costs time.
    """

    def __init__(self, folder: str | Path | None = None) -> None:
        self.folder = Path(folder) if folder is not None else default_cache_dir()
        self.hits = 0
        self.misses = 0

    @staticmethod
    def key(vertices: np.ndarray, faces: np.ndarray, params: Decomposition) -> str:
        h = hashlib.sha256()
        h.update(json.dumps({"version": CACHE_VERSION, "decomposer": decomposer_version(),
                             "params": dataclasses.asdict(params)}, sort_keys=True).encode())
        h.update(np.ascontiguousarray(vertices, dtype="<f8").tobytes())
        h.update(np.ascontiguousarray(faces, dtype="<i8").tobytes())
        return h.hexdigest()

    def path(self, key: str) -> Path:
        return self.folder / f"{key[:40]}.npz"

    def get(self, key: str) -> list[Part] | None:
        path = self.path(key)
        try:
            with np.load(path) as data:
                if str(data["key"]) != key:
                    return None
                n = int(data["n"])
                parts = [Part(data[f"v{i}"].astype(float), data[f"f{i}"].astype(np.int64))
                         for i in range(n)]
        except (OSError, KeyError, ValueError):
            return None
        return parts

    def put(self, key: str, parts: Sequence[Part]) -> bool:
        """Store ``parts`` under ``key``; False when the folder cannot be written."""
        arrays: dict[str, np.ndarray] = {"key": np.array(key), "n": np.array(len(parts))}
        for i, p in enumerate(parts):
            arrays[f"v{i}"], arrays[f"f{i}"] = p.vertices, p.faces
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=self.folder, suffix=".npz.tmp")
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **arrays)  # type: ignore[arg-type]
            os.replace(tmp, self.path(key))
        except OSError:
            return False
        return True


def decomposer_version() -> str:
    try:
        return f"vhacdx {importlib.metadata.version('vhacdx')}"
    except importlib.metadata.PackageNotFoundError:
        return "vhacdx (not installed)"


def run_vhacd(vertices: np.ndarray, faces: np.ndarray, params: Decomposition) -> list[Part]:
    """V-HACD 4 on one mesh; single-threaded (``asyncACD=False``) so results repeat."""
    try:
        import vhacdx
    except ImportError:
        raise SceneError("convex decomposition of non-convex meshes needs vhacdx: pip install "
                         "'ocl[meshes]'") from None
    hulls = vhacdx.compute_vhacd(
        np.ascontiguousarray(vertices, dtype=np.float64),
        np.ascontiguousarray(faces, dtype=np.uint32),
        maxConvexHulls=params.max_parts, resolution=params.resolution,
        minimumVolumePercentErrorAllowed=params.volume_error_percent,
        maxRecursionDepth=params.max_depth, maxNumVerticesPerCH=params.max_part_vertices,
        shrinkWrap=True, fillMode="flood", asyncACD=False)
    return [Part(np.asarray(v, dtype=float), np.asarray(f, dtype=np.int64)) for v, f in hulls]
