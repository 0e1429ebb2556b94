"""Calling the ``ocl`` command line in-process from tests."""

from __future__ import annotations

from ocl import cli


def run_cli(argv: list[str]) -> int:
    """``ocl.cli.main(argv)``, with argparse's own exits (bad int, bad choice) as a code."""
    try:
        return cli.main(argv)
    except SystemExit as e:
        return int(e.code or 0)


TINY_SET = ["--set", "n_c=2", "--set", "n_w=1", "--set", "s=2", "--set", "i_max=1",
            "--set", "sto_s=2", "--set", "sto_i_max=1", "--set", "mpc_iterations=1"]
"""``--set`` flags of the smallest planner: every stage runs, in a second."""
def run_captured(argv: list[str], capsys) -> tuple[int, str, str]:
    """:func:`run_cli`, and what it printed: ``(exit status, stdout, stderr)``."""
    code = run_cli(argv)
    out = capsys.readouterr()
    return code, out.out, out.err
