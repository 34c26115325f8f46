"""Helpers shared by the env tests."""

import os

os.environ.setdefault("MUJOCO_GL", "disable")
