"""Statistics and figures of an experiment (paper Sec. VII, Figs. 5 and 6).

:func:`make_report` reads ``out_dir/results.sqlite`` (see :mod:`ocl.experiment.runner`) and writes

- ``summary.md`` and ``summary.csv``: per method (OL, ROL, CP, CC, OCL, in the paper's
  order) the episodes, errors, successes, the success rate with its Wilson 95% interval, the
  planning and execution times as means with 95% Student-t intervals, the share of actions
  executed open-loop, and the mean expected divergence ``E_e`` (for CP the *normal* metric of
  the nominal model alone, for ROL and OCL the *real-world* ``E^r_e``); then the paper's
  claims set beside ours, and every crashed episode with its message;
- figures, each as PNG and PDF: ``success_rate``, ``planning_time``, ``execution_time``,
  ``ocl_open_closed`` (the open/closed-loop split of OCL's actions), ``divergence`` (normal,
  CP, vs real, ROL) and ``overview`` (the first three side by side, as the paper's Fig. 5).

Crashed episodes (status ``error``) have no outcome: they are counted and listed, and left
out of every rate, mean and interval. The report is a pure function of the store: run twice,
it writes the same summary. Figures are drawn on matplotlib's object API (no pyplot, no
global backend switch) and written atomically.

The Wilson interval and the Student-t quantile are SciPy's (``scipy.stats``).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from ocl.errors import ConfigError
from ocl.experiment.store import STORE, ResultStore, StoredEpisode

PAPER_ORDER = ("ol", "rol", "cp", "cc", "ocl")
COLORS = {"ol": "#8c8c8c", "rol": "#d62728", "cp": "#ff7f0e", "cc": "#1f77b4",
          "ocl": "#2ca02c"}

# ------------------------------------------------------------------------------ statistics


def wilson_interval(successes: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (SciPy's); ``(nan, nan)`` for
    ``n = 0``."""
    if n == 0:
        return (math.nan, math.nan)
    ci = stats.binomtest(successes, n).proportion_ci(confidence_level=level, method="wilson")
    # At 0 or n successes the bound is exactly 0 or 1; the formula would give it ± round-off.
    return (0.0 if successes == 0 else float(ci.low), 1.0 if successes == n else float(ci.high))


@dataclass(frozen=True)
class Interval:
    """An estimate with its 95% interval over ``n`` values (``nan`` bounds when undefined)."""

    value: float
    low: float
    high: float
    n: int


def mean_interval(values: Sequence[float], level: float = 0.95,
                  bounds: tuple[float, float] = (-math.inf, math.inf)) -> Interval:
    """Mean with the Student-t interval ``x̄ ± t_{(1+level)/2, n-1} s / √n``, clipped to
    ``bounds``, the values' possible range (a share cannot exceed 100%)."""
    n = len(values)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    mean = math.fsum(values) / n
    if n == 1:
        return Interval(mean, math.nan, math.nan, 1)
    s = math.sqrt(math.fsum((v - mean) ** 2 for v in values) / (n - 1))
    half = float(stats.t.ppf((1 + level) / 2, n - 1)) * s / math.sqrt(n)
    return Interval(mean, max(bounds[0], mean - half), min(bounds[1], mean + half), n)


# ------------------------------------------------------------------------------- summaries


@dataclass(frozen=True)
class MethodSummary:
    """One method's row of the summary (rates and shares as fractions, times in s)."""

    method: str
    episodes: int
    errors: int
    successes: int
    success_rate: Interval
    plan_feasible: Interval
    """Share of episodes whose first plan was feasible in the planning model (Wilson), of
    those that made one."""
    planning_time: Interval
    execution_time: Interval
    open_loop_fraction: Interval
    E_e: Interval

    @property
    def label(self) -> str:
        return self.method.upper()


def _order(methods: set[str]) -> list[str]:
    return [m for m in PAPER_ORDER if m in methods] + sorted(methods - set(PAPER_ORDER))


