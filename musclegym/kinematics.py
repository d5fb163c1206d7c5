"""The shared MuJoCo helpers, each written once: joint tables, postures, joint equalities,
muscle lengths and length sweeps, tendon Jacobians and moment arms, tendon path points, the
DOFs that can move a site.

Used by the environments (joint tables, Pose targets), ``grouping.discovery`` (posture
babbling, the geometric ground truth, muscle distances, figures) and the body generator
``envs_assets.build`` (length ranges, moment-arm coverage). Kinematics only: nothing here
steps the simulation.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
import mujoco

__all__ = [
    "ScalarJoints",
    "scalar_joints",
    "joint_dofs",
    "sample_postures",
    "apply_joint_equalities",
    "muscle_lengths_at",
    "length_sweep",
    "tendon_jacobian",
    "moment_arms",
    "spanned_dofs",
    "tendon_path_points",
    "site_chain_dofs",
]

_HINGE, _SLIDE = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)
_DOFS = {int(mujoco.mjtJoint.mjJNT_FREE): 6, int(mujoco.mjtJoint.mjJNT_BALL): 3}


class ScalarJoints(NamedTuple):
    """The hinge and slide joints of a model, in joint order (arrays of equal length)."""

    ids: np.ndarray  #: joint ids
    qposadr: np.ndarray  #: their ``qpos`` addresses
    dofadr: np.ndarray  #: their ``qvel`` addresses
    lo: np.ndarray  #: lower limit (``-inf`` if unlimited)
    hi: np.ndarray  #: upper limit (``+inf`` if unlimited)
    hinge: np.ndarray  #: True for hinges, False for slides


def scalar_joints(model: mujoco.MjModel) -> ScalarJoints:
    """The joint table of the hinge/slide joints (ball and free joints are left out)."""
    ids = [j for j in range(model.njnt) if int(model.jnt_type[j]) in (_HINGE, _SLIDE)]
    ids_a = np.asarray(ids, dtype=int)
    limited = model.jnt_limited[ids_a].astype(bool) if ids else np.zeros(0, dtype=bool)
    rng = model.jnt_range[ids_a] if ids else np.zeros((0, 2))
    return ScalarJoints(
        ids=ids_a,
        qposadr=np.asarray(model.jnt_qposadr[ids_a], dtype=int),
        dofadr=np.asarray(model.jnt_dofadr[ids_a], dtype=int),
        lo=np.where(limited, rng[:, 0], -np.inf).astype(float),
        hi=np.where(limited, rng[:, 1], np.inf).astype(float),
        hinge=np.asarray([int(model.jnt_type[j]) == _HINGE for j in ids], dtype=bool),
    )


def joint_dofs(model: mujoco.MjModel, j: int) -> list[int]:
    """The ``qvel`` (DOF) addresses of joint ``j``: 6 for free, 3 for ball, 1 otherwise."""
    start = int(model.jnt_dofadr[j])
    return list(range(start, start + _DOFS.get(int(model.jnt_type[j]), 1)))


def _joint_bounds(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sampling bounds per scalar joint: its range; an unlimited hinge ±π; an unlimited slide
    has no natural range and stays at its reference."""
    table = scalar_joints(model)
    ref = model.qpos0[table.qposadr]
    lo = np.where(np.isfinite(table.lo), table.lo, np.where(table.hinge, -np.pi, ref))
    hi = np.where(np.isfinite(table.hi), table.hi, np.where(table.hinge, np.pi, ref))
    return table.qposadr, lo, hi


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


