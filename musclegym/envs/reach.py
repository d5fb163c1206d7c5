"""``ReachEnv``: bring the hand site(s) to target points."""
from __future__ import annotations

import math
import os
from collections import OrderedDict
from typing import Any, Sequence

import mujoco
import numpy as np
from gymnasium import utils

from musclegym.envs.base import MuscleEnv
from musclegym.kinematics import apply_joint_equalities, sample_postures
from musclegym.model import ModelLoadError, did_you_mean

__all__ = ["ReachEnv", "DEFAULT_HAND_SITES"]

#: Site names tried, in order, when ``hand_sites`` is not given.
DEFAULT_HAND_SITES = (("left_hand", "right_hand"), ("hand",))


#: a model with more named sites than this gets the most distal ones listed, not all
MAX_LISTED_SITES = 12


def _site_choices(spec: mujoco.MjSpec) -> str:
    """The model's named sites for an error message: all of them when there are few, else the
    count and the most distal ones (most joints between them and the world, then farthest from
    the model's first body at its reference posture): a muscle model can have a thousand path
    sites, and the distal ones are where a hand or fingertip would be."""
    names = [s.name for s in spec.sites if s.name]
    if not names:
        return "the model has no named sites"
    if len(names) <= MAX_LISTED_SITES:
        return f"its sites are {', '.join(names)}"
    model = spec.copy().compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)

    def joints_above(body: int) -> int:
        n = 0
        while body > 0:
            n += int(model.body_jntnum[body])
            body = int(model.body_parentid[body])
        return n

    ranked = sorted(names, key=lambda n: (-joints_above(int(model.site(n).bodyid[0])),
                                          -float(np.linalg.norm(data.site(n).xpos - data.xpos[1 if model.nbody > 1 else 0])), n))
    return (f"it has {len(names)} named sites; the most distal: {', '.join(ranked[:MAX_LISTED_SITES])}")


