"""Per-group policies for stable-baselines3: one small network per muscle group, run as one batch.

Each group's sub-network sees its own muscles' observations plus the task-level ("shared")
observations and outputs only its own muscles' action means; there are no weights between
groups. All groups are computed together: a layer of G sub-networks is one
:class:`GroupedLinear` (a block-diagonal weight held as a flat parameter of exactly
``sum_g in_g * out_g`` numbers, expanded into a zero-padded ``(G, in_max, out_max)`` tensor and
applied with one ``torch.bmm``), so ``sum(p.numel())`` counts only real weights.

The policies run on the *flat* env (no wrapper); the grouping enters through ``policy_kwargs``,
built by :func:`grouped_policy_kwargs` from the env's observation description::

    from stable_baselines3 import PPO, SAC
    kwargs = grouped_policy_kwargs(env, "envs_assets/musashi/groups.json")
    PPO(GroupedActorCriticPolicy, env, policy_kwargs=kwargs)
    SAC(GroupedSACPolicy, env, policy_kwargs=kwargs)

Critics: by default (``critic="grouped"``) the critic is per group too, and the value (PPO) or
Q-value (SAC) is the *sum* of the groups' values — matching rewards that are sums of per-muscle
terms (``info["muscle_reward"]``). ``critic="full"`` uses SB3's ordinary dense critic over the
whole observation (``vf_arch`` / ``qf_arch`` layers) instead; the actor stays grouped.

Action distributions (PPO): ``action_dist="gaussian"`` is SB3's Gaussian clipped to the bounds;
``"beta"`` and ``"sigmoid"`` (:mod:`grouping.learn.distributions`) keep every sample inside the
``[0, 1]`` activations. :class:`ActivationActorCriticPolicy` is SB3's dense ``MlpPolicy`` with the
same option (the "full" baseline of the comparisons). The grouped policy also exposes per-group
values and log-probabilities (:meth:`GroupedActorCriticPolicy.evaluate_actions_grouped`) for the
per-group credit assignment of :class:`grouping.learn.ppo.GroupedPPO`.
"""
from __future__ import annotations

import logging
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy, ContinuousCritic
from stable_baselines3.common.torch_layers import create_mlp
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.sac.policies import Actor, SACPolicy
from torch import nn

from grouping.learn.distributions import (
    BetaDistribution,
    log_prob_per_action,
    make_activation_distribution,
)

logger = logging.getLogger(__name__)

__all__ = [
    "GroupedLinear",
    "GroupedMLP",
    "GroupedHead",
    "GroupedSum",
    "GroupedActorCriticPolicy",
    "ActivationActorCriticPolicy",
    "GroupedSACPolicy",
    "grouped_policy_kwargs",
    "transfer_grouped_policy",
    "GROUPED_PPO_ARCH",
    "GROUPED_SAC_ARCH",
    "count_parameters",
]


def count_parameters(module: nn.Module) -> int:
    """``sum(p.numel())`` over the module's parameters."""
    return int(sum(p.numel() for p in module.parameters()))


