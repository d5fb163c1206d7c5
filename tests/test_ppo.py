"""Grouped PPO (per-group credit assignment), activation distributions, reference controllers."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

import musclegym  # noqa: F401
from grouping import GroupedObservation
from grouping.learn.baselines import choose_rest_activation, reference_returns
from grouping.learn.distributions import BetaDistribution, SigmoidGaussianDistribution, rest_dist_kwargs
from grouping.learn.policies import ActivationActorCriticPolicy, GroupedActorCriticPolicy, grouped_policy_kwargs
from grouping.learn.ppo import GroupedPPO, GroupedRolloutBuffer, GroupedRolloutSamples, grouped_gae
from musclegym.model import body_groups_path

th.set_num_threads(1)
ARM = body_groups_path("arm")
POSE = "musclegym/ArmPose-v0"


def _venv(env_id=POSE, n_envs=2, **env_kwargs):
    return make_vec_env(env_id, n_envs=n_envs, seed=0, env_kwargs=env_kwargs)


def _model(advantage, env_id=POSE, dist="beta", seed=0, policy_kwargs=None, **kw):
    venv = _venv(env_id)
    pk = policy_kwargs or grouped_policy_kwargs(venv, ARM, action_dist=dist)
    return GroupedPPO(GroupedActorCriticPolicy, venv, policy_kwargs=pk, advantage=advantage, n_steps=16,
                      batch_size=32, n_epochs=1, seed=seed, device="cpu", **kw)


@pytest.mark.parametrize("dist", [BetaDistribution(5), SigmoidGaussianDistribution(5)])
def test_distribution_stays_in_bounds_and_log_prob_is_finite_at_the_bounds(dist):
    th.manual_seed(0)
    params = th.randn(4000, dist.n_params) * 3  # far from the initial distribution too
    if isinstance(dist, BetaDistribution):
        dist.proba_distribution(params)
    else:
        dist.proba_distribution(params, th.full((5,), 0.5))
    a = dist.sample()
    assert a.shape == (4000, 5) and (a >= 0).all() and (a <= 1).all()
    m = dist.mode()
    assert (m >= 0).all() and (m <= 1).all()
    bounds = th.cat([th.zeros(2000, 5), th.ones(2000, 5)])
    lp = dist.log_prob(bounds)
    assert th.isfinite(lp).all()
    assert th.isfinite(dist.log_prob(a)).all()
    # it is a density: the per-action log-probability matches torch's on interior points
    if isinstance(dist, BetaDistribution):
        x = th.full((4000, 5), 0.3)
        th.testing.assert_close(dist.log_prob_per_action(x), dist.distribution.log_prob(x))


def test_beta_closed_form_matches_torch_in_value_and_gradient():
    # log-probability and entropy are computed in closed form (one log B(α, β) shared by both);
    # they must be torch's Beta to float32 precision, gradients included, over a wide range of α, β
    th.manual_seed(1)
    params = (th.randn(500, 8) * 4).requires_grad_(True)
    x = th.rand(500, 4).clamp(1e-3, 1 - 1e-3)
    ours = BetaDistribution(4).proba_distribution(params)
    theirs = th.distributions.Beta(ours.alpha, ours.beta)
    th.testing.assert_close(ours.log_prob_per_action(x), theirs.log_prob(x), rtol=1e-5, atol=1e-4)
    th.testing.assert_close(ours.entropy(), theirs.entropy().sum(-1), rtol=1e-5, atol=1e-4)
    g_ours = th.autograd.grad((ours.log_prob(x) + ours.entropy()).sum(), params, retain_graph=True)[0]
    g_theirs = th.autograd.grad((theirs.log_prob(x).sum(-1) + theirs.entropy().sum(-1)).sum(), params)[0]
    th.testing.assert_close(g_ours, g_theirs, rtol=1e-4, atol=1e-4)
    # PPO's loss at ent_coef = 0 (the entropy times zero: its trigamma is skipped), and the entropy
    # alone: each gradient is torch's
    for w_logp, w_ent in ((1.0, 0.0), (0.0, 1.0), (1.0, -0.3)):
        d = BetaDistribution(4).proba_distribution(params)
        ref = th.distributions.Beta(d.alpha, d.beta)
        g_ours = th.autograd.grad((w_logp * d.log_prob(x) + w_ent * d.entropy()).sum(), params, retain_graph=True)[0]
        g_theirs = th.autograd.grad((w_logp * ref.log_prob(x).sum(-1) + w_ent * ref.entropy().sum(-1)).sum(),
                                    params)[0]
        th.testing.assert_close(g_ours, g_theirs, rtol=1e-4, atol=1e-4)
    # a new minibatch gets its own log B(α, β), not the last one's
    other = ours.proba_distribution(th.zeros(3, 8))
    th.testing.assert_close(other.log_prob_per_action(th.full((3, 4), 0.05)),
                            th.distributions.Beta(th.full((3, 4), 1.5), th.full((3, 4), 10.0)).log_prob(
                                th.full((3, 4), 0.05)))


def test_beta_log_prob_without_gradient_is_the_same_to_the_bit(monkeypatch):
    # a rollout step (no gradient) skips the digammas: the same log-probability, bit for bit, as
    # with autograd on, and no digamma is computed for it
    th.manual_seed(2)
    params = th.randn(64, 10) * 3
    x = th.rand(64, 5)
    with_grad = BetaDistribution(5).proba_distribution(params.clone().requires_grad_(True)).log_prob(x)
    calls = []
    digamma = th.digamma
    monkeypatch.setattr(th, "digamma", lambda t: calls.append(1) or digamma(t))
    with th.no_grad():
        d = BetaDistribution(5).proba_distribution(params)
        without = d.log_prob(x)
        assert not calls
        assert th.equal(without, with_grad.detach())
        d.entropy()  # the entropy still gets its digammas
        assert len(calls) == 3


def test_beta_initial_distribution_and_bad_arguments():
    d = BetaDistribution(3).proba_distribution(th.zeros(1, 6))
    th.testing.assert_close(d.alpha, th.full((1, 3), 1.5))
    th.testing.assert_close(d.beta, th.full((1, 3), 10.0))
    with pytest.raises(ValueError, match="alpha0 and beta0 must be > 1"):
        BetaDistribution(3, alpha0=0.5)
    with pytest.raises(ValueError, match="a0 must be in"):
        SigmoidGaussianDistribution(3, a0=1.0)
    with pytest.raises(ValueError, match="action_dist must be one of"):
        GroupedActorCriticPolicy(spaces.Box(-1, 1, (3,)), spaces.Box(0, 1, (3,)), lambda _: 1e-3,
                                 obs_indices=[[0, 1, 2]], action_indices=[[0, 1, 2]], action_dist="uniform")


def _grad_from_rewards(model: GroupedPPO, per_group: bool) -> np.ndarray:
    """|d(group g's policy loss) / d(group h's rewards)| summed over steps: a (G, G) matrix."""
    model.learn(32)  # fills the rollout buffer with a real rollout
    buf = model.rollout_buffer
    rewards = th.as_tensor(buf.group_rewards).requires_grad_(True)
    values = th.as_tensor(buf.group_values)
    starts = th.as_tensor(buf.episode_starts)
    last_v, last_d = th.zeros(buf.n_envs, buf.n_groups), th.zeros(buf.n_envs)
    if per_group:
        adv, ret = grouped_gae(rewards, values, starts, last_v, last_d, 0.9, 0.9)
        shared_adv = shared_ret = th.zeros(adv.shape[:2])
    else:
        a, r = grouped_gae(rewards.sum(-1, keepdim=True), values.sum(-1, keepdim=True), starts,
                           last_v.sum(-1, keepdim=True), last_d, 0.9, 0.9)
        shared_adv, shared_ret = a[..., 0], r[..., 0]
        adv, ret = th.zeros_like(rewards), th.zeros_like(rewards)

    def flat(x):
        return x.transpose(0, 1).reshape(-1, *x.shape[2:])

    batch = GroupedRolloutSamples(
        observations=th.as_tensor(buf.swap_and_flatten(buf.observations)),
        actions=th.as_tensor(buf.swap_and_flatten(buf.actions)),
        old_values=th.as_tensor(buf.swap_and_flatten(buf.values)).flatten(),
        old_group_values=th.as_tensor(buf.swap_and_flatten(buf.group_values)),
        old_group_log_prob=th.as_tensor(buf.swap_and_flatten(buf.group_log_probs)),
        advantages=flat(shared_adv), returns=flat(shared_ret),
        group_advantages=flat(adv), group_returns=flat(ret),
    )
    # perturb the policy so that ratios differ from 1 (the clipped surrogate is then not flat)
    with th.no_grad():
        for p in model.policy.parameters():
            p.add_(0.05 * th.randn_like(p))
    losses, _, _, _ = model.batch_losses(batch, clip_range=0.2, per_group=per_group)
    G = buf.n_groups
    out = np.zeros((G, G))
    for g in range(G):
        grad, = th.autograd.grad(losses[g], rewards, retain_graph=True)
        out[g] = grad.abs().sum(dim=(0, 1)).numpy()
    return out


def test_per_group_policy_loss_has_no_gradient_from_other_groups_rewards():
    th.manual_seed(0)
    per_group = _grad_from_rewards(_model("per_group"), per_group=True)
    off = per_group[~np.eye(len(per_group), dtype=bool)]
    assert (off == 0).all(), per_group
    assert (np.diag(per_group) > 0).all(), per_group
    th.manual_seed(0)
    shared = _grad_from_rewards(_model("shared"), per_group=False)
    assert (shared[~np.eye(len(shared), dtype=bool)] > 0).all(), shared


def test_grouped_gae_matches_sb3_per_column():
    venv = _venv(n_envs=2)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu")
    _, callback = model._setup_learn(32)
    model.collect_rollouts(model.env, callback, model.rollout_buffer, 16)  # no update: the buffer keeps (T, E)
    buf = model.rollout_buffer
    rewards, values = buf.rewards.copy(), buf.values.copy()
    last_values = th.zeros(2, 1)
    dones = np.zeros(2)
    buf.compute_returns_and_advantage(last_values=last_values, dones=dones)
    adv, ret = grouped_gae(th.as_tensor(rewards)[..., None], th.as_tensor(values)[..., None],
                           th.as_tensor(buf.episode_starts), last_values, th.as_tensor(dones), buf.gamma,
                           buf.gae_lambda)
    np.testing.assert_allclose(adv[..., 0].numpy(), buf.advantages, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(ret[..., 0].numpy(), buf.returns, rtol=1e-5, atol=1e-6)


def test_group_rewards_sum_to_the_reward_and_save_load(tmp_path):
    model = _model("per_group").learn(32)
    buf = model.rollout_buffer
    # the last step of each env has no truncation bootstrap (episodes are 100 steps long)
    np.testing.assert_allclose(buf.group_rewards.sum(-1), buf.rewards, rtol=1e-5, atol=1e-7)
    assert model.advantage_used == "per_group"
    obs = model.env.observation_space.sample()
    model.save(tmp_path / "gppo")
    loaded = GroupedPPO.load(tmp_path / "gppo", device="cpu")
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    assert loaded.advantage == "per_group"


def test_split_advantage_shares_the_global_reward_and_isolates_each_groups_gradient(caplog):
    """advantage='split' on Reach (one reward): r_g = r / G, no fallback, and group g's policy
    loss depends on no other group's reward share (the per-group GAE, as per_group)."""
    model = _model("split", env_id="musclegym/ArmReach-v0")
    with caplog.at_level("WARNING"):
        model.learn(32)
    assert model.advantage_used == "split" and "falling back" not in caplog.text
    buf = model.rollout_buffer
    G = buf.n_groups
    np.testing.assert_allclose(buf.group_rewards, np.repeat(buf.rewards[..., None] / G, G, axis=-1), rtol=1e-6)
    th.manual_seed(0)
    grads = _grad_from_rewards(_model("split"), per_group=True)
    assert (grads[~np.eye(G, dtype=bool)] == 0).all() and (np.diag(grads) > 0).all(), grads
    with pytest.raises(ValueError, match="split.*critic='grouped'"):
        _model("split", policy_kwargs={**grouped_policy_kwargs(_venv(POSE), ARM), "critic": "full"})


