"""Per-group policies on Ray RLlib (the optional ``ray`` extra), in local mode on the CPU."""
from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from grouping.learn.rllib import _grouped_parallel_env, own_policy
from musclegym.model import body_groups_path

ARM_TRUTH = str(body_groups_path("arm"))
ROOT = Path(__file__).resolve().parents[1]
HAVE_RAY = importlib.util.find_spec("ray") is not None and importlib.util.find_spec("ray.rllib") is not None
needs_ray = pytest.mark.skipif(not HAVE_RAY, reason="Ray RLlib is not installed (pip install 'musclegym[ray]')")
pytestmark = pytest.mark.xdist_group("ray")  # one local Ray at a time under pytest-xdist


def test_env_config_is_checked_and_agents_map_to_their_own_policy():
    with pytest.raises(ValueError, match="unknown key.*'grouping'"):
        _grouped_parallel_env({"env_id": "musclegym/ArmPose-v0", "grouping": ARM_TRUTH})
    with pytest.raises(ValueError, match="needs 'env_id'"):
        _grouped_parallel_env({"groups": ARM_TRUTH})
    env = _grouped_parallel_env({"env_id": "musclegym/ArmPose-v0", "groups": ARM_TRUTH})
    assert [own_policy(a) for a in env.possible_agents] == ["shoulder", "elbow", "wrist"]


@pytest.fixture
def local_ray():
    ray = pytest.importorskip("ray", reason="Ray RLlib is not installed (pip install 'musclegym[ray]')")
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@needs_ray
def test_per_group_ppo_trains_in_local_mode(local_ray):
    import torch

    from grouping.learn.rllib import evaluate_grouped, grouped_ppo_config, module_parameter_counts

    torch.set_num_threads(1)
    config = grouped_ppo_config("musclegym/ArmPose-v0", ARM_TRUTH, train_batch_size=200, minibatch_size=50,
                                num_epochs=2, hidden=(8,), seed=0)
    assert config.enable_rl_module_and_learner  # the new API stack
    algo = config.build_algo()
    try:
        groups = ["shoulder", "elbow", "wrist"]
        assert set(algo.config.policies) == set(groups)  # one policy per group in the policy map
        env = _grouped_parallel_env({"env_id": "musclegym/ArmPose-v0", "groups": ARM_TRUTH})
        before = {}
        for g in groups:
            module = algo.get_module(g)
            assert module.observation_space.shape == env.observation_space(g).shape
            assert module.action_space.shape == env.action_space(g).shape
            before[g] = [p.detach().clone() for p in module.parameters()]
        steps = 0
        while steps < 400:
            result = algo.train()
            steps = int(result["num_env_steps_sampled_lifetime"])
        runners = result["env_runners"]
        # per-group rewards: each module has its own returns, and they add up to the env return
        per_module = runners["module_episode_returns_mean"]
        assert set(per_module) == set(groups)
        assert len({round(float(v), 6) for v in per_module.values()}) == 3  # not one shared reward
        assert sum(float(v) for v in per_module.values()) == pytest.approx(float(runners["episode_return_mean"]), rel=1e-6)
        # every group's own learner updated its own network
        learners = result["learners"]
        for g in groups:
            assert g in learners and np.isfinite(float(learners[g]["policy_loss"]))
            after = list(algo.get_module(g).parameters())
            assert any(not torch.equal(a, b) for a, b in zip(after, before[g])), g
        counts = module_parameter_counts(algo)
        assert set(counts) == set(groups) and all(0 < c["actor_parameters"] < c["parameters"] for c in counts.values())
        returns = evaluate_grouped(algo, "musclegym/ArmPose-v0", ARM_TRUTH, 2, 10_000)
        assert returns.shape == (2,) and np.isfinite(returns).all() and (returns < 0).all()
        again = evaluate_grouped(algo, "musclegym/ArmPose-v0", ARM_TRUTH, 2, 10_000)
        np.testing.assert_array_equal(returns, again)  # deterministic actions, fixed seeds, frozen statistics
    finally:
        algo.stop()


@needs_ray
def test_env_factory_is_the_grouped_view_with_fixed_reset_seeds():
    from grouping.learn.multiagent import GroupedMuscleParallelEnv
    from grouping.learn.rllib import make_grouped_env

    env = make_grouped_env({"env_id": "musclegym/ArmPose-v0", "groups": ARM_TRUTH, "reset_seeds": [5, 6]})
    ref = GroupedMuscleParallelEnv("musclegym/ArmPose-v0", ARM_TRUTH)
    for expected_seed in (5, 6, 5):
        obs, _ = env.reset(seed=123)  # the list wins over RLlib's seed
        want, _ = ref.reset(seed=expected_seed)
        for g in ref.possible_agents:
            np.testing.assert_array_equal(obs[g], want[g])
    actions = {g: env.action_space[g].sample() for g in ref.possible_agents}
    _, rewards, term, trunc, _ = env.step(actions)
    _, want_rewards, *_ = ref.step(actions)
    assert rewards == want_rewards and term["__all__"] is False and trunc["__all__"] is False


@needs_ray
def test_bad_grouping_fails_before_ray_starts_work():
    from grouping.learn.rllib import grouped_ppo_config

    with pytest.raises(ValueError, match="'not_a_muscle'"):
        grouped_ppo_config("musclegym/ArmPose-v0", {"a": ["not_a_muscle"]})


@needs_ray
def test_observation_statistics_merge_across_groups_of_different_sizes():
    """Merging env runners' statistics (what a cluster run does) with agents of different observation sizes."""
    import gymnasium as gym

    from grouping.learn.rllib import _mean_std_filter

    env = _grouped_parallel_env({"env_id": "musclegym/ArmPose-v0", "groups": ARM_TRUTH})
    space = gym.spaces.Dict({g: env.observation_space(g) for g in env.possible_agents})
    assert len({s.shape for s in space.values()}) > 1  # the groups differ in size
    runners = []
    rng = np.random.default_rng(0)
    for k in range(2):
        f = _mean_std_filter()
        f.input_observation_space = space
        f._init_new_filters()
        for _ in range(10 + 10 * k):
            for g, sp in space.items():
                f._filters[g](rng.normal(k, 1.0, sp.shape), update=True)
        runners.append(f)
    merged = _mean_std_filter()
    merged.input_observation_space = space
    state = merged.merge_states([r.get_state() for r in runners])
    for g in space:
        assert merged._filters[g].running_stats.n == 30
        assert np.asarray(state[g]["shape"]).tolist() == list(space[g].shape)
