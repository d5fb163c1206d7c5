"""Shared test set-up: headless rendering, and SB3's default log folder kept out of /tmp.

MuJoCo reads ``MUJOCO_GL`` once, when it is first imported, and library code never changes the
backend, so the tests choose EGL here, before any test module imports MuJoCo (as
``make test`` and the ``musclegym`` command do).

Stable-Baselines3 makes an (empty) ``/tmp/SB3-<date>`` folder for every model that learns
without a logger of its own; ``SB3_LOGDIR`` sends those into the test session's temporary folder.
"""
import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(autouse=True, scope="session")
def _sb3_log_dir(tmp_path_factory):
    previous = os.environ.get("SB3_LOGDIR")
    os.environ["SB3_LOGDIR"] = str(tmp_path_factory.mktemp("sb3_logs"))
    yield
    if previous is None:
        os.environ.pop("SB3_LOGDIR", None)
    else:
        os.environ["SB3_LOGDIR"] = previous
