"""Test configuration: offscreen rendering through EGL, set before MuJoCo is imported."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
