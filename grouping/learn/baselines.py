"""Reference controllers: how far a learned policy got, on the same evaluation episodes.

None of them is learned; all are evaluated on fixed reset seeds (default 100–119, the seeds
``scripts/train.py`` evaluates on):

* ``zero`` — every activation 0;
* ``random`` — activations uniform in ``[0, 1]`` (a seeded generator);
* ``proportional`` — the per-muscle rule ``a_i = clip(bias + gain · (l_i − l*_i) / span_i, 0, 1)``
  toward the target lengths (:func:`musclegym.controllers.length_tracking_action`; Pose: the
  task's own target lengths, Reach: the lengths at the posture the targets were drawn from).
  Each muscle's rule reads only that muscle, so any per-group policy can represent it exactly.
  It is a reference point, not an upper bound.
* ``oracle`` — the model-based target-posture controller
  (:class:`musclegym.controllers.ComputedMuscleControl`: joint PD toward ``target_qpos`` plus
  bias compensation, static optimisation over the muscles). Privileged: it knows the posture
  and the dynamics. It shows what the task's targets allow.
* ``oracle-commands`` — the oracle passed through a group-command action space: on an env
  wrapped in :class:`~grouping.learn.commands.GroupCommandAction`, each step's oracle
  activations become the nearest command (:meth:`~grouping.learn.commands.GroupCommandAction.nearest_command`).
  It estimates what a policy over those commands can reach (an estimate, not a bound: a policy
  may find commands that do better than the nearest ones to the oracle's activations); where it
  falls well short of ``oracle``, the command space, not the learner, is what is missing.

:func:`reference_returns` returns, per controller, the mean and std of the return over the
episodes, the mean final ``length_error`` (Pose) / ``distance`` (Reach) and the success rate
(``info["success"]`` at each episode's last step).
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from grouping.learn.evaluation import Policy, evaluate
from musclegym.controllers import ComputedMuscleControl, length_tracking_action

__all__ = ["COMMAND_CONTROLLERS", "EVAL_SEEDS", "choose_rest_activation", "controller_policy", "reference_returns",
           "REFERENCE_CONTROLLERS", "REST_ACTIVATIONS", "run_controller"]

EVAL_SEEDS = tuple(range(100, 120))
#: candidates of :func:`choose_rest_activation`, the distributions' default (0.05) first
REST_ACTIVATIONS = (0.05, 0.02, 0.01, 0.005)
#: its episodes: reset seeds apart from the evaluation seeds (100–119) and from training's (seed + env index)
REST_SEEDS = tuple(range(50_000, 50_005))
REFERENCE_CONTROLLERS = ("zero", "random", "proportional", "oracle")
#: controllers for an env wrapped in GroupCommandAction (its actions are commands)
COMMAND_CONTROLLERS = ("oracle-commands",)


def controller_policy(env: gym.Env, controller: str, rng: np.random.Generator | None = None, gain: float = 2.0,
                      bias: float = 0.05) -> Policy:
    """``act(obs)`` of a reference controller on ``env`` (one of :data:`REFERENCE_CONTROLLERS`), for
    :func:`~grouping.learn.evaluation.evaluate`; ``rng`` draws the random controller's actions."""
    rng = rng if rng is not None else np.random.default_rng(0)
    n = env.action_space.shape[0]
    if controller == "zero":
        return lambda obs: np.zeros(n, dtype=np.float32)
    if controller == "random":
        return lambda obs: rng.uniform(0.0, 1.0, n).astype(np.float32)
    if controller == "proportional":
        return lambda obs: length_tracking_action(env, gain=gain, bias=bias)
    if controller == "oracle":
        cmc = ComputedMuscleControl(env)
        return lambda obs: cmc(env.unwrapped.target_qpos)
    if controller == "oracle-commands":
        commands, cmc = _command_wrapper(env), ComputedMuscleControl(env)
        return lambda obs: commands.nearest_command(cmc(env.unwrapped.target_qpos))
    raise ValueError(f"unknown controller {controller!r}: choose from "
                     f"{', '.join(REFERENCE_CONTROLLERS + COMMAND_CONTROLLERS)}")