def test_shared_advantage_trains_a_dense_critic():
    # a grouped actor with SB3's dense critic (critic="full"): the shared advantage's value is
    # the dense critic's own (its G equal shares sum to it), and the update trains that critic
    venv = _venv()
    model = GroupedPPO(GroupedActorCriticPolicy, venv, advantage="shared", n_steps=16, batch_size=32, n_epochs=1,
                       seed=0, device="cpu",
                       policy_kwargs=grouped_policy_kwargs(venv, ARM, critic="full", net_arch=dict(pi=[8], vf=[32, 32])))
    p = model.policy
    obs = th.as_tensor(venv.reset(), dtype=th.float32)
    latent_vf = p.mlp_extractor.forward_critic(p.extract_features(obs))
    values, group_values = p.values_by_group(latent_vf)
    th.testing.assert_close(values, p.predict_values(obs)[:, 0])
    th.testing.assert_close(group_values.sum(dim=1), values)
    assert group_values.shape == (obs.shape[0], p.n_groups)
    before = [w.detach().clone() for w in p.mlp_extractor.value_net.parameters()]
    model.learn(32)
    assert any(not th.equal(b, w) for b, w in zip(before, p.mlp_extractor.value_net.parameters()))


def test_reach_falls_back_to_the_shared_advantage(caplog):
    model = _model("per_group", env_id="musclegym/ArmReach-v0")
    with caplog.at_level("WARNING"):
        model.learn(32)
    assert model.advantage_used == "shared"
    assert "falling back to the shared advantage" in caplog.text


