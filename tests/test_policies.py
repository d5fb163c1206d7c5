"""Per-group SB3 policies: structure, parameter counts, PPO/SAC training, determinism, saving."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO, SAC

import musclegym  # noqa: F401
from grouping.learn.policies import (
    GroupedActorCriticPolicy,
    GroupedLinear,
    GroupedSACPolicy,
    count_parameters,
    grouped_policy_kwargs,
)
from musclegym.model import body_groups_path

th.set_num_threads(1)
ARM_TRUTH = body_groups_path("arm")
ENV = "musclegym/ArmReach-v0"  # has shared task observations


def _ppo(seed=0, **kw):
    env = gym.make(ENV)
    return PPO(GroupedActorCriticPolicy, env, policy_kwargs=grouped_policy_kwargs(env, ARM_TRUTH, **kw),
               n_steps=64, batch_size=32, n_epochs=2, seed=seed, device="cpu")


def test_grouped_linear_matches_separate_layers():
    layer = GroupedLinear([3, 5], [4, 2])
    assert count_parameters(layer) == 3 * 4 + 5 * 2 + 4 + 2  # no padding counted
    with th.no_grad():
        layer.bias.normal_()
    x = th.zeros(7, 2, 5)
    x[:, 0, :3] = th.randn(7, 3)
    x[:, 1] = th.randn(7, 5)
    y = layer(x)
    w = layer.padded_weight()
    b = th.zeros(2, 4).masked_scatter(layer.bias_mask[:, 0], layer.bias)
    th.testing.assert_close(y[:, 0, :4], x[:, 0, :3] @ w[0, :3, :4] + b[0])
    th.testing.assert_close(y[:, 1, :2], x[:, 1] @ w[1, :, :2] + b[1, :2])
    assert (y[:, 1, 2:] == 0).all()


def test_action_of_a_group_depends_only_on_its_observation():
    model = _ppo()
    policy = model.policy
    kw = policy._get_constructor_parameters()
    obs = th.as_tensor(model.env.observation_space.sample()[None], dtype=th.float32).requires_grad_(True)
    mean = policy.action_net(policy.mlp_extractor.forward_actor(policy.extract_features(obs)))
    for g, (oix, aix) in enumerate(zip(kw["obs_indices"], kw["action_indices"])):
        grad, = th.autograd.grad(mean[0, aix].sum(), obs, retain_graph=True)
        outside = np.setdiff1d(np.arange(obs.shape[1]), oix)
        assert (grad[0, outside] == 0).all(), f"group {g} reads another group's observation"
        assert grad[0, oix].abs().sum() > 0


def test_parameter_count_below_full_mlp():
    grouped = count_parameters(_ppo().policy)
    full = count_parameters(PPO("MlpPolicy", gym.make(ENV), device="cpu").policy)
    assert grouped < full


def test_ppo_learns_a_few_hundred_steps_and_is_deterministic(tmp_path):
    a = _ppo(seed=1).learn(256)  # build-then-learn: SB3 seeds torch's global RNG at construction
    b = _ppo(seed=1).learn(256)
    obs = a.env.observation_space.sample()
    act_a, _ = a.predict(obs, deterministic=True)
    act_b, _ = b.predict(obs, deterministic=True)
    np.testing.assert_array_equal(act_a, act_b)
    a.save(tmp_path / "ppo")
    loaded = PPO.load(tmp_path / "ppo", device="cpu")
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], act_a)
    assert isinstance(loaded.policy, GroupedActorCriticPolicy)


@pytest.mark.parametrize("critic", ["grouped", "full"])
def test_sac_learns_and_is_deterministic(critic, tmp_path):
    def make(seed):
        env = gym.make(ENV)
        kw = grouped_policy_kwargs(env, ARM_TRUTH, critic=critic, net_arch=[32, 32])
        return SAC(GroupedSACPolicy, env, policy_kwargs=kw, learning_starts=64, batch_size=32, seed=seed, device="cpu")

    a = make(2).learn(200)
    b = make(2).learn(200)
    obs = a.env.observation_space.sample()
    np.testing.assert_array_equal(a.predict(obs, deterministic=True)[0], b.predict(obs, deterministic=True)[0])
    a.save(tmp_path / "sac")
    loaded = SAC.load(tmp_path / "sac", device="cpu")
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], a.predict(obs, deterministic=True)[0])
    assert count_parameters(a.policy.actor) < count_parameters(SAC("MlpPolicy", gym.make(ENV), device="cpu").policy.actor)


def test_bad_kwargs_are_explained():
    env = gym.make(ENV)
    with pytest.raises(ValueError, match="grouped_policy_kwargs"):
        PPO(GroupedActorCriticPolicy, env, device="cpu")
    kw = grouped_policy_kwargs(env, ARM_TRUTH)
    kw["action_indices"] = [ix[:-1] for ix in kw["action_indices"]]
    with pytest.raises(ValueError, match="exactly once"):
        PPO(GroupedActorCriticPolicy, env, policy_kwargs=kw, device="cpu")


def test_no_grad_cache_follows_optimizer_steps():
    layer = GroupedLinear([4, 2], [3, 3])
    x = th.randn(5, 2, 4)
    x[:, 1, 2:] = 0
    with th.no_grad():
        before = layer(x)
    opt = th.optim.SGD(layer.parameters(), lr=0.5)
    layer(x).pow(2).sum().backward()
    opt.step()
    with th.no_grad():
        after = layer(x)
    th.testing.assert_close(after, layer(x).detach())  # cached == freshly built
    assert not th.allclose(before, after)


def test_ppo_full_critic_and_overlap_duplicate():
    env = gym.make("musclegym/ArmPose-v0")
    kw = grouped_policy_kwargs(env, ARM_TRUTH, overlap="duplicate", critic="full", net_arch=dict(pi=[16], vf=[32, 32]))
    model = PPO(GroupedActorCriticPolicy, env, policy_kwargs=kw, n_steps=64, batch_size=32, n_epochs=1, seed=0,
                device="cpu").learn(64)
    assert isinstance(model.policy.value_net, th.nn.Linear)
    # biceps is observed by both the shoulder and the elbow sub-networks, actuated by the shoulder only
    names = env.unwrapped.muscle_names
    b = names.index("biceps")
    obs_sets = [set(ix) for ix in kw["obs_indices"]]
    assert b in obs_sets[0] and b in obs_sets[1]
    assert b in kw["action_indices"][0] and b not in kw["action_indices"][1]


@pytest.mark.parametrize("action_dist", ["beta", "gaussian"])
def test_transfer_grouped_policy_acts_as_the_source(action_dist):
    """A trained policy over a coarse command space, copied into a finer one: the same values, the
    same muscle activations (new commands at their neutral value) and the same log-probability of
    every kept command; a policy of other widths, or a command moved to another group, is refused."""
    from grouping.learn.commands import GroupCommandAction, command_correspondence
    from grouping.learn.distributions import log_prob_per_action
    from grouping.learn.policies import transfer_grouped_policy

    env = gym.make("musclegym/ArmReach-v1")
    coarse = GroupCommandAction(env, body_groups_path("arm"), variance=0.5, babbling_samples=3000)
    fine = GroupCommandAction(env, body_groups_path("arm"), variance=1.0, babbling_samples=3000)
    mapping = command_correspondence(coarse, fine)

    def policy(wrapper, **kw):
        kwargs = wrapper.policy_kwargs(action_dist=action_dist, **kw)
        return GroupedActorCriticPolicy(env.observation_space, wrapper.action_space, lambda _: 1e-3, **kwargs)

    th.manual_seed(0)
    source, target = policy(coarse), policy(fine)
    with th.no_grad():  # a "trained" source: every parameter away from its initial value
        for p in source.parameters():
            p.add_(0.3 * th.randn_like(p))
    new_means = fine.neutral_command if action_dist == "gaussian" else None  # a Beta starts there already
    assert transfer_grouped_policy(source, target, mapping, new_means) == {"kept": coarse.n_commands,
                                                                "new": fine.n_commands - coarse.n_commands}
    obs = th.as_tensor(np.random.default_rng(1).normal(size=(6, env.observation_space.shape[0])), dtype=th.float32)
    with th.no_grad():
        th.testing.assert_close(target.predict_values(obs), source.predict_values(obs))
        d_s, d_t = source.get_distribution(obs), target.get_distribution(obs)
        c_s, c_t = d_s.mode().numpy(), d_t.mode().numpy()
        kept = mapping >= 0
        np.testing.assert_allclose(c_t[:, kept], c_s[:, mapping[kept]], atol=1e-6)
        np.testing.assert_allclose(c_t[:, ~kept], 0.5, atol=1e-6)  # the added directions: neutral
        for a, b in zip(c_s, c_t):
            np.testing.assert_allclose(fine.activations(b), coarse.activations(a), atol=1e-5)
        # the log-probability of the kept commands is the source's (per action, summed)
        sample = th.as_tensor(np.clip(c_t + 0.01, 0.0, 1.0), dtype=th.float32)
        lp_t = log_prob_per_action(d_t, sample)[:, th.as_tensor(np.flatnonzero(kept))]
        lp_s = log_prob_per_action(d_s, _reorder(sample, mapping, coarse.n_commands))
        th.testing.assert_close(lp_t, lp_s[:, th.as_tensor(mapping[kept])], rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match="hidden widths"):
        transfer_grouped_policy(source, policy(fine, net_arch=[8]), mapping)
    if action_dist == "beta":
        with pytest.raises(ValueError, match="new_means is for Gaussian heads"):
            transfer_grouped_policy(source, policy(fine), mapping, fine.neutral_command)
    moved = mapping.copy()
    a, b = fine.command_indices["shoulder"][0], fine.command_indices["elbow"][0]
    moved[a], moved[b] = mapping[b], mapping[a]
    with pytest.raises(ValueError, match="continues source action"):
        transfer_grouped_policy(source, policy(fine), moved)


def _reorder(target_actions: th.Tensor, mapping: np.ndarray, n_source: int) -> th.Tensor:
    """Source-ordered actions from target-ordered ones (kept commands; the rest at 0.5)."""
    out = th.full((target_actions.shape[0], n_source), 0.5)
    kept = np.flatnonzero(mapping >= 0)
    out[:, th.as_tensor(mapping[kept])] = target_actions[:, th.as_tensor(kept)]
    return out
