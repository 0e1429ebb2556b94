"""Videos: ``ocl --video`` writes GIF or MP4 by the file's suffix (MP4 through imageio's
PyAV plugin, the optional ``video`` extra), decoded here with the same library."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _cli import TINY_SET
from _cli import run_captured as run

from ocl.errors import ConfigError
from ocl.video import missing_writer, write_video


def _decode(path: Path) -> np.ndarray:
    import imageio.v3 as iio

    return np.asarray(iio.imread(path, plugin="pyav"))


def test_an_mp4_episode_decodes_to_its_frames(tmp_path: Path, capsys) -> None:
    path = tmp_path / "clips" / "episode.mp4"
    code, out, err = run(["--scene", "default", "--method", "ol", "--seed", "1",
                          "--plan-backend", "mujoco", "--exec-backend", "mujoco", *TINY_SET,
                          "--video", str(path)], capsys)
    assert code == 0, err
    assert f"video       {path} (created folder {path.parent})" in out
    frames = _decode(path)
    # 25 frames per simulated second of the five actions (1 s), and the first one
    assert frames.shape == (26, 240, 320, 3)
    assert frames.dtype == np.uint8
    # the gripper moves: the first and the last frame differ, and so does every second one
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 0.5
    assert all(np.any(frames[k] != frames[k + 2]) for k in range(0, 20, 5))
    assert [p.name for p in path.parent.iterdir()] == ["episode.mp4"]  # no temporary file


def test_write_video_by_suffix(tmp_path: Path) -> None:
    from PIL import Image

    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (31, 41, 3), dtype=np.uint8) for _ in range(7)]
    gif = write_video(frames, tmp_path / "a.GIF", 10.0)
    with Image.open(gif) as im:
        assert im.n_frames == 7 and im.size == (41, 31)
    mp4 = _decode(write_video(frames, tmp_path / "a.mp4", 10.0))
    assert mp4.shape == (7, 32, 42, 3)  # odd sizes padded by one row and column for H.264
    assert missing_writer(".mp4") is None and missing_writer(".gif") is None
    assert missing_writer(".avi") == "expected a video file ending in .gif, .mp4"
    with pytest.raises(ConfigError, match="no frames to write"):
        write_video([], tmp_path / "b.mp4", 10.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.GIF", "a.mp4"]


def test_an_unknown_video_suffix_is_one_line_before_any_work(tmp_path: Path, capsys) -> None:
    code, _, err = run(["--scene", "nowhere", "--video", str(tmp_path / "v.webm")], capsys)
    assert code == 2 and err.count("\n") == 1, err
    assert "expected a video file ending in .gif, .mp4" in err
    assert list(tmp_path.iterdir()) == []