class GroupedLinear(nn.Module):
    """G independent linear layers (``in_sizes[g] → out_sizes[g]``) applied in one ``bmm``.

    Input ``(B, G, max(in_sizes))`` (entries past ``in_sizes[g]`` must be zero), output
    ``(B, G, max(out_sizes))`` with zeros past ``out_sizes[g]``.
    """

    def __init__(self, in_sizes: Sequence[int], out_sizes: Sequence[int]):
        super().__init__()
        if len(in_sizes) != len(out_sizes) or not in_sizes:
            raise ValueError("in_sizes and out_sizes must be non-empty and of equal length")
        self.in_sizes = [int(s) for s in in_sizes]
        self.out_sizes = [int(s) for s in out_sizes]
        if min(self.in_sizes) < 1 or min(self.out_sizes) < 1:
            raise ValueError(f"every group needs at least one input and output, got {self.in_sizes} → {self.out_sizes}")
        g, i_max, o_max = len(self.in_sizes), max(self.in_sizes), max(self.out_sizes)
        mask = th.zeros(g, i_max, o_max, dtype=th.bool)
        bmask = th.zeros(g, 1, o_max, dtype=th.bool)
        for k, (i, o) in enumerate(zip(self.in_sizes, self.out_sizes)):
            mask[k, :i, :o] = True
            bmask[k, 0, :o] = True
        self.register_buffer("mask", mask, persistent=False)
        self.register_buffer("bias_mask", bmask, persistent=False)
        self.weight = nn.Parameter(th.empty(int(mask.sum())))
        self.bias = nn.Parameter(th.empty(int(bmask.sum())))
        self._cache: tuple | None = None
        self.reset_parameters()

    def reset_parameters(self, gain: float | None = None) -> None:
        """Per group: orthogonal weights with ``gain`` (default: PyTorch's Linear init), zero bias."""
        chunks = []
        for i, o in zip(self.in_sizes, self.out_sizes):
            w = th.empty(o, i)
            if gain is None:
                nn.init.kaiming_uniform_(w, a=math.sqrt(5))
            else:
                nn.init.orthogonal_(w, gain=gain)
            chunks.append(w.t().reshape(-1))  # (in, out) row-major = masked_scatter order
        with th.no_grad():
            self.weight.copy_(th.cat(chunks))
            self.bias.zero_()
        self._cache = None

    def padded_weight(self) -> th.Tensor:
        return self._padded()[0]

    def _padded(self) -> tuple[th.Tensor, th.Tensor]:
        """The zero-padded ``(G, in, out)`` weight and ``(G, 1, out)`` bias.

        Without autograd (rollouts, ``predict``) they are cached until an optimizer step changes
        the parameters (tracked by the tensors' in-place version counters).
        """
        caching = not th.is_grad_enabled()
        if caching:
            key = (self.weight._version, self.bias._version, self.weight.data_ptr(), self.bias.data_ptr())
            if self._cache is not None and self._cache[0] == key:
                return self._cache[1], self._cache[2]
        w = self.weight.new_zeros(self.mask.shape).masked_scatter(self.mask, self.weight)
        b = self.bias.new_zeros(self.bias_mask.shape).masked_scatter(self.bias_mask, self.bias)
        if caching:
            self._cache = (key, w, b)
        return w, b

    def load_padded(self, weight: th.Tensor, bias: th.Tensor) -> None:
        """Set the parameters from a zero-padded ``(G, in, out)`` weight and ``(G, 1, out)`` bias
        (the inverse of :meth:`_padded`; entries past a group's sizes are ignored)."""
        with th.no_grad():
            self.weight.copy_(weight[self.mask])
            self.bias.copy_(bias[self.bias_mask])

    def forward(self, x: th.Tensor) -> th.Tensor:
        w, b = self._padded()
        # (G, B, in) @ (G, in, out) + (G, 1, out) -> (G, B, out)
        return th.baddbmm(b, x.transpose(0, 1), w).transpose(0, 1)


class GroupedMLP(nn.Module):
    """G MLPs: group ``g`` reads ``x[:, in_indices[g]]`` and has hidden layers ``hidden``.

    ``forward(x)`` maps ``(B, D)`` to ``(B, G, hidden[-1])`` (or the gathered ``(B, G, in_max)``
    input when ``hidden`` is empty).
    """

    def __init__(self, in_indices: Sequence[Sequence[int]], hidden: Sequence[int], activation_fn: type[nn.Module] = nn.Tanh):
        super().__init__()
        sizes = [len(ix) for ix in in_indices]
        if not sizes or min(sizes) < 1:
            raise ValueError("every group needs at least one input index")
        pad = max(max(ix) for ix in in_indices) + 1  # index of an appended zero column
        gather = th.full((len(sizes), max(sizes)), pad, dtype=th.long)
        for g, ix in enumerate(in_indices):
            gather[g, : len(ix)] = th.as_tensor(list(ix), dtype=th.long)
        self.register_buffer("gather", gather, persistent=False)
        self.input_dim = pad
        layers: list[nn.Module] = []
        last = sizes
        for width in hidden:
            layers += [GroupedLinear(last, [int(width)] * len(sizes)), activation_fn()]
            last = [int(width)] * len(sizes)
        self.net = nn.Sequential(*layers)
        self.out_dim = int(hidden[-1]) if hidden else max(sizes)
        self.out_sizes = last

    def forward(self, x: th.Tensor) -> th.Tensor:
        x = x[:, : self.input_dim]
        x = th.nn.functional.pad(x, (0, 1))
        # index_select of the flat index, not x[:, gather]: the same values, and 6x faster on CPU
        # (advanced indexing with a 2-D index was a tenth of a grouped PPO update)
        gathered = x.index_select(1, self.gather.reshape(-1))
        return self.net(gathered.view(x.shape[0], *self.gather.shape))


