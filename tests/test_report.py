"""Statistics against known values, and the report as a pure function of the store."""

from __future__ import annotations

import csv
import json
import math

import pytest

from ocl.experiment.report import (
    make_report,
    mean_interval,
    summarize,
    wilson_interval,
)
from ocl.experiment.store import EpisodeOutcome, ResultStore


@pytest.mark.parametrize(("values", "t975"), [
    ([1.0, 3.0], 12.706), ([1, 2, 3, 4, 5], 2.776), (list(range(11)), 2.228),
    (list(range(31)), 2.042)])
def test_mean_interval_uses_the_t_table(values, t975) -> None:
    """The half width is t_{0.975, n-1} s / sqrt(n), with t from a printed table."""
    i = mean_interval(values)
    n = len(values)
    mean = sum(values) / n
    s = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    assert (i.high - i.low) / 2 == pytest.approx(t975 * s / math.sqrt(n), rel=3e-4)


def test_wilson_interval_known_values() -> None:
    assert wilson_interval(7, 20) == pytest.approx((0.18119, 0.56715), abs=1e-5)
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.27753), abs=1e-5)
    assert wilson_interval(10, 10) == pytest.approx((0.72247, 1.0), abs=1e-5)
    assert wilson_interval(10, 10)[1] == 1.0 and wilson_interval(0, 10)[0] == 0.0
    assert wilson_interval(50, 100) == pytest.approx((0.40383, 0.59617), abs=1e-5)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_mean_interval() -> None:
    i = mean_interval([1, 2, 3, 4, 5])
    half = 2.7764451 * math.sqrt(2.5) / math.sqrt(5)
    assert (i.value, i.n) == (3.0, 5)
    assert (i.low, i.high) == pytest.approx((3 - half, 3 + half), abs=1e-6)
    one = mean_interval([2.0])
    assert one.value == 2.0 and math.isnan(one.low) and math.isnan(one.high)
    assert mean_interval([0.0, 1.0], bounds=(0, 1)).low == 0.0  # a share stays in [0, 1]
    assert math.isnan(mean_interval([]).value)


def _report(success: bool, plan: float, execute: float, open_loop: float, e_e: float | None):
    # a successful episode's first plan was feasible here; a failed one's was not
    return json.dumps({"success": success, "planning_time": plan, "execution_time": execute,
                       "open_loop_fraction": open_loop, "E_e": e_e, "plan_feasible": success})


def fill(store: ResultStore) -> None:
    """A small store with known numbers: OL 1/2 ok, OCL 2/3 + 1 error, CP and ROL 1 each."""
    outcomes = [
        ("s0", "ocl", _report(True, 4.0, 1.0, 0.4, 1.1)),
        ("s1", "ocl", _report(True, 6.0, 1.2, 0.6, 1.3)),
        ("s2", "ocl", _report(False, 5.0, 1.4, 0.2, 1.2)),
        ("s0", "ol", _report(True, 1.0, 1.0, 1.0, None)),
        ("s1", "ol", _report(False, 2.0, 1.0, 1.0, None)),
        ("s0", "rol", _report(True, 3.0, 1.0, 1.0, 1.5)),
        ("s0", "cp", _report(False, 2.0, 1.0, 1.0, 1.05)),
    ]
    for k, (scene, method, rep) in enumerate(outcomes):
        store.record(EpisodeOutcome(scene, method, 0, "ok", rep, None, None, k, k + 1, "t"))
    store.record(EpisodeOutcome("s3", "ocl", 0, "error", None, "PlanningError: no luck | x",
                                "Traceback ...", 9, 10, "t"))
    store.set_meta({"plan_backend": "mujoco", "exec_backend": "pybullet",
                    "difficulty": "medium"})


def test_summary_from_a_store(tmp_path) -> None:
    with ResultStore(tmp_path / "results.sqlite") as store:
        fill(store)
        stats = {s.method: s for s in summarize(store.rows())}
    assert list(stats) == ["ol", "rol", "cp", "ocl"]  # the paper's order
    ocl = stats["ocl"]
    assert (ocl.episodes, ocl.errors, ocl.successes) == (3, 1, 2)
    assert ocl.success_rate.value == pytest.approx(2 / 3)
    assert (ocl.success_rate.low, ocl.success_rate.high) == pytest.approx(
        wilson_interval(2, 3))
    assert ocl.plan_feasible.value == pytest.approx(2 / 3)
    assert (ocl.plan_feasible.low, ocl.plan_feasible.high) == pytest.approx(
        wilson_interval(2, 3))
    assert ocl.planning_time.value == pytest.approx(5.0)
    assert ocl.planning_time.high - 5.0 == pytest.approx(4.302653 * 1.0 / math.sqrt(3), 1e-6)
    assert ocl.open_loop_fraction.value == pytest.approx(0.4)
    assert stats["ol"].E_e.n == 0 and stats["cp"].E_e.value == pytest.approx(1.05)


