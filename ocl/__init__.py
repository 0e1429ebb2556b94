"""OCL: robust physics-based manipulation by interleaving open and closed-loop execution."""

from pathlib import Path as _Path

__version__ = "0.1.0"

# Installed, the top-level backends/ and scenes/ folders of the repository live inside this
# package as ocl.backends and ocl.scenes (see pyproject.toml). Run from a source checkout
# (``python -m ocl.cli`` in the repository), they sit beside it instead: let the package
# find them there. Installed copies are never redirected, since ocl/backends exists.
_here = _Path(__file__).resolve().parent
if not (_here / "backends").is_dir() and (_here.parent / "backends" / "__init__.py").is_file():
    __path__.append(str(_here.parent))  # noqa: F821 - the package's own __path__
del _Path, _here
