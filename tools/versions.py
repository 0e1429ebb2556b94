"""Print the installed version of every package a constraints file pins, beside the pin.

``python tools/versions.py constraints/tested.txt`` shows what this environment got against
the last versions that passed CI (a newer engine release shows up here first);
``--exact`` fails (exit 1) unless every pin is installed exactly, which .ci/run's floors
step uses to prove it runs the floors it claims. ``--freeze OUT`` writes every package
installed here (but OCL itself) as a new constraints file: how ``constraints/tested.txt``
is refreshed from the environment of a green CI run.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import re
import sys
from pathlib import Path

PIN = re.compile(r"^\s*([A-Za-z0-9_.\-]+)\s*==\s*([^\s;#]+)")


def pins(path: Path) -> dict[str, str]:
    """``{name: version}`` of the ``name==version`` lines of a constraints file."""
    out = {}
    for line in path.read_text().splitlines():
        m = PIN.match(line)
        if m:
            out[m[1]] = m[2]
    return out


def installed(name: str) -> str | None:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("constraints", type=Path)
    ap.add_argument("--exact", action="store_true",
                    help="exit 1 unless every pinned package is installed at its pin")
    ap.add_argument("--freeze", type=Path, metavar="OUT",
                    help="write every installed package's version to OUT")
    args = ap.parse_args()
    wanted = pins(args.constraints)
    width = max(map(len, wanted), default=0)
    mismatched = []
    print(f"installed against {args.constraints}:")
    for name, pin in wanted.items():
        got = installed(name)
        mark = "" if got == pin else "   <- differs"
        if got != pin:
            mismatched.append(name)
        print(f"  {name:<{width}}  {got or 'not installed':<12} (pinned {pin}){mark}")
    if args.freeze:
        found = {d.metadata["Name"]: d.version for d in importlib.metadata.distributions()}
        lines = sorted(f"{n}=={v}" for n, v in found.items() if n and n.lower() != "ocl")
        header = (f"# The versions of every package in the environment of the last green CI "
                  f"run (Python {sys.version.split()[0]}).\n# Reproduce its tables exactly: "
                  f"pip install -c constraints/tested.txt .\n")
        args.freeze.write_text(header + "\n".join(lines) + "\n")
        print(f"wrote {args.freeze}")
    if args.exact and mismatched:
        print(f"not at the pinned versions: {', '.join(mismatched)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
