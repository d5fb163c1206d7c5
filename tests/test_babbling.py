"""Babbling: posture and dynamic modes, kinematics speed path, .npz round trip, bad data."""
from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from grouping.discovery.babbling import DynamicConfig, babble, babble_dynamic, babbling_ranges
from grouping.discovery.babbling_data import load_babbling, save_babbling
from grouping.discovery.validate import BabblingError, check_lengths
from musclegym.kinematics import muscle_lengths_at, sample_postures
from musclegym.model import NoMusclesError, load_model, muscle_actuator_ids

SHARED_MODELS = Path(__file__).resolve().parents[1].parent / "shared" / "models"
LEG = SHARED_MODELS / "myoconverter_leg6dof9musc" / "leg6dof9musc_cvt3.xml"
needs_shared = pytest.mark.skipif(not SHARED_MODELS.is_dir(), reason="../shared/models absent")


@pytest.fixture(scope="module")
def arm():
    return load_model("arm")


def test_fast_lengths_match_fwd_position(arm):
    ids = muscle_actuator_ids(arm)
    qpos = sample_postures(arm, 50, np.random.default_rng(1))
    data = mujoco.MjData(arm)
    expected = []
    for q in qpos:
        data.qpos[:] = q
        mujoco.mj_fwdPosition(arm, data)
        expected.append(data.actuator_length[ids].copy())
    np.testing.assert_allclose(muscle_lengths_at(arm, qpos, ids), np.array(expected), atol=1e-12)
    many = sample_postures(arm, 4000, np.random.default_rng(2))
    np.testing.assert_array_equal(muscle_lengths_at(arm, many, ids, n_threads=2),
                                  muscle_lengths_at(arm, many, ids))


def test_posture_babbling_is_seeded_and_in_range(arm):
    a = babble(arm, 500, seed=3)
    b = babble(arm, 500, seed=3)
    c = babble(arm, 500, seed=4)
    assert a.lengths.shape == (500, 16) and a.mode == "posture"
    np.testing.assert_array_equal(a.lengths, b.lengths)
    assert not np.allclose(a.lengths, c.lengths)
    ids = muscle_actuator_ids(arm)
    lo, hi = arm.actuator_lengthrange[ids].T
    assert np.all(a.lengths >= lo - 1e-9) and np.all(a.lengths <= hi + 1e-9)
    assert np.all(a.lengths.std(axis=0) > 0)


def test_posture_babbling_free_base():
    model = load_model("arm", free_base=True)
    data = babble(model, 200, seed=0)
    assert np.isfinite(data.lengths).all() and data.lengths.shape[1] == 16


def test_dynamic_babbling_tracks_and_is_seeded(arm):
    cfg = DynamicConfig(noise_std=0.0)
    a = babble_dynamic(arm, 30, seed=1, config=cfg)
    b = babble_dynamic(arm, 30, seed=1, config=cfg)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (30, 16) and np.isfinite(a).all()
    lo, hi = babbling_ranges(arm)
    # the body moves: every muscle changes length by a good part of its range
    assert np.all(np.ptp(a, axis=0) > 0.1 * (hi - lo))
    noisy = babble_dynamic(arm, 30, seed=1, config=DynamicConfig(noise_std=0.01))
    assert 0.005 < np.std(noisy - a) < 0.02


def test_dynamic_babbling_averages_its_readings(arm):
    """``readings`` encoder readings a sample, each with its own noise: the noise of their mean
    is noise_std / √readings (the noise never feeds back into the controller, so the motion is
    the same with and without it)."""
    clean = babble_dynamic(arm, 40, seed=2, config=DynamicConfig(noise_std=0.0, readings=4))
    noisy = babble_dynamic(arm, 40, seed=2, config=DynamicConfig(noise_std=0.01, readings=4))
    assert np.std(noisy - clean) == pytest.approx(0.005, rel=0.15)
    last = babble_dynamic(arm, 40, seed=2, config=DynamicConfig(noise_std=0.0, readings=1))
    lo, hi = babbling_ranges(arm)
    # the mean of the last readings is near the last reading, not equal (the body still moves)
    assert 0 < np.max(np.abs(clean - last)) < 0.2 * np.max(hi - lo)
    with pytest.raises(ValueError, match="readings"):
        babble_dynamic(arm, 4, config=DynamicConfig(readings=0))


def test_dynamic_babbling_threads_are_deterministic(arm):
    cfg = DynamicConfig(n_envs=2)
    a = babble_dynamic(arm, 10, seed=5, config=cfg)
    b = babble_dynamic(arm, 10, seed=5, config=cfg)
    assert a.shape == (10, 16)
    np.testing.assert_array_equal(a, b)