def summarize(rows: Sequence[StoredEpisode]) -> list[MethodSummary]:
    """Per-method statistics of stored episodes, in the paper's method order."""
    out = []
    for m in _order({r.method for r in rows}):
        ok = [r.report for r in rows if r.method == m and r.status == "ok" and r.report]
        wins = sum(bool(r["success"]) for r in ok)
        lo, hi = wilson_interval(wins, len(ok))
        planned = [r for r in ok if r.get("planned", True)]  # policy: no first plan
        feasible = sum(bool(r.get("plan_feasible")) for r in planned)
        f_lo, f_hi = wilson_interval(feasible, len(planned))
        e_e = [float(r["E_e"]) for r in ok if r.get("E_e") is not None
               and math.isfinite(float(r["E_e"]))]
        out.append(MethodSummary(
            m, len(ok), sum(r.method == m and r.status != "ok" for r in rows), wins,
            Interval(wins / len(ok) if ok else math.nan, lo, hi, len(ok)),
            Interval(feasible / len(planned) if planned else math.nan, f_lo, f_hi,
                     len(planned)),
            mean_interval([float(r["planning_time"]) for r in ok], bounds=(0, math.inf)),
            mean_interval([float(r["execution_time"]) for r in ok], bounds=(0, math.inf)),
            mean_interval([float(r["open_loop_fraction"]) for r in ok], bounds=(0, 1)),
            mean_interval(e_e, bounds=(0, math.inf))))
    return out


def replanning_lines(rows: Sequence[StoredEpisode]) -> list[str]:
    """The MPC re-planning table of ``summary.md``: per method that re-plans, over its
    episodes, the re-planning time per action (an episode's re-planning time over its
    actions) at the median and the 90th percentile, and over every single re-plan (reports
    that record them) the median, the 90th percentile and the longest. Real-time MPC needs
    a re-plan within the control duration ``dt``. A controller's episodes (``policy``)
    re-plan nothing: their computation is not MPC's."""
    out = []
    for m in _order({r.method for r in rows}):
        ok = [r.report for r in rows if r.method == m and r.status == "ok" and r.report
              and r.report.get("planned", True)]
        per_action = [float(r["replanning_time"]) / r["actions"] for r in ok
                      if r.get("actions") and float(r.get("replanning_time", 0.0)) > 0]
        single = [float(t) for r in ok for t in r.get("replan_times") or []]
        if not per_action:
            continue

        def q(values: list[float], p: float) -> str:
            return f"{float(np.quantile(values, p)):.3g}" if values else "–"

        out.append(f"| {m.upper()} | {len(per_action)} | {q(per_action, 0.5)} | "
                   f"{q(per_action, 0.9)} | {len(single)} | {q(single, 0.5)} | "
                   f"{q(single, 0.9)} | {max(single) if single else float('nan'):.3g} |")
    if not out:
        return []
    return ["", "## Re-planning during execution (MPC)", "",
            "Per episode: re-planning time over actions; per re-plan: each MPC re-plan's "
            "wall time (s).", "",
            "| method | episodes | per action, median | per action, 90th pct | re-plans | "
            "per re-plan, median | per re-plan, 90th pct | longest |",
            "|---|---:|---:|---:|---:|---:|---:|---:|", *out]


def _fmt(i: Interval, scale: float = 1.0, digits: int = 3) -> str:
    if i.n == 0 or not math.isfinite(i.value):
        return "–"
    v = f"{i.value * scale:.{digits}g}"
    if not math.isfinite(i.low):
        return v
    return f"{v} [{i.low * scale:.{digits}g}, {i.high * scale:.{digits}g}]"


def _solved_by_both(rows: Sequence[StoredEpisode], a: str, b: str) -> list[tuple[float, float]]:
    """Execution times ``(a, b)`` of the (scene, seed) pairs both methods succeeded on."""
    won: dict[tuple[str, str, int], float] = {}
    for r in rows:
        if r.status == "ok" and r.report and r.report.get("success"):
            won[(r.method, r.scene, r.seed)] = float(r.report["execution_time"])
    return [(t, won[(b, scene, seed)]) for (m, scene, seed), t in sorted(won.items())
            if m == a and (b, scene, seed) in won]


