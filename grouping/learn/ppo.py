"""Grouped PPO: per-group credit assignment for :class:`~grouping.learn.policies.GroupedActorCriticPolicy`.

Standard PPO gives every action one advantage, computed from the total reward. When the
reward is a sum of per-muscle terms (``info["muscle_reward"]``, as in the Pose tasks), each
muscle group has its own reward ``r_g = Σ_{i ∈ g} muscle_reward_i``, and the policy of group
``g`` can be credited with *its own* advantage — the factored ("independent-learner") form of
PPO. :class:`GroupedPPO` (a small subclass of SB3's :class:`~stable_baselines3.PPO`) does this
with ``advantage="per_group"``:

* each group has its own value head ``V_g`` (``critic="grouped"``: the grouped policy's value is
  already ``Σ_g V_g``), trained on group ``g``'s return;
* GAE runs per group: ``δ_g = r_g + γ V_g(s') − V_g(s)``, ``A_g = GAE(δ_g)``
  (:func:`grouped_gae`), normalised per group over each minibatch;
* the clipped surrogate of group ``g`` uses group ``g``'s probability ratio (the product over its
  own muscles) and ``A_g``: ``L = Σ_g E[min(ρ_g A_g, clip(ρ_g) A_g)]``. No advantage, value or
  ratio of group ``h`` enters group ``g``'s term.

``clip_range_vf`` clips each group's value prediction around its value at collection time, as
SB3's PPO clips its one value (``"shared"``: the total value ``Σ_g V_g``, the one trained there).
The rollout buffer is SB3's ``rollout_buffer_class`` hook (:class:`GroupedRolloutBuffer`, sized by
the policy's groups); time-limit truncations bootstrap with ``γ V(terminal obs)`` (per group with
``γ V_g``), as SB3 does. With one group of every muscle, :class:`GroupedPPO` *is* SB3's PPO with
the same policy (same seed, same parameters after an update, up to float rounding).

``advantage="shared"`` keeps the same per-group surrogate but gives every group the advantage of
the total reward (computed from the summed value ``Σ_g V_g``): the only difference between the
two modes is the credit assignment. (SB3's plain ``PPO`` with the grouped policy is the third
option: one joint ratio and one advantage.)

Tasks whose reward does not split (Reach: no ``info["muscle_reward"]``) fall back to the shared
advantage, with a warning, and ``model.advantage_used`` says which one ran.

``advantage="split"`` is a value decomposition for one global reward (VDN-style): every group
gets an equal share ``r_g = r / G`` and its own value head, so ``δ_g = r / G + γ V_g(s') −
V_g(s)`` with ``Σ_g δ_g = δ``; a group's advantage departs from ``A / G`` exactly where its
own value head (its muscles' observations and the shared ones) predicts the return
differently from the others'. It needs no ``info["muscle_reward"]``. With
``VecNormalize(norm_reward=True)`` the group rewards are scaled by the same running factor as
the total reward (reward clipping is not applied to them).

Usage::

    from grouping.learn.ppo import GroupedPPO
    from grouping.learn.policies import GroupedActorCriticPolicy, grouped_policy_kwargs

    kwargs = grouped_policy_kwargs(venv, "envs_assets/musashi/groups.json", action_dist="beta")
    model = GroupedPPO(GroupedActorCriticPolicy, venv, policy_kwargs=kwargs, advantage="per_group")
    model.learn(200_000)
"""
from __future__ import annotations

import logging
from collections.abc import Generator
from typing import Any, Literal, NamedTuple

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.utils import explained_variance, obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv

from grouping.learn.distributions import log_prob_per_action
from grouping.learn.policies import GroupedActorCriticPolicy

logger = logging.getLogger(__name__)

__all__ = ["GroupedPPO", "GroupedRolloutBuffer", "grouped_gae", "group_policy_losses", "ADVANTAGE_MODES"]

ADVANTAGE_MODES = ("per_group", "shared", "split")
Advantage = Literal["per_group", "shared", "split"]


