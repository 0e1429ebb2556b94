"""Golden reports pin OCL's behaviour: exactly under the engine releases they were recorded
with, within a release's measured drift under any other (``tools/golden.py``).

The files in ``tests/golden`` are recorded under mujoco 4.2.0 and are runs whose decisions
(accepted samples, feasibility, segments, actions, outcome) hold between mujoco 4.0.1, 4.1.0
and 4.2.0, chosen from a pool of 102 and a second draw of default CP plans
(``docs/design.md``, "Engine releases"): every method, both directions, both presets.
``python tools/golden.py check DIR`` reruns any such folder.
"""

from __future__ import annotations

import copy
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


tool = _golden_tool()


@pytest.mark.parametrize("name", sorted(p.name for p in GOLDEN.glob("*.json")))
def test_report_matches_its_golden_file(name: str) -> None:
    golden = json.loads((GOLDEN / name).read_text())
    new = tool.record(name)
    diffs = tool.compare(golden, new)
    assert not diffs, "\n".join(diffs[:10])


def test_the_golden_set_covers_every_method_both_directions_and_both_presets() -> None:
    names = [p.name for p in GOLDEN.glob("*.json")]
    runs = [tool.argv_of(n) for n in names]
    methods = {a[a.index("--method") + 1] for a in runs}
    assert methods == {"ol", "rol", "cp", "cc", "ocl"}
    assert {a[a.index("--preset") + 1] for a in runs} == {"paper", "default"}
    episodes = [a for a in runs if a[0] != "plan"]
    assert {a[a.index("--plan-backend") + 1] for a in episodes} == {"mujoco", "pybullet"}
    assert any(a[0] == "plan" for a in runs)


# -- the comparison itself ----------------------------------------------------------------

REPORT = {"recorded_with": {"mujoco": "4.1.0", "pybullet": "3.2.7", "numpy": "2.4.6"},
          "controls": [[0.25, -0.1, 0.0]], "J": 12.5, "E_e": 1.1, "feasible": True,
          "iterations": [{"iteration": 0, "cost": 30.0, "accepted": True}],
          "segments": [{"start": 0, "end": 5, "robust": True}], "true_params": [0.6]}


def _other_release(report: dict, mujoco: str = "4.0.1") -> dict:
    out = copy.deepcopy(report)
    out["recorded_with"]["mujoco"] = mujoco
    return out


def test_same_engines_compare_every_bit() -> None:
    new = copy.deepcopy(REPORT)
    assert tool.compare(REPORT, new) == []
    new["J"] = 12.5 + 1e-12
    assert tool.compare(REPORT, new) == ["J: 12.5 in the golden report, 12.500000000001 now "
                                         "(tolerance 0 + 0 x |value|)"]
    # numpy's version alone does not make a comparison tolerant
    new["recorded_with"]["numpy"] = "1.26.4"
    assert tool.compare(REPORT, new) != []


def test_another_release_allows_each_fields_measured_drift_and_no_more() -> None:
    atol_u = tool.TOLERANCES["controls"][0]
    near = _other_release(REPORT)
    near["controls"][0][0] += 0.5 * atol_u
    near["J"] *= 1.05  # within 2 + 10 %
    near["iterations"][0]["cost"] += 5.0
    assert tool.compare(REPORT, near) == []
    far = _other_release(REPORT)
    far["controls"][0][0] += 2 * atol_u
    assert [d.split(":")[0] for d in tool.compare(REPORT, far)] == ["controls[0][0]"]
    far = _other_release(REPORT)
    far["true_params"][0] += 1e-9  # a family without a tolerance compares exactly
    assert [d.split(":")[0] for d in tool.compare(REPORT, far)] == ["true_params[0]"]


@pytest.mark.parametrize(("change", "where"), [
    (lambda r: r.update(feasible=False), "feasible"),
    (lambda r: r["iterations"][0].update(accepted=False), "iterations[0].accepted"),
    (lambda r: r["segments"][0].update(end=4), "segments[0].end"),
    (lambda r: r["segments"].append({"start": 5, "end": 6, "robust": False}), "segments"),
    (lambda r: r.pop("E_e"), "E_e"),
])
def test_another_release_still_compares_every_decision_exactly(change, where) -> None:
    new = _other_release(REPORT)
    change(new)
    diffs = tool.compare(REPORT, new)
    assert diffs and diffs[0].startswith(where + ":")


def test_a_ten_percent_change_of_a_planner_parameter_fails_across_releases() -> None:
    """The tolerance leaves teeth: the golden plan with ``sampling_scale`` 10% larger,
    compared as if made by another mujoco release, differs beyond it."""
    name = "paper_plan_ol_seed1.json"
    golden = json.loads((GOLDEN / name).read_text())
    changed = tool.run_json([*tool.argv_of(name), "--set", "sampling_scale=0.275"])
    new = {"recorded_with": {**golden["recorded_with"], "mujoco": "0.0.0-other"}, **changed}
    diffs = tool.compare(golden, new)
    assert any(d.startswith("controls[") for d in diffs)
    assert tool.compare(golden, {**new, **{k: v for k, v in golden.items()
                                           if k != "recorded_with"}}) == []


def test_golden_file_names_are_runs() -> None:
    assert tool.argv_of("paper_plan_ol_seed1.json") == [
        "plan", "--method", "ol", "--json", "--seed", "1", "--preset", "paper"]
    assert tool.argv_of("default_episode_cc_pybullet_seed2.json") == [
        "--method", "cc", "--plan-backend", "pybullet", "--json", "--seed", "2",
        "--preset", "default"]
    with pytest.raises(ValueError, match="not a golden file name"):
        tool.argv_of("plan_ol_seed0.json")