def _paper_lines(by: dict[str, MethodSummary],
                 rows: Sequence[StoredEpisode] = ()) -> list[str]:
    """The paper's claims (Sec. VII) beside this run's numbers, where both methods ran."""
    def rate(m: str) -> float:
        return 100 * by[m].success_rate.value if m in by and by[m].episodes else math.nan

    lines = []
    pairs = [("ocl", "cc", "similar (OCL close to CC)"), ("ocl", "ol", "about +35 points"),
             ("rol", "cp", "about +10 points")]
    for a, b, claim in pairs:
        d = rate(a) - rate(b)
        if math.isfinite(d):
            lines.append(f"- success, {a.upper()} − {b.upper()}: {d:+.0f} percentage points "
                         f"(paper: {claim})")
    if "ocl" in by and "cc" in by:
        x, y = by["ocl"].execution_time.value, by["cc"].execution_time.value
        if math.isfinite(x) and math.isfinite(y) and y > 0:
            lines.append(f"- execution time, OCL vs CC: {100 * (x / y - 1):+.0f}% "
                         f"(paper: about −40%)")
        both = _solved_by_both(rows, "ocl", "cc")
        if both:
            x2, y2 = (sum(t) / len(both) for t in zip(*both, strict=True))
            if y2 > 0:
                lines.append(f"  - on the {len(both)} episodes both solved: OCL {x2:.3g} s, "
                             f"CC {y2:.3g} s, {100 * (x2 / y2 - 1):+.0f}% (failed episodes "
                             f"spend their whole step budget re-planning)")
    if "ocl" in by and math.isfinite(by["ocl"].open_loop_fraction.value):
        lines.append(f"- OCL's actions executed open-loop: "
                     f"{_fmt(by['ocl'].open_loop_fraction, 100)}% (paper: 38%, ±13.8)")
    if "cp" in by and "rol" in by and by["cp"].E_e.n and by["rol"].E_e.n:
        lines.append(f"- expected divergence: CP's normal Ê_e {_fmt(by['cp'].E_e)}, ROL's "
                     f"real-world E^r_e {_fmt(by['rol'].E_e)} (paper: CP's lower, yet ROL "
                     f"succeeds more)")
    return lines


def summary_markdown(rows: Sequence[StoredEpisode], meta: dict[str, Any],
                     figures: Sequence[str] = ()) -> str:
    """The text of ``summary.md``."""
    stats = summarize(rows)
    errors = [r for r in rows if r.status != "ok"]
    scenes = sorted({r.scene for r in rows})
    seeds = sorted({r.seed for r in rows})
    out = ["# OCL experiment summary", "",
           f"{len(rows)} episodes stored ({len(rows) - len(errors)} ok, {len(errors)} errors) "
           f"over {len(scenes)} scenes × {len(stats)} methods × {len(seeds)} seed(s); planned "
           f"in {meta.get('plan_backend', '?')}, executed in {meta.get('exec_backend', '?')}; "
           f"scene difficulty {meta.get('difficulty') or 'given scenes'}"
           + (f", scene set {meta['scene_set']}" if meta.get("scene_set") else "") + ".", "",
           "Success rate and first-plan feasibility (in the planning model) with their Wilson "
           "95% intervals; times and shares as means with their "
           "95% Student-t intervals, over the episodes that ran (errors excluded). E_e: "
           "CP's normal metric (nominal model only), ROL's and OCL's real-world E^r_e.", "",
           "| method | episodes | errors | successes | success rate (%) | first plan feasible "
           "(%) | planning time (s) | execution time (s) | open-loop actions (%) | E_e |",
           "|---|---:|---:|---:|---|---|---|---|---|---|"]
    for s in stats:
        out.append(f"| {s.label} | {s.episodes} | {s.errors} | {s.successes} | "
                   f"{_fmt(s.success_rate, 100)} | {_fmt(s.plan_feasible, 100)} | "
                   f"{_fmt(s.planning_time)} | "
                   f"{_fmt(s.execution_time)} | {_fmt(s.open_loop_fraction, 100)} | "
                   f"{_fmt(s.E_e)} |")
    out += replanning_lines(rows)
    paper = _paper_lines({s.method: s for s in stats}, rows)
    if paper:
        out += ["", "## Against the paper's claims (Sec. VII)", "", *paper]
    out += ["", f"## Errors ({len(errors)})", ""]
    if errors:
        out += ["| scene | method | seed | message |", "|---|---|---:|---|"]
        for r in errors:
            msg = (r.error or "").splitlines()[0] if r.error else ""
            msg = (msg[:197] + "...") if len(msg) > 200 else msg
            out.append(f"| {r.scene} | {r.method.upper()} | {r.seed} | "
                       f"{msg.replace('|', '/')} |")
    else:
        out.append("None.")
    if figures:
        out += ["", "## Figures", "", *(f"- `{f}`" for f in figures)]
    return "\n".join(out) + "\n"