def grouped_gae(rewards: th.Tensor, values: th.Tensor, episode_starts: th.Tensor, last_values: th.Tensor,
                last_dones: th.Tensor, gamma: float, gae_lambda: float) -> tuple[th.Tensor, th.Tensor]:
    """GAE(λ) per column: advantages and returns of shape ``(T, E, G)``.

    ``rewards``, ``values``: ``(T, E, G)``; ``episode_starts``: ``(T, E)`` (SB3's convention: step
    ``t`` began a new episode); ``last_values``: ``(E, G)`` (the value after the last step);
    ``last_dones``: ``(E,)``. Differentiable in ``rewards`` (used by the gradient-isolation test).
    """
    T = rewards.shape[0]
    advantages = []
    last_gae = th.zeros_like(last_values)
    for t in reversed(range(T)):
        if t == T - 1:
            non_terminal = (1.0 - last_dones.to(rewards.dtype))[:, None]
            next_values = last_values
        else:
            non_terminal = (1.0 - episode_starts[t + 1].to(rewards.dtype))[:, None]
            next_values = values[t + 1]
        delta = rewards[t] + gamma * next_values * non_terminal - values[t]
        last_gae = delta + gamma * gae_lambda * non_terminal * last_gae
        advantages.append(last_gae)
    adv = th.stack(advantages[::-1])
    return adv, adv + values


def group_policy_losses(log_ratio: th.Tensor, advantages: th.Tensor, clip_range: float) -> th.Tensor:
    """Clipped PPO surrogate per group: ``(B, G)`` log-ratios and advantages → ``(G,)`` losses."""
    ratio = th.exp(log_ratio)
    surrogate = th.min(advantages * ratio, advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range))
    return -surrogate.mean(dim=0)


def _normalize_columns(x: th.Tensor) -> th.Tensor:
    if x.shape[0] < 2:
        return x
    return (x - x.mean(dim=0)) / (x.std(dim=0) + 1e-8)


class GroupedRolloutSamples(NamedTuple):
    observations: th.Tensor
    actions: th.Tensor
    old_values: th.Tensor  # (B,) total value at collection (for clip_range_vf)
    old_group_values: th.Tensor  # (B, G)
    old_group_log_prob: th.Tensor  # (B, G)
    advantages: th.Tensor  # (B,) shared
    returns: th.Tensor  # (B,) shared
    group_advantages: th.Tensor  # (B, G)
    group_returns: th.Tensor  # (B, G)


def clip_values(values: th.Tensor, old_values: th.Tensor, clip_range_vf: float | None) -> th.Tensor:
    """SB3's value clipping, elementwise: ``old + clamp(values − old, −c, c)`` (``None``: no clipping)."""
    if clip_range_vf is None:
        return values
    return old_values + th.clamp(values - old_values, -clip_range_vf, clip_range_vf)


class GroupedRolloutBuffer(RolloutBuffer):
    """SB3's rollout buffer plus per-group rewards, values, log-probabilities and GAE."""

    def __init__(self, *args: Any, n_groups: int, **kwargs: Any):
        self.n_groups = int(n_groups)
        super().__init__(*args, **kwargs)

    def reset(self) -> None:
        shape = (self.buffer_size, self.n_envs, self.n_groups)
        self.group_rewards = np.zeros(shape, dtype=np.float32)
        self.group_values = np.zeros(shape, dtype=np.float32)
        self.group_log_probs = np.zeros(shape, dtype=np.float32)
        self.group_advantages = np.zeros(shape, dtype=np.float32)
        self.group_returns = np.zeros(shape, dtype=np.float32)
        super().reset()

    def add_groups(self, group_rewards: np.ndarray, group_values: np.ndarray, group_log_probs: np.ndarray) -> None:
        """Per-group data of the step that the next :meth:`add` stores (call it first)."""
        self.group_rewards[self.pos] = group_rewards
        self.group_values[self.pos] = group_values
        self.group_log_probs[self.pos] = group_log_probs

    def compute_group_returns_and_advantage(self, last_group_values: np.ndarray, dones: np.ndarray) -> None:
        adv, ret = grouped_gae(th.as_tensor(self.group_rewards), th.as_tensor(self.group_values),
                               th.as_tensor(self.episode_starts), th.as_tensor(last_group_values, dtype=th.float32),
                               th.as_tensor(dones, dtype=th.float32), self.gamma, self.gae_lambda)
        self.group_advantages[:] = adv.numpy()
        self.group_returns[:] = ret.numpy()

    def get(self, batch_size: int | None = None) -> Generator[GroupedRolloutSamples, None, None]:  # type: ignore[override]
        assert self.full, "the rollout buffer is not full"
        n = self.buffer_size * self.n_envs
        flat = {
            name: self.swap_and_flatten(getattr(self, name))
            for name in ("observations", "actions", "values", "group_values", "advantages", "returns",
                         "group_log_probs", "group_advantages", "group_returns")
        }
        indices = np.random.permutation(n)
        batch_size = n if batch_size is None else batch_size
        for start in range(0, n, batch_size):
            ix = indices[start:start + batch_size]
            yield GroupedRolloutSamples(
                observations=self.to_torch(flat["observations"][ix]),
                actions=self.to_torch(flat["actions"][ix]),
                old_values=self.to_torch(flat["values"][ix].flatten()),
                old_group_values=self.to_torch(flat["group_values"][ix]),
                old_group_log_prob=self.to_torch(flat["group_log_probs"][ix]),
                advantages=self.to_torch(flat["advantages"][ix].flatten()),
                returns=self.to_torch(flat["returns"][ix].flatten()),
                group_advantages=self.to_torch(flat["group_advantages"][ix]),
                group_returns=self.to_torch(flat["group_returns"][ix]),
            )