def test_per_group_needs_a_grouped_critic_and_a_grouped_policy():
    venv = _venv()
    with pytest.raises(ValueError, match="critic='grouped'"):
        GroupedPPO(GroupedActorCriticPolicy, venv, policy_kwargs=grouped_policy_kwargs(venv, ARM, critic="full"),
                   device="cpu")
    with pytest.raises(TypeError, match="GroupedActorCriticPolicy"):
        GroupedPPO("MlpPolicy", venv, device="cpu")
    with pytest.raises(ValueError, match="grouped_policy_kwargs"):
        GroupedPPO(GroupedActorCriticPolicy, venv, device="cpu")
    with pytest.raises(TypeError, match="must subclass GroupedRolloutBuffer"):
        GroupedPPO(GroupedActorCriticPolicy, venv, policy_kwargs=grouped_policy_kwargs(venv, ARM),
                   rollout_buffer_class=RolloutBuffer, device="cpu")


class _SizedBuffer(GroupedRolloutBuffer):
    pass


def test_rollout_buffer_comes_from_sb3s_hook_and_survives_save_load(tmp_path):
    venv = _venv()
    pk = grouped_policy_kwargs(venv, ARM)
    model = GroupedPPO(GroupedActorCriticPolicy, venv, policy_kwargs=pk, rollout_buffer_class=_SizedBuffer,
                       n_steps=16, batch_size=32, device="cpu")
    # SB3's _setup_model built it (one buffer, of the class asked for), sized by the policy's groups
    assert type(model.rollout_buffer) is _SizedBuffer
    assert model.rollout_buffer.n_groups == model.policy.n_groups == 3
    assert model.rollout_buffer_kwargs == {"n_groups": 3}
    assert type(_model("shared").rollout_buffer) is GroupedRolloutBuffer
    model.learn(32)
    model.save(tmp_path / "m")
    loaded = GroupedPPO.load(tmp_path / "m", env=_venv(), device="cpu")
    assert type(loaded.rollout_buffer) is _SizedBuffer and loaded.rollout_buffer.group_rewards.shape == (16, 2, 3)
    loaded.learn(32)


