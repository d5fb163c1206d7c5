"""Reach-v1 (targets the body can hold, the error observed), the reference controllers toward a
target posture, and the success metric the evaluations report."""
from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import musclegym
from grouping.learn.baselines import reference_returns, run_controller
from grouping.learn.controls import control_groups, random_groups_like, singleton_groups, whole_body_group
from grouping.learn.evaluation import evaluate, run_episode
from musclegym.controllers import ComputedMuscleControl, length_tracking_action, target_lengths
from musclegym.kinematics import muscle_lengths_at, sample_postures, scalar_joints, site_chain_dofs


def _episode(env, policy, seed):
    env.reset(seed=seed)
    done, info = False, {}
    while not done:
        _, _, terminated, truncated, info = env.step(policy())
        done = terminated or truncated
    return info


def test_v1_is_registered_for_every_body_and_keeps_v0():
    ids = set(musclegym.registered_ids())
    for prefix in ("Arm", "Musashi", "Kengoro", ""):
        assert f"musclegym/{prefix}Reach-v0" in ids and f"musclegym/{prefix}Reach-v1" in ids
    v0, v1 = gym.make("musclegym/MusashiReach-v0"), gym.make("musclegym/MusashiReach-v1")
    assert v0.unwrapped.frame_skip == 10 and v0.spec.max_episode_steps == 200
    assert "hand_error" not in v0.unwrapped.observation_structure
    assert v1.unwrapped.frame_skip == 25 and v1.spec.max_episode_steps == 50
    assert v1.unwrapped.observation_structure["hand_error"] == 6
    with pytest.raises(ValueError, match=r"MusashiReach-v1 is the 'musashi' body's id.*musclegym/Reach-v1', body='arm'"):
        gym.make("musclegym/MusashiReach-v1", body="arm")


def test_v1_targets_lie_within_the_target_range_of_the_reset_posture():
    env = gym.make("musclegym/MusashiReach-v1").unwrapped
    table = scalar_joints(env.model)
    span = table.hi - table.lo
    centre = env._target_centre[table.qposadr]
    for seed in range(5):
        env.reset(seed=seed)
        q = env.target_qpos[table.qposadr]
        assert np.all(np.abs(q - centre) <= 0.3 * span + 1e-9)
    full = gym.make("musclegym/MusashiReach-v0", target_range=1.0).unwrapped
    spread_v0 = np.std([full.reset(seed=s) and full.target_qpos[table.qposadr] for s in range(20)], axis=0).mean()
    spread_v1 = np.std([env.reset(seed=s) and env.target_qpos[table.qposadr] for s in range(20)], axis=0).mean()
    assert spread_v1 < 0.5 * spread_v0


def test_hand_error_is_hand_minus_target_and_inside_the_space():
    env = gym.make("musclegym/KengoroReach-v1")
    obs, _ = env.reset(seed=3)
    for _ in range(3):
        obs, *_ = env.step(env.action_space.sample())
    u = env.unwrapped
    views, start = {}, 0
    for name, size in u.observation_structure.items():
        views[name] = obs[start:start + size]
        start += size
    np.testing.assert_allclose(views["hand_error"], (u.data.site_xpos[u._hand_ids] - u.target_pos).ravel())
    np.testing.assert_allclose(views["hand_error"], views["hand_pos"] - views["target_pos"])
    assert env.observation_space.contains(obs)


