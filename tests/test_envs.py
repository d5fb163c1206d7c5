"""Tests of the musclegym environments: every registered id, plus bring-your-own models."""
from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; must precede mujoco's GL import

import pickle
import warnings
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import musclegym
from musclegym.model import ModelLoadError

SHARED_MODELS = Path(__file__).resolve().parents[1].parent / "shared" / "models"
MYO_FINGER = SHARED_MODELS / "myo_finger" / "myofinger_v0.xml"
ARM26 = SHARED_MODELS / "mujoco_arm26" / "arm26.xml"

ALL_IDS = musclegym.registered_ids()
TASK_IDS = [i for i in ALL_IDS if "Babble" not in i]


def _make(env_id: str, **kwargs) -> gym.Env:
    return gym.make(env_id, **kwargs)


def _rollout(env: gym.Env, n_steps: int, seed: int = 0, reset: bool = True):
    rng = np.random.default_rng(seed)
    obs = [env.reset(seed=seed)[0]] if reset else []
    rewards = []
    for _ in range(n_steps):
        o, r, *_ = env.step(rng.uniform(0, 1, env.action_space.shape).astype(np.float32))
        obs.append(o)
        rewards.append(r)
    return np.array(obs), np.array(rewards)


def test_ids_registered():
    expected = {f"musclegym/{b}{t}-v0" for b in ("Arm", "Musashi", "Kengoro") for t in ("Babble", "Pose", "Reach")}
    expected |= {f"musclegym/{t}-v0" for t in ("Babble", "Pose", "Reach")}
    assert expected <= set(ALL_IDS)
    for env_id in expected:
        assert gym.spec(env_id).max_episode_steps


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_check_env(env_id):
    env = _make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    u = env.unwrapped
    assert u.action_space == gym.spaces.Box(0, 1, (u.n_muscles,), np.float32)
    assert len(u.muscle_names) == u.n_muscles
    assert env.observation_space.shape == (sum(u.observation_structure.values()),)
    for name in u.per_muscle_observations:
        assert u.observation_structure[name] == u.n_muscles
    env.close()


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_same_seed_same_rollout(env_id):
    env_a, env_b = _make(env_id), _make(env_id)
    obs_a, rew_a = _rollout(env_a, 30, seed=4)
    obs_b, rew_b = _rollout(env_b, 30, seed=4)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(rew_a, rew_b)
    obs_c, _ = _rollout(env_a, 3, seed=5)
    assert not np.array_equal(obs_a[:4], obs_c)  # another seed, another start/target


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_pickle_round_trip_continues_identically(env_id):
    env = _make(env_id, length_noise_std=1e-4)  # noise: the rng state must travel too
    _rollout(env, 5, seed=1)
    for original in (env, env.unwrapped):
        copy = pickle.loads(pickle.dumps(original))
        obs_a, rew_a = _rollout(original, 8, seed=2, reset=False)
        obs_b, rew_b = _rollout(copy, 8, seed=2, reset=False)
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(rew_a, rew_b)
        copy.close()


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_reward_is_sum_of_terms(env_id):
    env = _make(env_id)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    u = env.unwrapped
    for _ in range(10):
        _, reward, _, _, info = env.step(rng.uniform(0, 1, u.n_muscles))
        assert isinstance(reward, float)
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        if "Babble" in env_id:
            assert reward == 0.0 and not terms
            continue
        assert len(terms) >= 2
        assert reward == pytest.approx(sum(terms), rel=1e-12, abs=1e-12)
        if "Pose" in env_id:
            assert info["muscle_reward"].shape == (u.n_muscles,)
            assert reward == pytest.approx(info["muscle_reward"].sum(), rel=1e-12, abs=1e-12)
            assert reward < 0
        assert isinstance(info["success"], bool)


