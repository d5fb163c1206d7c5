"""Privileged reference controllers toward a target posture: what a task's targets allow.

Neither controller is learned and both read what no policy observes (the posture a target was
drawn from, ``env.unwrapped.target_qpos``, and for the second the model's dynamics). They say
how far a learner could get on a task, and whether a target can be reached and held at all.

* :func:`length_tracking_action` — per muscle, ``a_i = clip(bias + gain · (l_i − l*_i) / span_i,
  0, 1)`` toward the lengths ``l*`` at the target posture: a muscle longer than at the target
  pulls, one shorter relaxes. Model-free (each muscle reads only itself).
* :class:`ComputedMuscleControl` — model-based, after OpenSim's computed muscle control: a
  joint-space PD law toward the target posture plus the bias forces (gravity, Coriolis, passive
  joint forces), ``τ = M(q)·(k_p (q* − q) − k_d q̇) + c(q, q̇) − τ_passive``, turned into
  activations by static optimisation: ``min ‖Rᵀ(g ⊙ a + b) − τ‖² + λ‖a‖²`` over ``0 ≤ a ≤ 1``,
  with ``R`` the actuator moment arms, ``g`` each actuator's force per unit of activation and
  ``b`` its force at zero activation (a MuJoCo muscle's passive force) at the current state
  (``scipy.optimize.lsq_linear``).

Both work on any musclegym env (any MuJoCo muscle model); the free base of a floating body is
left to the simulation (the law acts on the hinge and slide joints).
"""
from __future__ import annotations

import math

import mujoco
import numpy as np
from scipy.optimize import lsq_linear

from musclegym.kinematics import muscle_lengths_at, scalar_joints

__all__ = ["length_tracking_action", "target_lengths", "ComputedMuscleControl"]


def target_lengths(env) -> np.ndarray:
    """Muscle lengths (m, model order) at ``env.unwrapped.target_qpos``."""
    u = env.unwrapped
    if not hasattr(u, "target_qpos"):
        raise TypeError(f"{type(u).__name__} has no target_qpos: the controllers need a task drawn from a posture")
    return muscle_lengths_at(u.model, np.asarray(u.target_qpos)[None], u._muscle_ids)[0]


def length_tracking_action(env, target_length: np.ndarray | None = None, gain: float = 2.0,
                           bias: float = 0.05) -> np.ndarray:
    """The per-muscle proportional controller's action toward ``target_length`` (default: the
    lengths at the target posture; a Pose env's ``target_length``)."""
    u = env.unwrapped
    if target_length is None:
        target_length = u.target_length if hasattr(u, "target_length") else target_lengths(env)
    e = (u.muscle_length - target_length) / u._length_range
    return np.clip(bias + gain * e, 0.0, 1.0).astype(np.float32)


class ComputedMuscleControl:
    """Joint-space PD toward a posture plus bias compensation, by static optimisation.

    Args:
        env: a musclegym env (wrapped or not); read, never stepped.
        frequency: natural frequency (Hz) of the PD law: ``k_p = (2π f)²``, ``k_d = 2 ζ (2π f)``.
        damping_ratio: ``ζ``.
        regularization: the weight of ``‖a‖²`` (spreads force over muscles, relaxes the ones
            not needed), relative to the mean over muscles of ``‖Rᵀ g‖²`` (the squared joint
            torque of one unit activation), so one value suits bodies of any size.

    ``controller(target_qpos)`` returns the activations (float32, model order) for the env's
    current state.
    """

    def __init__(self, env, frequency: float = 2.0, damping_ratio: float = 1.0, regularization: float = 1e-3):
        for name, value in (("frequency", frequency), ("damping_ratio", damping_ratio),
                            ("regularization", regularization)):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        self.env = env.unwrapped
        self.kp = (2 * math.pi * frequency) ** 2
        self.kd = 2 * damping_ratio * 2 * math.pi * frequency
        self.regularization = float(regularization)
        m = self.env.model
        self._ids = np.asarray(self.env._muscle_ids, dtype=int)
        table = scalar_joints(m)
        self._qadr, self._vadr = table.qposadr, table.dofadr
        self._scratch = mujoco.MjData(m)
        self._mass = np.zeros((m.nv, m.nv))
        self._moment = np.zeros((m.nu, m.nv))
        self._has_act = m.actuator_actadr[self._ids] >= 0
        self._act_idx = np.where(self._has_act, m.actuator_actadr[self._ids] + m.actuator_actnum[self._ids] - 1, 0)

    def _forces(self, d: mujoco.MjData, level: float) -> np.ndarray:
        """Actuator forces of the muscles at activation ``level`` (other actuators as they are)."""
        m = self.env.model
        if self._has_act.any():
            d.act[self._act_idx[self._has_act]] = level
        ctrl = self.env._ctrl_lo + self.env._ctrl_span * level
        d.ctrl[self._ids] = ctrl
        mujoco.mj_fwdActuation(m, d)
        return d.actuator_force[self._ids].copy()

    def __call__(self, target_qpos: np.ndarray) -> np.ndarray:
        m, d = self.env.model, self._scratch
        src = self.env.data
        d.qpos[:], d.qvel[:] = src.qpos, src.qvel
        d.act[:], d.ctrl[:] = src.act, src.ctrl
        mujoco.mj_forward(m, d)  # positions, velocities, bias and passive forces, moment arms
        q_err = np.zeros(m.nv)
        q_err[self._vadr] = np.asarray(target_qpos)[self._qadr] - d.qpos[self._qadr]
        qacc = np.zeros(m.nv)
        qacc[self._vadr] = self.kp * q_err[self._vadr] - self.kd * d.qvel[self._vadr]
        mujoco.mj_fullM(m, d, self._mass)
        tau = self._mass @ qacc + d.qfrc_bias - d.qfrc_passive
        mujoco.mju_sparse2dense(self._moment, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
        bias = self._forces(d, 0.0)
        gain = self._forces(d, 1.0) - bias
        R = self._moment[self._ids][:, self._vadr]  # muscles × scalar dofs
        A = R.T * gain  # torque per unit activation
        y = tau[self._vadr] - R.T @ bias
        n = len(self._ids)
        # λ relative to the mean squared torque of one unit activation: scale-free across bodies
        lam = self.regularization * max(float(np.mean(A * A)) * A.shape[0], 1e-12)
        A = np.vstack([A, math.sqrt(lam) * np.eye(n)])
        y = np.concatenate([y, np.zeros(n)])
        sol = lsq_linear(A, y, bounds=(0.0, 1.0), method="bvls")
        return np.clip(sol.x, 0.0, 1.0).astype(np.float32)