def test_info_has_every_hands_distance_and_run_episode_keeps_its_final_and_closest():
    env = gym.make("musclegym/KengoroReach-v1")
    env.reset(seed=3)
    _, _, _, _, info = env.step(env.action_space.sample())
    u = env.unwrapped
    expected = np.linalg.norm(u.data.site_xpos[u._hand_ids] - u.target_pos, axis=1)
    np.testing.assert_allclose(info["hand_distances"], expected)
    assert len(expected) == 2 and info["distance"] == pytest.approx(expected.mean())
    seen = []
    rng = np.random.default_rng(0)

    def act(obs):
        if seen:  # the distances after the previous step
            seen[-1] = np.linalg.norm(u.data.site_xpos[u._hand_ids] - u.target_pos, axis=1)
        seen.append(None)
        return rng.uniform(size=env.action_space.shape).astype(np.float32)

    episode = run_episode(env, act, seed=5)
    seen[-1] = np.linalg.norm(u.data.site_xpos[u._hand_ids] - u.target_pos, axis=1)
    np.testing.assert_allclose(episode["final_hand_distances"], seen[-1])
    np.testing.assert_allclose(episode["closest_hand_distances"], np.min(seen, axis=0))
    assert episode["final_error"] == pytest.approx(np.mean(seen[-1]))


def test_far_threshold_ends_the_episode():
    env = gym.make("musclegym/ArmReach-v1", far_threshold=1e-6)
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    assert terminated and not truncated and info["distance"] > 1e-6
    env = gym.make("musclegym/ArmReach-v1")  # default: never terminates
    env.reset(seed=0)
    assert not env.step(np.zeros(env.action_space.shape, dtype=np.float32))[2]


def test_precision_term_is_the_mean_per_hand_exponential_and_off_by_default():
    action = np.full(74, 0.1, dtype=np.float32)
    plain, shaped = gym.make("musclegym/MusashiReach-v1"), gym.make("musclegym/MusashiReach-v1", precision_weight=0.5)
    plain.reset(seed=4)
    shaped.reset(seed=4)
    for _ in range(3):
        _, r_plain, *_, info_plain = plain.step(action)
        _, r_shaped, *_, info = shaped.step(action)
    u = shaped.unwrapped
    d = np.linalg.norm(u.data.site_xpos[u._hand_ids] - u.target_pos, axis=1)
    assert len(d) == 2 and d[0] != d[1]  # two hands, different distances: the mean is per hand
    expected = 0.5 * np.mean(np.exp(-d / 0.05))
    assert info["reward_precision"] == pytest.approx(expected, rel=1e-12) and expected > 0
    assert info_plain["reward_precision"] == 0.0  # every registered version: off
    assert r_shaped == pytest.approx(r_plain + expected, rel=1e-12)  # the same physics, one more term
    assert r_shaped == pytest.approx(sum(v for k, v in info.items() if k.startswith("reward_")), rel=1e-12)


def test_a_missing_hand_site_lists_the_most_distal_sites_not_all():
    """musashi has more named sites than are listed: the error names the count and the sites with
    the most joints between them and the world, and stays short."""
    from musclegym.envs.reach import MAX_LISTED_SITES
    from musclegym.model import ModelLoadError, load_model

    with pytest.raises(ModelLoadError, match="no site.s. lefthand; did you mean 'left_hand'") as err:
        gym.make("musclegym/Reach-v1", body="musashi", hand_sites=("lefthand",))
    message = str(err.value)
    model = load_model("musashi")
    named = [model.site(i).name for i in range(model.nsite) if model.site(i).name]
    assert f"it has {len(named)} named sites; the most distal: " in message and len(named) > MAX_LISTED_SITES
    listed = message.split("the most distal: ")[1].split(", ")
    assert len(listed) == MAX_LISTED_SITES and set(listed) <= set(named)

    def joints_above(site):
        body, n = int(model.site(site).bodyid[0]), 0
        while body > 0:
            n, body = n + int(model.body_jntnum[body]), int(model.body_parentid[body])
        return n

    assert min(map(joints_above, listed)) >= max(joints_above(n) for n in named if n not in listed)
    assert "left_hand" in listed and len(message) < 1000


@pytest.mark.parametrize("bad", [dict(target_range=0.0), dict(target_range=1.5), dict(far_threshold=-1.0),
                                 dict(observe_error="yes"), dict(precision_weight=-0.1),
                                 dict(precision_weight=0.5, success_threshold=0.0)])
