"""Test-wide settings."""

import os

# MuJoCo chooses its OpenGL backend at import; EGL renders offscreen without a display.
os.environ.setdefault("MUJOCO_GL", "egl")