# ------------------------------------------------------------------ one group = SB3's PPO
def _params(model) -> dict[str, np.ndarray]:
    return {k: v.detach().cpu().numpy().copy() for k, v in model.policy.state_dict().items()}


def _one_group_models(advantage: str, clip_range_vf: float | None, dist: str) -> tuple[dict, dict]:
    """GroupedPPO and SB3's PPO, one group of every muscle, same seed, after one update each."""
    out = []
    for algo in (GroupedPPO, PPO):
        # 10-step episodes: each 16-step rollout holds a time-limit truncation per env
        venv = _venv(n_envs=2, max_episode_steps=10)
        muscles = venv.get_attr("muscle_names", indices=[0])[0]
        pk = grouped_policy_kwargs(venv, {"all": list(muscles)}, action_dist=dist)
        extra = dict(advantage=advantage) if algo is GroupedPPO else {}
        model = algo(GroupedActorCriticPolicy, venv, policy_kwargs=pk, n_steps=16, batch_size=8, n_epochs=3,
                     clip_range_vf=clip_range_vf, seed=0, device="cpu", **extra)
        model.learn(32)
        assert model._n_updates == 3
        out.append(_params(model))
    return out[0], out[1]


@pytest.mark.parametrize("advantage,dist", [("shared", "gaussian"), ("per_group", "gaussian"), ("shared", "beta")])
def test_one_group_is_sb3_ppo(advantage, dist):
    """One group over every muscle: GroupedPPO is SB3's PPO with the same policy (same rollout,
    truncation bootstraps, minibatches, losses — value clipping included —, gradients); only float
    rounding differs (the group log-probability is an index_add over the muscles, SB3's a sum)."""
    results = {}
    for clip_range_vf in (None, 0.01):
        grouped, sb3 = _one_group_models(advantage, clip_range_vf, dist)
        assert grouped.keys() == sb3.keys()
        for name in sb3:
            np.testing.assert_allclose(grouped[name], sb3[name], rtol=1e-4, atol=1e-6, err_msg=name)
        results[clip_range_vf] = grouped
    # the clip is not a no-op here, so the equality above checks that it is applied as SB3 applies it
    value_head = [k for k in results[None] if k.startswith("value_net")]
    assert value_head and any(not np.allclose(results[None][k], results[0.01][k], atol=1e-6) for k in value_head)