def test_dynamic_babbling_centres_each_simulation_on_the_overall_mean(arm):
    centred = babble_dynamic(arm, 10, seed=5, config=DynamicConfig(n_envs=2))
    raw = babble_dynamic(arm, 10, seed=5, config=DynamicConfig(n_envs=2, center_runs=False))
    halves = np.split(raw, 2)  # 5 samples each, as the two simulations recorded them
    # each simulation moved by its own offset (its mean onto the overall one), nothing else
    for got, part in zip(np.split(centred, 2), halves):
        np.testing.assert_allclose(got - part, np.broadcast_to(raw.mean(0) - part.mean(0), part.shape), atol=1e-12)
        np.testing.assert_allclose(got.mean(0), raw.mean(0), atol=1e-12)
    assert not np.allclose(halves[0].mean(0), halves[1].mean(0))  # so the test could fail
    one = DynamicConfig(n_envs=1)
    np.testing.assert_array_equal(babble_dynamic(arm, 6, seed=5, config=one),
                                  babble_dynamic(arm, 6, seed=5, config=DynamicConfig(n_envs=1, center_runs=False)))


@needs_shared
@pytest.mark.thirdparty
def test_babbling_coupled_and_locked_joints():
    model = load_model(LEG, strip_unknown_attributes=True)
    data = babble(model, 300, seed=0)
    assert data.lengths.shape == (300, 9) and np.isfinite(data.lengths).all()
    dyn = babble(model, 10, mode="dynamic", seed=0)
    assert dyn.lengths.shape == (10, 9) and np.isfinite(dyn.lengths).all()


def test_save_load_round_trip(tmp_path, arm):
    data = babble(arm, 100, seed=2, model_name="arm")
    path = save_babbling(tmp_path / "b.npz", data)
    assert [p.name for p in tmp_path.iterdir()] == ["b.npz"]  # no temp file left behind
    back = load_babbling(path, muscle_names=data.muscle_names)
    np.testing.assert_array_equal(back.lengths, data.lengths)
    assert (back.muscle_names, back.model, back.mode, back.seed) == (data.muscle_names, "arm", "posture", 2)
    assert back.config["n_samples"] == 100
    with pytest.raises(BabblingError, match="do not match"):
        load_babbling(path, muscle_names=data.muscle_names[::-1])
    with pytest.raises(BabblingError, match="lacks"):
        load_babbling(path, muscle_names=data.muscle_names[:-1] + ["ghost"])


def test_load_rejects_foreign_and_corrupt_files(tmp_path):
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(BabblingError, match="missing"):
        load_babbling(tmp_path / "other.npz")
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(BabblingError, match="not a readable"):
        load_babbling(tmp_path / "junk.npz")
    with pytest.raises(BabblingError, match="no such file"):
        load_babbling(tmp_path / "absent.npz")


def test_check_lengths_names_the_bad_muscle():
    x = np.random.default_rng(0).normal(size=(20, 3))
    x[4, 1] = np.nan
    with pytest.raises(BabblingError, match="'b'.*NaN"):
        check_lengths(x, ["a", "b", "c"])
    x = np.random.default_rng(0).normal(size=(20, 3))
    x[:, 2] = 0.25
    with pytest.raises(BabblingError, match="'c'.*constant"):
        check_lengths(x, ["a", "b", "c"])


def test_model_without_muscles_is_rejected(tmp_path):
    xml = tmp_path / "motor.xml"
    xml.write_text("""<mujoco><worldbody><body><joint name="j" type="hinge"/>
      <geom size="0.1"/></body></worldbody>
      <actuator><motor joint="j"/></actuator></mujoco>""")
    with pytest.raises(NoMusclesError, match="no muscle or tendon actuators"):
        babble(xml, 10)


def test_bad_mode_and_sizes(arm):
    with pytest.raises(ValueError, match="mode"):
        babble(arm, 10, mode="wild")
    with pytest.raises(ValueError, match="n_samples"):
        babble(arm, 1)


def test_posture_chunks_and_float32_do_not_change_the_data():
    from grouping.discovery.babbling import babble_postures

    model = load_model("arm")
    whole = babble_postures(model, 500, 3, noise_std=0.001)
    assert np.array_equal(babble_postures(model, 500, 3, noise_std=0.001, chunk=7), whole)
    single = babble(model, 500, seed=3, noise_std=0.001, dtype=np.float32).lengths
    assert single.dtype == np.float32 and np.allclose(single, whole, rtol=1e-6, atol=0)


