"""Golden reports: a few JSON reports of ``ocl --json`` and ``ocl plan --json`` with the
paper preset (wall times removed) must come out byte for byte the same. Their plans and
executions were recorded before the package was restructured and before the default search
existed (only the report's ``config`` has gained the new parameters since).
``python tools/golden.py check DIR`` runs the full set (every method in both directions,
three plan methods over three seeds); this keeps three cheap ones."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = Path(__file__).resolve().parent / "golden"


def _golden_tool():
    spec = importlib.util.spec_from_file_location("golden_tool", ROOT / "tools" / "golden.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", ["plan_ol_seed0.json", "episode_ol_mujoco.json",
                                  "episode_ol_pybullet.json"])
def test_report_matches_its_golden_file(name: str) -> None:
    tool = _golden_tool()
    argv = tool.runs("all")[name]
    text = json.dumps(tool.run_json(argv), indent=1, sort_keys=True) + "\n"
    assert text == (GOLDEN / name).read_text()