# ------------------------------------------------------------------ truncation bootstrap
class _Clock(gym.Env):
    """Two 'muscles' and a clock: observation ``(t/4, 1, 0.5)``, never terminates. Under
    ``TimeLimit(4)`` the terminal observation (t = 4) is one no reset or step ever returns."""

    observation_space = spaces.Box(-10.0, 10.0, (3,), np.float32)
    action_space = spaces.Box(0.0, 1.0, (2,), np.float32)
    MUSCLE_REWARD = np.array([1.0, 0.25])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {}

    def _obs(self):
        return np.array([self.t / 4, 1.0, 0.5], np.float32)

    def step(self, action):
        self.t += 1
        return self._obs(), float(self.MUSCLE_REWARD.sum()), False, False, {"muscle_reward": self.MUSCLE_REWARD}


CLOCK_KW = dict(obs_indices=[[0, 1], [0, 2]], action_indices=[[0], [1]], group_names=["a", "b"])


def _clock_rollout(algo, **kw):
    venv = make_vec_env(lambda: TimeLimit(_Clock(), max_episode_steps=4), n_envs=1, seed=0)
    model = algo(GroupedActorCriticPolicy, venv, policy_kwargs=CLOCK_KW, n_steps=10, batch_size=10, n_epochs=1,
                 gamma=0.9, gae_lambda=0.8, seed=0, device="cpu", **kw)
    _, callback = model._setup_learn(10)
    model.collect_rollouts(model.env, callback, model.rollout_buffer, 10)
    return model, model.rollout_buffer