@pytest.mark.parametrize("env_id", ["musclegym/ArmPose-v0", "musclegym/KengoroReach-v0"])
def test_bad_actions_raise(env_id):
    env = _make(env_id)
    env.reset(seed=0)
    n = env.unwrapped.n_muscles
    body = env.unwrapped.body
    with pytest.raises(ValueError, match=rf"shape \({n + 1},\).*expected \({n},\).*muscle of {body}\)"):
        env.step(np.zeros(n + 1))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((1, n)))
    bad = np.zeros(n)
    bad[n - 1] = np.nan
    with pytest.raises(ValueError, match=env.unwrapped.muscle_names[n - 1]):
        env.step(bad)
    bad[n - 1] = np.inf
    with pytest.raises(ValueError, match="not finite"):
        env.step(bad)


def test_body_specific_id_refuses_another_body():
    with pytest.raises(ValueError, match=r"MusashiPose-v0 is the 'musashi' body's id.*musclegym/Pose-v0', body='arm'"):
        gym.make("musclegym/MusashiPose-v0", body="arm")
    env = gym.make("musclegym/Pose-v0", body="arm")
    assert env.unwrapped.body == "arm" and env.spec.id == "musclegym/Pose-v0"
    assert gym.make("musclegym/ArmPose-v0", body="arm").spec.max_episode_steps == 100  # its own body: fine


def test_out_of_range_actions_are_clipped():
    env_a, env_b = _make("musclegym/ArmPose-v0"), _make("musclegym/ArmPose-v0")
    n = env_a.unwrapped.n_muscles
    env_a.reset(seed=0)
    env_b.reset(seed=0)
    wild = np.where(np.arange(n) % 2 == 0, 3.0, -2.0)
    for _ in range(3):
        obs_a, rew_a, *_ = env_a.step(wild)
        obs_b, rew_b, *_ = env_b.step(np.clip(wild, 0, 1))
    np.testing.assert_array_equal(obs_a, obs_b)
    assert rew_a == rew_b
    np.testing.assert_array_equal(env_a.unwrapped.data.ctrl, env_b.unwrapped.data.ctrl)


@pytest.mark.parametrize("env_id", ["musclegym/ArmPose-v0", "musclegym/ArmReach-v0", "musclegym/ArmBabble-v0"])
def test_observation_options(env_id):
    base = _make(env_id).unwrapped
    full = _make(env_id, observe_velocity=True, observe_force=True, observe_activation=True).unwrapped
    bare = _make(env_id, observe_task=False).unwrapped
    n = base.n_muscles
    blocks = ["muscle_length", "muscle_velocity", "muscle_force", "muscle_activation"]
    assert list(full.observation_structure)[:4] == blocks
    task_blocks = [k for k in base.observation_structure if k != "muscle_length"]
    assert list(full.observation_structure)[4:] == task_blocks
    assert list(bare.observation_structure) == ["muscle_length"]
    assert bare.per_muscle_observations == ("muscle_length",)
    assert set(blocks) <= set(full.per_muscle_observations)
    assert ("target_length" in full.per_muscle_observations) == ("Pose" in env_id)
    for env in (base, full, bare):
        obs, _ = env.reset(seed=0)
        assert obs.shape == env.observation_space.shape == (sum(env.observation_structure.values()),)
    full.reset(seed=0)
    for _ in range(5):
        obs, *_ = full.step(np.full(n, 0.7, np.float32))
    parts, start = {}, 0
    for name, size in full.observation_structure.items():
        parts[name] = obs[start:start + size]
        start += size
    ids = full._muscle_ids
    np.testing.assert_array_equal(parts["muscle_length"], full.data.actuator_length[ids])
    np.testing.assert_array_equal(parts["muscle_velocity"], full.data.actuator_velocity[ids])
    np.testing.assert_array_equal(parts["muscle_force"], -full.data.actuator_force[ids])
    assert (parts["muscle_force"] >= 0).all() and parts["muscle_force"].max() > 0  # tensions pull
    np.testing.assert_array_equal(parts["muscle_activation"], full.data.act[full.model.actuator_actadr[ids]])
    assert 0 < parts["muscle_activation"].min() <= parts["muscle_activation"].max() <= 0.7


