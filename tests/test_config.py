"""Planner configuration: Table I defaults, layered sources, clear errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from ocl.cli import main
from ocl.config import PlannerConfig, load_config_file, parse_assignments, resolve_config
from ocl.errors import ConfigError


def test_table_one_defaults() -> None:
    c = PlannerConfig()
    assert (c.c_ro, c.c_nr, c.n_c, c.n_w, c.beta) == (1, 1000, 4, 4, 50)
    assert (c.s, c.i_max, c.v_e, c.v_m, c.v_j) == (4, 10, 2, 0.5, 1)
    assert (c.v_a, c.v_c, c.v_d, c.v_y, c.w_phi) == (0.001, 200, 1000, 200, 0.019)
    assert c.threshold == 1.2 and c.combine == "worst"


def test_concerns_hold_the_flat_names() -> None:
    c = PlannerConfig(n_c=8, v_d=500, mpc_iterations=3, metric_mode="all")
    assert (c.metrics.n_c, c.task.v_d, c.execution.mpc_iterations) == (8, 500, 3)
    assert c.metric_state.mode == "all" and c.to_dict()["metric_mode"] == "all"
    assert c.replace(c_ro=2.0).graph.c_ro == 2.0 and c.replace(c_ro=2.0).metrics == c.metrics
    assert PlannerConfig.from_sources(("x", c.to_dict())) == c
    assert c.task_type == "reach" and "v_p" in c.to_dict()
    with pytest.raises(ConfigError, match="unknown planner parameter 'v_pp'"):
        PlannerConfig(v_pp=1)


def test_the_goal_level_is_the_task_s_not_a_planner_parameter() -> None:
    with pytest.raises(ConfigError) as e:
        resolve_config({}, None, ["alpha=12"])
    assert "alpha: the goal set's level is the task's now" in str(e.value)
    assert "task: {goal_alpha" in str(e.value)


def test_layers_in_priority_order(tmp_path: Path) -> None:
    f = tmp_path / "c.yaml"
    f.write_text("planner: {n_c: 6, n_w: 3, combine: mean}\n")
    c = resolve_config({"n_c": 5, "i_max": 7, "beta": 12}, f, ["n_w=2", "s=8"], seed=9)
    assert (c.n_c, c.n_w, c.i_max, c.beta, c.s, c.seed, c.combine) == (6, 2, 7, 12.0, 8, 9,
                                                                       "mean")
    assert isinstance(c.beta, float)


@pytest.mark.parametrize(("items", "message"), [
    (["n_c=0"], "n_c: expected an integer in [1, 256], got 0"),
    (["threshold=-1"], "threshold: expected a number in (0, 1e+06]"),
    (["combine=median"], "median"),
    (["metric_mode=some"], "metric_mode: expected one of active, all"),
    (["sampling_std=[0.1, -1]"], "sampling_std: expected a list of positive finite numbers"),
    (["n_cc=3"], "unknown planner parameter 'n_cc' (did you mean n_c"),
    (["n_c"], "expected NAME=VALUE"),
    (["c_ro=2000"], "c_ro must be smaller than c_nr"),
])
def test_bad_values_are_named(items, message) -> None:
    with pytest.raises(ConfigError) as e:
        resolve_config({}, None, items)
    assert message in str(e.value)


def test_scene_section_errors_name_the_scene() -> None:
    with pytest.raises(ConfigError, match=r"^myscene: planner: planner parameter beta"):
        resolve_config({"beta": "x"}, scene_source="myscene")


def test_config_file_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read config file"):
        load_config_file(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("[1, 2]\n")
    with pytest.raises(ConfigError, match="expected a mapping"):
        load_config_file(bad)


def test_numbers_in_exponent_notation_without_a_dot() -> None:
    # YAML 1.1 reads "1e-9" as a string; on the command line it is the number.
    assert resolve_config({}, None, ["threshold=1e-9", "v_d=2E3"]).threshold == 1e-9
    assert resolve_config({}, None, ["v_d=2E3"]).v_d == 2000.0
    with pytest.raises(ConfigError, match="threshold: expected a finite number, got 'x'"):
        resolve_config({}, None, ["threshold=x"])


def test_parse_assignments() -> None:
    assert parse_assignments(["a=1", " b = x=y "]) == {"a": "1", "b": "x=y"}


def test_cli_reports_bad_config_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "--set", "i_max=-2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "i_max: expected an integer in [0, 10000]" in err


def test_planner_and_episode_default_to_the_scene_section() -> None:
    # The Python API, like the CLI, puts a scene's own planner section over the defaults.
    from ocl.catalog import load
    from ocl.execution.executor import Episode
    from ocl.planning.planner import Planner

    class _Backend:  # the planner only reads the scene from its backend when configuring
        def __init__(self, scene):
            self.scene = scene

    scene = load("panda_shelf")
    assert scene.planner_overrides()["sampling_scale"] == 0.2
    assert PlannerConfig.for_scene(scene).sampling_scale == 0.2
    assert Planner(_Backend(scene), None, "sto").config.sampling_scale == 0.2  # type: ignore[arg-type]
    assert Episode(scene, "ol", seed=3).config.replace(seed=0) == PlannerConfig.for_scene(scene)
    assert Planner(_Backend(load("default")), None, "sto").config == PlannerConfig()  # type: ignore[arg-type]
