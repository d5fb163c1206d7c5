"""Per-group policies on Ray RLlib: one PPO policy per muscle group, RLlib's multi-agent API.

The PettingZoo view :class:`grouping.learn.multiagent.GroupedMuscleParallelEnv` makes every muscle
group an agent with its own observation (its muscles' blocks + the task blocks), its own action
(its muscles' activations) and, on Pose tasks, its own reward (the sum of its muscles'
``info["muscle_reward"]``). :func:`grouped_ppo_config` puts one RLModule per group into RLlib's
policy map and maps every agent to its own module (``policy_mapping_fn``: agent ``g`` → policy
``g``), so each group has its own actor, its own value function trained on its own reward, its
own optimizer and loss — independent PPO learners. Ray spreads the work: ``num_env_runners``
rollout workers and ``num_learners`` learner workers, each an actor Ray may place on another core
or node (docs/ray.md).

RLlib's **new API stack** (RLModule / Learner / EnvRunner with ConnectorV2, PPO's default in the Ray
version tested, 2.61) is used: it has the multi-agent RLModule spec per policy, a multi-agent
observation-normalising connector (:class:`ray.rllib.connectors.env_to_module.MeanStdFilter`, the
counterpart of SB3's ``VecNormalize`` in ``scripts/train.py``) and no deprecation warnings. The
old stack (``ModelV2`` / ``RolloutWorker``) is deprecated in Ray 2.x and not needed here.

Ray is an optional dependency (``pip install "musclegym[ray]"``); this module imports it only
inside its functions. Ray workers are fresh processes that do not inherit the Gymnasium
registry, so the env factory :func:`make_grouped_env` imports :mod:`musclegym` itself.
"""
from __future__ import annotations

import functools
import logging
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

logger = logging.getLogger(__name__)

__all__ = [
    "ENV_NAME",
    "make_grouped_env",
    "register_grouped_env",
    "own_policy",
    "grouped_ppo_config",
    "evaluate_grouped",
    "module_parameter_counts",
]

ENV_NAME = "musclegym_grouped"
"""Name under which :func:`register_grouped_env` registers the env factory with Ray Tune."""

_ENV_KEYS = ("env_id", "groups", "overlap", "trial", "reward", "make_kwargs", "reset_seeds")


def _require_ray():
    try:
        import ray  # noqa: F401
        from ray.rllib.algorithms.ppo import PPOConfig  # noqa: F401
    except ImportError as err:  # pragma: no cover - exercised only without the extra
        raise ImportError(
            "Ray RLlib is not installed: pip install 'musclegym[ray]' (or pip install 'ray[rllib]')"
        ) from err


def _grouped_parallel_env(config: Mapping[str, Any]):
    import musclegym  # noqa: F401  (registers the ids inside a fresh Ray worker)
    from grouping.learn.multiagent import GroupedMuscleParallelEnv

    unknown = set(config) - set(_ENV_KEYS)
    if unknown:
        raise ValueError(f"env_config has unknown key(s) {sorted(unknown)}; known: {', '.join(_ENV_KEYS)}")
    if "env_id" not in config or "groups" not in config:
        raise ValueError("env_config needs 'env_id' (a musclegym id) and 'groups' (a mapping or a grouping file)")
    return GroupedMuscleParallelEnv(
        config["env_id"], config["groups"], overlap=config.get("overlap", "auto"), trial=config.get("trial"),
        reward=config.get("reward", "auto"), **dict(config.get("make_kwargs") or {}),
    )


def make_grouped_env(config: Mapping[str, Any]):
    """Ray env factory: an RLlib ``MultiAgentEnv`` over :class:`GroupedMuscleParallelEnv`.

    ``config`` (RLlib's ``env_config``): ``env_id``, ``groups`` (a mapping, a
    :class:`~grouping.learn.wrappers.Grouping`, or a file path readable on the worker's
    machine), optional ``overlap``, ``trial``, ``reward``, ``make_kwargs`` (for
    ``gymnasium.make``) and ``reset_seeds`` (a list: the ``k``-th reset uses
    ``reset_seeds[k % len]``, whatever seed RLlib passes — fixed targets for evaluation runners).
    """
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    par = _grouped_parallel_env(config)
    seeds = config.get("reset_seeds")

    class _GroupedMuscleEnv(ParallelPettingZooEnv):
        def __init__(self, env):
            self._seeds = list(seeds) if seeds else None
            self._k = 0
            super().__init__(env)

        def reset(self, *, seed=None, options=None):
            if self._seeds:
                seed = int(self._seeds[self._k % len(self._seeds)])
                self._k += 1
            obs, info = self.par_env.reset(seed=seed, options=options)
            return obs, info or {}

        def render(self):
            return self.par_env.render()

    return _GroupedMuscleEnv(par)