class ReachEnv(MuscleEnv):
    """
    ## Description
    Bring the hand site(s) of the body to target points: both hands (sites ``left_hand`` and
    ``right_hand``) for the humanoids, the site ``hand`` for ``arm``, or any sites of a user
    model (``hand_sites=("fingertip",)``). Targets are drawn at every reset as the hand
    positions at a random posture within the joint ranges, so every target is reachable;
    ``target_range < 1`` draws that posture within that fraction of each joint's range around
    the reset posture (``q = q_reset + target_range · (u − q_reset)``, ``u`` uniform in the
    ranges, couplings re-applied), so that the body can also *hold* it against gravity.
    Targets are drawn in the scene as translucent spheres whose radius is ``success_threshold``
    (sites of mocap bodies ``target_<hand site>`` added to the model).

    ## Action Space
    ``Box(0, 1, (n_muscles,), float32)``: one activation per muscle, model order; clipped to
    ``[0, 1]``; wrong shape or NaN/inf raise ``ValueError``.

    ## Observation Space
    The muscle blocks of :class:`~musclegym.envs.babble.BabbleEnv`, then, when
    ``observe_task=True`` (shared, task-level blocks, world frame, metres):

    | block | size | description |
    |---|---|---|
    | `target_pos` | 3 · n_hands | target points, hand after hand |
    | `hand_pos` | 3 · n_hands | hand site positions |
    | `hand_error` | 3 · n_hands | `hand_pos − target_pos` (only with ``observe_error=True``) |

    ## Rewards
    With ``d_h`` the distance of hand ``h`` to its target and ``a`` the clipped activations:

    * ``reward_distance = -distance_weight · mean_h(d_h)``
    * ``reward_ctrl = -ctrl_cost_weight · mean_i(a_i²)``
    * ``reward_success = success_bonus`` when every ``d_h < success_threshold``, else 0
    * ``reward_precision = precision_weight · mean_h exp(−d_h / success_threshold)`` (0 unless
      ``precision_weight > 0``): a graded, per-hand term that grows sharply inside the last few
      centimetres, where ``reward_distance`` changes little; a training-time shaping, off in
      every registered version (``scripts/train.py --train-env-kwarg precision_weight=0.5``)

    The reward is their sum; each is in ``info`` with ``distance`` (mean ``d_h``),
    ``hand_distances`` (every ``d_h``, in ``hand_sites`` order) and ``success``.

    ## Starting State
    As :class:`~musclegym.envs.babble.BabbleEnv`; targets drawn with the env's ``np_random``;
    the posture they come from is ``env.unwrapped.target_qpos``.

    ## Episode End
    Truncated by the registered ``TimeLimit`` (v0: 100 steps for ``arm``, 200 otherwise; v1: 50
    steps of 0.05 s). Terminates only with ``far_threshold``: when the mean hand distance
    exceeds it (MyoSuite's convention; off by default, because with a reward that is negative
    on every step, ending the episode early is itself rewarded unless a penalty is added).

    ## Arguments
    The base arguments of :class:`~musclegym.envs.base.MuscleEnv`, and:

    | Parameter | Type | Default | Description |
    |---|---|---|---|
    | `hand_sites` | sequence of str or None | `None` | sites to bring to targets; `None`: `left_hand`+`right_hand`, else `hand` |
    | `distance_weight` | float | `1.0` | weight of the mean hand-target distance (per metre) |
    | `ctrl_cost_weight` | float | `0.01` | weight of the mean squared activation |
    | `success_bonus` | float | `0.1` | reward added while every hand is within the threshold |
    | `success_threshold` | float | `0.05` | success radius (m) |
    | `target_range` | float | `1.0` | fraction of each joint's range around the reset posture the target posture is drawn from, in (0, 1] |
    | `observe_error` | bool | `False` | add the `hand_error` block |
    | `far_threshold` | float or None | `None` | end the episode when the mean hand distance exceeds it (m) |
    | `precision_weight` | float | `0.0` | weight of the per-hand precision term `reward_precision` |

    ## Version History
    * v1: targets the body can reach *and hold*: ``target_range=0.3`` (the model-based
      target-posture oracle, :class:`musclegym.controllers.ComputedMuscleControl`, succeeds on
      90 % of MusashiReach-v1's 20 evaluation episodes and 100 % of KengoroReach-v1's, against
      40 % of MusashiReach-v0's), ``observe_error=True``, ``observe_velocity=True``,
      ``success_bonus=0.5``, ``frame_skip=25`` (0.05 s per step), 50-step (2.5 s) episodes.
      No reward term hands over the answer: the reward is the v0 reward with a larger bonus.
    * v0: initial version (musclegym 0.1.0).
    """

    def __init__(
        self,
        body: str | os.PathLike = "arm",
        hand_sites: Sequence[str] | None = None,
        distance_weight: float = 1.0,
        ctrl_cost_weight: float = 0.01,
        success_bonus: float = 0.1,
        success_threshold: float = 0.05,
        target_range: float = 1.0,
        observe_error: bool = False,
        far_threshold: float | None = None,
        precision_weight: float = 0.0,
        **kwargs: Any,
    ):
        utils.EzPickle.__init__(
            self, body=body, hand_sites=hand_sites, distance_weight=distance_weight,
            ctrl_cost_weight=ctrl_cost_weight, success_bonus=success_bonus,
            success_threshold=success_threshold, target_range=target_range, observe_error=observe_error,
            far_threshold=far_threshold, precision_weight=precision_weight, **kwargs,
        )
        for name, value in (("distance_weight", distance_weight), ("ctrl_cost_weight", ctrl_cost_weight),
                            ("success_bonus", success_bonus), ("success_threshold", success_threshold),
                            ("precision_weight", precision_weight)):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if precision_weight > 0 and success_threshold == 0:
            raise ValueError("precision_weight > 0 needs success_threshold > 0 (its length scale)")
        if not (math.isfinite(target_range) and 0 < target_range <= 1):
            raise ValueError(f"target_range must be in (0, 1], got {target_range!r}")
        if far_threshold is not None and not (math.isfinite(far_threshold) and far_threshold > 0):
            raise ValueError(f"far_threshold must be None or a finite number > 0, got {far_threshold!r}")
        if not isinstance(observe_error, (bool, np.bool_)):
            raise TypeError(f"observe_error must be a bool, got {observe_error!r}")
        if observe_error and not kwargs.get("observe_task", True):
            raise ValueError("observe_error=True needs observe_task=True (the error is a task block)")
        self._target_range = float(target_range)
        self._observe_error = bool(observe_error)
        self._far_threshold = None if far_threshold is None else float(far_threshold)
        if isinstance(hand_sites, str):
            hand_sites = (hand_sites,)
        self._requested_hands = None if hand_sites is None else tuple(hand_sites)
        self._distance_weight = float(distance_weight)
        self._ctrl_cost_weight = float(ctrl_cost_weight)
        self._success_bonus = float(success_bonus)
        self._success_threshold = float(success_threshold)
        self._precision_weight = float(precision_weight)
        MuscleEnv.__init__(self, body=body, **kwargs)
        m = self.model
        self._hand_ids = np.array([m.site(name).id for name in self.hand_sites], dtype=int)
        self._target_mocap = np.array([m.body_mocapid[m.body(f"target_{name}").id] for name in self.hand_sites],
                                      dtype=int)
        self._scratch = mujoco.MjData(m)
        if self._key_id >= 0:
            mujoco.mj_resetDataKeyframe(m, self._scratch, self._key_id)
        self._target_centre = self._scratch.qpos.copy()  # targets are drawn around the reset posture
        self.target_qpos = self._scratch.qpos.copy()  # the posture the targets come from
        mujoco.mj_kinematics(m, self._scratch)
        self.target_pos = self._scratch.site_xpos[self._hand_ids].copy()
        self._set_targets(self.target_pos)
        self._w_ctrl = self._ctrl_cost_weight / self.n_muscles

    def _edit_spec(self, spec: mujoco.MjSpec) -> None:
        names = [s.name for s in spec.sites]
        if self._requested_hands is not None:
            missing = [h for h in self._requested_hands if h not in names]
            if missing:
                raise ModelLoadError(
                    f"{self._model_path}: no site(s) {', '.join(missing)}"
                    f"{did_you_mean(missing[0], [n for n in names if n])}; {_site_choices(spec)}"
                )
            hands = self._requested_hands
        else:
            for candidate in DEFAULT_HAND_SITES:
                if all(h in names for h in candidate):
                    hands = candidate
                    break
            else:
                raise ModelLoadError(
                    f"{self._model_path}: no hand site ('hand' or 'left_hand'/'right_hand'); pass "
                    f"hand_sites=(...): {_site_choices(spec)}"
                )
        if not hands:
            raise ValueError("hand_sites must name at least one site")
        self.hand_sites: tuple[str, ...] = tuple(hands)
        palette = ((1.0, 0.3, 0.2, 0.5), (0.2, 0.5, 1.0, 0.5))
        for k, name in enumerate(self.hand_sites):
            # a mocap body: its position is simulation state (data.mocap_pos), reset and saved
            # with the rest; a site (not a geom) so it changes neither mass nor contacts
            target = spec.worldbody.add_body(name=f"target_{name}", mocap=True)
            target.add_site(
                name=f"target_{name}",
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[max(self._success_threshold, 1e-3), 0, 0],
                rgba=list(palette[k % len(palette)]),
                group=0,
            )

    def _task_blocks(self):
        bounds = self._position_bounds(3 * len(self.hand_sites))
        blocks = OrderedDict(target_pos=bounds, hand_pos=bounds)
        if self._observe_error:
            r = np.full(3 * len(self.hand_sites), 4.0 * self.model.stat.extent)
            blocks["hand_error"] = (-r, r) if not self._free_base else (np.full_like(r, -2e3), np.full_like(r, 2e3))
        return blocks, ()

    def _set_targets(self, targets: np.ndarray) -> None:
        self.target_pos = np.array(targets, dtype=float).reshape(len(self.hand_sites), 3)
        self.data.mocap_pos[self._target_mocap] = self.target_pos

    def _reset_task(self) -> None:
        q = sample_postures(self.model, 1, self.np_random)[0]
        if self._target_range < 1.0:
            # shrink toward the reset posture, joint by joint (MyoSuite's reach range); the
            # couplings are linear, so re-applying them keeps the posture consistent
            q = self._target_centre + self._target_range * (q - self._target_centre)
            apply_joint_equalities(self.model, q)
        self.target_qpos = q
        self._scratch.qpos[:] = self.target_qpos
        mujoco.mj_kinematics(self.model, self._scratch)
        self._set_targets(self._scratch.site_xpos[self._hand_ids])

    def _write_task_obs(self, views):
        views["target_pos"][:] = self.target_pos.ravel()
        views["hand_pos"][:] = self.data.site_xpos[self._hand_ids].ravel()
        if self._observe_error:
            np.subtract(views["hand_pos"], views["target_pos"], out=views["hand_error"])

    def _reward(self, action):
        diff = self.data.site_xpos[self._hand_ids] - self.target_pos
        dist = np.sqrt((diff * diff).sum(axis=1))
        mean_dist = float(dist.mean())
        success = bool((dist < self._success_threshold).all())
        reward_distance = -self._distance_weight * mean_dist
        reward_ctrl = -self._w_ctrl * float(action @ action)
        reward_success = self._success_bonus if success else 0.0
        reward_precision = 0.0
        if self._precision_weight > 0:
            reward_precision = self._precision_weight * float(np.exp(-dist / self._success_threshold).mean())
        info = {
            "reward_distance": reward_distance,
            "reward_ctrl": reward_ctrl,
            "reward_success": reward_success,
            "reward_precision": reward_precision,
            "distance": mean_dist,
            "hand_distances": dist,
            "success": success,
        }
        return reward_distance + reward_ctrl + reward_success + reward_precision, info

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        if self._far_threshold is not None and info["distance"] > self._far_threshold:
            terminated = True
        return obs, reward, terminated, truncated, info

    def _get_task_state(self):
        return {"target_pos": self.target_pos.copy(), "target_qpos": self.target_qpos.copy()}

    def _set_task_state(self, state):
        self.target_qpos = state["target_qpos"].copy()
        self._set_targets(state["target_pos"])