def test_v1_rejects_bad_arguments(bad):
    with pytest.raises((ValueError, TypeError), match=next(iter(bad))):
        gym.make("musclegym/ArmReach-v1", **bad)


def test_target_lengths_are_the_lengths_at_the_target_posture():
    env = gym.make("musclegym/ArmReach-v1")
    env.reset(seed=1)
    u = env.unwrapped
    expected = muscle_lengths_at(u.model, u.target_qpos[None], u._muscle_ids)[0]
    np.testing.assert_allclose(target_lengths(env), expected)
    u.data.qpos[:] = u.target_qpos
    import mujoco

    mujoco.mj_forward(u.model, u.data)
    np.testing.assert_allclose(u.muscle_length, expected, atol=1e-9)
    np.testing.assert_allclose(length_tracking_action(env, gain=2.0, bias=0.05), 0.05, atol=1e-6)


@pytest.mark.parametrize("env_id,episodes", [("musclegym/ArmReach-v1", 4), ("musclegym/MusashiReach-v1", 2)])
def test_the_model_based_oracle_reaches_and_holds_the_target(env_id, episodes):
    env = gym.make(env_id)
    oracle = ComputedMuscleControl(env)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    for seed in range(100, 100 + episodes):
        info = _episode(env, lambda: oracle(env.unwrapped.target_qpos), seed)
        assert info["success"], (seed, info["distance"])
        assert info["distance"] < 0.5 * _episode(env, lambda: zero, seed)["distance"]


def test_the_oracle_is_a_static_optimisation_of_the_pd_torque():
    """At rest at the target, the activations it picks produce the bias-compensating torque."""
    import mujoco

    env = gym.make("musclegym/ArmReach-v1")
    env.reset(seed=2)
    u = env.unwrapped
    u.data.qpos[:] = u.target_qpos
    u.data.qvel[:] = 0
    mujoco.mj_forward(u.model, u.data)
    a = ComputedMuscleControl(env, regularization=0.0)(u.target_qpos)
    assert a.dtype == np.float32 and np.all((a >= 0) & (a <= 1))
    d = mujoco.MjData(u.model)
    d.qpos[:], d.qvel[:] = u.data.qpos, 0
    d.act[:] = a[u._act_idx] if u._has_act.all() else d.act
    d.ctrl[:] = a
    mujoco.mj_forward(u.model, d)
    need = d.qfrc_bias - d.qfrc_passive  # qacc = 0 at the target with zero velocity
    np.testing.assert_allclose(d.qfrc_actuator, need, atol=1e-3 * max(1.0, np.abs(need).max()))


def test_oracle_rejects_a_negative_gain():
    with pytest.raises(ValueError, match="frequency"):
        ComputedMuscleControl(gym.make("musclegym/ArmReach-v1"), frequency=-1.0)


