"""Test-wide settings, and the fixtures the browser tests share."""

import os

import pytest

# MuJoCo chooses its OpenGL backend at import; EGL renders offscreen without a display.
os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="module")
def chromium() -> str:
    """The headless browser the 3-D view's and the workbench's page tests drive (skipped,
    saying why, without one)."""
    from _browser import find_chromium

    exe = find_chromium()
    if exe is None:
        pytest.skip("no Chromium browser to drive: install Debian's chromium package "
                    "(apt-get install chromium; .ci/run does)")
    return exe
