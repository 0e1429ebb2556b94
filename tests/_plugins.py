"""Plugins as another package installs them: a module on the path with a distribution's
metadata naming its entry point, and ``ocl`` run in a process that finds it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path


def plugin_package(folder: Path, module: str, source: str, group: str, entry: str) -> Path:
    """``folder/site`` holding ``module.py`` (``source``) and a ``.dist-info`` whose
    ``entry_points.txt`` registers ``entry = module:ATTRIBUTE`` under ``group``."""
    pkg = folder / "site"
    pkg.mkdir()
    (pkg / f"{module}.py").write_text(source)
    info = pkg / f"{module}_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {module}-plugin\n"
                                   f"Version: 0.1\n")
    (info / "entry_points.txt").write_text(f"[{group}]\n{entry}\n")
    return pkg


def ocl_in(args: list[str], pkg: Path, cwd: Path) -> subprocess.CompletedProcess:
    """``python -m ocl.cli ARGS`` with ``pkg`` on the path."""
    env = {**os.environ, "PYTHONPATH": str(pkg)}
    return subprocess.run([sys.executable, "-m", "ocl.cli", *args], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=600)
