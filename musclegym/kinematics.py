"""Random postures within joint ranges, and muscle lengths at given postures (no dynamics).

Shared by the environments (Pose targets) and ``grouping.discovery.babbling`` (posture mode).
"""
from __future__ import annotations

import numpy as np
import mujoco

__all__ = ["sample_postures", "apply_joint_equalities", "muscle_lengths_at"]


def _joint_bounds(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per scalar-joint (hinge/slide) qpos address, lower and upper bound."""
    adr, lo, hi = [], [], []
    for j in range(model.njnt):
        jtype = int(model.jnt_type[j])  # MuJoCo enums do not match numpy ints under `in`
        if jtype not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            continue
        if model.jnt_limited[j]:
            low, high = model.jnt_range[j]
        elif jtype == int(mujoco.mjtJoint.mjJNT_HINGE):
            low, high = -np.pi, np.pi
        else:  # an unlimited slide has no natural range: leave it at its reference
            low = high = model.qpos0[model.jnt_qposadr[j]]
        adr.append(model.jnt_qposadr[j])
        lo.append(low)
        hi.append(high)
    return np.asarray(adr, dtype=int), np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)


def apply_joint_equalities(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """Overwrite joints driven by active joint equalities (couplings and locks), in place.

    ``joint1 = poly(joint2 - ref2) + ref1`` for a coupling; ``joint1 = polycoef[0] + ref1`` for a
    lock (no joint2), as MuJoCo's ``mjEQ_JOINT`` defines them.
    """
    for e in range(model.neq):
        if int(model.eq_type[e]) != int(mujoco.mjtEq.mjEQ_JOINT) or not model.eq_active0[e]:
            continue
        j1, j2 = model.eq_obj1id[e], model.eq_obj2id[e]
        a1 = model.jnt_qposadr[j1]
        coef = model.eq_data[e, :5]
        if j2 < 0:
            qpos[..., a1] = model.qpos0[a1] + coef[0]
        else:
            a2 = model.jnt_qposadr[j2]
            x = qpos[..., a2] - model.qpos0[a2]
            qpos[..., a1] = model.qpos0[a1] + coef[0] + x * (coef[1] + x * (coef[2] + x * (coef[3] + x * coef[4])))
    return qpos


def sample_postures(model: mujoco.MjModel, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` postures (``n × nq``) uniform within joint ranges, equality couplings enforced.

    Ball and free joints stay at their reference (``qpos0``); unlimited hinges span ±π.
    """
    qpos = np.tile(model.qpos0, (n, 1))
    adr, lo, hi = _joint_bounds(model)
    if adr.size:
        qpos[:, adr] = rng.uniform(lo, hi, size=(n, adr.size))
    return apply_joint_equalities(model, qpos)


def _lengths_chunk(model: mujoco.MjModel, qpos: np.ndarray, tendon_ids: np.ndarray,
                   gear: np.ndarray, data: mujoco.MjData | None) -> np.ndarray:
    data = data if data is not None else mujoco.MjData(model)
    out = np.empty((len(qpos), model.ntendon))
    kinematics, com_pos, tendon = mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_tendon
    ten_length, data_qpos = data.ten_length, data.qpos  # views, fetched once
    for k in range(len(qpos)):
        data_qpos[:] = qpos[k]
        kinematics(model, data)
        com_pos(model, data)
        tendon(model, data)
        out[k] = ten_length
    return out[:, tendon_ids] * gear


def muscle_lengths_at(model: mujoco.MjModel, qpos: np.ndarray, actuator_ids: np.ndarray,
                      data: mujoco.MjData | None = None, n_threads: int = 1) -> np.ndarray:
    """Actuator lengths (``len(qpos) × len(actuator_ids)``) at each posture, kinematics only.

    Runs only the pipeline stages a tendon length needs (``mj_kinematics``, ``mj_comPos``,
    ``mj_tendon``) instead of the whole ``mj_fwdPosition`` (about 2.5× faster), and computes
    ``actuator_length = gear · ten_length`` for tendon transmissions. Actuators with any other
    transmission fall back to ``mj_fwdPosition`` + ``actuator_length``. ``n_threads > 1``
    splits the postures over that many ``MjData`` in a thread pool (MuJoCo releases the GIL).
    """
    qpos = np.atleast_2d(np.asarray(qpos, dtype=float))
    actuator_ids = np.asarray(actuator_ids, dtype=int)
    tendon_trn = model.actuator_trntype[actuator_ids] == int(mujoco.mjtTrn.mjTRN_TENDON)
    if not np.all(tendon_trn):
        data = data if data is not None else mujoco.MjData(model)
        out = np.empty((len(qpos), len(actuator_ids)))
        for k, q in enumerate(qpos):
            data.qpos[:] = q
            mujoco.mj_fwdPosition(model, data)
            out[k] = data.actuator_length[actuator_ids]
        return out
    tendon_ids = model.actuator_trnid[actuator_ids, 0]
    gear = model.actuator_gear[actuator_ids, 0]
    if n_threads <= 1 or len(qpos) < 2000:
        return _lengths_chunk(model, qpos, tendon_ids, gear, data)
    from concurrent.futures import ThreadPoolExecutor

    chunks = np.array_split(qpos, n_threads)
    with ThreadPoolExecutor(n_threads) as pool:
        parts = list(pool.map(lambda c: _lengths_chunk(model, c, tendon_ids, gear, None), chunks))
    return np.concatenate(parts, axis=0)
