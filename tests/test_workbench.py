"""``ocl workbench``: controls generated from the declared rules (every parameter of every
group once, of the right kind and range, a plug-in optimiser's too), the config they make
and the file it is saved to (read back by ``ocl --config`` to the same config and the same
episode), and the workbench served in-process with real viser and real engines (a refused
value plans nothing, plan / execute / keep / compare, stop and close end every thread).
The page in a real browser: ``tests/test_workbench_browser.py``."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import pytest
from _browser import free_port
from _cli import TINY_SET, run_cli

from ocl import catalog, optimizers, tasks
from ocl.config import (
    CONCERNS,
    PlannerConfig,
    load_config_file,
    optimizer_params_type,
    parameter_names,
    resolve_config,
    task_weights_type,
)
from ocl.execution.episode import EpisodeReport
from ocl.fields import Params, Rule, param
from ocl.optimizers.greedy import Greedy, GreedyParams
from ocl.workbench.controls import SLIDER_COUNTS, Control, as_text, controls, raw_value
from ocl.workbench.server import Workbench
from ocl.workbench.settings import build_config, groups

TINY = TINY_SET[1::2]
"""``n_c=2``, ... as ``--set`` gives them."""


def _rule(cls: type[Params], name: str) -> Rule:
    rule: Rule = cls.declared()[name].metadata["rule"]
    return rule


def _check_control(cls: type[Params], c: Control) -> None:
    """``c`` is the control its rule asks for (the table in ocl/workbench/controls.py)."""
    rule = _rule(cls, c.name)
    if rule.kind == "flag":
        assert c.widget == "checkbox", c
    elif rule.kind == "choice":
        assert (c.widget, c.options) == ("dropdown", rule.options), c
    elif rule.choices is not None:
        assert c.widget == "dropdown" and set(rule.choices()) <= set(c.options), c
    elif rule.kind == "count" and not rule.optional:
        assert (c.lo, c.hi, c.step) == (rule.lo, rule.hi, 1), c
        assert c.widget == ("slider" if rule.hi - rule.lo < SLIDER_COUNTS else "number"), c
    elif rule.kind == "number" and not rule.optional:
        assert c.widget in ("slider", "number") and c.lo == rule.lo, c
        assert c.hi == rule.hi if rule.hi is not None else c.hi is None, c
        assert c.widget == "number" or rule.hi - rule.lo <= 1, c
    else:
        assert c.widget == "text" and isinstance(c.value, str), c


def _every_group() -> Iterator[tuple[str, type[Params], dict[str, Any]]]:
    """Every declaring class: the planner's concerns, every task type's weights, every
    registered optimiser's parameters, with their defaults."""
    defaults = PlannerConfig().to_dict()
    for key, cls in CONCERNS.items():
        yield key, cls, defaults
    for t in tasks.available_tasks():
        yield f"task {t}", task_weights_type(t), task_weights_type(t)().values()
    for o in optimizers.available_optimizers():
        yield f"optimizer {o}", optimizer_params_type(o), optimizer_params_type(o)().values()


@pytest.mark.parametrize("where, cls, values", list(_every_group()),
                         ids=[w for w, _, _ in _every_group()])
def test_every_declared_parameter_gets_one_control_of_its_rule(
        where: str, cls: type[Params], values: dict[str, Any]) -> None:
    cs = controls(cls, values, where)
    assert [c.name for c in cs] == list(cls.declared())  # each once, in order
    for c in cs:
        _check_control(cls, c)
        assert where in c.hint
        # The widget's value reads back, through the rule, to the value it shows.
        parsed = cls.parse(c.name, raw_value(c, c.value), "test")
        assert parsed == (tuple(values[c.name]) if isinstance(values[c.name], list)
                          else values[c.name]), c


@pytest.mark.parametrize("task", tasks.available_tasks())
@pytest.mark.parametrize("optimizer", optimizers.available_optimizers())
def test_the_groups_hold_every_parameter_of_the_config_exactly_once(task: str,
                                                                    optimizer: str) -> None:
    names = [c.name for g in groups(task, optimizer)
             for c in controls(g.params, {}, g.label)]
    assert len(names) == len(set(names))
    assert sorted([*names, "preset", "seed"]) == sorted(parameter_names(task, optimizer))