@pytest.mark.parametrize("advantage", ["per_group", "shared"])
def test_truncated_step_bootstraps_with_the_terminal_observations_value(advantage):
    model, buf = _clock_rollout(GroupedPPO, advantage=advantage)
    np.testing.assert_array_equal(buf.episode_starts[:, 0], [1, 0, 0, 0, 1, 0, 0, 0, 1, 0])
    terminal = th.tensor([[1.0, 1.0, 0.5]])  # t = 4: the observation TimeLimit cut off
    reset = th.tensor([[0.0, 1.0, 0.5]])
    with th.no_grad():
        gv_term = model.policy.predict_group_values(terminal)[0].numpy()
        gv_reset = model.policy.predict_group_values(reset)[0].numpy()
    assert not np.allclose(gv_term, gv_reset, atol=1e-3)  # a bootstrap from the reset obs would show
    g, r = 0.9, _Clock.MUSCLE_REWARD
    for t in (3, 7):  # the truncated steps: the next step starts a new episode, GAE stops there
        if advantage == "per_group":  # (shared spreads the total reward evenly; only its sum is used)
            np.testing.assert_allclose(buf.group_rewards[t, 0], r + g * gv_term, rtol=1e-5)
        np.testing.assert_allclose(buf.rewards[t, 0], r.sum() + g * gv_term.sum(), rtol=1e-5)
        np.testing.assert_allclose(buf.advantages[t, 0], r.sum() + g * gv_term.sum() - buf.values[t, 0],
                                   rtol=1e-5, atol=1e-6)
        if advantage == "per_group":
            np.testing.assert_allclose(buf.group_advantages[t, 0], r + g * gv_term - buf.group_values[t, 0],
                                       rtol=1e-5, atol=1e-6)
    if advantage == "per_group":  # a step before it: one GAE step on, into the truncated step's advantage
        delta = r + g * buf.group_values[3, 0] - buf.group_values[2, 0]
        np.testing.assert_allclose(buf.group_advantages[2, 0], delta + g * 0.8 * buf.group_advantages[3, 0],
                                   rtol=1e-5, atol=1e-6)
    # the shared advantage is SB3's, step for step (same seed, same policy)
    _, ref = _clock_rollout(PPO)
    np.testing.assert_allclose(buf.rewards, ref.rewards, rtol=1e-6)
    np.testing.assert_allclose(buf.advantages, ref.advantages, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(buf.returns, ref.returns, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("wrap", [lambda v: v, lambda v: VecNormalize(v)])
def test_grouped_policy_kwargs_accepts_a_vec_env(wrap):
    venv = wrap(_venv())
    kw = grouped_policy_kwargs(venv, ARM)
    assert kw == grouped_policy_kwargs(gym.make(POSE), ARM)
    PPO(GroupedActorCriticPolicy, venv, policy_kwargs=kw, n_steps=16, batch_size=32, device="cpu").learn(32)


def test_dict_observation_env_is_refused_with_the_fix():
    env = GroupedObservation(gym.make(POSE), ARM)
    with pytest.raises(TypeError, match="use the flat env with GroupedActorCriticPolicy"):
        grouped_policy_kwargs(env, ARM)
    kw = grouped_policy_kwargs(gym.make(POSE), ARM)
    with pytest.raises(TypeError, match="use the flat env with GroupedActorCriticPolicy"):
        PPO(GroupedActorCriticPolicy, env, policy_kwargs=kw, device="cpu")


@pytest.mark.parametrize("dist", ["beta", "sigmoid", "gaussian"])
def test_full_activation_policy_trains_and_reloads(dist, tmp_path):
    model = PPO(ActivationActorCriticPolicy, _venv(), policy_kwargs=dict(action_dist=dist), n_steps=16,
                batch_size=32, n_epochs=1, seed=0, device="cpu").learn(32)
    obs = model.env.observation_space.sample()
    a = model.predict(obs, deterministic=True)[0]
    assert ((a >= 0) & (a <= 1)).all()
    model.save(tmp_path / "m")
    loaded = PPO.load(tmp_path / "m", device="cpu")
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], a)
    assert loaded.policy.action_dist_name == dist


