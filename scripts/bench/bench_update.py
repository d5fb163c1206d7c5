"""Benchmark: one PPO update (``model.train()``: ``n_epochs`` × minibatches) with the closed-form
Beta of :class:`grouping.learn.distributions.BetaDistribution` vs torch's ``Beta`` (defined here:
the same class with the log-probability and the entropy taken from ``torch.distributions.Beta``,
as it was before the closed form), same model, same rollout, same gradients to float32 precision.
With ``--policy grouped`` (the per-group policy, ``GroupedPPO`` with the shared advantage) a third
version is the baseline of both changes: torch's ``Beta`` and the per-group inputs and outputs
gathered by advanced indexing (``x[:, index]``, as ``GroupedMLP`` / ``GroupedHead`` did before
``index_select``; the same values).

    python scripts/bench/bench_update.py [--env musclegym/MusashiPose-v0] [--policy grouped] [--repeats 5]

The two versions take turns on the same filled rollout buffer (a fresh copy of the model's
parameters and optimiser each time), and the best of ``--repeats`` is kept for each, so a busy
neighbour on a shared machine slows both alike. Prints both times and their ratio.
"""
from __future__ import annotations

import copy
import time
import types
from dataclasses import dataclass
from typing import Literal

import torch
import tyro
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

import musclegym  # noqa: F401  (registers the ids)
from grouping.learn.distributions import BetaDistribution
from grouping.learn.policies import (ActivationActorCriticPolicy, GroupedActorCriticPolicy, GroupedHead, GroupedMLP,
                                     grouped_policy_kwargs)
from grouping.learn.ppo import GroupedPPO
from musclegym.model import body_groups_path


@dataclass
class Args:
    env: str = "musclegym/MusashiPose-v0"
    """Gymnasium id of the musclegym environment."""
    policy: Literal["full", "grouped"] = "full"
    """The dense policy (SB3's PPO) or the per-group one over the body's groups (GroupedPPO, shared advantage)."""
    n_envs: int = 8
    rollout: int = 1024
    """Env steps per update (all envs together)."""
    batch_size: int = 256
    n_epochs: int = 10
    repeats: int = 5
    """Timing repeats of each version (the best is kept)."""
    seed: int = 0


class TorchBetaDistribution(BetaDistribution):
    """The reference: log-probability and entropy from ``torch.distributions.Beta``."""

    def log_prob_per_action(self, actions: torch.Tensor) -> torch.Tensor:
        return self.distribution.log_prob(self._clamp(actions))

    def entropy(self) -> torch.Tensor:
        return self.distribution.entropy().sum(dim=-1)


def _mlp_by_advanced_indexing(self: GroupedMLP, x: torch.Tensor) -> torch.Tensor:
    x = torch.nn.functional.pad(x[:, : self.input_dim], (0, 1))
    return self.net(x[:, self.gather])


def _head_by_advanced_indexing(self: GroupedHead, latent: torch.Tensor) -> torch.Tensor:
    y = self.linear(latent)
    return y.reshape(y.shape[0], -1)[:, self.position]


def _use_advanced_indexing(model: PPO, on: bool) -> None:
    for module in model.policy.modules():
        replacement = {GroupedMLP: _mlp_by_advanced_indexing, GroupedHead: _head_by_advanced_indexing}.get(type(module))
        if replacement is not None:
            if on:
                module.forward = types.MethodType(replacement, module)
            else:
                module.__dict__.pop("forward", None)  # back to the class's forward


def timed_update(model: PPO, dist_class: type, state: dict, advanced_indexing: bool = False) -> float:
    model.policy.load_state_dict(state["policy"])
    model.policy.optimizer.load_state_dict(state["optimizer"])
    model.policy.action_dist.__class__ = dist_class
    _use_advanced_indexing(model, advanced_indexing)
    t0 = time.perf_counter()
    model.train()
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> dict:
    args = tyro.cli(Args, args=argv)
    torch.set_num_threads(1)
    venv = VecNormalize(make_vec_env(args.env, n_envs=args.n_envs, seed=args.seed))
    common = dict(n_steps=args.rollout // args.n_envs, batch_size=args.batch_size, n_epochs=args.n_epochs,
                  seed=args.seed, verbose=0, device="cpu")
    if args.policy == "full":
        model = PPO(ActivationActorCriticPolicy, venv, policy_kwargs=dict(action_dist="beta"), **common)
    else:
        body = venv.get_attr("body", indices=[0])[0]
        kwargs = grouped_policy_kwargs(venv, body_groups_path(body), action_dist="beta")
        model = GroupedPPO(GroupedActorCriticPolicy, venv, policy_kwargs=kwargs, advantage="shared", **common)
    model.learn(args.rollout)  # fills the rollout buffer (and runs one update)
    state = {"policy": copy.deepcopy(model.policy.state_dict()),
             "optimizer": copy.deepcopy(model.policy.optimizer.state_dict())}
    versions = {"closed form": (BetaDistribution, False), "torch Beta": (TorchBetaDistribution, False)}
    if args.policy == "grouped":
        versions["torch Beta, x[:, index]"] = (TorchBetaDistribution, True)
    times = {k: [] for k in versions}
    for _ in range(args.repeats):
        for name, (dist_class, indexing) in versions.items():
            times[name].append(timed_update(model, dist_class, state, indexing))
    best = {k: min(v) for k, v in times.items()}
    steps = args.n_epochs * -(-args.rollout // args.batch_size)
    print(f"{args.env}: one PPO update = {steps} minibatch steps of {args.batch_size} "
          f"({args.n_epochs} epochs over {args.rollout} env steps), {args.policy} Beta policy, one torch thread")
    for k, v in best.items():
        print(f"  {k:24s} {v * 1e3:7.1f} ms  ({v / steps * 1e3:.2f} ms per minibatch)")
    for k in list(best)[1:]:
        print(f"  ratio {k} / closed form: {best[k] / best['closed form']:.2f}x")
    return best


if __name__ == "__main__":
    main()