def summary_csv(rows: Sequence[StoredEpisode]) -> str:
    """The text of ``summary.csv``: one row per method; empty cells where undefined."""
    def num(v: float) -> str:
        return f"{v:.6g}" if math.isfinite(v) else ""

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    stats_cols = ("success_rate", "plan_feasible", "planning_time", "execution_time",
                  "open_loop_fraction", "E_e")
    w.writerow(["method", "episodes", "errors", "successes",
                *(f"{c}{x}" for c in stats_cols for x in ("", "_ci_low", "_ci_high"))])
    for s in summarize(rows):
        cells = [s.label, s.episodes, s.errors, s.successes]
        for c in stats_cols:
            i = getattr(s, c)
            cells += [num(i.value), num(i.low), num(i.high)]
        w.writerow(cells)
    return buf.getvalue()


# --------------------------------------------------------------------------------- figures


def _bars(ax: Any, stats: list[MethodSummary], field: str, scale: float = 1.0) -> None:
    """One bar per method with its interval as error bars (none where undefined)."""
    shown = [s for s in stats if getattr(s, field).n > 0]
    xs = range(len(shown))
    vals = [getattr(s, field).value * scale for s in shown]
    err = [[max(0.0, v - getattr(s, field).low * scale) if math.isfinite(getattr(s, field).low)
            else 0.0 for s, v in zip(shown, vals, strict=True)],
           [max(0.0, getattr(s, field).high * scale - v) if math.isfinite(getattr(s, field).high)
            else 0.0 for s, v in zip(shown, vals, strict=True)]]
    ax.bar(xs, vals, yerr=err, capsize=5, color=[COLORS.get(s.method, "#555555")
                                                 for s in shown], edgecolor="black", lw=0.6)
    ax.set_xticks(list(xs), [s.label for s in shown])
    ax.set_xlabel("method")
    ax.grid(axis="y", alpha=0.3)
    ax.set_axisbelow(True)


def _draw_success(ax: Any, stats: list[MethodSummary]) -> None:
    _bars(ax, stats, "success_rate", 100)
    shown = [s for s in stats if s.episodes]
    ax.set_xticks(range(len(shown)), [f"{s.label}\n{s.successes}/{s.episodes}" for s in shown])
    ax.set_ylim(0, 105)
    ax.set_ylabel("success rate (%)")
    ax.set_title("Success rate (95% Wilson interval)", fontsize=10)


def _draw_time(ax: Any, stats: list[MethodSummary], field: str, what: str) -> None:
    _bars(ax, stats, field)
    ax.set_ylim(bottom=0)
    ax.set_ylabel(f"{field.replace('_', ' ')} (s)")
    ax.set_title(f"{what}\n(mean, 95% t-interval)", fontsize=10)


def _save(fig: Any, out_dir: Path, stem: str) -> list[str]:
    """Write ``stem``.png and .pdf atomically, with no timestamp in the files."""
    names = []
    for ext, meta in (("png", {"Software": None}), ("pdf", {"CreationDate": None})):
        path = out_dir / f"{stem}.{ext}"
        tmp = path.with_name(f".{path.stem}.tmp.{ext}")
        try:
            fig.savefig(tmp, dpi=150, bbox_inches="tight", metadata=meta)
            tmp.replace(path)
        finally:
            tmp.unlink(missing_ok=True)
        names.append(path.name)
    return names