def test_text_controls_show_values_as_the_command_line_writes_them() -> None:
    assert [as_text(v) for v in (None, (0.1, 0.25), "cvar:0.25", "", 3)] == [
        "null", "[0.1, 0.25]", "cvar:0.25", "", "3"]
    c = {c.name: c for g in groups("reach", "greedy") for c in controls(g.params, {})}
    assert c["sto_s"].widget == "text" and c["sto_s"].value == "16"
    assert c["combine"].options == ("worst", "mean", "cvar")
    kept = controls(CONCERNS["metrics"], {"combine": "cvar:0.25"})
    assert next(k for k in kept if k.name == "combine").options[-1] == "cvar:0.25"
    assert raw_value(c["n_c"], 3.0) == 3 and isinstance(raw_value(c["n_c"], 3.0), int)


@dataclass(frozen=True)
class WideParams(GreedyParams):
    """A plug-in optimiser's own parameters, one of each kind."""

    spread: int = param.count(3, 1, 9)
    shape: str = param.choice("round", ("round", "flat"))
    loud: bool = param.flag(False)
    reach_out: float = param.number(2.5, positive=True, hi=100.0)
    widths: tuple[float, ...] | None = param.numbers(None)


class Wide(Greedy):
    """The greedy update with parameters of its own (registered at run time)."""

    name = "wide_test"
    params_type: ClassVar[type[Params]] = WideParams
    describe = "a test plug-in"


@pytest.fixture
def plugin() -> Iterator[str]:
    optimizers.register_optimizer("wide_test", Wide)
    try:
        yield "wide_test"
    finally:
        optimizers._registered.pop("wide_test", None)  # noqa: SLF001 - undo the registration
        optimizers._loaded.pop("wide_test", None)  # noqa: SLF001


def test_an_optimiser_registered_at_run_time_gets_its_controls(plugin: str) -> None:
    (group,) = [g for g in groups("reach", plugin) if g.key == "optimizer"]
    cs = {c.name: c for c in controls(group.params, {})}
    assert {n: c.widget for n, c in cs.items()} == {
        "noise_decay": "slider", "noise_floor": "number", "spread": "slider",
        "shape": "dropdown", "loud": "checkbox", "reach_out": "number", "widths": "text"}
    assert (cs["spread"].lo, cs["spread"].hi) == (1, 9) and cs["reach_out"].hi == 100.0
    search = {c.name: c for c in controls(CONCERNS["search"], {})}
    assert plugin in search["optimizer"].options


# ------------------------------------------------------------------------------- config


def test_values_are_checked_by_their_rules_as_the_command_line_checks_them() -> None:
    values = {**PlannerConfig().to_dict(), "sto_s": "0"}
    with pytest.raises(Exception, match=r"^workbench: planner parameter sto_s: expected an "
                                        r"integer in \[1, 4096\] or null, got 0$"):
        build_config("reach", values)
    config = build_config("reach", {**values, "sto_s": "null", "sampling_std": "[0.1, 0.1, 0.5]"})
    assert config.sto_s is None and config.sampling_std == (0.1, 0.1, 0.5)


# ------------------------------------------------------------------------- in-process


def tiny(scene: Any, preset: str, seed: int) -> PlannerConfig:
    """A scene's config with the smallest planner on top (as ``ocl workbench --set ...``)."""
    return resolve_config(scene.planner_overrides(), None, TINY, task=scene.task.type,
                          preset=preset, seed=seed)


@pytest.fixture
def bench(tmp_path: Path) -> Iterator[Workbench]:
    wb = Workbench(catalog.load("default"), "default", configure=tiny, port=free_port(),
                   save_path=tmp_path / "saved.yaml")
    try:
        yield wb
    finally:
        wb.close()
    assert not [t.name for t in threading.enumerate() if t.name.startswith("ocl-")]


def _set(wb: Workbench, **values: Any) -> None:
    """Set controls as the page does (the handle's value; its callbacks run)."""
    for name, v in values.items():
        (h,) = [f.handles[name] for f in wb.folders.values() if name in f.handles]
        h.value = v


