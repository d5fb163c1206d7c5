"""Shared test set-up: headless rendering, and SB3's default log folder kept out of /tmp.

MuJoCo reads ``MUJOCO_GL`` once, when it is first imported, and library code never changes the
backend, so the tests choose EGL here, before any test module imports MuJoCo (as
``make test`` and the ``musclegym`` command do).

Stable-Baselines3 makes an (empty) ``/tmp/SB3-<date>`` folder for every model that learns
without a logger of its own; ``SB3_LOGDIR`` sends those into the test session's temporary folder.
"""
import os

import numpy as np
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


@pytest.fixture
def simulate_one_second():
    """Check a compiled muscle model and step it 1 s under random activations (Menagerie-style).

    Every actuator must be a MuJoCo muscle (``ctrlrange 0 1``, a length range); the run must
    raise no MuJoCo warning and leave qpos, qvel and activations finite.
    """
    import mujoco

    def check(model):
        assert np.all(model.actuator_dyntype == mujoco.mjtDyn.mjDYN_MUSCLE)
        assert np.all(model.actuator_gaintype == mujoco.mjtGain.mjGAIN_MUSCLE)
        assert np.all(model.actuator_ctrlrange == [0.0, 1.0])
        assert np.all(model.actuator_lengthrange[:, 1] > model.actuator_lengthrange[:, 0])
        data = mujoco.MjData(model)
        rng = np.random.default_rng(0)
        for step in range(int(round(1.0 / model.opt.timestep))):
            if step % 20 == 0:
                data.ctrl[:] = rng.uniform(0.0, 1.0, model.nu)
            mujoco.mj_step(model, data)
        warnings = {mujoco.mjtWarning(k).name: data.warning[k].number for k in range(len(data.warning))
                    if data.warning[k].number}
        assert warnings == {}
        assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel)) and np.all(np.isfinite(data.act))

    return check