def write_figures(stats: list[MethodSummary], out_dir: Path) -> list[str]:
    """Every figure there is data for; returns the file names written."""
    from matplotlib.figure import Figure

    by = {s.method: s for s in stats if s.episodes}
    stats = [s for s in stats if s.episodes]
    if not stats:
        return []
    names: list[str] = []
    fig = Figure(figsize=(4.5, 3.6))
    _draw_success(fig.subplots(), stats)
    names += _save(fig, out_dir, "success_rate")
    fig = Figure(figsize=(4.5, 3.6))
    _draw_time(fig.subplots(), stats, "planning_time", "Planning time: wall time before the "
                                                       "first action")
    names += _save(fig, out_dir, "planning_time")
    fig = Figure(figsize=(4.5, 3.6))
    _draw_time(fig.subplots(), stats, "execution_time", "Execution time: motion + "
                                                        "re-planning during execution")
    names += _save(fig, out_dir, "execution_time")
    fig = Figure(figsize=(12.5, 3.8), layout="constrained")
    a, b, c = fig.subplots(1, 3)
    _draw_success(a, stats)
    _draw_time(b, stats, "planning_time", "Planning time")
    _draw_time(c, stats, "execution_time", "Execution time")
    names += _save(fig, out_dir, "overview")
    if "ocl" in by:
        i = by["ocl"].open_loop_fraction
        split = [Interval(i.value, i.low, i.high, i.n),
                 Interval(1 - i.value, 1 - i.high, 1 - i.low, i.n)]
        fig = Figure(figsize=(4.5, 3.6))
        ax = fig.subplots()
        err = [[0 if not math.isfinite(x.low) else 100 * (x.value - x.low) for x in split],
               [0 if not math.isfinite(x.high) else 100 * (x.high - x.value) for x in split]]
        ax.bar([0, 1], [100 * x.value for x in split], yerr=err, capsize=5,
               color=["#d62728", "#1f77b4"], edgecolor="black", lw=0.6)
        for k, x in enumerate(split):
            ax.annotate(f"{100 * x.value:.0f}%", (k, 100 * x.value / 2), ha="center",
                        color="white", fontweight="bold")
        ax.set_xticks([0, 1], ["open-loop\n(robust segments)", "closed-loop\n(MPC)"])
        ax.set_ylim(0, 105)
        ax.set_ylabel("share of OCL's actions per episode (%)")
        ax.set_title(f"OCL: open- vs closed-loop actions\n(mean over {i.n} episodes, "
                     f"95% t-interval)", fontsize=10)
        names += _save(fig, out_dir, "ocl_open_closed")
    pairs = [(m, lbl) for m, lbl in (("cp", "CP: normal $\\hat{E}_e$\n(nominal model only)"),
                                     ("rol", "ROL: real-world $E^r_e$\n(worst of all worlds)"))
             if m in by and by[m].E_e.n]
    if pairs:
        fig = Figure(figsize=(4.5, 3.6))
        ax = fig.subplots()
        _bars(ax, [by[m] for m, _ in pairs], "E_e")
        ax.set_xticks(range(len(pairs)), [lbl for _, lbl in pairs])
        ax.axhline(1.0, color="black", lw=0.8, ls=":")
        ax.set_ylabel("expected divergence $E_e$ (ratio; 1 = none)")
        ax.set_title("Normal vs real-world divergence of the plan\n(mean, 95% t-interval)",
                     fontsize=10)
        names += _save(fig, out_dir, "divergence")
    return names


# ---------------------------------------------------------------------------------- report


@dataclass(frozen=True)
class Report:
    """What :func:`make_report` wrote, and the statistics it wrote them from."""

    summary_md: Path
    summary_csv: Path
    figures: tuple[Path, ...]
    methods: tuple[MethodSummary, ...]


def _write(path: Path, text: str) -> Path:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)
    return path


def make_report(out_dir: str | Path) -> Report:
    """Read ``out_dir/results.sqlite``; write the summary and the figures into ``out_dir``."""
    out_dir = Path(out_dir)
    with ResultStore(out_dir / STORE, create=False) as store:
        rows, meta = store.rows(), store.meta()
    try:
        stats = summarize(rows)
        summary_markdown(rows, meta, ())
        csv_text = summary_csv(rows)
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as e:
        # a row written by something else than OCL's runner (or damaged on disk)
        raise ConfigError(f"{out_dir / STORE}: a stored episode report is malformed "
                          f"({type(e).__name__}: {e})") from None
    figures = write_figures(stats, out_dir)
    md = _write(out_dir / "summary.md", summary_markdown(rows, meta, figures))
    sv = _write(out_dir / "summary.csv", csv_text)
    return Report(md, sv, tuple(out_dir / f for f in figures), tuple(stats))