class GroupedHead(nn.Module):
    """Per-group linear outputs scattered into one vector: group ``g`` writes ``out_indices[g]``.

    ``out_indices`` must partition ``range(n_out)``. Maps ``(B, G, in_dim)`` to ``(B, n_out)``.
    """

    def __init__(self, in_sizes: Sequence[int], out_indices: Sequence[Sequence[int]]):
        super().__init__()
        flat = [int(i) for ix in out_indices for i in ix]
        n_out = len(flat)
        if sorted(flat) != list(range(n_out)):
            raise ValueError("out_indices must cover every output exactly once")
        self.linear = GroupedLinear(in_sizes, [len(ix) for ix in out_indices])
        o_max = max(len(ix) for ix in out_indices)
        pos = th.empty(n_out, dtype=th.long)
        for g, ix in enumerate(out_indices):
            for k, i in enumerate(ix):
                pos[int(i)] = g * o_max + k
        self.register_buffer("position", pos, persistent=False)

    def reset_parameters(self, gain: float | None = None) -> None:
        self.linear.reset_parameters(gain)

    def forward(self, latent: th.Tensor) -> th.Tensor:
        y = self.linear(latent)
        return y.reshape(y.shape[0], -1).index_select(1, self.position)


class GroupedSum(nn.Module):
    """Per-group scalar outputs summed: ``(B, G, in_dim)`` → ``(B, 1)`` (a value decomposition)."""

    def __init__(self, in_sizes: Sequence[int]):
        super().__init__()
        self.linear = GroupedLinear(in_sizes, [1] * len(in_sizes))

    def reset_parameters(self, gain: float | None = None) -> None:
        self.linear.reset_parameters(gain)

    def forward(self, latent: th.Tensor) -> th.Tensor:
        return self.linear(latent).sum(dim=1)


def _init(module: nn.Module, gain: float) -> None:
    for m in module.modules():
        if isinstance(m, GroupedLinear):
            m.reset_parameters(gain)
        elif isinstance(m, nn.Linear):
            nn.init.orthogonal_(m.weight, gain=gain)
            m.bias.data.fill_(0.0)


def _check_indices(obs_indices: Any, action_indices: Any, obs_dim: int, act_dim: int) -> tuple[list[list[int]], list[list[int]]]:
    if obs_indices is None or action_indices is None:
        raise ValueError("grouped policies need obs_indices and action_indices: use grouped_policy_kwargs(env, groups)")
    obs_indices = [[int(i) for i in ix] for ix in obs_indices]
    action_indices = [[int(i) for i in ix] for ix in action_indices]
    if len(obs_indices) != len(action_indices):
        raise ValueError(f"{len(obs_indices)} observation groups but {len(action_indices)} action groups")
    for g, ix in enumerate(obs_indices):
        if not ix or min(ix) < 0 or max(ix) >= obs_dim:
            raise ValueError(f"group {g}: observation indices must be non-empty and within [0, {obs_dim})")
    flat = sorted(i for ix in action_indices for i in ix)
    if flat != list(range(act_dim)):
        raise ValueError(f"action_indices must cover each of the {act_dim} actions exactly once")
    return obs_indices, action_indices


class _GroupedMlpExtractor(nn.Module):
    """SB3 ``mlp_extractor`` interface: latents of shape ``(B, G, width)``."""

    def __init__(self, obs_indices, pi_arch, vf_arch, activation_fn, critic: str, obs_dim: int):
        super().__init__()
        self.policy_net = GroupedMLP(obs_indices, pi_arch, activation_fn)
        if critic == "grouped":
            self.value_net = GroupedMLP(obs_indices, vf_arch, activation_fn)
            self.latent_dim_vf = self.value_net.out_dim
        else:
            self.value_net = nn.Sequential(*create_mlp(obs_dim, -1, list(vf_arch), activation_fn)) if vf_arch else nn.Identity()
            self.latent_dim_vf = int(vf_arch[-1]) if vf_arch else obs_dim
        self.latent_dim_pi = self.policy_net.out_dim

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        return self.policy_net(features)

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        return self.value_net(features)


#: Default hidden widths of each group's sub-network: grouped PPO/A2C and grouped SAC policies.
GROUPED_PPO_ARCH = (24,)
GROUPED_SAC_ARCH = (64, 64)


def _split_arch(net_arch: Any, default: Sequence[int]) -> tuple[list[int], list[int]]:
    if net_arch is None:
        return list(default), list(default)
    if isinstance(net_arch, Mapping):
        return list(net_arch.get("pi", default)), list(net_arch.get("vf", net_arch.get("qf", default)))
    return list(net_arch), list(net_arch)