def test_report_regenerates_the_same_summary(tmp_path) -> None:
    with ResultStore(tmp_path / "results.sqlite") as store:
        fill(store)
    first = make_report(tmp_path)
    md, sv = first.summary_md.read_text(), first.summary_csv.read_text()
    second = make_report(tmp_path)
    assert second.summary_md.read_text() == md and second.summary_csv.read_text() == sv
    for stem in ("success_rate", "planning_time", "execution_time", "overview",
                 "ocl_open_closed", "divergence"):
        for ext in ("png", "pdf"):
            path = tmp_path / f"{stem}.{ext}"
            assert path in second.figures and path.stat().st_size > 1000
    assert not list(tmp_path.glob(".*tmp*"))
    # Errors are counted and listed, never silently dropped.
    assert "## Errors (1)" in md and "| s3 | OCL | 0 | PlanningError: no luck / x |" in md
    assert "| OCL | 3 | 1 | 2 | 66.7 [" in md
    assert "success, OCL − OL: +17 percentage points (paper: about +35 points)" in md
    table = list(csv.DictReader(sv.splitlines()))
    assert [r["method"] for r in table] == ["OL", "ROL", "CP", "OCL"]
    assert table[3]["errors"] == "1" and float(table[3]["planning_time"]) == 5.0
    assert table[0]["E_e"] == ""  # undefined for OL: empty, not 0


def test_report_without_a_store_is_a_clear_error(tmp_path) -> None:
    from ocl.errors import ConfigError

    with pytest.raises(ConfigError, match="no result store"):
        make_report(tmp_path)


def test_execution_time_on_episodes_both_solved(tmp_path) -> None:
    # OCL and CC both solve s0 and s1; CC alone solves s2 (slowly), OCL alone s3.
    outcomes = [("s0", "ocl", True, 1.0), ("s0", "cc", True, 3.0),
                ("s1", "ocl", True, 2.0), ("s1", "cc", True, 5.0),
                ("s2", "ocl", False, 30.0), ("s2", "cc", True, 40.0),
                ("s3", "ocl", True, 9.0), ("s3", "cc", False, 1.0)]
    with ResultStore(tmp_path / "results.sqlite") as store:
        for k, (scene, method, ok, t) in enumerate(outcomes):
            store.record(EpisodeOutcome(scene, method, 0, "ok", _report(ok, 1.0, t, 0.5, 1.0),
                                        None, None, k, k + 1, "t"))
        store.set_meta({"plan_backend": "mujoco", "exec_backend": "pybullet"})
    text = make_report(tmp_path).summary_md.read_text()
    # all episodes: OCL 10.5 s, CC 12.25 s; both solved (s0, s1): 1.5 s vs 4 s, -62%
    assert "execution time, OCL vs CC: -14%" in text
    assert "on the 2 episodes both solved: OCL 1.5 s, CC 4 s, -62%" in text


def test_re_planning_per_action_and_per_re_plan() -> None:
    from ocl.experiment.report import replanning_lines
    from ocl.experiment.store import StoredEpisode

    def row(method: str, times: list[float], actions: int) -> StoredEpisode:
        rep = {"replanning_time": sum(times), "actions": actions, "replan_times": times}
        return StoredEpisode("s", method, 0, "ok", rep, None, 0.0, 1.0)

    rows = [row("cc", [0.1, 0.3], 2), row("cc", [0.2] * 4, 8), row("cc", [1.0] * 9, 10),
            row("ol", [], 5)]
    lines = replanning_lines(rows)
    cc = next(line for line in lines if line.startswith("| CC |"))
    # per action: 0.2, 0.1, 0.9 -> median 0.2, 90th percentile 0.76; 15 re-plans, 9 of 1 s
    assert cc == "| CC | 3 | 0.2 | 0.76 | 15 | 1 | 1 | 1 |"
    assert not any(line.startswith("| OL |") for line in lines)  # no re-plans, no row
    assert replanning_lines([row("ol", [], 5)]) == []
