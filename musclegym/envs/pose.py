"""``PoseEnv``: reach a target posture given as target muscle lengths."""
from __future__ import annotations

import math
import os
from collections import OrderedDict
from typing import Any

import mujoco
import numpy as np
from gymnasium import utils

from musclegym.envs.base import MuscleEnv
from musclegym.kinematics import muscle_lengths_at, sample_postures

__all__ = ["PoseEnv"]


class PoseEnv(MuscleEnv):
    """
    ## Description
    The body must take a target posture that is given the way a tendon-driven robot would
    know it: as the muscle lengths of that posture. At every reset a posture is drawn
    uniformly within the joint ranges (joint couplings enforced) and its muscle lengths
    become the targets. The reward is per muscle, so policies that act per muscle group can be
    credited per group (``info["muscle_reward"]``).

    ## Action Space
    ``Box(0, 1, (n_muscles,), float32)``: one activation per muscle, model order; clipped to
    ``[0, 1]``; wrong shape or NaN/inf raise ``ValueError``.

    ## Observation Space
    The blocks of :class:`~musclegym.envs.babble.BabbleEnv` (``muscle_length``, and optionally
    ``muscle_velocity``, ``muscle_force``, ``muscle_activation``), then, when
    ``observe_task=True``:

    | block | size | unit | description |
    |---|---|---|---|
    | `target_length` | n_muscles | m | the target posture's muscle lengths (per muscle) |
    | `length_error` | n_muscles | – | with ``observe_error=True``: ``(l_i − l*_i) / span_i`` of the *observed* (noisy) length (per muscle) |

    ``length_error`` is a feature of what is already observed (the encoder length and the
    target length, scaled by the muscle's length range), not privileged state: a robot computes
    it from its own readings. It spares a policy learning, from raw metres, the subtraction that
    every per-muscle controller needs first.

    ## Rewards
    Per muscle ``i`` with normalised error ``e_i = (l_i - l*_i) / (lengthrange_i span)``
    (``l`` without sensor noise) and clipped activation ``a_i``:

    ``muscle_reward_i = -tracking_weight · e_i² / n - ctrl_cost_weight · a_i² / n``

    so the scale does not depend on the number of muscles. ``info`` holds
    ``reward_tracking`` (sum of the first terms), ``reward_ctrl`` (sum of the second),
    ``muscle_reward`` (shape ``(n_muscles,)``); both sum to the reward. It also holds
    ``length_error`` (root mean square of ``e_i``) and ``success``
    (``length_error < success_threshold``).

    ## Starting State
    As :class:`~musclegym.envs.babble.BabbleEnv`; the target posture is drawn with the env's
    ``np_random`` (so ``reset(seed=...)`` fixes it) and kept in ``env.unwrapped.target_qpos``.

    ## Episode End
    Never terminates; truncated by the registered ``TimeLimit`` (100 steps for ``arm``,
    200 for the humanoids and the generic id).

    ## Arguments
    The base arguments of :class:`~musclegym.envs.base.MuscleEnv`, and:

    | Parameter | Type | Default | Description |
    |---|---|---|---|
    | `tracking_weight` | float | `1.0` | weight of the squared normalised length error |
    | `ctrl_cost_weight` | float | `0.01` | weight of the squared activation |
    | `success_threshold` | float | `0.05` | RMS normalised error under which `info["success"]` |
    | `observe_error` | bool | `False` | add the `length_error` block (needs `observe_task=True`) |

    ## Version History
    * v0: initial version (musclegym 0.1.0); `observe_error` added (default off: the v0
      observation is unchanged).
    """

    def __init__(
        self,
        body: str | os.PathLike = "arm",
        tracking_weight: float = 1.0,
        ctrl_cost_weight: float = 0.01,
        success_threshold: float = 0.05,
        observe_error: bool = False,
        **kwargs: Any,
    ):
        utils.EzPickle.__init__(
            self, body=body, tracking_weight=tracking_weight, ctrl_cost_weight=ctrl_cost_weight,
            success_threshold=success_threshold, observe_error=observe_error, **kwargs,
        )
        if not isinstance(observe_error, (bool, np.bool_)):
            raise TypeError(f"observe_error must be a bool, got {observe_error!r}")
        if observe_error and not kwargs.get("observe_task", True):
            raise ValueError("observe_error=True needs observe_task=True (the error is a task block)")
        self._observe_error = bool(observe_error)
        for name, value in (("tracking_weight", tracking_weight), ("ctrl_cost_weight", ctrl_cost_weight),
                            ("success_threshold", success_threshold)):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        self._tracking_weight = float(tracking_weight)
        self._ctrl_cost_weight = float(ctrl_cost_weight)
        self._success_threshold = float(success_threshold)
        MuscleEnv.__init__(self, body=body, **kwargs)
        n = self.n_muscles
        self._scratch = mujoco.MjData(self.model)
        self.target_qpos = self.model.qpos0.copy()
        self.target_length = muscle_lengths_at(self.model, self.target_qpos[None], self._muscle_ids,
                                               data=self._scratch)[0]
        self._inv_range = 1.0 / self._length_range
        self._w_track = self._tracking_weight / n
        self._w_ctrl = self._ctrl_cost_weight / n

    def _task_blocks(self):
        blocks = OrderedDict(target_length=self._length_bounds())
        if self._observe_error:
            # the observed length and the target each lie within their length bounds
            obs_lo, obs_hi = self._length_bounds(self._length_noise_std)
            tgt_lo, tgt_hi = blocks["target_length"]
            bound = np.maximum(obs_hi - tgt_lo, tgt_hi - obs_lo) / self._length_range
            blocks["length_error"] = (-bound, bound)
        return blocks, tuple(blocks)

    def _reset_task(self) -> None:
        self.target_qpos = sample_postures(self.model, 1, self.np_random)[0]
        self.target_length = muscle_lengths_at(self.model, self.target_qpos[None], self._muscle_ids,
                                               data=self._scratch)[0]

    def _write_task_obs(self, views):
        views["target_length"][:] = self.target_length
        if self._observe_error:
            err = views["length_error"]
            np.subtract(views["muscle_length"], self.target_length, out=err)
            err /= self._length_range

    def _reward(self, action):
        e = self.data.actuator_length[self._sel] - self.target_length
        e *= self._inv_range
        sq_error = float(e @ e)
        sq_ctrl = float(action @ action)
        muscle_reward = e * e
        muscle_reward *= -self._w_track
        muscle_reward -= self._w_ctrl * (action * action)
        reward_tracking = -self._w_track * sq_error
        reward_ctrl = -self._w_ctrl * sq_ctrl
        error = math.sqrt(sq_error / self.n_muscles)
        info = {
            "reward_tracking": reward_tracking,
            "reward_ctrl": reward_ctrl,
            "muscle_reward": muscle_reward,
            "length_error": error,
            "success": error < self._success_threshold,
        }
        return reward_tracking + reward_ctrl, info

    def muscle_length_error(self) -> np.ndarray:
        """Per-muscle normalised length error ``e_i = (l_i - l*_i) / span_i`` now (what the reward squares)."""
        return (self.data.actuator_length[self._sel] - self.target_length) * self._inv_range

    def _get_task_state(self):
        return {"target_qpos": self.target_qpos.copy(), "target_length": self.target_length.copy()}

    def _set_task_state(self, state):
        self.target_qpos = state["target_qpos"].copy()
        self.target_length = state["target_length"].copy()