def register_grouped_env(name: str = ENV_NAME) -> str:
    """Register :func:`make_grouped_env` with Ray Tune under ``name``; returns ``name``."""
    _require_ray()
    from ray.tune.registry import register_env

    register_env(name, make_grouped_env)
    return name


def own_policy(agent_id: str, episode: Any = None, **kwargs: Any) -> str:
    """RLlib ``policy_mapping_fn``: every group's agent uses the policy of the same name."""
    return agent_id


def grouped_ppo_config(
    env_id: str,
    groups: Mapping[str, Any] | str | os.PathLike,
    *,
    overlap: str = "auto",
    trial: int | None = None,
    reward: str = "auto",
    make_kwargs: Mapping[str, Any] | None = None,
    seed: int = 0,
    hidden: Sequence[int] = (24,),
    lr: float = 3e-4,
    gamma: float = 0.99,
    lambda_: float = 0.95,
    train_batch_size: int = 2048,
    minibatch_size: int = 64,
    num_epochs: int = 10,
    clip_param: float = 0.2,
    vf_loss_coeff: float = 0.5,
    grad_clip: float | None = 0.5,
    normalize_observations: bool = True,
    num_env_runners: int = 0,
    num_learners: int = 0,
    num_cpus_per_env_runner: float = 1,
    num_gpus_per_learner: float = 0,
):
    """An RLlib ``PPOConfig`` training one PPO policy per muscle group.

    Defaults mirror ``scripts/train.py``'s PPO as of commit 9afd21c (rollout 2048 steps, minibatch 64, 10 epochs, lr
    3e-4, γ 0.99, λ 0.95, clip 0.2, value coefficient 0.5, gradient norm 0.5, no KL penalty,
    observation normalisation) with one tanh MLP of ``hidden`` per group for the actor and one
    for the critic. ``num_env_runners=0`` and ``num_learners=0`` sample and learn in the driver
    process ("local mode": what the tests use); raise them to spread rollouts and updates over
    Ray workers. Evaluate with :func:`evaluate_grouped` (seeded episodes, deterministic actions).

    Returns:
        A ``ray.rllib.algorithms.ppo.PPOConfig``; ``config.build_algo()`` builds the algorithm.
    """
    _require_ray()
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from grouping.learn.wrappers import read_grouping

    # read here, sent by value: workers on other nodes need no copy of the grouping file
    env_config = {"env_id": env_id, "groups": read_grouping(groups, trial=trial), "overlap": overlap, "trial": None,
                  "reward": reward, "make_kwargs": dict(make_kwargs or {})}
    probe = _grouped_parallel_env(env_config)  # validates the grouping here, with a clear error
    agents = list(probe.possible_agents)
    probe.close()
    name = register_grouped_env()
    model = DefaultModelConfig(fcnet_hiddens=list(hidden), fcnet_activation="tanh", vf_share_layers=False)
    config = (
        PPOConfig()
        .environment(name, env_config=env_config)
        .framework("torch")
        .env_runners(num_env_runners=num_env_runners, num_envs_per_env_runner=1,
                     num_cpus_per_env_runner=num_cpus_per_env_runner, rollout_fragment_length="auto")
        .learners(num_learners=num_learners, num_gpus_per_learner=num_gpus_per_learner)
        .multi_agent(policies=set(agents), policy_mapping_fn=own_policy, policies_to_train=list(agents))
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={g: RLModuleSpec(model_config=model) for g in agents}))
        .training(lr=lr, gamma=gamma, lambda_=lambda_, train_batch_size_per_learner=train_batch_size,
                  minibatch_size=minibatch_size, num_epochs=num_epochs, clip_param=clip_param,
                  vf_loss_coeff=vf_loss_coeff, grad_clip=grad_clip, grad_clip_by="global_norm",
                  use_kl_loss=False, entropy_coeff=0.0, vf_clip_param=float("inf"))
        .debugging(seed=seed, log_level="WARN")
    )
    if normalize_observations:
        config = config.env_runners(env_to_module_connector=_mean_std_filter)
    return config