class _EndSuccessEnv(gym.Env):
    """Episodes of 3 steps; info["success"] is True on every step but the last of odd episodes."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Box(0.0, 1.0, (2,), np.float32)

    def __init__(self):
        self.t = 0
        self.episode = -1

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.episode = int(seed) if seed is not None else self.episode + 1
        self.t = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.t += 1
        last = self.t == 3
        success = not (last and self.episode % 2 == 1)
        # two reward terms that sum to the reward; the first step has no success in episode 15
        success = success and not (self.episode == 15 and self.t == 1)
        info = {"success": success, "reward_bonus": 1.0 if success else 0.0, "reward_step": -0.5, "distance": 0.1 * self.t}
        return np.zeros(1, np.float32), info["reward_bonus"] + info["reward_step"], False, last, info


def test_success_rate_counts_only_each_episodes_last_step():
    result = run_controller(_EndSuccessEnv(), "zero", seeds=[10, 11, 12, 13, 15])
    assert result["success"] == pytest.approx(2 / 5)  # 10 and 12 end in success; 11, 13, 15 do not
    assert result["reached"] == 1.0  # ... but 11, 13 and 15 had it at steps 1-2 and lost it
    assert result["returns"] == [1.5, 0.5, 1.5, 0.5, -0.5]
    # 15 first had success at its step 2, the others at step 1; the terms are episode sums, averaged
    assert result["first_success_step"] == pytest.approx((1 + 1 + 1 + 1 + 2) / 5)
    assert result["reward_terms"] == pytest.approx({"reward_bonus": (3 + 2 + 3 + 2 + 1) / 5, "reward_step": -1.5})
    assert sum(result["reward_terms"].values()) == pytest.approx(result["mean"])
    assert result["final_error"] == pytest.approx(0.3)


def test_an_episode_without_success_has_no_first_success_step():
    episode = run_episode(_EndSuccessEnv(), lambda obs: np.zeros(2, np.float32), seed=0)
    assert episode["first_success_step"] == 1
    never = evaluate(_NeverEnv(), lambda obs: np.zeros(2, np.float32), [0, 1])
    assert never["first_success_step_mean"] is None and never["reached"] == 0.0
    assert never["reward_terms_mean"] == {}  # an env that reports no reward_* terms


class _NeverEnv(_EndSuccessEnv):
    def step(self, action):
        self.t += 1
        return np.zeros(1, np.float32), -1.0, False, self.t == 2, {}


def test_reference_returns_rank_the_controllers_on_reach_v1():
    refs = reference_returns("musclegym/ArmReach-v1", seeds=(100, 101, 102))
    assert set(refs) == {"zero", "random", "proportional", "oracle"}
    assert refs["oracle"]["success"] == 1.0 and refs["zero"]["success"] == 0.0
    assert refs["oracle"]["mean"] > refs["proportional"]["mean"] > refs["zero"]["mean"]
    assert set(reference_returns("musclegym/ArmBabble-v0", seeds=(100,), controllers=("zero", "oracle"))) == {"zero"}


def test_control_groupings():
    groups = {"a": ["m0", "m1", "m2"], "b": ["m3"], "c": ["m4", "m5"]}
    shuffled = random_groups_like(groups, seed=0)
    assert list(shuffled) == ["a", "b", "c"] and [len(v) for v in shuffled.values()] == [3, 1, 2]
    assert sorted(m for v in shuffled.values() for m in v) == [f"m{i}" for i in range(6)]
    assert shuffled == random_groups_like(groups, seed=0)
    assert any(random_groups_like(groups, seed=s) != groups for s in range(3))
    assert singleton_groups(["x", "y"]) == {"x": ["x"], "y": ["y"]}
    assert whole_body_group(["x", "y"]) == {"whole_body": ["x", "y"]} == control_groups("whole", groups, ["x", "y"])
    assert control_groups("none", groups, []) == groups
    with pytest.raises(ValueError, match="partition"):
        random_groups_like({"a": ["m0"], "b": ["m0"]})
    with pytest.raises(ValueError, match="unknown grouping control"):
        control_groups("shuffle", groups, [])


def test_site_chain_dofs_are_the_dofs_whose_jacobian_moves_the_site():
    """site_chain_dofs: exactly the DOFs whose translational Jacobian at the site is non-zero, at a
    generic posture (the legs of a fixed-base humanoid do not move its hands)."""
    env = gym.make("musclegym/MusashiReach-v1")
    model = env.unwrapped.model
    data = mujoco.MjData(model)
    data.qpos[:] = sample_postures(model, 1, np.random.default_rng(0))[0]
    mujoco.mj_forward(model, data)
    for site in ("left_hand", "right_hand"):
        jacp = np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jacp, None, model.site(site).id)
        np.testing.assert_array_equal(site_chain_dofs(model, site), np.flatnonzero(np.abs(jacp).max(axis=0) > 1e-9))
    both = site_chain_dofs(model, ["left_hand", "right_hand"])
    assert 0 < len(both) < model.nv  # the waist is on both chains, the legs on neither
    with pytest.raises(KeyError, match="no site 'nosuch'"):
        site_chain_dofs(model, "nosuch")