_DICT_MESSAGE = ("{name} got a Dict observation (a GroupedObservation-wrapped env): "
                 "use the flat env with {name} and grouped_policy_kwargs(env, groups) — the grouping "
                 "enters through policy_kwargs, not through the observation")


def _init_groups(policy, observation_space, action_space, obs_indices, action_indices, group_names,
                 critic: str, use_sde: bool) -> None:
    """Checks and group attributes shared by the grouped PPO and SAC policies."""
    name = type(policy).__name__
    if isinstance(observation_space, spaces.Dict):
        raise TypeError(_DICT_MESSAGE.format(name=name))
    if not isinstance(action_space, spaces.Box) or not isinstance(observation_space, spaces.Box):
        raise TypeError(f"{name} needs a flat Box observation and a Box action space")
    if use_sde:
        raise ValueError(f"{name} does not support use_sde")
    if critic not in ("grouped", "full"):
        raise ValueError(f"critic must be 'grouped' or 'full', not {critic!r}")
    policy.obs_indices, policy.action_indices = _check_indices(
        obs_indices, action_indices, int(np.prod(observation_space.shape)), int(action_space.shape[0])
    )
    policy.group_names = (list(group_names) if group_names is not None
                          else [f"group{g}" for g in range(len(policy.obs_indices))])
    policy.critic_kind = critic


def _with_group_parameters(policy, data: dict[str, Any], **critic_arch: list[int]) -> dict[str, Any]:
    """Constructor parameters (for saving/loading) plus the grouped policies' own."""
    data.update(net_arch=dict(pi=policy.pi_arch, **critic_arch), obs_indices=policy.obs_indices,
                action_indices=policy.action_indices, group_names=policy.group_names,
                critic=policy.critic_kind)
    return data


class _ActivationDistMixin:
    """The ``action_dist`` option shared by the dense and the grouped actor-critic policies."""

    action_dist_name: str
    action_dist_kwargs: dict

    def _set_activation_dist(self, action_dist: str, action_dist_kwargs: Mapping[str, Any] | None,
                             action_space: spaces.Box) -> None:
        self.action_dist_name = str(action_dist)
        # plain lists (per-action initial distributions), so the saved model's data stays JSON-able
        self.action_dist_kwargs = {k: (np.asarray(v).tolist() if np.ndim(v) else v)
                                   for k, v in dict(action_dist_kwargs or {}).items()}
        # validate now (a clear error before SB3 builds anything)
        make_activation_distribution(self.action_dist_name, int(action_space.shape[0]), **self.action_dist_kwargs)

    def _replace_action_dist(self) -> None:
        custom = make_activation_distribution(self.action_dist_name, int(self.action_space.shape[0]),
                                              **self.action_dist_kwargs)
        if custom is not None:
            self.action_dist = custom

    def _get_action_dist_from_latent(self, latent_pi: th.Tensor):
        if isinstance(self.action_dist, BetaDistribution):
            return self.action_dist.proba_distribution(self.action_net(latent_pi))
        return super()._get_action_dist_from_latent(latent_pi)

    def _dist_constructor_parameters(self, data: dict[str, Any]) -> dict[str, Any]:
        data.update(action_dist=self.action_dist_name, action_dist_kwargs=self.action_dist_kwargs)
        return data


class ActivationActorCriticPolicy(_ActivationDistMixin, ActorCriticPolicy):
    """SB3's dense ``MlpPolicy`` with an activation distribution (``action_dist``).

    Args:
        action_dist: ``"beta"`` (default), ``"sigmoid"`` or ``"gaussian"`` (SB3's, clipped).
        action_dist_kwargs: arguments of the distribution (``alpha0``/``beta0`` for Beta, ``a0``
            for the sigmoid Gaussian; see :mod:`grouping.learn.distributions`).
        Other arguments as :class:`stable_baselines3.common.policies.ActorCriticPolicy`.
    """

    def __init__(self, observation_space, action_space, lr_schedule, *args: Any,
                 action_dist: str = "beta", action_dist_kwargs: Mapping[str, Any] | None = None, **kwargs: Any):
        if isinstance(observation_space, spaces.Dict):
            raise TypeError("ActivationActorCriticPolicy got a Dict observation: use the flat env")
        if not isinstance(action_space, spaces.Box):
            raise TypeError(f"ActivationActorCriticPolicy needs a Box action space, got {action_space}")
        self._set_activation_dist(action_dist, action_dist_kwargs, action_space)
        super().__init__(observation_space, action_space, lr_schedule, *args, **kwargs)

    def _build(self, lr_schedule) -> None:
        self._replace_action_dist()
        if not isinstance(self.action_dist, BetaDistribution):
            super()._build(lr_schedule)  # Gaussian / sigmoid Gaussian: SB3's head and log_std
            return
        self._build_mlp_extractor()
        self.action_net = self.action_dist.proba_distribution_net(self.mlp_extractor.latent_dim_pi)
        self.value_net = nn.Linear(self.mlp_extractor.latent_dim_vf, 1)
        if self.ortho_init:
            for module, gain in ((self.features_extractor, np.sqrt(2)), (self.mlp_extractor, np.sqrt(2)),
                                 (self.action_net, 0.01), (self.value_net, 1.0)):
                module.apply(lambda m, gain=gain: self.init_weights(m, gain=gain))
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return self._dist_constructor_parameters(super()._get_constructor_parameters())