@functools.lru_cache(maxsize=None)
def _per_agent_mean_std_filter_class():
    """RLlib's multi-agent ``MeanStdFilter`` with a merge that checks each agent against itself.

    Ray 2.61's ``MeanStdFilter.merge_states`` (run when several env runners' statistics are
    merged) asserts that every agent's filter has the *first* agent's observation shape, so it
    fails for groups of different sizes — exactly the per-group case. This subclass merges each
    agent's running statistics into that agent's filter, checking shapes per agent.
    """
    import tree
    from ray.rllib.connectors.env_to_module import MeanStdFilter
    from ray.rllib.utils.filter import MeanStdFilter as _RunningFilter
    from ray.rllib.utils.filter import RunningStat

    class PerAgentMeanStdFilter(MeanStdFilter):
        def merge_states(self, states):
            if self._filters is None:
                self._init_new_filters()
            for state in states:
                for agent_id, agent_state in state.items():
                    mine = self._filters[agent_id]
                    if not np.array_equal(np.asarray(agent_state["shape"]), np.asarray(mine.shape)):
                        raise ValueError(f"observation statistics of agent {agent_id!r} have shape "
                                         f"{agent_state['shape']}, expected {mine.shape}")
                    incoming = _RunningFilter(agent_state["shape"], demean=agent_state["de_mean_to_zero"],
                                              destd=agent_state["de_std_to_one"], clip=agent_state["clip_by_value"])
                    incoming.buffer = tree.unflatten_as(
                        agent_state["shape"], [RunningStat.from_state(st) for st in agent_state["running_stats"]]
                    )
                    mine.apply_changes(incoming, with_buffer=False)
            return MeanStdFilter._get_state_from_filters(self._filters)

    return PerAgentMeanStdFilter


def _mean_std_filter(env=None, spaces=None, device=None):
    return _per_agent_mean_std_filter_class()(multi_agent=True)


def module_parameter_counts(algo) -> dict[str, dict[str, int]]:
    """Per group: parameters of its RLModule in total and in its actor (actor encoder + policy head)."""
    out = {}
    for g in sorted(algo.config.policies, key=str):
        module = algo.get_module(g)
        total = sum(p.numel() for p in module.parameters())
        actor = sum(p.numel() for n, p in module.named_parameters() if n.startswith(("encoder.actor_encoder.", "pi.")))
        out[str(g)] = {"parameters": int(total), "actor_parameters": int(actor)}
    return out


def evaluate_grouped(algo, env_id: str, groups: Any, n_episodes: int, seed: int, *, overlap: str = "auto",
                     trial: int | None = None, make_kwargs: Mapping[str, Any] | None = None) -> np.ndarray:
    """Deterministic env returns of a trained per-group algorithm on episodes reset with seeds ``seed + i``.

    Runs the :class:`GroupedMuscleParallelEnv` here, normalises each agent's observation with the
    training env runner's ``MeanStdFilter`` statistics (not updated), takes the mean action of
    each group's RLModule and sums the agents' rewards (= the env reward on Pose tasks), so the
    number is comparable with ``scripts/train.py``'s ``eval_return_mean``.
    """
    import torch
    from ray.rllib.connectors.env_to_module import MeanStdFilter
    from ray.rllib.core.columns import Columns
    from ray.rllib.utils.spaces.space_utils import unsquash_action

    env = _grouped_parallel_env({"env_id": env_id, "groups": groups, "overlap": overlap, "trial": trial,
                                 "reward": "auto", "make_kwargs": dict(make_kwargs or {})})
    runner = algo.env_runner_group.local_env_runner if algo.env_runner_group is not None else algo.env_runner
    filters = None
    pipeline = getattr(runner, "_env_to_module", None)
    for piece in getattr(pipeline, "connectors", []):
        if isinstance(piece, MeanStdFilter):
            if piece._filters is None:
                piece._init_new_filters()
            filters = piece._filters
    modules = {g: algo.get_module(g) for g in env.possible_agents}
    normalize_actions = bool(algo.config.normalize_actions)
    returns = []
    for i in range(n_episodes):
        obs, _ = env.reset(seed=seed + i)
        total, done = 0.0, False
        while not done:
            actions = {}
            for g, o in obs.items():
                x = filters[g](o, update=False) if filters is not None else o
                with torch.no_grad():
                    out = modules[g].forward_inference({Columns.OBS: torch.as_tensor(np.asarray(x, np.float32))[None]})
                dist = modules[g].get_inference_action_dist_cls().from_logits(out[Columns.ACTION_DIST_INPUTS])
                a = dist.to_deterministic().sample()[0].numpy()
                space = env.action_space(g)
                a = unsquash_action(a, space) if normalize_actions else a
                actions[g] = np.clip(a, space.low, space.high).astype(space.dtype)
            obs, rewards, term, trunc, _ = env.step(actions)
            total += float(sum(rewards.values()))
            done = all(term.values()) or all(trunc.values())
        returns.append(total)
    env.close()
    return np.asarray(returns)
