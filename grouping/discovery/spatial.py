"""Spatial connections: distances between the centres of the muscle paths.

The paper (sec. IV-B) measures how far the centre of each muscle path is from every other one
with arms and legs spread, adds Gaussian noise (std 100 mm: "obtaining the information of
spatial connections from the geometric model is unrealistic") and gives each muscle pair the
edge weight ``-β d``.

* Pose: the model's ``spread`` keyframe if it has one, else its reference pose ``qpos0``.
* Centre of a spatial tendon: the mean of its path points (sites and wrapping tangent points,
  ``data.wrap_xpos``; pulleys skipped), or with ``center="midpoint"`` the point half-way
  along the path. A fixed tendon's centre is the mean anchor of the joints it couples.
* Noise: one Gaussian draw per muscle pair (symmetric), zero diagonal, clipped at 0.
* β: "a coefficient for aligning the averages of W and βd" — we take
  ``β = mean(|W|) / mean(d)``, the means over all entries of the functional weights and over
  the off-diagonal distances, so that the mean spatial weight is ``-mean(|W|)``
  (:func:`spatial_weights`). Read literally this makes the spatial term of CalcEval (α = 10
  times a *sum* over a group) dwarf the functional *mean*, while the paper describes it as
  "negative near 0"; :class:`grouping.discovery.estimator.MuscleGrouper` therefore scales β by
  ``beta_scale`` (default 0.3, measured on musashi; 1 = the literal reading).
"""
from __future__ import annotations

import logging
import os
from pathlib import Path

import mujoco
import numpy as np

from musclegym.kinematics import tendon_path_points
from musclegym.model import MuscleInfo

logger = logging.getLogger(__name__)

__all__ = ["DistanceError", "path_centers", "muscle_distances", "add_distance_noise",
           "validate_distances", "load_distances", "spatial_beta", "spatial_weights",
           "reference_qpos"]


class DistanceError(ValueError):
    """A distance matrix is malformed (shape, symmetry, NaN, negative entries)."""


def reference_qpos(model: mujoco.MjModel, keyframe: str = "spread") -> np.ndarray:
    """``qpos`` of the named keyframe, or ``qpos0`` if the model has none by that name."""
    for k in range(model.nkey):
        if model.key(k).name == keyframe:
            return model.key_qpos[k].copy()
    return model.qpos0.copy()


def path_centers(model: mujoco.MjModel, qpos: np.ndarray | None = None, center: str = "mean") -> np.ndarray:
    """World positions (``M × 3``) of each muscle path's centre at ``qpos`` (default: spread)."""
    if center not in ("mean", "midpoint"):
        raise ValueError(f"center must be 'mean' or 'midpoint', got {center!r}")
    info = MuscleInfo.from_model(model)
    data = mujoco.MjData(model)
    data.qpos[:] = reference_qpos(model) if qpos is None else qpos
    mujoco.mj_fwdPosition(model, data)
    out = np.zeros((len(info), 3))
    for k, t in enumerate(info.tendon_ids):
        pts = tendon_path_points(model, data, t)
        if len(pts) == 0:  # fixed tendon: joints it couples
            wadr, wnum = int(model.tendon_adr[t]), int(model.tendon_num[t])
            joints = [int(model.wrap_objid[w]) for w in range(wadr, wadr + wnum)
                      if int(model.wrap_type[w]) == int(mujoco.mjtWrap.mjWRAP_JOINT)]
            out[k] = data.xanchor[joints].mean(axis=0) if joints else 0.0
        elif center == "mean" or len(pts) == 1:
            out[k] = pts.mean(axis=0)
        else:
            seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
            cum = np.concatenate([[0.0], np.cumsum(seg)])
            half = cum[-1] / 2
            i = min(int(np.searchsorted(cum, half, side="right")) - 1, len(seg) - 1)
            frac = 0.0 if seg[i] == 0 else (half - cum[i]) / seg[i]
            out[k] = pts[i] + frac * (pts[i + 1] - pts[i])
    return out


def muscle_distances(model: mujoco.MjModel, qpos: np.ndarray | None = None, center: str = "mean") -> np.ndarray:
    """Distances (``M × M``) between muscle path centres, no noise.

    ``scipy.spatial.distance.cdist``: no ``M × M × 3`` temporary (2.4 GB at 10,000 muscles).
    """
    from scipy.spatial.distance import cdist

    c = path_centers(model, qpos, center)
    return cdist(c, c)


