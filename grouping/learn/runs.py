"""A saved run of ``scripts/train.py``: what it trained on, and its policy back in the same env.

A run folder holds ``model.zip`` (PPO or SAC, full or grouped policy), ``vecnormalize.pkl``
(observation statistics, when the run normalised), ``summary.json`` (env id, env keywords,
algorithm, evaluation seeds, group commands) and ``grouping.json``. :func:`run_info` reads what
the run was, :func:`load_run` loads its model and frozen statistics, :func:`make_run_env` builds
its env (under the same :class:`~grouping.learn.commands.GroupCommandAction` when it acted
through group commands), and :func:`load_run_policy` does all three for an evaluation;
:func:`eval_curve` reads its ``eval.csv`` (the evaluation curve).
``scripts/evaluate.py`` and the development tools read runs through this module only.

Problems with a folder raise :class:`RunFolderError` naming the file and what is wrong.
"""
from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from musclegym.io import read_json

__all__ = ["RunFolderError", "command_kwargs_of", "eval_curve", "load_run", "load_run_policy", "make_run_env",
           "run_info"]

logger = logging.getLogger(__name__)


class RunFolderError(ValueError):
    """A run folder that cannot be read: the message names the file and the problem."""


def _read_json(path: Path) -> dict[str, Any]:
    return read_json(path, RunFolderError)