def test_length_noise_is_seeded():
    clean = _make("musclegym/ArmBabble-v0", reset_noise_scale=0.0).unwrapped
    noisy = _make("musclegym/ArmBabble-v0", reset_noise_scale=0.0, length_noise_std=1e-3).unwrapped
    obs_clean, _ = clean.reset(seed=0)
    obs_a, _ = noisy.reset(seed=0)
    obs_b, _ = noisy.reset(seed=0)
    np.testing.assert_array_equal(obs_a, obs_b)
    assert 1e-5 < np.abs(obs_a - obs_clean).max() < 1e-2


def test_reset_restores_the_full_state():
    env = _make("musclegym/ArmBabble-v0", observe_activation=True).unwrapped
    first, _ = env.reset(seed=3)
    for _ in range(10):
        env.step(np.ones(env.n_muscles))
    assert env.data.act.max() > 0.5
    again, _ = env.reset(seed=3)
    np.testing.assert_array_equal(first, again)
    assert not env.data.act.any() and env.data.time == 0.0


def test_unknown_body_lists_bundled_bodies():
    with pytest.raises(ModelLoadError, match="bundled bodies are"):
        gym.make("musclegym/Pose-v0", body="no_such_body")


def test_unknown_hand_site_is_named():
    with pytest.raises(ModelLoadError, match="no site.*nose"):
        _make("musclegym/ArmReach-v0", hand_sites=("nose",))


def test_free_base_keeps_keyframes():
    mounted = _make("musclegym/ArmBabble-v0", reset_noise_scale=0.0).unwrapped
    free = _make("musclegym/ArmBabble-v0", reset_noise_scale=0.0, free_base=True).unwrapped
    mounted.reset(seed=0)
    free.reset(seed=0)
    np.testing.assert_array_equal(free.data.qpos[7:], mounted.data.qpos)
    np.testing.assert_allclose(free.data.xpos[1], mounted.data.xpos[1])  # root where it was
    np.testing.assert_allclose(free.data.actuator_length, mounted.data.actuator_length, atol=1e-12)


@pytest.mark.parametrize("body", ["musashi", "kengoro"])
def test_free_base(body):
    mounted = _make("musclegym/Babble-v0", body=body).unwrapped
    free = _make("musclegym/Babble-v0", body=body, free_base=True).unwrapped
    assert free.model.nq == mounted.model.nq + 7
    assert free.n_muscles == mounted.n_muscles
    free.reset(seed=0)
    z0 = free.data.body("pelvis").xpos[2]
    for _ in range(10):
        obs, *_ = free.step(np.zeros(free.n_muscles))
    assert np.isfinite(obs).all()
    assert free.data.body("pelvis").xpos[2] < z0  # falls under gravity: it is not mounted