def test_a_refused_value_is_one_line_in_the_panel_and_plans_nothing(bench: Workbench) -> None:
    _set(bench, c_ro=0.0)
    assert bench.check.content == ("**refused:** workbench: planner parameter c_ro: expected "
                                   "a number in (0, 1e+12], got 0.0")
    assert not bench.start("plan") and not bench.busy and bench.latest is None
    _set(bench, c_ro=1.0, c_nr=0.5)  # a rule of the concern, across its fields
    assert "c_ro must be smaller than c_nr" in bench.check.content
    _set(bench, c_nr=1000.0)
    assert bench.check.content.startswith("settings valid")
    _set(bench, combine="cvar")  # a registered name that needs its argument
    assert bench.check.content == (
        "**refused:** workbench: planner parameter combine: risk measure 'cvar' needs its "
        "tail share: cvar:ALPHA with ALPHA in (0, 1], e.g. cvar:0.25")


def test_a_value_given_on_the_command_line_stays_among_the_options(tmp_path: Path) -> None:
    def start(scene: Any, preset: str, seed: int) -> PlannerConfig:
        return resolve_config(scene.planner_overrides(), None, [*TINY, "combine=cvar:0.25"],
                              task=scene.task.type, preset=preset, seed=seed)

    wb = Workbench(catalog.load("default"), "default", configure=start, port=free_port())
    try:
        h = wb.folders["metrics"].handles["combine"]
        assert h.value == "cvar:0.25" and tuple(h.options) == ("worst", "mean", "cvar",
                                                               "cvar:0.25")
        assert wb.config().to_dict()["combine"] == "cvar:0.25"
    finally:
        wb.close()


def test_plan_keep_and_compare_then_execute(bench: Workbench) -> None:
    assert bench.start("plan") and not bench.start("plan")  # a second click is ignored
    assert "ignored" in bench.status.content
    assert bench.wait(600) and bench.latest is not None
    a = bench.latest
    assert a.report is None and a.plan.perturbed is not None
    assert "E^r_e" in bench.results.content and "planned OCL" in bench.status.content
    assert {"/latest", "/latest/samples"} <= set(bench.stage.frames)
    bench.show_samples.value = False  # the page's toggles hide a run's folder as a whole
    assert not bench.stage.frames["/latest/samples"].visible
    assert bench.stage.frames["/latest"].visible
    bench.show_samples.value = True
    bench.keep()
    assert bench.kept is a and bench.latest is None
    _set(bench, n_c=3)
    assert bench.start("execute") and bench.wait(600)
    b = bench.latest
    assert b is not None and b.report is not None and b.job.config.n_c == 3
    table = bench.results.content
    assert "A (kept)" in table and "B (latest)" in table and "| episode |" in table
    assert "B differs from A: n_c 2 → 3" in table
    # The executed run plays in the world; its first plan is the report's.
    playback = bench.stage.playback
    assert playback is not None and playback.view.frames == b.report.actions + 1
    assert b.plan.E_e == pytest.approx(b.report.E_e, nan_ok=True)
    assert [tuple(s) for s in b.segments] == [tuple(s) for s in b.report.segments]


def test_the_optimiser_and_the_task_rebuild_their_folders(bench: Workbench,
                                                          plugin: str) -> None:
    assert list(bench.folders["optimizer"].handles) == ["noise_decay", "noise_floor"]
    _set(bench, optimizer="cem")
    assert list(bench.folders["optimizer"].handles) == ["elites", "cem_smoothing",
                                                        "noise_floor"]
    _set(bench, optimizer=plugin, n_c=3)
    assert list(bench.folders["optimizer"].handles)[2:] == ["spread", "shape", "loud",
                                                            "reach_out", "widths"]
    _set(bench, spread=5, shape="flat", widths="[0.2, 0.2, 0.4]")
    config = bench.config()
    assert (config.optimizer, config.spread, config.shape, config.widths) == (
        plugin, 5, "flat", (0.2, 0.2, 0.4))
    assert bench.start("plan") and bench.wait(600)
    assert bench.latest is not None and bench.latest.job.config.spread == 5
    assert list(bench.folders["task"].handles)[-1] == "v_p"
    bench.scene_choice.value = "push_default"
    assert bench.scene.task.type == "push" and bench.latest is None
    assert list(bench.folders["task"].handles) == list(task_weights_type("push").declared())
    assert bench.folders["task"].folder.label == "task weights (push)"
    assert bench.config().task_type == "push" and bench.config().n_c == 2  # reset: tiny again


