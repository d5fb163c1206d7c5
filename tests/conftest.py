"""Shared test set-up: headless rendering.

MuJoCo reads ``MUJOCO_GL`` once, when it is first imported, and library code never changes the
backend, so the tests choose EGL here, before any test module imports MuJoCo (as
``make test`` and the ``musclegym`` command do).
"""
import os

os.environ.setdefault("MUJOCO_GL", "egl")