class GroupedActorCriticPolicy(_ActivationDistMixin, ActorCriticPolicy):
    """PPO/A2C policy with one actor sub-network (and by default one critic) per muscle group.

    Args:
        obs_indices: per group, the flat-observation indices its sub-network reads.
        action_indices: per group, the action indices it outputs (a partition of the actions).
        group_names: optional names, for logs and saved models.
        net_arch: hidden widths of *each group's* sub-network: a list (actor and critic) or
            ``dict(pi=[...], vf=[...])``. Default ``[24]`` (one hidden layer of 24 units per group:
            on MusashiPose-v0's 14 groups about 1/3 of SB3's default dense MlpPolicy).
        critic: ``"grouped"`` (value = sum of per-group values) or ``"full"`` (a dense critic
            over the whole observation with the ``vf`` widths).
        action_dist: ``"gaussian"`` (default: SB3's, clipped to the bounds), ``"beta"`` or
            ``"sigmoid"`` (see :mod:`grouping.learn.distributions`); the distribution's
            parameters of group ``g``'s muscles come from group ``g``'s head only.
        action_dist_kwargs: arguments of that distribution.
        Other arguments as :class:`stable_baselines3.common.policies.ActorCriticPolicy`
        (``use_sde`` is not supported).
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule,
        net_arch: Any = None,
        activation_fn: type[nn.Module] = nn.Tanh,
        *args: Any,
        obs_indices: Sequence[Sequence[int]] | None = None,
        action_indices: Sequence[Sequence[int]] | None = None,
        group_names: Sequence[str] | None = None,
        critic: Literal["grouped", "full"] = "grouped",
        action_dist: str = "gaussian",
        action_dist_kwargs: Mapping[str, Any] | None = None,
        **kwargs: Any,
    ):
        _init_groups(self, observation_space, action_space, obs_indices, action_indices, group_names, critic,
                     kwargs.get("use_sde", False))
        self._set_activation_dist(action_dist, action_dist_kwargs, action_space)
        self.pi_arch, self.vf_arch = _split_arch(net_arch, GROUPED_PPO_ARCH)
        super().__init__(observation_space, action_space, lr_schedule, dict(pi=self.pi_arch, vf=self.vf_arch), activation_fn, *args, **kwargs)

    @property
    def n_groups(self) -> int:
        return len(self.obs_indices)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = _GroupedMlpExtractor(
            self.obs_indices, self.pi_arch, self.vf_arch, self.activation_fn, self.critic_kind, self.features_dim
        )

    def _build(self, lr_schedule) -> None:
        self._build_mlp_extractor()
        self._replace_action_dist()
        if not isinstance(self.action_dist, (DiagGaussianDistribution, BetaDistribution)):
            raise NotImplementedError(f"GroupedActorCriticPolicy supports Box actions only, got {self.action_dist}")
        g = len(self.obs_indices)
        n = int(self.action_space.shape[0])
        pi_in = self.mlp_extractor.policy_net.out_sizes
        if isinstance(self.action_dist, BetaDistribution):  # (x_alpha, x_beta) of group g's muscles
            self.action_net = GroupedHead(pi_in, [list(ix) + [n + i for i in ix] for ix in self.action_indices])
        else:
            self.action_net = GroupedHead(pi_in, self.action_indices)
            self.log_std = nn.Parameter(th.ones(n) * self.log_std_init, requires_grad=True)
        group_of_action = th.empty(n, dtype=th.long)
        for k, ix in enumerate(self.action_indices):
            group_of_action[list(ix)] = k
        self.register_buffer("group_of_action", group_of_action, persistent=False)
        if self.critic_kind == "grouped":
            self.value_net = GroupedSum(self.mlp_extractor.value_net.out_sizes)
        else:
            self.value_net = nn.Linear(self.mlp_extractor.latent_dim_vf, 1)
        if self.ortho_init:
            _init(self.mlp_extractor, np.sqrt(2))
            _init(self.action_net, 0.01)
            _init(self.value_net, 1.0)
        logger.debug("grouped actor-critic: %d groups, %d parameters", g, count_parameters(self))
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)

    def group_sum(self, per_action: th.Tensor) -> th.Tensor:
        """``(B, n_actions)`` → ``(B, G)``: per-action values summed over each group's muscles."""
        out = per_action.new_zeros(per_action.shape[0], self.n_groups)
        return out.index_add_(1, self.group_of_action, per_action)

    def _group_values(self, latent_vf: th.Tensor) -> th.Tensor:
        if self.critic_kind != "grouped":
            raise ValueError("per-group values need critic='grouped' (one value head per group)")
        return self.value_net.linear(latent_vf)[..., 0]

    def values_by_group(self, latent_vf: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Total ``(B,)`` and per-group ``(B, G)`` values: the value heads' own with the grouped
        critic; with the dense one its value in ``G`` equal shares (what the shared advantage
        needs: the sum is the value; per-group advantages refuse a dense critic)."""
        if self.critic_kind == "grouped":
            group_values = self._group_values(latent_vf)
            return group_values.sum(dim=1), group_values
        values = self.value_net(latent_vf)[:, 0]
        return values, values[:, None].expand(-1, self.n_groups) / self.n_groups

    def predict_group_values(self, obs: th.Tensor) -> th.Tensor:
        """Per-group values ``(B, G)`` (their sum is :meth:`predict_values`)."""
        features = self.extract_features(obs, self.vf_features_extractor)
        return self._group_values(self.mlp_extractor.forward_critic(features))

    def evaluate_actions_grouped(self, obs: th.Tensor, actions: th.Tensor) -> tuple[th.Tensor, th.Tensor, th.Tensor | None]:
        """Per-group values ``(B, G)``, per-group log-probabilities ``(B, G)`` (the sum over each
        group's actions) and the entropy ``(B,)`` (``None`` without a closed form)."""
        features = self.extract_features(obs)
        latent_pi, latent_vf = self.mlp_extractor(features)
        distribution = self._get_action_dist_from_latent(latent_pi)
        log_prob = self.group_sum(log_prob_per_action(distribution, actions))
        return self.values_by_group(latent_vf)[1], log_prob, distribution.entropy()

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = _with_group_parameters(self, super()._get_constructor_parameters(), vf=self.vf_arch)
        return self._dist_constructor_parameters(data)


def transfer_grouped_policy(source: GroupedActorCriticPolicy, target: GroupedActorCriticPolicy,
                            action_map: Sequence[int], new_means: Sequence[float] | None = None) -> dict[str, int]:
    """Copy a trained grouped policy into one over another action vector of the same groups.

    ``action_map[j]`` is the ``source`` action that target action ``j`` continues, or −1 for a
    new action (:func:`grouping.learn.commands.command_correspondence` gives it for two group
    command spaces). The trunks, the critic and, per kept action, its head outputs (the Beta's
    ``(x_α, x_β)`` or the Gaussian's mean and log-std) are copied. A new action's head outputs are
    set to 0: a Beta then sits at its initial distribution (a command's neutral value under
    :meth:`~grouping.learn.commands.GroupCommandAction.action_dist_kwargs`), a Gaussian at mean
    0, or at ``new_means[j]`` when given (one value per target action; e.g. the wrapper's
    ``neutral_command``; Gaussian heads only). With the same initial distributions for kept
    actions, ``target`` then acts exactly as ``source`` on them.

    Both policies must read the same observations with the same groups and hidden widths, and a
    kept action must stay in its group; anything else is a ``ValueError`` naming it. Returns
    ``{"kept": ..., "new": ...}`` (action counts).
    """
    for p in (source, target):
        if not isinstance(p, GroupedActorCriticPolicy):
            raise TypeError(f"transfer_grouped_policy needs GroupedActorCriticPolicy, got {type(p).__name__}")
    if source.obs_indices != target.obs_indices:
        raise ValueError("the two policies' groups read different observations")
    if type(source.action_dist) is not type(target.action_dist):
        raise ValueError(f"action distributions differ: {type(source.action_dist).__name__} and "
                         f"{type(target.action_dist).__name__}")
    if (source.pi_arch, source.vf_arch, source.critic_kind) != (target.pi_arch, target.vf_arch, target.critic_kind):
        raise ValueError(f"hidden widths or critics differ: actor {source.pi_arch} / {target.pi_arch}, critic "
                         f"{source.critic_kind} {source.vf_arch} / {target.critic_kind} {target.vf_arch}")
    n_src, n_tgt = int(source.action_space.shape[0]), int(target.action_space.shape[0])
    amap = np.asarray(action_map, dtype=np.int64)
    if amap.shape != (n_tgt,) or amap.max(initial=-1) >= n_src or amap.min(initial=0) < -1:
        raise ValueError(f"action_map must hold {n_tgt} entries in [-1, {n_src}), got shape {amap.shape}")
    kept = amap >= 0
    beta = isinstance(target.action_dist, BetaDistribution)
    if new_means is not None:
        if beta:
            raise ValueError("new_means is for Gaussian heads: a Beta head's new actions start at its initial "
                             "distribution (action_dist_kwargs)")
        new_means = np.asarray(new_means, dtype=np.float32)
        if new_means.shape != (n_tgt,):
            raise ValueError(f"new_means must hold {n_tgt} values, got shape {new_means.shape}")
    if len(set(amap[kept].tolist())) != int(kept.sum()):
        raise ValueError("action_map maps two target actions to one source action")
    src_group = source.group_of_action.cpu().numpy()
    tgt_group = target.group_of_action.cpu().numpy()
    moved = np.flatnonzero(kept & (src_group[np.maximum(amap, 0)] != tgt_group))
    if moved.size:
        j = int(moved[0])
        raise ValueError(f"target action {j} (group {target.group_names[tgt_group[j]]!r}) continues source action "
                         f"{amap[j]} of group {source.group_names[src_group[amap[j]]]!r}")
    with th.no_grad():
        target.mlp_extractor.load_state_dict(source.mlp_extractor.state_dict())
        target.value_net.load_state_dict(source.value_net.state_dict())
        # head outputs: the Beta's (x_alpha, x_beta) of action i are outputs i and n + i
        per_action = 2 if beta else 1
        src_out = np.concatenate([np.where(kept, amap + r * n_src, -1) for r in range(per_action)])
        src_w, src_b = source.action_net.linear._padded()
        tgt_w, tgt_b = (t.clone() for t in target.action_net.linear._padded())
        s_pos, t_pos = source.action_net.position, target.action_net.position
        s_o, t_o = src_w.shape[2], tgt_w.shape[2]
        for j, s in enumerate(src_out.tolist()):
            g, k = divmod(int(t_pos[j]), t_o)
            if s < 0:
                tgt_w[g, :, k] = 0.0
                tgt_b[g, 0, k] = 0.0 if new_means is None else float(new_means[j])
            else:
                gs, ks = divmod(int(s_pos[s]), s_o)
                tgt_w[g, :, k], tgt_b[g, 0, k] = src_w[gs, :, ks], src_b[gs, 0, ks]
        target.action_net.linear.load_padded(tgt_w, tgt_b)
        if hasattr(target, "log_std"):
            log_std = target.log_std.detach().clone()
            log_std[th.as_tensor(np.flatnonzero(kept))] = source.log_std[th.as_tensor(amap[kept])]
            target.log_std.copy_(log_std)
    return {"kept": int(kept.sum()), "new": int((~kept).sum())}


class _GroupedActor(Actor):
    """SAC actor whose trunk, mean and log-std heads are per group."""

    def __init__(self, *args: Any, obs_indices, action_indices, **kwargs: Any):
        super().__init__(*args, **kwargs)
        arch = list(self.net_arch)
        if not arch:
            raise ValueError("GroupedSACPolicy needs at least one hidden layer per group")
        self.latent_pi = GroupedMLP(obs_indices, arch, self.activation_fn)
        sizes = self.latent_pi.out_sizes
        self.mu = GroupedHead(sizes, action_indices)
        self.log_std = GroupedHead(sizes, action_indices)


class _GroupedCritic(ContinuousCritic):
    """SAC critic: each Q-network is a sum of per-group Q_g(obs_g + shared, a_g)."""

    def __init__(self, *args: Any, obs_indices, action_indices, **kwargs: Any):
        super().__init__(*args, **kwargs)
        if args:
            raise TypeError("_GroupedCritic takes keyword arguments only (as SACPolicy passes them)")
        obs_dim = int(kwargs["features_dim"])
        q_indices = [list(o) + [obs_dim + a for a in acts] for o, acts in zip(obs_indices, action_indices)]
        arch = list(kwargs["net_arch"])
        if not arch:
            raise ValueError("GroupedSACPolicy needs at least one hidden critic layer per group")
        self.q_networks = []
        for idx in range(self.n_critics):
            trunk = GroupedMLP(q_indices, arch, kwargs.get("activation_fn", nn.ReLU))
            q_net = nn.Sequential(trunk, GroupedSum(trunk.out_sizes))
            self.add_module(f"qf{idx}", q_net)
            self.q_networks.append(q_net)


class GroupedSACPolicy(SACPolicy):
    """SAC policy whose actor is one sub-network per muscle group (and by default the critics too).

    Args:
        obs_indices, action_indices, group_names: as :class:`GroupedActorCriticPolicy`.
        net_arch: hidden widths of each group's sub-network, a list or ``dict(pi=..., qf=...)``.
            Default ``[64, 64]``.
        critic: ``"grouped"`` (each Q = sum of per-group Q_g) or ``"full"`` (SB3's dense critic
            with the ``qf`` widths).
        Other arguments as :class:`stable_baselines3.sac.policies.SACPolicy` (no ``use_sde``).
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule,
        net_arch: Any = None,
        *args: Any,
        obs_indices: Sequence[Sequence[int]] | None = None,
        action_indices: Sequence[Sequence[int]] | None = None,
        group_names: Sequence[str] | None = None,
        critic: Literal["grouped", "full"] = "grouped",
        **kwargs: Any,
    ):
        _init_groups(self, observation_space, action_space, obs_indices, action_indices, group_names, critic,
                     kwargs.get("use_sde", False))
        self.pi_arch, self.qf_arch = _split_arch(net_arch, GROUPED_SAC_ARCH)
        super().__init__(observation_space, action_space, lr_schedule, dict(pi=self.pi_arch, qf=self.qf_arch), *args, **kwargs)

    def make_actor(self, features_extractor=None) -> Actor:
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return _GroupedActor(**actor_kwargs, obs_indices=self.obs_indices, action_indices=self.action_indices).to(self.device)

    def make_critic(self, features_extractor=None) -> ContinuousCritic:
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        if self.critic_kind == "full":
            return ContinuousCritic(**critic_kwargs).to(self.device)
        return _GroupedCritic(**critic_kwargs, obs_indices=self.obs_indices, action_indices=self.action_indices).to(self.device)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return _with_group_parameters(self, super()._get_constructor_parameters(), qf=self.qf_arch)


def grouped_policy_kwargs(
    env: gym.Env | VecEnv,
    groups: Mapping[str, Sequence[str]] | str | os.PathLike,
    *,
    overlap: str = "first",
    **extra: Any,
) -> dict[str, Any]:
    """``policy_kwargs`` for :class:`GroupedActorCriticPolicy` / :class:`GroupedSACPolicy`.

    ``env`` is the flat musclegym env or a VecEnv of them (SB3's ``DummyVecEnv`` /
    ``SubprocVecEnv``, possibly under ``VecNormalize``): the layout is read from its first env.
    ``groups`` is a mapping or a grouping file; ``overlap`` resolves muscles listed in two
    groups (see :mod:`grouping.learn.wrappers`); ``extra`` (e.g. ``net_arch``, ``critic``,
    ``action_dist``) is added.
    """
    from grouping.learn.wrappers import GroupLayout

    if isinstance(env.observation_space, spaces.Dict):
        raise TypeError(_DICT_MESSAGE.format(name="GroupedActorCriticPolicy (or GroupedSACPolicy)"))
    if isinstance(env, VecEnv):
        attrs = {}
        for attr in ("muscle_names", "observation_structure", "per_muscle_observations"):
            try:
                attrs[attr] = env.get_attr(attr, indices=[0])[0]
            except AttributeError:
                raise TypeError(f"the VecEnv's envs have no {attr!r}: not musclegym envs") from None
        layout = GroupLayout.from_structure(groups, attrs["muscle_names"], attrs["observation_structure"],
                                            attrs["per_muscle_observations"], overlap=overlap)
        if env.observation_space.shape != (layout.obs_size,):
            raise ValueError(f"observation_structure sums to {layout.obs_size} but the VecEnv's observation "
                             f"space has shape {env.observation_space.shape}")
        if env.action_space.shape != (len(layout.muscle_names),):
            raise ValueError(f"the VecEnv's action shape {env.action_space.shape} is not one value per muscle "
                             f"({len(layout.muscle_names)})")
    else:
        layout = GroupLayout.from_env(env, groups, overlap=overlap)
    kwargs = layout.policy_kwargs()
    kwargs.update(extra)
    return kwargs