def add_distance_noise(d: np.ndarray, std: float = 0.1, rng: np.random.Generator | int | None = None) -> np.ndarray:
    """``d`` plus symmetric Gaussian noise (std ``std``), zero diagonal, clipped at 0.

    One draw per pair ``i < j``, row by row (the order of ``np.triu_indices``), added to
    ``d[i, j]`` and mirrored to ``[j, i]`` (``d`` is symmetric: :func:`validate_distances`).
    The noise is drawn one row at a time into the result, so beside it nothing ``M × M`` is
    allocated (no index arrays: 800 MB at 10,000 muscles) and the numbers are those of one
    draw of all pairs.
    """
    rng = np.random.default_rng(rng)
    out = np.array(d, dtype=float)
    m = len(out)
    if std > 0:
        for i in range(m - 1):
            out[i, i + 1:] += rng.normal(0.0, std, size=m - 1 - i)
        block = 512
        for a in range(0, m, block):  # lower triangle ← upper: out[r, c] = out[c, r] for c < r
            rows = np.arange(a, min(a + block, m))
            upper = out[:, a:a + block].T  # upper[k, c] = out[c, rows[k]]
            lower = np.arange(m)[None, :] < rows[:, None]
            out[a:a + block][lower] = upper[lower]
    np.clip(out, 0.0, None, out=out)
    np.fill_diagonal(out, 0.0)
    return out


def validate_distances(d: np.ndarray, n_muscles: int, where: str = "distance matrix",
                       atol: float = 1e-8) -> np.ndarray:
    """Check a user distance matrix: ``M × M``, finite, symmetric, ≥ 0; diagonal set to 0.

    Returns ``d`` itself (no copy: 800 MB at 10,000 muscles) when it is float64 with a zero
    diagonal already, else a float64 copy with the diagonal set to 0."""
    d = np.asarray(d, dtype=float)
    if d.shape != (n_muscles, n_muscles):
        raise DistanceError(f"{where}: expected shape ({n_muscles}, {n_muscles}) for {n_muscles} muscles, got {d.shape}")
    if not np.isfinite(d).all():
        i, j = np.argwhere(~np.isfinite(d))[0]
        raise DistanceError(f"{where}: non-finite entry at ({i}, {j})")
    if (d < 0).any():
        i, j = np.argwhere(d < 0)[0]
        raise DistanceError(f"{where}: negative distance {d[i, j]:g} at ({i}, {j})")
    tol = atol * max(1.0, float(d.max()))  # d ≥ 0: max |d| = max d
    worst, at = -1.0, (0, 0)
    for a in range(0, n_muscles, 512):  # |d - dᵀ| row block by row block (no M × M temporaries)
        asym = np.abs(d[a:a + 512] - d[:, a:a + 512].T)
        k = int(np.argmax(asym))
        if asym.flat[k] > worst:
            worst, at = float(asym.flat[k]), (a + k // n_muscles, k % n_muscles)
    if worst > tol:
        i, j = at
        raise DistanceError(f"{where}: not symmetric: d[{i},{j}]={d[i, j]:g} but d[{j},{i}]={d[j, i]:g}")
    if np.any(np.diagonal(d) != 0):
        d = d.copy()
        np.fill_diagonal(d, 0.0)
    return d


def load_distances(path: str | os.PathLike, n_muscles: int) -> np.ndarray:
    """Read a distance matrix from ``.npy`` or ``.csv``/``.txt`` (comma or space separated)."""
    path = Path(path)
    if not path.is_file():
        raise DistanceError(f"{path}: no such file")
    try:
        if path.suffix == ".npy":
            d = np.load(path, allow_pickle=False)
        else:
            text = path.read_text()
            d = np.loadtxt(path, delimiter="," if "," in text else None, ndmin=2)
    except Exception as err:
        raise DistanceError(f"{path}: cannot read a distance matrix ({type(err).__name__}: {err})") from None
    return validate_distances(d, n_muscles, where=str(path))


def spatial_beta(functional_weights: np.ndarray | None, d: np.ndarray) -> float:
    """``β = mean(|W|) / mean(d)`` (off-diagonal ``d``); 1/mean(d) without functional weights."""
    m = len(d)
    mean_d = float((np.sum(d) - np.trace(d)) / (m * (m - 1))) if m > 1 else 0.0
    if mean_d <= 0:
        raise DistanceError("all muscle distances are zero: spatial connections carry no information")
    mean_w = 1.0 if functional_weights is None else float(np.mean(np.abs(functional_weights)))
    return mean_w / mean_d


def spatial_weights(d: np.ndarray, functional_weights: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """Spatial edge weights ``-β d`` (zero diagonal) and ``β``."""
    beta = spatial_beta(functional_weights, d)
    w = -beta * np.asarray(d, dtype=float)
    np.fill_diagonal(w, 0.0)
    return w, beta