def test_observe_error_block():
    env = gym.make(POSE, observe_error=True, length_noise_std=1e-3)
    obs, _ = env.reset(seed=3)
    u = env.unwrapped
    n = u.n_muscles
    assert list(u.observation_structure) == ["muscle_length", "target_length", "length_error"]
    assert "length_error" in u.per_muscle_observations
    np.testing.assert_allclose(obs[2 * n:], (obs[:n] - obs[n:2 * n]) / u._length_range)
    assert env.observation_space.contains(obs)
    with pytest.raises(ValueError, match="observe_task=True"):
        gym.make(POSE, observe_error=True, observe_task=False)


def test_reference_controllers_order():
    refs = reference_returns(POSE, seeds=(100, 101))
    assert set(refs) == {"zero", "random", "proportional", "oracle"}
    assert refs["proportional"]["mean"] > refs["zero"]["mean"]  # the rule tracks the target
    assert "proportional" not in reference_returns("musclegym/ArmBabble-v0", seeds=(100,))


def test_rest_dist_kwargs_start_the_policy_at_the_activation_asked_for():
    for m in (0.05, 0.01):
        beta = BetaDistribution(4, **rest_dist_kwargs("beta", m)).proba_distribution(th.zeros(1, 8))
        th.testing.assert_close(beta.mode(), th.full((1, 4), m))
        assert float(beta.distribution.mean[0, 0]) < 3 * m  # a lower start also samples lower
        sig = SigmoidGaussianDistribution(4, **rest_dist_kwargs("sigmoid", m))
        sig.proba_distribution(th.zeros(1, 4), th.zeros(4))
        th.testing.assert_close(sig.mode(), th.full((1, 4), m))
    assert rest_dist_kwargs("beta", 0.05)["beta0"] == pytest.approx(10.5)  # ≈ the default Beta(1.5, 10)
    with pytest.raises(ValueError, match=r"in \(0, 0.5\), got 0.7"):
        rest_dist_kwargs("beta", 0.7)
    with pytest.raises(ValueError, match="needs action_dist 'beta' or 'sigmoid'"):
        rest_dist_kwargs("gaussian", 0.01)


class _ConstantTask(gym.Env):
    """One-step episodes whose reward is −|a − target| summed over two actions (0 without a target)."""
    observation_space = spaces.Box(-1, 1, (1,))
    action_space = spaces.Box(0, 1, (2,))

    def __init__(self, target: float | None = 0.02):
        self.target = target

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(1, np.float32), {}

    def step(self, action):
        reward = 0.0 if self.target is None else -float(np.abs(action - self.target).sum())
        return np.zeros(1, np.float32), reward, True, False, {}


def test_choose_rest_activation_keeps_the_best_constant_and_the_first_of_ties():
    best, scores = choose_rest_activation(_ConstantTask())
    assert best == 0.02 and list(scores) == [0.05, 0.02, 0.01, 0.005]
    assert scores[0.05] == pytest.approx(-0.06) and scores[0.01] == pytest.approx(-0.02)
    best, _ = choose_rest_activation(_ConstantTask(target=None), candidates=(0.01, 0.03))  # a tie: the first
    assert best == 0.01
    with pytest.raises(ValueError, match="candidate 0.6 not in"):
        choose_rest_activation(_ConstantTask(), candidates=(0.6,))