def test_render_rgb_array():
    try:
        from mujoco.egl import GLContext

        GLContext(8, 8).free()
    except Exception as err:  # no EGL on this machine
        pytest.skip(f"EGL unavailable: {err}")
    env = _make("musclegym/ArmReach-v0", render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    env.step(np.ones(env.unwrapped.n_muscles, np.float32))
    image = env.render()
    assert image.shape == (120, 160, 3) and image.dtype == np.uint8
    assert image.std() > 5  # not blank
    colours = np.unique(image.reshape(-1, 3) // 32, axis=0)
    assert len(colours) > 8
    env.close()


needs_models = pytest.mark.skipif(not SHARED_MODELS.is_dir(), reason=f"{SHARED_MODELS} absent")


@pytest.mark.thirdparty
@needs_models
@pytest.mark.parametrize("task", ["Babble", "Pose", "Reach"])
def test_generic_model_myo_finger(task):
    kwargs = {"hand_sites": ("IFtip",), "success_threshold": 0.01} if task == "Reach" else {}
    env = gym.make(f"musclegym/{task}-v0", body=str(MYO_FINGER), **kwargs)
    u = env.unwrapped
    assert u.muscle_names == ["extn", "adabR", "adabL", "mflx", "dflx"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(u, skip_render_check=True)
    obs_a, rew_a = _rollout(env, 20, seed=0)
    obs_b, rew_b = _rollout(gym.make(f"musclegym/{task}-v0", body=str(MYO_FINGER), **kwargs), 20, seed=0)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(rew_a, rew_b)
    copy = pickle.loads(pickle.dumps(env))
    np.testing.assert_array_equal(_rollout(env, 3, seed=1, reset=False)[0], _rollout(copy, 3, seed=1, reset=False)[0])


@pytest.mark.thirdparty
@needs_models
def test_generic_model_arm26_needs_fix_lengthrange():
    with pytest.raises(ModelLoadError, match="fix_lengthrange=True"):
        gym.make("musclegym/Pose-v0", body=str(ARM26))
    env = gym.make("musclegym/Pose-v0", body=str(ARM26), fix_lengthrange=True)
    u = env.unwrapped
    assert u.muscle_names == ["SF", "SE", "EF", "EE", "BF", "BE"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(u, skip_render_check=True)
    obs, rewards = _rollout(env, 20, seed=0)
    assert np.isfinite(obs).all() and np.isfinite(rewards).all()


@pytest.mark.parametrize("body", ["Arm", "Kengoro"])
def test_pose_target_is_a_reachable_posture(body):
    env = _make(f"musclegym/{body}Pose-v0").unwrapped
    obs, _ = env.reset(seed=7)
    n = env.n_muscles
    np.testing.assert_array_equal(obs[n:2 * n], env.target_length)
    env.data.qpos[:] = env.target_qpos  # put the body in the target posture
    mujoco.mj_forward(env.model, env.data)
    np.testing.assert_allclose(env.data.actuator_length[env._muscle_ids], env.target_length, atol=1e-9)
    reward, info = env._reward(np.zeros(n))
    assert reward == pytest.approx(0.0, abs=1e-12) and info["success"]
    env.reset(seed=7)
    _, info = env._reward(np.zeros(n))
    assert info["length_error"] > 0.01 and not info["success"]


@pytest.mark.parametrize("body", ["Arm", "Kengoro"])
def test_reach_targets_are_reachable(body):
    env = _make(f"musclegym/{body}Reach-v0").unwrapped
    obs, _ = env.reset(seed=7)
    k = 3 * len(env.hand_sites)
    task = obs[-2 * k:]
    np.testing.assert_array_equal(task[:k], env.target_pos.ravel())
    np.testing.assert_array_equal(task[k:], env.data.site_xpos[env._hand_ids].ravel())
    env.data.qpos[:] = env.target_qpos  # the posture the targets came from
    mujoco.mj_forward(env.model, env.data)
    np.testing.assert_allclose(env.data.site_xpos[env._hand_ids], env.target_pos, atol=1e-9)
    reward, info = env._reward(np.zeros(env.n_muscles))
    assert info["success"] and reward == pytest.approx(0.1)


# A MyoSuite-style body: muscle length ranges written into the file (MuJoCo keeps them), one
# muscle across a joint locked by an equality (its length never changes under kinematics and
# lies above its written range), one with both ends on one body (a constant length just above
# a written range much narrower than 5 % of it).
MYO_STYLE_XML = """
<mujoco model="myostyle">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002"/>
  <default>
    <default class="muscle"><muscle ctrllimited="true" ctrlrange="0 1"/></default>
    <joint damping="0.5" armature="0.01"/>
  </default>
  <worldbody>
    <body name="base" pos="0 0 1">
      <geom type="capsule" size="0.03" fromto="0 0 0 0 0 -0.3" mass="1"/>
      <site name="base_front" pos="0.05 0 -0.05"/>
      <site name="base_back" pos="-0.05 0 -0.05"/>
      <site name="base_a" pos="0.03 0 -0.1"/>
      <site name="base_b" pos="0.03 0 -0.25"/>
      <body name="upper" pos="0 0 -0.3">
        <joint name="hinge" axis="0 1 0" range="-1.2 1.2"/>
        <geom type="capsule" size="0.025" fromto="0 0 0 0 0 -0.3" mass="0.5"/>
        <site name="upper_front" pos="0.04 0 -0.1"/>
        <site name="upper_back" pos="-0.04 0 -0.1"/>
        <site name="upper_low" pos="0.03 0 -0.25"/>
        <body name="lower" pos="0 0 -0.3">
          <joint name="locked" axis="0 1 0" range="-1 1"/>
          <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2" mass="0.3"/>
          <site name="lower_front" pos="0.03 0 -0.1"/>
          <site name="tip" pos="0 0 -0.2"/>
        </body>
      </body>
    </body>
  </worldbody>
  <equality><joint name="lock" joint1="locked" polycoef="0.3 0 0 0 0"/></equality>
  <tendon>
    <spatial name="flexor_tendon"><site site="base_front"/><site site="upper_front"/></spatial>
    <spatial name="extensor_tendon"><site site="base_back"/><site site="upper_back"/></spatial>
    <spatial name="locked_tendon"><site site="upper_low"/><site site="lower_front"/></spatial>
    <spatial name="rigid_tendon"><site site="base_a"/><site site="base_b"/></spatial>
  </tendon>
  <actuator>
    <muscle name="flexor" class="muscle" tendon="flexor_tendon" force="50" lengthrange="0.2 0.5"/>
    <muscle name="extensor" class="muscle" tendon="extensor_tendon" force="50" lengthrange="0.2 0.5"/>
    <muscle name="locked" class="muscle" tendon="locked_tendon" force="20" lengthrange="0.05 0.1"/>
    <muscle name="rigid" class="muscle" tendon="rigid_tendon" force="20" lengthrange="0.1498 0.1499"/>
  </actuator>
</mujoco>
"""
ALL_BLOCKS = {"observe_velocity": True, "observe_force": True, "observe_activation": True}


def _stays_inside(env: gym.Env, n_steps: int, seed: int = 0) -> None:
    """check_env (warnings are errors), then every observation of a seeded random rollout."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    space = env.observation_space
    names = [f"{block}[{i}]" for block, size in env.unwrapped.observation_structure.items() for i in range(size)]
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for t in range(n_steps + 1):
        outside = np.flatnonzero(~((obs >= space.low) & (obs <= space.high)))
        assert outside.size == 0, (t, [(names[i], obs[i], space.low[i], space.high[i]) for i in outside[:3]])
        obs, *_ = env.step(rng.uniform(0, 1, env.action_space.shape).astype(np.float32))


@pytest.mark.parametrize("task", ["Babble", "Pose"])
def test_locked_and_out_of_range_muscles_stay_inside_the_space(tmp_path, task):
    path = tmp_path / "myostyle.xml"
    path.write_text(MYO_STYLE_XML)
    env = gym.make(f"musclegym/{task}-v0", body=str(path), **ALL_BLOCKS)
    u = env.unwrapped
    assert u.muscle_names == ["flexor", "extensor", "locked", "rigid"]
    # the case: the locked and rigid muscles sit above their written length ranges, and their
    # length never changes over postures
    lr = u.model.actuator_lengthrange[u._muscle_ids]
    env.reset(seed=0)
    assert np.all(u.muscle_length[2:] > lr[2:, 1] + 1e-4)
    from musclegym.kinematics import length_sweep

    lo, hi = length_sweep(u.model, u._muscle_ids, 50)
    np.testing.assert_allclose(lo[2:], hi[2:], atol=1e-12)
    _stays_inside(env, 200)
    if task == "Pose":
        env = gym.make("musclegym/Pose-v0", body=str(path), observe_error=True)
        _stays_inside(env, 50)


@pytest.mark.thirdparty
@needs_models
@pytest.mark.parametrize("rel, kwargs", [
    ("mujoco_arm26/arm26.xml", {"fix_lengthrange": True}),
    ("myo_finger/myofinger_v0.xml", {}),
    ("myoconverter_leg6dof9musc/leg6dof9musc_cvt3.xml", {"strip_unknown_attributes": True}),
])
@pytest.mark.parametrize("task", ["Babble", "Pose"])
def test_third_party_models_stay_inside_the_space(rel, kwargs, task):
    # leg6dof9musc: random activations drive its knee 0.5 rad past its range (vastus
    # intermedius 1.3 spans shorter than any posture in the ranges): the lower length bound of a
    # spatial tendon is 0. (Episodes later its simulation diverges, and then no bound holds.)
    env = gym.make(f"musclegym/{task}-v0", body=str(SHARED_MODELS / rel), **kwargs, **ALL_BLOCKS)
    _stays_inside(env, 100)