def test_typod_muscle_names_get_a_did_you_mean(tmp_path):
    from musclegym.model import MuscleInfo

    info = MuscleInfo.from_model(load_model("arm"))
    assert info.index("biceps") == info.names.index("biceps")
    with pytest.raises(KeyError, match="no muscle 'bicepz'; did you mean 'biceps'"):
        info.index("bicepz")
    data = babble("arm", 50, seed=0)
    data.muscle_names[data.muscle_names.index("biceps")] = "bicepz"
    save_babbling(tmp_path / "typo.npz", data)
    with pytest.raises(BabblingError, match="did you mean 'biceps'"):
        load_babbling(tmp_path / "typo.npz", muscle_names=info.names)


# --- the "auto" timestep's probe --------------------------------------------------------------


def _probe_calls(monkeypatch):
    """Record the timestep of every probe run by ``_choose_timestep``."""
    from grouping.discovery import babbling

    calls: list[float] = []
    worker = babbling._dynamic_worker

    def spy(model, *args, **kwargs):
        calls.append(float(model.opt.timestep))
        return worker(model, *args, **kwargs)

    monkeypatch.setattr(babbling, "_dynamic_worker", spy)
    return calls


def _choose(model, caplog, **cfg) -> tuple[float, str]:
    import copy
    import logging

    from grouping.discovery.babbling import _choose_timestep

    model = copy.copy(model)
    with caplog.at_level(logging.INFO, logger="grouping.discovery.babbling"):
        _choose_timestep(model, DynamicConfig(**cfg), 0)
    messages = [r.getMessage() for r in caplog.records if "dynamic babbling: timestep" in r.getMessage()]
    assert len(messages) == 1
    return float(model.opt.timestep), messages[0]


def test_auto_timestep_keeps_the_cheap_probe_where_the_posture_ranges_hold(monkeypatch, caplog):
    calls = _probe_calls(monkeypatch)
    dt, message = _choose(load_model("musashi"), caplog)
    assert dt == 0.01 and message.endswith("timestep 0.01 s (coarse probe stable)")
    assert calls == [0.01]  # the probe at the model's own timestep never ran


def test_auto_timestep_accepts_motion_beyond_the_posture_ranges_seen_at_the_fine_step(monkeypatch, caplog):
    """Dynamics drive joints to their limits, and polyarticular muscles then reach lengths that
    random postures rarely do: the lengths leave the posture ranges at the model's own timestep
    just as at the coarse one, so the coarse step changed nothing and is kept."""
    from envs_assets.synthetic import make_synthetic_body, realistic_spec
    from grouping.discovery.babbling import _dynamic_worker

    xml, _ = make_synthetic_body(realistic_spec(40, seed=0, kind="shoulder"))
    model = mujoco.MjModel.from_xml_string(xml)
    own = float(model.opt.timestep)
    lo, hi = babbling_ranges(model)
    span = hi - lo
    probe = DynamicConfig(timestep=None, noise_std=0.0)
    for dt in (0.01, own):  # the posture-range test alone fails at both timesteps, with no resets
        model.opt.timestep, resets = dt, []
        lengths = _dynamic_worker(model, 8, np.random.SeedSequence(0), probe, lo + 0.1 * span,
                                  hi - 0.1 * span, resets_out=resets)
        assert resets == [0] and np.min((lengths - lo) / span) < -0.15
    model.opt.timestep = own
    calls = _probe_calls(monkeypatch)
    dt, message = _choose(model, caplog)
    assert dt == 0.01 and calls == [0.01, own]
    assert "coarse probe stable (lengths beyond the posture ranges" in message
    assert f"as at the model's own {own:.4g} s" in message


def test_auto_timestep_rejects_a_diverging_coarse_step(monkeypatch, caplog):
    calls = _probe_calls(monkeypatch)
    dt, message = _choose(load_model("arm"), caplog, coarse_timestep=0.1)
    assert dt == 0.002 and "coarse 0.1 s was unstable: the probe diverged" in message
    assert calls == [0.1]  # resets settle it: no probe at the model's own timestep


def test_auto_timestep_rejects_a_coarse_step_that_changes_the_motion(monkeypatch, caplog):
    """No resets, but the coarse step's lengths go far beyond both the posture ranges and the
    motion at the model's own timestep."""
    calls = _probe_calls(monkeypatch)
    dt, message = _choose(load_model("musashi"), caplog, coarse_timestep=0.2)
    assert dt == 0.002 and calls == [0.2, 0.002]
    assert "coarse 0.2 s was unstable: lengths beyond the posture ranges and the motion at the model's own 0.002 s" in message