def test_a_scene_file_is_opened_and_a_bad_one_is_one_line(bench: Workbench,
                                                           tmp_path: Path) -> None:
    mine = tmp_path / "mine.yaml"
    catalog.save(catalog.load("push_default"), mine)
    assert bench.open_scene(str(mine))
    assert bench.source == str(mine) and str(mine) in bench.scene_choice.options
    assert bench.scene.task.type == "push" and "task weights (push)" in [
        f.folder.label for f in bench.folders.values()]
    bad = tmp_path / "bad.yaml"
    bad.write_text("objects: 3\n")
    assert not bench.open_scene(str(bad))
    assert bench.status.content.startswith(f"**not opened:** {bad}: ")
    assert "\n" not in bench.status.content and bench.source == str(mine)


def test_stop_cancels_a_plan_and_close_ends_every_thread(bench: Workbench) -> None:
    assert bench.start("plan")
    bench.stop_button.value = True  # the click (buttons run their callbacks on assignment)
    assert bench.wait(600)
    assert bench.status.content == "stopped: planning was cancelled" and bench.latest is None
    assert not bench.plan_button.disabled and bench.stop_button.disabled
    assert bench.start("execute")
    bench.close()  # while it runs: cancelled and joined (the fixture checks the threads)
    assert not bench.busy


def test_saved_settings_read_back_by_ocl_config_to_the_same_config_and_episode(
        bench: Workbench, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _set(bench, n_c=3, combine="mean", sto_i_max="null", sampling_std="[0.2, 0.2, 0.6]",
         goal_margin=0.4, metric_joints=True, optimizer="cem")
    _set(bench, elites=2)
    bench.method.value = "rol"
    bench.seed.value = 3
    config = bench.config()
    path = bench.save()
    assert path == tmp_path / "saved.yaml" and "wrote" in bench.status.content
    scene = catalog.load("default")
    loaded = resolve_config(scene.planner_overrides(), path, task=scene.task.type)
    assert loaded.to_dict() == config.to_dict()
    assert load_config_file(path)["elites"] == 2
    assert f"ocl --scene default --method rol --plan-backend mujoco --exec-backend " \
           f"pybullet --config {path}" in path.read_text()
    # The same episode: the workbench's execute and the main job with the file.
    assert bench.start("execute") and bench.wait(600)
    assert bench.latest is not None and bench.latest.report is not None
    capsys.readouterr()
    assert run_cli(["--scene", "default", "--method", "rol", "--config", str(path),
                    "--json"]) == 0
    report = EpisodeReport.from_dict(json.loads(capsys.readouterr().out))
    assert report.without_wall_times() == bench.latest.report.without_wall_times()


# ------------------------------------------------------------------------------ the CLI


def test_without_the_view_extra_one_line_names_the_install(tmp_path: Path) -> None:
    code = ("import sys; sys.modules['viser'] = None\n"
            "from ocl.cli import main\nsys.exit(main(sys.argv[1:]))")
    proc = subprocess.run([sys.executable, "-c", code, "workbench"], capture_output=True,
                          text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr == 'ocl: error: the workbench needs the optional viewer: pip install ' \
                          '"ocl[view]"\n'


@pytest.mark.parametrize("argv, message", [
    (["no_such_scene"], "no_such_scene"),
    (["--set", "n_c=0"], "--set: planner parameter n_c: expected an integer in [1, 256]"),
    (["--plan-backend", "bullet3"], "unknown physics backend 'bullet3'"),
    (["--set", "v_p=1", "push_default"], "unknown planner parameter 'v_p'"),
])
def test_bad_arguments_are_one_line_exit_2(capsys: pytest.CaptureFixture[str],
                                           argv: list[str], message: str) -> None:
    assert run_cli(["workbench", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err


def test_help_names_the_defaults(capsys: pytest.CaptureFixture[str]) -> None:
    assert run_cli(["workbench", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())  # whatever the terminal's width
    for word in ("127.0.0.1", "8080", "--set", "--config", "--preset", "workbench.yaml",
                 "declared rule"):
        assert word in text, word
    assert run_cli(["--help"]) == 0
    assert "workbench" in capsys.readouterr().out


def test_a_run_keeps_its_own_config(bench: Workbench) -> None:
    """A job holds the values of when it started: a control moved while it runs changes
    the next run, not this one."""
    assert bench.start("plan")
    _set(bench, n_c=4)
    assert bench.wait(600) and bench.latest is not None
    assert bench.latest.job.config.n_c == 2 and bench.config().n_c == 4
    assert dataclasses.is_dataclass(bench.latest.job)