def length_sweep(model: mujoco.MjModel, actuator_ids: np.ndarray, n: int, seed: int = 0,
                 extra_qpos: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(min, max) actuator length over ``n`` random postures (:func:`sample_postures` with
    ``seed``) plus ``extra_qpos`` (e.g. the keyframes): the kinematic length range."""
    qpos = sample_postures(model, n, np.random.default_rng(seed))
    if extra_qpos is not None:
        qpos = np.concatenate([qpos, np.atleast_2d(extra_qpos)], axis=0)
    lengths = muscle_lengths_at(model, qpos, np.asarray(actuator_ids, dtype=int))
    return lengths.min(axis=0), lengths.max(axis=0)


def tendon_jacobian(model: mujoco.MjModel, data: mujoco.MjData, out: np.ndarray | None = None) -> np.ndarray:
    """Dense tendon Jacobian ``∂l/∂q`` (``ntendon × nv``) after the position stages.

    MuJoCo ≥ 3.3 stores ``data.ten_J`` sparse (CSR); ``mujoco.mju_sparse2dense`` expands it.
    """
    out = np.zeros((model.ntendon, model.nv)) if out is None else out
    if hasattr(model, "ten_J_rownnz"):
        mujoco.mju_sparse2dense(out, data.ten_J, model.ten_J_rownnz, model.ten_J_rowadr, model.ten_J_colind)
    else:  # older MuJoCo: dense
        out[:] = np.asarray(data.ten_J).reshape(model.ntendon, model.nv)
    return out


def moment_arms(model: mujoco.MjModel, qpos: np.ndarray, tendon_ids: np.ndarray | None = None,
                data: mujoco.MjData | None = None) -> np.ndarray:
    """Tendon moment arms ``∂l/∂q`` (postures × tendons × nv) at each posture.

    Args:
        tendon_ids: which tendons (default: each actuator's tendon, in actuator order).
    """
    qpos = np.atleast_2d(np.asarray(qpos, dtype=float))
    tendon_ids = model.actuator_trnid[:, 0] if tendon_ids is None else np.asarray(tendon_ids, dtype=int)
    data = data if data is not None else mujoco.MjData(model)
    dense = np.zeros((model.ntendon, model.nv))
    out = np.empty((len(qpos), len(tendon_ids), model.nv))
    for k, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_fwdPosition(model, data)
        tendon_jacobian(model, data, dense)
        out[k] = dense[tendon_ids]
    return out


def spanned_dofs(model: mujoco.MjModel, tendon_ids: np.ndarray | None = None, n_postures: int = 200,
                 rtol: float = 1e-3, seed: int = 0) -> np.ndarray:
    """Which DOFs each tendon acts on (``tendons × nv``, bool): those on which its largest
    ``|∂l/∂q|`` over ``n_postures`` postures drawn in the joint ranges (:func:`sample_postures`,
    seeded by ``seed``) exceeds ``rtol`` of its largest on any DOF. The geometric ground truth's
    rule (:func:`grouping.discovery.truth.derive_truth`).

    Args:
        tendon_ids: which tendons (default: each actuator's tendon, in actuator order).
    """
    qpos = sample_postures(model, int(n_postures), np.random.default_rng(seed))
    peak = np.abs(moment_arms(model, qpos, tendon_ids)).max(axis=0)
    return peak > rtol * np.maximum(peak.max(axis=1, keepdims=True), 1e-300)


def tendon_path_points(model: mujoco.MjModel, data: mujoco.MjData, tendon: int) -> np.ndarray:
    """World positions (``k × 3``) of a spatial tendon's path points (sites and wrapping
    tangent points; pulleys skipped) after the position stages; empty for a fixed tendon."""
    adr, num = int(data.ten_wrapadr[tendon]), int(data.ten_wrapnum[tendon])
    pts = data.wrap_xpos.reshape(-1, 3)[adr:adr + num]
    obj = data.wrap_obj.reshape(-1)[adr:adr + num]
    return pts[obj != -2].copy()


def site_chain_dofs(model: mujoco.MjModel, sites) -> np.ndarray:
    """The DOFs (``qvel`` indices, sorted) of every joint on the chains from the world to the
    bodies of ``sites`` (site names): the DOFs that can move a site. Unknown names raise a
    ``KeyError`` that lists the model's sites."""
    if isinstance(sites, str):
        sites = (sites,)
    dofs: set[int] = set()
    for name in sites:
        try:
            body = int(model.site_bodyid[model.site(name).id])
        except KeyError:
            names = [model.site(i).name for i in range(model.nsite)]
            raise KeyError(f"no site {name!r} in the model (sites: {', '.join(names[:20])}"
                           + (", ..." if len(names) > 20 else "") + ")") from None
        while body > 0:
            dofs.update(range(int(model.body_dofadr[body]), int(model.body_dofadr[body]) + int(model.body_dofnum[body])))
            body = int(model.body_parentid[body])
    return np.asarray(sorted(dofs), dtype=int)
