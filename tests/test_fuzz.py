"""Fuzzing every input path of the CLI (the CI share of ``tools/fuzz.py``), with hypothesis.

The property of every case: exit 0, or exit 2 with exactly one line on stderr (MuJoCo's
C-level output counted, and no MUJOCO_LOG.TXT left behind); within a time bound; nothing
written on exit 2; every scene mutant that loads builds and steps in both engines with
finite observations (or reports its rollout blown up). The inputs: scene files, --set and
--config, experiment folders and report files, meshes, MJCF worlds, task sections, output
paths and experiment arguments. Each case is
built from one drawn seed, so a failure names the seed that replays it
(``python tools/fuzz.py --only KIND --seed-base SEED --cases 1``).
"""

from __future__ import annotations

import importlib.util
import sys
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("ocl_fuzz_tool", ROOT / "tools" / "fuzz.py")
assert _spec is not None and _spec.loader is not None
fuzz = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = fuzz  # its dataclasses look their module up
_spec.loader.exec_module(fuzz)

SEEDS = st.integers(min_value=0, max_value=2**32 - 1)
SETTINGS = settings(deadline=None, database=None, derandomize=True,
                    suppress_health_check=list(HealthCheck))


@pytest.fixture(scope="module")
def work():
    with tempfile.TemporaryDirectory(prefix="ocl-fuzz-test-") as root:
        case = Path(root) / "case"
        case.mkdir()
        yield case


def _ok(o) -> None:
    assert o.defect is None, f"{o.kind} seed {o.seed}: {o.defect} (stderr: {o.stderr[:2]})"


@settings(SETTINGS, max_examples=60)
@given(seed=SEEDS)
def test_scene_files_mutated_from_every_shipped_scene(work, seed) -> None:
    _ok(fuzz.case_scene(seed, work))


@settings(SETTINGS, max_examples=15)
@given(seed=SEEDS)
def test_set_assignments(work, seed) -> None:
    _ok(fuzz.case_set(seed, work))


@settings(SETTINGS, max_examples=15)
@given(name=st.sampled_from(["n_c", "alpha", "combine", "sampling_std", "seed", "preset"]),
       value=st.text(max_size=40))
def test_set_values_of_any_text(name, value) -> None:
    code, lines, _, defect = fuzz.run_cli(["plan", "--method", "ol", "--json", "--set",
                                           f"{name}={value}", "--set", "i_max=0", "--set",
                                           "sto_i_max=0", "--set", "s=1", "--set", "sto_s=1"])
    assert defect is None, (name, value, defect, lines)


@settings(SETTINGS, max_examples=12)
@given(seed=SEEDS)
def test_config_files(work, seed) -> None:
    _ok(fuzz.case_config(seed, work))


@settings(SETTINGS, max_examples=8)
@given(seed=SEEDS)
def test_experiment_folders_damaged(work, seed) -> None:
    _ok(fuzz.case_experiment(seed, work))


@settings(SETTINGS, max_examples=8)
@given(seed=SEEDS)
def test_report_files(work, seed) -> None:
    _ok(fuzz.case_report(seed, work))


@settings(SETTINGS, max_examples=6)
@given(seed=SEEDS)
def test_meshes(work, seed) -> None:
    _ok(fuzz.case_mesh(seed, work))


@settings(SETTINGS, max_examples=30)
@given(seed=SEEDS)
def test_mjcf_worlds_mutated_from_exports_and_the_benchmark(work, seed) -> None:
    _ok(fuzz.case_mjcf(seed, work))


@settings(SETTINGS, max_examples=15)
@given(seed=SEEDS)
def test_task_sections_of_every_registered_task(work, seed) -> None:
    _ok(fuzz.case_task(seed, work))


@settings(SETTINGS, max_examples=15)
@given(seed=SEEDS)
def test_output_paths_of_every_command_that_writes(work, seed) -> None:
    _ok(fuzz.case_output(seed, work))


@settings(SETTINGS, max_examples=6)
@given(seed=SEEDS)
def test_experiment_arguments(work, seed) -> None:
    _ok(fuzz.case_arguments(seed, work))


def test_every_input_kind_is_in_the_mixed_run() -> None:
    assert set(fuzz.SHARE) == set(fuzz.CASES)
    assert abs(sum(fuzz.SHARE.values()) - 1.0) < 1e-9


@pytest.mark.parametrize(("text", "message"), [
    ("a: " + "[" * 5000 + "]" * 5000, "nested too deeply"),
    ("objects: [{name: a, shape: box, half_extents: [1.0e+300, 0.03, 0.03], "
     "pose: [0.1, 0, 0]}]\ntarget: a", "half_extents[0]: expected a number in [0.001, 0.4] m"),
    ("objects: [{name: a, shape: box, half_extents: [0.03, 0.03, 0.03], pose: [0.1, 0, 0]}]"
     "\ntarget: a\ntask: {dt: 86400.0}", "task.dt: expected a number in [0.0001, 10] s"),
    ("objects: [{name: a, shape: box, half_extents: [0.03, 0.03, 0.03], pose: [0.1, 0, 0]}]"
     "\ntarget: a\ntask: {dt: 5.0, timestep: 0.0001, horizon: 1000}",
     "task.horizon: expected horizon x dt / timestep of at most 20000"),
])
def test_the_issue_cases_are_one_line(tmp_path, text, message) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    code, lines, _, defect = fuzz.run_cli(["scene", "show", str(path), "--out",
                                           str(tmp_path / "x.png")], [tmp_path / "x.png"])
    assert defect is None and code == 2 and message in lines[0], lines
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00binary")
    code, lines, _, defect = fuzz.run_cli(["scene", "show", str(path)])
    assert defect is None and code == 2, lines


def test_the_bounds_table_in_the_design_notes_is_the_code() -> None:
    from ocl.scene.bounds import table

    doc = (ROOT / "docs" / "design.md").read_text()
    for field, rng in table():
        assert f"| {field} | {rng} |" in doc, field
