"""The PettingZoo multi-agent view of a musclegym env."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import musclegym  # noqa: F401
from grouping.learn.multiagent import GroupedMuscleParallelEnv
from musclegym.model import body_groups_path

ARM_TRUTH = body_groups_path("arm")


@pytest.mark.parametrize("env_id", ["musclegym/ArmPose-v0", "musclegym/ArmReach-v0"])
def test_parallel_api(env_id):
    parallel_api_test(GroupedMuscleParallelEnv(env_id, ARM_TRUTH), num_cycles=150)


def test_pose_rewards_sum_to_env_reward_and_actions_scatter():
    ma = GroupedMuscleParallelEnv("musclegym/ArmPose-v0", ARM_TRUTH)
    ref = gym.make("musclegym/ArmPose-v0")
    obs, _ = ma.reset(seed=5)
    flat, _ = ref.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(10):
        actions = {g: rng.uniform(0, 1, ma.action_space(g).shape).astype(np.float32) for g in ma.agents}
        vec = np.empty(ref.action_space.shape, np.float32)
        for g, a in actions.items():
            vec[ma.layout.action_indices[g]] = a
        obs, rewards, term, trunc, infos = ma.step(actions)
        flat, r, *_ = ref.step(vec)
        assert sum(rewards.values()) == pytest.approx(r, abs=1e-12)
        for g in ma.agents:
            np.testing.assert_array_equal(obs[g], flat[ma.layout.agent_obs_indices(g)])
            assert ma.observation_space(g).contains(obs[g])
        np.testing.assert_array_equal(ma.state(), flat)
    # a group's reward is its own muscles' terms, not an equal split
    shoulder = ma.layout.action_indices["shoulder"]
    assert rewards["shoulder"] == pytest.approx(infos["shoulder"]["muscle_reward"][shoulder].sum())


def test_reach_shares_the_reward_and_episode_ends_together():
    ma = GroupedMuscleParallelEnv("musclegym/ArmReach-v0", ARM_TRUTH, max_episode_steps=4)
    ma.reset(seed=0)
    for t in range(4):
        _, rewards, term, trunc, _ = ma.step({g: ma.action_space(g).sample() for g in ma.agents})
        assert len(set(rewards.values())) == 1
    assert all(trunc.values()) and ma.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        ma.step({})
    with pytest.raises(KeyError, match="muscle_reward"):
        bad = GroupedMuscleParallelEnv("musclegym/ArmReach-v0", ARM_TRUTH, reward="muscle")
        bad.reset(seed=0)
        bad.step({g: bad.action_space(g).sample() for g in bad.agents})


def test_unmoved_agent_and_primary_partition():
    """A hand-made result with unmoved muscles and overlapping groups: agents = primary groups + 'unmoved'."""
    names = list(gym.make("musclegym/ArmPose-v0").unwrapped.muscle_names)
    unmoved, rest = names[:2], names[2:]
    primary = [rest[0::2], rest[1::2]]
    result = {"muscles": names, "unmoved": unmoved,
              "trials": [{"groups": [primary[0] + [primary[1][0]], primary[1]], "primary": primary}]}
    ma = GroupedMuscleParallelEnv("musclegym/ArmPose-v0", result)
    assert ma.possible_agents == ["group0", "group1", "unmoved"]
    assert [names[i] for i in ma.layout.action_indices["unmoved"]] == unmoved
    parallel_api_test(ma, num_cycles=20)
    ref = gym.make("musclegym/ArmPose-v0")
    ma.reset(seed=2)
    ref.reset(seed=2)
    rng = np.random.default_rng(1)
    actions = {g: rng.uniform(0, 1, ma.action_space(g).shape).astype(np.float32) for g in ma.agents}
    vec = np.empty(ref.action_space.shape, np.float32)
    for g, a in actions.items():
        vec[ma.layout.action_indices[g]] = a
    _, rewards, *_ = ma.step(actions)
    _, r, *_ = ref.step(vec)
    assert sum(rewards.values()) == pytest.approx(r, abs=1e-12)
    # a plain mapping is a partition: a muscle in two agents is an error naming it
    with pytest.raises(ValueError, match=f"{primary[1][0]}.*more than one group"):
        GroupedMuscleParallelEnv("musclegym/ArmPose-v0", {"a": primary[0] + [primary[1][0]], "b": primary[1], "u": unmoved})