class GroupedPPO(PPO):
    """PPO over a :class:`GroupedActorCriticPolicy` with per-group (or shared) advantages.

    Args:
        advantage: ``"per_group"`` (each group's own reward, value head and GAE advantage) or
            ``"shared"`` (every group gets the total reward's advantage).
        clip_range_vf: as in SB3's PPO, the value prediction is clipped to within
            ``clip_range_vf`` of its value at collection time before the value loss. With
            ``"per_group"`` each group's value ``V_g`` is clipped around its own old value (each
            head is trained on its own return); with ``"shared"`` the total ``Σ_g V_g`` (the
            value trained on the total return), as SB3 clips its one value. ``None`` (default):
            no clipping.
        rollout_buffer_class: SB3's hook; default (and required: a subclass of)
            :class:`GroupedRolloutBuffer`. ``rollout_buffer_kwargs`` gets ``n_groups`` from the
            policy's ``action_indices``.
        Other arguments as :class:`stable_baselines3.PPO`. The policy must be a
        :class:`GroupedActorCriticPolicy` with the grouping in ``policy_kwargs``
        (:func:`~grouping.learn.policies.grouped_policy_kwargs`); per-group advantages need
        ``critic="grouped"``.

    With one group covering every muscle and ``advantage="shared"`` (or ``"per_group"``, whose
    one group reward is then the total reward), a model is SB3's ``PPO`` with the same policy:
    the same seed gives the same parameters up to float rounding (``tests/test_ppo.py``).
    """

    def __init__(self, policy: Any, env: Any, *args: Any, advantage: Advantage = "per_group",
                 rollout_buffer_class: type[RolloutBuffer] | None = None, **kwargs: Any):
        if advantage not in ADVANTAGE_MODES:
            raise ValueError(f"advantage must be one of {ADVANTAGE_MODES}, not {advantage!r}")
        self.advantage = advantage
        self.advantage_used: str = advantage
        self._warned_fallback = False
        super().__init__(policy, env, *args, rollout_buffer_class=rollout_buffer_class or GroupedRolloutBuffer,
                         **kwargs)

    def _setup_model(self) -> None:
        # checked before SB3 builds the buffer (it does so before the policy) and the policy
        if not (isinstance(self.policy_class, type) and issubclass(self.policy_class, GroupedActorCriticPolicy)):
            name = getattr(self.policy_class, "__name__", repr(self.policy_class))
            raise TypeError(f"GroupedPPO needs a GroupedActorCriticPolicy, got {name}")
        if not (isinstance(self.rollout_buffer_class, type) and issubclass(self.rollout_buffer_class, GroupedRolloutBuffer)):
            raise TypeError(f"GroupedPPO's rollout_buffer_class must subclass GroupedRolloutBuffer, "
                            f"got {getattr(self.rollout_buffer_class, '__name__', self.rollout_buffer_class)}")
        action_indices = self.policy_kwargs.get("action_indices")
        if action_indices is None:
            raise ValueError("GroupedPPO needs the grouping in policy_kwargs (obs_indices, action_indices): "
                             "use policy_kwargs=grouped_policy_kwargs(env, groups)")
        n_groups = len(action_indices)
        given = self.rollout_buffer_kwargs.get("n_groups", n_groups)
        if given != n_groups:
            raise ValueError(f"rollout_buffer_kwargs n_groups={given} but the policy has {n_groups} groups")
        self.rollout_buffer_kwargs = {**self.rollout_buffer_kwargs, "n_groups": n_groups}
        super()._setup_model()  # SB3: schedules, seeding, rollout_buffer_class(...), the policy
        if self.advantage in ("per_group", "split") and self.policy.critic_kind != "grouped":
            raise ValueError(f"advantage={self.advantage!r} needs critic='grouped' (one value head per group)")

    # ------------------------------------------------------------------ rollouts
    def _forward_grouped(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor, th.Tensor]:
        """Sampled actions, total values ``(B,)``, per-group values ``(B, G)`` and log-probs ``(B, G)``."""
        p = self.policy
        latent_pi, latent_vf = p.mlp_extractor(p.extract_features(obs))
        dist = p._get_action_dist_from_latent(latent_pi)
        actions = dist.get_actions()
        group_logp = p.group_sum(log_prob_per_action(dist, actions))
        values, group_values = p.values_by_group(latent_vf)
        return actions, values, group_values, group_logp

    def _predict_values(self, obs: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Total ``(B,)`` and per-group ``(B, G)`` values, without sampling an action (as SB3's
        ``predict_values``: bootstrapping leaves the random state alone)."""
        p = self.policy
        return p.values_by_group(p.mlp_extractor.forward_critic(p.extract_features(obs, p.vf_features_extractor)))

    def _group_rewards(self, infos: list[dict], rewards: np.ndarray) -> np.ndarray | None:
        """``(E, G)`` per-group rewards (scaled as the env scaled ``rewards``), or None if they don't split.

        A group's reward is the sum of ``info["muscle_reward"]`` over the muscles it actuates,
        summed with the policy's own group map (:meth:`GroupedActorCriticPolicy.group_sum`, the
        one that sums its log-probabilities), so reward ``g`` is always head ``g``'s.
        """
        if self.advantage == "split":  # the total reward in equal shares: r_g = r / G
            return np.repeat(np.asarray(rewards, dtype=np.float64)[:, None] / self.policy.n_groups,
                             self.policy.n_groups, axis=1)
        if self.advantage != "per_group":
            return None
        parts = [info.get("muscle_reward") for info in infos]
        if any(p is None for p in parts):
            if not self._warned_fallback:
                logger.warning("GroupedPPO: the env's info has no 'muscle_reward' (the reward does not split "
                               "per muscle): falling back to the shared advantage")
                self._warned_fallback = True
            self.advantage_used = "shared"
            return None
        per_muscle = np.asarray(parts, dtype=np.float64)
        n_actions = int(self.action_space.shape[0])
        if per_muscle.shape != (len(infos), n_actions):
            raise ValueError(f"info['muscle_reward'] has {per_muscle.shape[1:]} entries per env, the action "
                             f"has {n_actions} (one per muscle)")
        with th.no_grad():
            out = self.policy.group_sum(th.as_tensor(per_muscle, device=self.device)).cpu().numpy()
        vn = self._vec_normalize_env
        if vn is not None and vn.norm_reward:
            out /= np.sqrt(vn.ret_rms.var + vn.epsilon)
        return out

    def collect_rollouts(self, env: VecEnv, callback, rollout_buffer: GroupedRolloutBuffer, n_rollout_steps: int) -> bool:
        assert self._last_obs is not None, "No previous observation was provided"
        self.policy.set_training_mode(False)
        n_steps = 0
        rollout_buffer.reset()
        callback.on_rollout_start()
        G = self.policy.n_groups
        while n_steps < n_rollout_steps:
            with th.no_grad():
                actions, values, group_values, group_logp = self._forward_grouped(obs_as_tensor(self._last_obs, self.device))
            actions = actions.cpu().numpy()
            clipped = np.clip(actions, self.action_space.low, self.action_space.high)
            new_obs, rewards, dones, infos = env.step(clipped)
            self.num_timesteps += env.num_envs
            callback.update_locals(locals())
            if not callback.on_step():
                return False
            self._update_info_buffer(infos, dones)
            n_steps += 1

            group_rewards = self._group_rewards(infos, rewards)
            if group_rewards is None:  # shared: the total reward, spread evenly (only its sum is used)
                group_rewards = np.repeat(np.asarray(rewards, dtype=np.float64)[:, None] / G, G, axis=1)
            # time-limit truncation: bootstrap with the value of the terminal observation (SB3 #633),
            # the total reward with the total value, group g's reward with V_g
            for idx, done in enumerate(dones):
                if done and infos[idx].get("terminal_observation") is not None and infos[idx].get("TimeLimit.truncated", False):
                    terminal_obs = self.policy.obs_to_tensor(infos[idx]["terminal_observation"])[0]
                    with th.no_grad():
                        v_term, gv_term = self._predict_values(terminal_obs)
                    rewards[idx] += self.gamma * float(v_term[0])
                    group_rewards[idx] += self.gamma * gv_term[0].cpu().numpy()

            rollout_buffer.add_groups(group_rewards, group_values.cpu().numpy(), group_logp.cpu().numpy())
            rollout_buffer.add(self._last_obs, actions, rewards, self._last_episode_starts, values[:, None],
                               group_logp.sum(dim=1))
            self._last_obs = new_obs
            self._last_episode_starts = dones

        with th.no_grad():
            last_values, last_group_values = self._predict_values(obs_as_tensor(new_obs, self.device))
        rollout_buffer.compute_returns_and_advantage(last_values=last_values[:, None], dones=dones)
        rollout_buffer.compute_group_returns_and_advantage(last_group_values.cpu().numpy(), dones)
        callback.update_locals(locals())
        callback.on_rollout_end()
        return True

    # ------------------------------------------------------------------ update
    def batch_losses(self, batch: GroupedRolloutSamples, clip_range: float, per_group: bool,
                     clip_range_vf: float | None = None) -> tuple[th.Tensor, th.Tensor, th.Tensor, th.Tensor]:
        """Per-group policy losses ``(G,)``, value loss, entropy loss and log-ratios ``(B, G)`` of a minibatch.

        ``per_group``: group ``g``'s surrogate uses ``batch.group_advantages[:, g]`` and each value
        head its own return; else every group uses ``batch.advantages`` (the total reward's) and
        the summed value the total return. ``clip_range_vf``: SB3's value clipping of the value(s)
        so trained (per group, or of the total), around their values at collection time.
        """
        values, group_logp, entropy = self.policy.evaluate_actions_grouped(batch.observations, batch.actions)
        if per_group:
            advantages = batch.group_advantages
        else:
            advantages = batch.advantages[:, None].expand(-1, self.policy.n_groups)
        if self.normalize_advantage:
            advantages = _normalize_columns(advantages)
        log_ratio = group_logp - batch.old_group_log_prob
        group_losses = group_policy_losses(log_ratio, advantages, clip_range)
        if per_group:
            values_pred = clip_values(values, batch.old_group_values, clip_range_vf)
            value_loss = ((values_pred - batch.group_returns) ** 2).mean(dim=0).sum()
        else:
            values_pred = clip_values(values.sum(dim=1), batch.old_values, clip_range_vf)
            value_loss = ((values_pred - batch.returns) ** 2).mean()
        entropy_loss = th.mean(group_logp.sum(dim=1)) if entropy is None else -th.mean(entropy)
        return group_losses, value_loss, entropy_loss, log_ratio

    def train(self) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        clip_range = self.clip_range(self._current_progress_remaining)
        clip_range_vf = None if self.clip_range_vf is None else self.clip_range_vf(self._current_progress_remaining)
        per_group = self.advantage_used in ("per_group", "split")
        pg_losses, value_losses, entropy_losses, clip_fractions, approx_kl_divs = [], [], [], [], []
        continue_training = True
        loss = th.zeros(())
        for epoch in range(self.n_epochs):
            approx_kl_divs = []
            for batch in self.rollout_buffer.get(self.batch_size):
                group_losses, value_loss, entropy_loss, log_ratio = self.batch_losses(
                    batch, clip_range, per_group, clip_range_vf)
                policy_loss = group_losses.sum()
                loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss

                with th.no_grad():
                    joint = log_ratio.sum(dim=1)
                    approx_kl = float(th.mean(th.exp(joint) - 1 - joint))
                    clip_fractions.append(float(th.mean((th.abs(th.exp(log_ratio) - 1) > clip_range).float())))
                approx_kl_divs.append(approx_kl)
                pg_losses.append(policy_loss.item())
                value_losses.append(value_loss.item())
                entropy_losses.append(entropy_loss.item())
                if self.target_kl is not None and approx_kl > 1.5 * self.target_kl:
                    continue_training = False
                    break
                self.policy.optimizer.zero_grad()
                loss.backward()
                th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
                self.policy.optimizer.step()
            self._n_updates += 1
            if not continue_training:
                break

        buf = self.rollout_buffer
        if per_group:
            explained = explained_variance(buf.group_values.flatten(), buf.group_returns.flatten())
        else:
            explained = explained_variance(buf.values.flatten(), buf.returns.flatten())
        self.logger.record("train/entropy_loss", np.mean(entropy_losses))
        self.logger.record("train/policy_gradient_loss", np.mean(pg_losses))
        self.logger.record("train/value_loss", np.mean(value_losses))
        self.logger.record("train/approx_kl", np.mean(approx_kl_divs) if approx_kl_divs else 0.0)
        self.logger.record("train/clip_fraction", np.mean(clip_fractions))
        self.logger.record("train/loss", loss.item())
        self.logger.record("train/explained_variance", explained)
        if hasattr(self.policy, "log_std"):
            self.logger.record("train/std", th.exp(self.policy.log_std).mean().item())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)
        if clip_range_vf is not None:
            self.logger.record("train/clip_range_vf", clip_range_vf)
        self.logger.record("train/advantage_per_group", float(per_group))
