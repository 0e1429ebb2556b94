"""The Gymnasium environment ocl/Clutter-v0 (ocl/gym.py): Gymnasium's own checker for both
tasks and both engines, the episode it shares step for step with the ``policy`` method, and
its bad input. Skipped without the ``gym`` extra."""

from __future__ import annotations

import importlib.metadata
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import ocl.gym  # noqa: E402
from ocl.errors import ConfigError, PolicyError  # noqa: E402
from ocl.execution.executor import Episode  # noqa: E402


@pytest.mark.parametrize("engine", ["pybullet", "mujoco"])
@pytest.mark.parametrize("task", ["reach", "push"])
def test_gymnasiums_checker_passes(task: str, engine: str) -> None:
    env = gymnasium.make(ocl.gym.ENV_ID, task=task, engine=engine)
    try:
        assert env.unwrapped.scene.task.type == task
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # its advice to normalise the action space
            check_env(env.unwrapped)  # also renders, through the spec, in rgb_array
    finally:
        env.close()


def test_the_module_id_form_imports_and_registers() -> None:
    env = gymnasium.make("ocl.gym:ocl/Clutter-v0")
    assert isinstance(env.unwrapped, ocl.gym.ClutterEnv)
    env.close()


def test_the_entry_point_names_the_registration() -> None:
    eps = importlib.metadata.entry_points(group="gymnasium.envs")
    assert any(ep.value == "ocl.gym:register" for ep in eps)


def test_import_ocl_does_not_import_gymnasium() -> None:
    out = subprocess.run([sys.executable, "-c", "import sys, ocl, ocl.cli, ocl.execution."
                          "policy; print('gymnasium' in sys.modules)"],
                         capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_an_episode_is_the_seeds_episode_and_ends_at_the_budget() -> None:
    env = ocl.gym.ClutterEnv("default", max_steps=3)
    obs0, info = env.reset(seed=4)
    assert env.observation_space.contains(obs0) and info["seed"] == 4
    again, _ = env.reset(seed=4)
    np.testing.assert_array_equal(obs0, again)
    other, _ = env.reset(seed=5)
    assert not np.array_equal(obs0, other)  # another start perturbation and noise
    env.reset(seed=4)
    zero = np.zeros(env.action_space.shape)
    ends = [env.step(zero)[2:4] for _ in range(3)]
    assert ends == [(False, False), (False, False), (False, True)]
    with pytest.raises(PolicyError, match="reset"):
        env.step(zero)
    env.close()


def test_a_frame_is_the_engines_image() -> None:
    env = ocl.gym.ClutterEnv("default", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (240, 320, 3)
    assert frame.std() > 5  # a picture, not a blank
    env.close()


def test_bad_actions_are_one_line_errors() -> None:
    env = ocl.gym.ClutterEnv("default")
    env.reset(seed=0)
    with pytest.raises(PolicyError, match=r"shape \(2,\); expected \(3,\)"):
        env.step(np.zeros(2))
    with pytest.raises(PolicyError, match="non-finite"):
        env.step(np.array([0.0, np.nan, 0.0]))
    # An action out of bounds is clipped to the scene's velocity bounds, as the policy's.
    _, _, _, _, info = env.step(np.array([50.0, 0.0, 0.0]))
    assert info["actions"] == 1
    env.close()


def test_bad_settings_are_one_line_errors() -> None:
    with pytest.raises(ConfigError, match="is a 'reach' task, not 'push'"):
        ocl.gym.ClutterEnv("default", task="push")
    with pytest.raises(ConfigError, match="render_mode"):
        ocl.gym.ClutterEnv("default", render_mode="human")
    with pytest.raises(ConfigError, match="max_steps"):
        ocl.gym.ClutterEnv("default", max_steps=0)
    from ocl.errors import OCLError

    with pytest.raises(OCLError, match="nosuch"):
        ocl.gym.ClutterEnv("default", engine="nosuch")


ACTIONS = [[0.3, 0.1, 0.2], [0.5, -0.2, 0.0], [-0.1, 0.4, -1.0], [0.2, 0.2, 0.5],
           [0.0, 0.0, 0.0], [0.4, -0.5, 3.0]]


def test_a_fixed_action_sequence_is_the_same_episode_as_the_policy_method(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The env and the policy method's episode of one seed: the same observations, the same
    rewards, the same executed trajectory."""
    (tmp_path / "fixed_actions_ctl.py").write_text(textwrap.dedent(f"""
        import numpy as np
        ACTIONS = {ACTIONS!r}
        SEEN = []
        def act(obs):
            SEEN.append(np.array(obs))
            return ACTIONS[min(len(SEEN) - 1, len(ACTIONS) - 1)]
    """))
    monkeypatch.chdir(tmp_path)
    seed = 3
    report = Episode(ocl.gym.resolve_scene("default", None), "policy",
                     plan_backend="mujoco", exec_backend="pybullet", seed=seed,
                     policy="fixed_actions_ctl:act").run()
    ctl = sys.modules["fixed_actions_ctl"]
    env = ocl.gym.ClutterEnv("default", engine="pybullet", plan_engine="mujoco")
    obs, _ = env.reset(seed=seed)
    seen, rewards, done = [obs], [], False
    while not done:
        a = ACTIONS[min(len(rewards), len(ACTIONS) - 1)]
        obs, r, term, trunc, _ = env.step(np.array(a))
        rewards.append(r)
        seen.append(obs)
        done = term or trunc
    assert report.actions == len(rewards) == len(ctl.SEEN)
    np.testing.assert_array_equal(np.array(ctl.SEEN), np.array(seen[:-1]))
    np.testing.assert_array_equal(report.rewards, rewards)
    assert env.world is not None
    np.testing.assert_array_equal(report.executed_positions,
                                  [o.positions for o in env.world.trajectory])
    assert report.planned is False and report.policy == "fixed_actions_ctl:act"
    env.close()


def test_without_the_extra_the_import_names_it() -> None:
    """``import ocl.gym`` where Gymnasium is missing says which extra to install."""
    import subprocess
    import sys

    code = "import sys; sys.modules['gymnasium'] = None; import ocl.gym"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode != 0
    assert "pip install 'ocl[gym]'" in out.stderr.splitlines()[-1]
