"""The one seeded evaluator: a policy on the episodes reset with given seeds.

A policy here is any function ``act(obs) -> action``: a trained SB3 model
(:func:`model_policy`, observations normalised by the run's frozen ``VecNormalize``), a
reference controller (:mod:`grouping.learn.baselines`) or your own. ``scripts/train.py``'s
checkpoints, ``scripts/evaluate.py``, ``scripts/compare.py``'s reference lines and the reference
controllers all evaluate through :func:`evaluate`, so the same seeds give the same episodes
and the same numbers everywhere.

Per episode (:func:`run_episode`): the return, the length, ``success`` (``info["success"]`` at
the episode's last step: Reach, every hand within the success threshold; Pose, the RMS length
error below it), ``reached`` (success at any step: a policy that gets there and drifts away
again has ``reached`` without ``success``), the share of steps with success, the step it first
had success (``first_success_step``, 1-based), the task's error (``info["length_error"]`` on
Pose, ``info["distance"]`` on Reach) at the end and on average, and the episode's sum of every
reward term the env reports (``info["reward_*"]``, Gymnasium's convention): ``reward_terms``, so
that a return can be split into what it is made of (on Reach: how much is lost to distance, how
much to bonus steps missed).
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["ERROR_KEYS", "Policy", "evaluate", "model_policy", "run_episode"]

#: The task error each env reports in ``info``, first found wins (Pose, Reach).
ERROR_KEYS = ("length_error", "distance")
Policy = Callable[[np.ndarray], np.ndarray]


def model_policy(model, normalizer=None, deterministic: bool = True) -> Policy:
    """``act(obs)`` of an SB3 model; ``normalizer`` (a ``VecNormalize``) normalises the observation
    with its current statistics and does not update them."""

    def act(obs: np.ndarray) -> np.ndarray:
        x = normalizer.normalize_obs(obs) if normalizer is not None else obs
        return model.predict(x, deterministic=deterministic)[0]

    return act


def run_episode(env: gym.Env, act: Policy, seed: int, *, frames: list | None = None,
                frame_every: int = 1, render: Callable[[], np.ndarray] | None = None) -> dict[str, Any]:
    """One episode of ``act`` reset with ``seed``: return, length, success and error (on Reach
    also every hand's distance to its target at the end and its closest, from
    ``info["hand_distances"]``; None elsewhere).

    With ``frames``, the reset frame and every ``frame_every``-th step's frame are appended:
    ``render()`` (default ``env.render``).
    """
    render = render or env.render
    obs, _ = env.reset(seed=int(seed))
    if frames is not None:
        frames.append(render())
    total, length, successes, errors, done = 0.0, 0, [], [], False
    hands = []  # Reach: every hand's distance to its target, step by step
    error_key = None
    terms: dict[str, float] = {}
    while not done:
        obs, reward, terminated, truncated, info = env.step(act(obs))
        total += float(reward)
        length += 1
        successes.append(bool(info.get("success", False)))
        for key, value in info.items():
            if key.startswith("reward_"):
                terms[key] = terms.get(key, 0.0) + float(value)
        error_key = error_key or next((k for k in ERROR_KEYS if k in info), None)
        if error_key:
            errors.append(float(info[error_key]))
        if "hand_distances" in info:
            hands.append(np.asarray(info["hand_distances"], dtype=np.float64))
        done = terminated or truncated
        if frames is not None and length % frame_every == 0:
            frames.append(render())
    return {
        "seed": int(seed), "return": total, "length": length,
        "success": successes[-1] if successes else False,
        "reached": any(successes),
        "success_rate": float(np.mean(successes)) if successes else 0.0,
        "first_success_step": successes.index(True) + 1 if any(successes) else None,
        "error_name": error_key,
        "final_error": errors[-1] if errors else None,
        "mean_error": float(np.mean(errors)) if errors else None,
        "final_hand_distances": hands[-1].tolist() if hands else None,
        "closest_hand_distances": np.min(hands, axis=0).tolist() if hands else None,
        "reward_terms": terms,
    }


def _mean(values: Sequence[float | None]) -> float | None:
    kept = [v for v in values if v is not None]
    return float(np.mean(kept)) if kept else None


def evaluate(env: gym.Env, act: Policy, seeds: Sequence[int], *, progress: bool = False) -> dict[str, Any]:
    """``act`` on the episodes reset with ``seeds``, one after the other in ``env``.

    Returns the episodes (:func:`run_episode`) and their summary: ``return_mean``,
    ``return_std``, ``returns``, ``success`` (share of episodes that end in success),
    ``reached`` (share of episodes with success at some step), ``success_rate_mean``,
    ``first_success_step_mean`` (over the episodes that had success; None if none did),
    ``error_name``, ``final_error_mean``, ``mean_error_mean``, ``length_mean`` and
    ``reward_terms_mean`` (each ``info["reward_*"]`` term's episode sum, averaged over episodes).
    """
    if len(seeds) == 0:
        raise ValueError("evaluate needs at least one seed")
    if progress:
        from tqdm.auto import tqdm

        seeds = tqdm(list(seeds), desc="episodes")
    episodes = [run_episode(env, act, s) for s in seeds]
    returns = [e["return"] for e in episodes]
    return {
        "episodes": episodes, "seeds": [e["seed"] for e in episodes], "returns": returns,
        "return_mean": float(np.mean(returns)), "return_std": float(np.std(returns)),
        "length_mean": float(np.mean([e["length"] for e in episodes])),
        "success": float(np.mean([e["success"] for e in episodes])),
        "reached": float(np.mean([e["reached"] for e in episodes])),
        "success_rate_mean": float(np.mean([e["success_rate"] for e in episodes])),
        "error_name": episodes[0]["error_name"],
        "final_error_mean": _mean([e["final_error"] for e in episodes]),
        "mean_error_mean": _mean([e["mean_error"] for e in episodes]),
        "first_success_step_mean": _mean([e["first_success_step"] for e in episodes]),
        "reward_terms_mean": {k: float(np.mean([e["reward_terms"].get(k, 0.0) for e in episodes]))
                              for k in sorted({k for e in episodes for k in e["reward_terms"]})},
    }
