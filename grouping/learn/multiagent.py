"""A musclegym env seen as a PettingZoo ``ParallelEnv``: every muscle group is an agent.

Agent ``g`` observes its muscles' per-muscle observations followed by the task-level ("shared")
ones (the same vector a group's sub-network reads in :mod:`grouping.learn.policies`), acts on its own
muscles, and is rewarded:

``reward="muscle"``
    the sum of ``info["muscle_reward"]`` over the muscles it actuates (Pose tasks), so the
    agents' rewards sum to the env reward;
``reward="shared"``
    the env reward, given to every agent (a fully cooperative team);
``reward="auto"`` (default)
    ``"muscle"`` when the env reports ``info["muscle_reward"]``, else ``"shared"``.

All agents end together: when the env terminates or truncates, every agent does. Agents are
the groups in grouping order (``possible_agents``), the unmoved group, if any, last.
"""
from __future__ import annotations

import functools
import logging
import os
from collections.abc import Mapping
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from grouping.learn.wrappers import Grouping, GroupLayout, OverlapRule

logger = logging.getLogger(__name__)

__all__ = ["GroupedMuscleParallelEnv"]


class GroupedMuscleParallelEnv(ParallelEnv):
    """Multi-agent view of a musclegym env, one agent per muscle group.

    Args:
        env_or_id: a musclegym env instance or a registered id (``musclegym/MusashiPose-v0``).
        groups: group name → muscle names, a grouping file or a :class:`~grouping.learn.wrappers.Grouping`
            (:mod:`grouping.learn.wrappers`: unmoved muscles are one more agent, ``"unmoved"``; a
            result's ``primary`` partition is used when its groups overlap).
        overlap: rule for muscles in two groups (:mod:`grouping.learn.wrappers`).
        trial: trial of a result file (default: the best).
        reward: ``"auto"``, ``"muscle"`` or ``"shared"`` (module docstring).
        **make_kwargs: passed to ``gymnasium.make`` when ``env_or_id`` is an id.
    """

    metadata = {"render_modes": ["human", "rgb_array", "depth_array"], "name": "grouped_muscle_v0"}

    def __init__(
        self,
        env_or_id: gym.Env | str,
        groups: Mapping[str, Any] | str | os.PathLike | Grouping,
        *,
        overlap: OverlapRule = "auto",
        trial: int | None = None,
        reward: Literal["auto", "muscle", "shared"] = "auto",
        **make_kwargs: Any,
    ):
        if reward not in ("auto", "muscle", "shared"):
            raise ValueError(f"reward must be 'auto', 'muscle' or 'shared', not {reward!r}")
        if isinstance(env_or_id, str):
            self.env = gym.make(env_or_id, **make_kwargs)
        else:
            if make_kwargs:
                raise TypeError("keyword arguments are for gymnasium.make; pass them only with an env id")
            self.env = env_or_id
        self.layout = GroupLayout.from_env(self.env, groups, overlap=overlap, trial=trial)
        self.reward_mode = reward
        self.possible_agents = list(self.layout.group_names)
        self.agents: list[str] = []
        self.render_mode = getattr(self.env, "render_mode", None)
        obs_box, act_box = self.env.observation_space, self.env.action_space
        self._agent_obs_idx = {g: self.layout.agent_obs_indices(g) for g in self.possible_agents}
        self.observation_spaces = {
            g: spaces.Box(obs_box.low[ix], obs_box.high[ix], dtype=obs_box.dtype) for g, ix in self._agent_obs_idx.items()
        }
        self.action_spaces = {
            g: spaces.Box(act_box.low[ix], act_box.high[ix], dtype=act_box.dtype)
            for g, ix in self.layout.action_indices.items()
        }
        self._n_muscles = act_box.shape[0]
        self._act_dtype = act_box.dtype
        self._last_obs: np.ndarray | None = None

    # PettingZoo requires the same space object on every call.
    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> spaces.Space:
        return self.observation_spaces[agent]

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> spaces.Space:
        return self.action_spaces[agent]

    @property
    def muscle_names(self) -> list[str]:
        return list(self.layout.muscle_names)

    def _split(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        return {g: obs[self._agent_obs_idx[g]] for g in self.agents}

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._last_obs = np.asarray(obs)
        self.agents = list(self.possible_agents)
        return self._split(np.asarray(obs)), {g: dict(info) for g in self.agents}

    def _rewards(self, reward: float, info: Mapping[str, Any]) -> dict[str, float]:
        mode = self.reward_mode
        if mode == "auto":
            mode = "muscle" if "muscle_reward" in info else "shared"
        if mode == "shared":
            return {g: float(reward) for g in self.agents}
        if "muscle_reward" not in info:
            raise KeyError("reward='muscle' needs an env that reports info['muscle_reward'] (a Pose task)")
        sums = self.layout.group_sums(info["muscle_reward"])
        if sums.ndim != 1:
            raise ValueError(f"info['muscle_reward'] has shape {np.shape(info['muscle_reward'])}, "
                             f"expected ({self._n_muscles},)")
        by_group = dict(zip(self.layout.group_names, sums.tolist()))
        return {g: by_group[g] for g in self.agents}

    def step(self, actions: Mapping[str, np.ndarray]):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode: call reset() first")
        missing = [g for g in self.agents if g not in actions]
        if missing:
            raise ValueError(f"no action for agent(s) {', '.join(missing)}")
        vec = self.layout.scatter_action(actions, self._act_dtype, what="action for agent")
        obs, reward, terminated, truncated, info = self.env.step(vec)
        self._last_obs = np.asarray(obs)
        agents = list(self.agents)
        observations = self._split(np.asarray(obs))
        rewards = self._rewards(reward, info)
        terminations = {g: bool(terminated) for g in agents}
        truncations = {g: bool(truncated) for g in agents}
        infos = {g: dict(info) for g in agents}
        if terminated or truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def render(self):
        return self.env.render()

    def close(self) -> None:
        self.env.close()

    def state(self) -> np.ndarray:
        """The last flat env observation (a global state for centralised critics)."""
        if self._last_obs is None:
            raise RuntimeError("state() before reset()")
        return self._last_obs.copy()