def eval_curve(eval_csv: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Checkpoint steps, deterministic evaluation returns and success rates of one run (its
    ``eval.csv``; success 0 where an older run did not record it)."""
    data = np.genfromtxt(eval_csv, delimiter=",", names=True, ndmin=1)
    success = data["success"] if "success" in data.dtype.names else np.zeros(len(data))
    return (np.asarray(data["step"], dtype=float), np.asarray(data["return_mean"], dtype=float),
            np.asarray(success, dtype=float))


def run_info(model_dir: str | Path, *, env: str | None = None, algo: str | None = None, seed: int | None = None,
             episodes: int | None = None, max_episode_steps: int | None = None) -> dict[str, Any]:
    """Env id, ``gym.make`` keywords, algorithm, group commands and evaluation seeds of a run folder
    (and ``args``: the training arguments its ``summary.json`` stores, ``{}`` without one).

    Each comes from the argument when given, then ``summary.json`` (``args``, as scripts/train.py
    writes it), then ``grouping.json``. The env keywords follow scripts/train.py: ``observe_error``
    on Pose tasks, ``frame_skip`` and ``episode_steps`` (→ ``max_episode_steps``) when the run
    set them, or ``env_kwargs`` when the summary stores them. ``seed`` / ``episodes`` default to
    the run's own evaluation episodes (10000 × 5 for runs that do not record them).
    """
    model_dir = Path(model_dir)
    if not model_dir.is_dir():
        raise RunFolderError(f"{model_dir}: no such run folder")
    summary_path = model_dir / "summary.json"
    summary = _read_json(summary_path) if summary_path.is_file() else {}
    saved = summary.get("args", {})
    grouping = model_dir / "grouping.json"
    env_id = env or saved.get("env") or (_read_json(grouping).get("env") if grouping.is_file() else None)
    if not env_id:
        raise RunFolderError(f"{model_dir}: no summary.json or grouping.json names the env: pass --env")
    algo = algo or saved.get("algo")
    if algo is None:
        raise RunFolderError(f"{model_dir}: no summary.json names the algorithm: pass --algo ppo or --algo sac")
    if algo not in ("ppo", "sac"):
        raise RunFolderError(f"{summary_path}: algo {algo!r} is neither ppo nor sac")
    if "env_kwargs" in summary:
        kwargs = dict(summary["env_kwargs"])
    else:
        kwargs = {"observe_error": True} if saved.get("observe_error") and "Pose" in env_id else {}
        if saved.get("frame_skip") is not None:
            kwargs["frame_skip"] = int(saved["frame_skip"])
        if saved.get("episode_steps") is not None:
            kwargs["max_episode_steps"] = int(saved["episode_steps"])
    if max_episode_steps is not None:
        kwargs["max_episode_steps"] = max_episode_steps
    # GroupedPPO saved the per-group learners; --advantage joint is SB3's PPO over a grouped policy
    grouped_ppo = (algo == "ppo" and saved.get("obs") == "grouped" and saved.get("advantage") != "joint"
                   if "obs" in saved else str(summary.get("variant", "")).startswith("grouped"))
    return {
        "model_dir": model_dir, "env": env_id, "algo": algo, "env_kwargs": kwargs, "grouped_ppo": grouped_ppo,
        "commands": summary.get("commands"), "args": saved,
        "seed": seed if seed is not None else int(saved.get("eval_seed", 10_000)),
        "episodes": episodes if episodes is not None else int(saved.get("eval_episodes") or 5),
    }


def make_run_env(env_id: str, env_kwargs: dict, command_kwargs: dict | None = None, **extra) -> gym.Env:
    """The run's env, under its :class:`~grouping.learn.commands.GroupCommandAction` when it had one."""
    env = gym.make(env_id, **env_kwargs, **extra)
    if command_kwargs is not None:
        from grouping.learn.commands import GroupCommandAction

        env = GroupCommandAction(env, **command_kwargs)
    return env


def command_kwargs_of(info: dict[str, Any]) -> dict | None:
    """The :class:`~grouping.learn.commands.GroupCommandAction` keywords of a run that acted
    through group commands (the same groups and weights), else None."""
    if not info["commands"]:
        return None
    from grouping.learn.commands import command_wrapper_kwargs

    probe = gym.make(info["env"], **info["env_kwargs"])
    try:
        return command_wrapper_kwargs(probe.unwrapped.model, info["commands"])
    finally:
        probe.close()


def load_run(model_dir: str | Path, env_id: str, algo: str, env_kwargs: dict | None = None, grouped_ppo: bool = False):
    """The model and (if saved) the frozen VecNormalize of a scripts/train.py run folder."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import grouping.learn.policies  # noqa: F401  (the grouped policy classes model.zip refers to)

    model_dir = Path(model_dir)
    env_kwargs = dict(env_kwargs or {})
    path = model_dir / "model.zip"
    if not path.is_file():
        raise RunFolderError(f"{path}: no such file (a scripts/train.py run folder holds model.zip)")
    cls = SAC if algo == "sac" else PPO
    if grouped_ppo:
        from grouping.learn.ppo import GroupedPPO as cls  # per-group advantages: its own class
    model = cls.load(path, device="cpu")
    probe = gym.make(env_id, **env_kwargs)
    expected = probe.observation_space.shape
    probe.close()
    if model.observation_space.shape != expected:
        raise RunFolderError(f"{path}: the model observes shape {model.observation_space.shape}, "
                             f"{env_id} with {env_kwargs} gives {expected}")
    normalizer = None
    stats = model_dir / "vecnormalize.pkl"
    if stats.is_file():
        normalizer = VecNormalize.load(str(stats), DummyVecEnv([lambda: gym.make(env_id, **env_kwargs)]))
        normalizer.training = False
        normalizer.norm_reward = False
    else:
        logger.info("%s: no vecnormalize.pkl, observations are used raw", model_dir)
    return model, normalizer


def load_run_policy(info: dict[str, Any], deterministic: bool = True):
    """``(info, env, act)`` of a run folder read by :func:`run_info` (``info``; a copy is returned
    with the model's class, whether it normalised and its group-command keywords), the run's env
    and its policy (:func:`~grouping.learn.evaluation.model_policy`), ready for
    :func:`~grouping.learn.evaluation.evaluate` on ``range(info["seed"], info["seed"] + info["episodes"])``."""
    from grouping.learn.evaluation import model_policy

    import musclegym  # noqa: F401  (registers the env ids)

    info = dict(info)
    model, normalizer = load_run(info["model_dir"], info["env"], info["algo"], info["env_kwargs"], info["grouped_ppo"])
    info["model_class"] = type(model).__name__
    info["normalized"] = normalizer is not None
    info["command_kwargs"] = command_kwargs_of(info)
    env = make_run_env(info["env"], info["env_kwargs"], info["command_kwargs"])
    return info, env, model_policy(model, normalizer, deterministic)
