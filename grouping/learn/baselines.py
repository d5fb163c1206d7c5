"""Reference controllers: how far a learned policy got, on the same evaluation episodes.

Three controllers, none of them learned, evaluated on fixed reset seeds (default 100–103, the
seeds every comparison in ``docs/results.md`` evaluates on):

* ``zero`` — every activation 0;
* ``random`` — activations uniform in ``[0, 1]`` (a seeded generator);
* ``proportional`` — the per-muscle rule ``a_i = clip(bias + gain · (l_i − l*_i) / span_i, 0, 1)``
  (Pose tasks only: it needs target lengths): a muscle longer than its target pulls, one
  shorter relaxes. Each muscle's rule reads only that muscle, so any per-group policy can
  represent it exactly. It is a reference point, not an upper bound.

:func:`reference_returns` returns, per controller, the mean and std of the return over the
episodes and the mean final ``length_error`` (Pose) / ``distance`` (Reach).
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["EVAL_SEEDS", "proportional_action", "reference_returns", "REFERENCE_CONTROLLERS"]

EVAL_SEEDS = (100, 101, 102, 103)
REFERENCE_CONTROLLERS = ("zero", "random", "proportional")


def proportional_action(env: gym.Env, gain: float = 2.0, bias: float = 0.05) -> np.ndarray:
    """The proportional controller's action for a Pose env's current state (true lengths)."""
    u = env.unwrapped
    if not hasattr(u, "target_length"):
        raise TypeError(f"{type(u).__name__} has no target_length: the proportional controller needs a Pose task")
    e = (u.muscle_length - u.target_length) / u._length_range
    return np.clip(bias + gain * e, 0.0, 1.0).astype(np.float32)


def _run(env: gym.Env, controller: str, seeds: Sequence[int], rng: np.random.Generator, gain: float,
         bias: float) -> tuple[list[float], list[float]]:
    n = env.action_space.shape[0]
    returns, finals = [], []
    for seed in seeds:
        env.reset(seed=int(seed))
        total, done, info = 0.0, False, {}
        while not done:
            if controller == "zero":
                action = np.zeros(n, dtype=np.float32)
            elif controller == "random":
                action = rng.uniform(0.0, 1.0, n).astype(np.float32)
            else:
                action = proportional_action(env, gain, bias)
            _, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
        finals.append(float(info.get("length_error", info.get("distance", np.nan))))
    return returns, finals


def reference_returns(env_id: str, seeds: Sequence[int] = EVAL_SEEDS, *, env_kwargs: dict[str, Any] | None = None,
                      seed: int = 0, gain: float = 2.0, bias: float = 0.05) -> dict[str, dict[str, Any]]:
    """``{controller: {"mean", "std", "returns", "final_error"}}`` on the episodes reset with ``seeds``.

    ``env_kwargs`` go to ``gym.make`` (e.g. ``frame_skip``, ``max_episode_steps``: evaluate the
    references in the configuration the policies ran in). The proportional controller is left
    out (not an error) for tasks without target lengths. ``seed`` seeds the random controller.
    """
    import musclegym  # noqa: F401  (registers the ids)

    env = gym.make(env_id, **(env_kwargs or {}))
    rng = np.random.default_rng(seed)
    out: dict[str, dict[str, Any]] = {}
    try:
        for controller in REFERENCE_CONTROLLERS:
            if controller == "proportional" and not hasattr(env.unwrapped, "target_length"):
                continue
            returns, finals = _run(env, controller, seeds, rng, gain, bias)
            out[controller] = dict(mean=float(np.mean(returns)), std=float(np.std(returns)), returns=returns,
                                   final_error=float(np.mean(finals)))
    finally:
        env.close()
    return out