def _command_wrapper(env: gym.Env):
    """The :class:`~grouping.learn.commands.GroupCommandAction` in ``env``'s wrapper chain."""
    from grouping.learn.commands import GroupCommandAction

    layer = env
    while layer is not None:
        if isinstance(layer, GroupCommandAction):
            return layer
        layer = getattr(layer, "env", None)
    raise TypeError("the 'oracle-commands' controller needs an env wrapped in GroupCommandAction "
                    f"(its actions are commands); got {env}")


def run_controller(env: gym.Env, controller: str, seeds: Sequence[int], *, seed: int = 0, gain: float = 2.0,
                   bias: float = 0.05) -> dict[str, Any]:
    """One reference controller on the episodes reset with ``seeds`` (:func:`~grouping.learn.evaluation.evaluate`):
    ``mean``/``std``/``returns`` of the return, the mean ``final_error``, the ``success`` rate and
    the share of episodes ``reached`` (success at some step), ``first_success_step`` (mean over
    those) and ``reward_terms`` (each ``info["reward_*"]`` term's episode sum, averaged)."""
    result = evaluate(env, controller_policy(env, controller, np.random.default_rng(seed), gain, bias), seeds)
    final = result["final_error_mean"]
    return dict(mean=result["return_mean"], std=result["return_std"], returns=result["returns"],
                final_error=float("nan") if final is None else final, success=result["success"],
                reached=result["reached"], first_success_step=result["first_success_step_mean"],
                reward_terms=result["reward_terms_mean"])


def choose_rest_activation(env: gym.Env, candidates: Sequence[float] = REST_ACTIVATIONS,
                           seeds: Sequence[int] = REST_SEEDS) -> tuple[float, dict[float, float]]:
    """The constant activation (of ``candidates``) whose episodes score best: where a policy over
    muscle activations should start (:func:`grouping.learn.distributions.rest_dist_kwargs`).

    A policy starts near one activation on every muscle; on a body whose muscles are strong for
    its segments, the default 0.05 already pulls it far from its posture, and learning first
    has to undo that. The choice runs each candidate as a constant controller on ``seeds``
    (apart from the evaluation seeds; a few episodes), and keeps the best mean return; ties
    keep the earlier candidate. Returns the choice and ``{candidate: mean return}``.
    """
    if not candidates:
        raise ValueError("choose_rest_activation: no candidates")
    n = env.action_space.shape[0]
    scores: dict[float, float] = {}
    for a in candidates:
        if not 0.0 < float(a) < 0.5:
            raise ValueError(f"choose_rest_activation: candidate {a} not in (0, 0.5)")
        const = np.full(n, float(a), dtype=np.float32)
        scores[float(a)] = float(evaluate(env, lambda obs, c=const: c, seeds)["return_mean"])
    return max(scores, key=scores.get), scores  # max keeps the first of equal scores


def reference_returns(env_id: str, seeds: Sequence[int] = EVAL_SEEDS, *, env_kwargs: dict[str, Any] | None = None,
                      seed: int = 0, gain: float = 2.0, bias: float = 0.05,
                      controllers: Sequence[str] = REFERENCE_CONTROLLERS) -> dict[str, dict[str, Any]]:
    """``{controller: {"mean", "std", "returns", "final_error", "success"}}`` on the episodes reset with ``seeds``.

    ``env_kwargs`` go to ``gym.make`` (e.g. ``frame_skip``, ``max_episode_steps``, ``body``:
    evaluate the references in the configuration the policies ran in). The proportional and
    oracle controllers are left out (not an error) for tasks without a target posture
    (``target_qpos``). ``seed`` seeds the random controller.
    """
    import musclegym  # noqa: F401  (registers the ids)

    env = gym.make(env_id, **(env_kwargs or {}))
    out: dict[str, dict[str, Any]] = {}
    try:
        for controller in controllers:
            if controller in ("proportional", "oracle") and not hasattr(env.unwrapped, "target_qpos"):
                continue
            out[controller] = run_controller(env, controller, seeds, seed=seed, gain=gain, bias=bias)
    finally:
        env.close()
    return out
