"""Overlapping groups and the number of groups, from babbling lengths alone (independent sources).

Under posture babbling every joint moves independently, so a muscle's length is (nearly) a sum
of contributions of the joint groups it spans, and muscles that share no joint are
statistically independent. Independent component analysis (python-picard's Picard-O, or
scikit-learn's :class:`~sklearn.decomposition.FastICA`) of the z-scored lengths recovers those independent
*sources* — the joint angles, and the non-linear functions of them that lengths carry — and its
mixing matrix says how much of each muscle's variance each source explains:

``share[i, c] = A[i, c]² / Σ_c' A[i, c']²``  (sources are unit-variance and independent).

From the shares (:func:`source_shares`):

* **Number of groups** (:func:`choose_n_groups`): sources of one joint group load on the same
  muscles (a muscle crossing a joint changes length with every axis of it); sources of two
  groups share only the polyarticular muscles that span both. Sources are clustered by average
  linkage on ``1 - cos`` of their ``√share`` profiles over the muscles; the number of groups is
  where the dendrogram's merge heights drop most (the largest gap between consecutive heights);
  a second pass weights each muscle by how concentrated its variance is (so polyarticular
  muscles do not glue adjacent groups' sources together) and cuts again.
* **Memberships** (:func:`overlap_memberships`): given a primary partition of the muscles
  (each muscle's main group: the spectral partition of the muscle affinity), each source is
  given to the primary group that holds the largest part of its loading mass, if that part
  is at least ``purity`` (sources mixed over several groups — cross-group non-linear terms,
  noise — are given to none). A muscle's membership in group ``g`` is the part of its
  explained variance from the sources of ``g`` (rows sum to 1).
* **Groups** (:func:`overlapping_groups`): a muscle is in its primary group and in every group
  where its membership is at least ``threshold``, (when muscle distances are given) whose
  nearest primary member is within ``max_distance`` typical within-group spacings of it
  (:func:`near_groups`): ICA leaves some sources mixed over distant groups (non-linear cross
  terms, noise), and a muscle far from a group's joints cannot move with them — and (when the
  lengths are given) whose own members explain at least ``min_r2`` of its variance
  (:func:`dependence_r2`): a muscle that moves with a group's joints depends on the lengths of
  the group's members that do not span its own group, one that does not is independent of
  them, however ICA mixed the sources (nearly Gaussian sources, which ICA cannot separate).

Before the groups, :func:`reassign_primary` moves a muscle whose sources lie almost all in
another group (membership there ≥ its own + ``margin``, under the same distance and dependence
tests) to that group: the spectral partition sometimes puts a polyarticular muscle with joints it
does not cross.

Constants (``purity`` 0.5, ``threshold`` 0.15, ``margin`` 0.7, ``max_distance`` 4, ``min_r2``
0.02, 99.9 % of the variance kept, at most 20,000 samples) were chosen on development bodies only
(see docs/grouping.md).
"""
from __future__ import annotations

import logging
import warnings

import numpy as np
from threadpoolctl import threadpool_limits

logger = logging.getLogger(__name__)

__all__ = ["source_shares", "source_cosines", "source_linkage", "choose_n_groups", "overlap_memberships",
           "reassign_primary", "overlapping_groups", "extra_membership_candidates", "near_groups", "dependence_r2", "OVERLAP_THRESHOLD", "OVERLAP_DISTANCE",
           "OVERLAP_MIN_R2", "OVERLAP_R2_JOIN", "SOURCE_PURITY", "EXPLAINED_VARIANCE"]

OVERLAP_THRESHOLD = 0.15
"""A muscle joins a group besides its primary one when ≥ this part of its variance comes from it
(0.3 until session 2026-12-24 f, chosen together with :data:`REASSIGN_MARGIN`; docs/grouping.md §4)."""
OVERLAP_DISTANCE = 4.0
"""... and when its path centre is within this many typical within-group spacings of the group's
nearest primary member (:func:`near_groups`; 3 until session 2026-12-25; docs/grouping.md §4)."""
OVERLAP_MIN_R2 = 0.02
"""... and when the group's members that do not span its primary group explain at least this part
of its variance beyond chance (:func:`dependence_r2`)."""
OVERLAP_R2_JOIN = float("inf")
"""... or, whatever its share, when they explain at least this much (:func:`overlapping_groups`;
``inf``: the share decides)."""
DEPENDENCE_SAMPLES = 5000
""":func:`dependence_r2` regresses on a random subset of at most this many samples."""
DEPENDENCE_MEMBERS = 30
"""... on at most this many members of the group (those with the largest membership in it)."""
DEPENDENCE_SHARED = 0.1
"""A member of the group "spans" the muscle's primary group when its membership there is ≥ this."""
SOURCE_PURITY = 0.5
"""A source is given to a group only when ≥ this part of its loading mass lies in that group (0.4,
the development rule's choice in session 2026-12-25, was not adopted: it put kengoro at 9/10;
docs/grouping.md §4, eighth round)."""
REASSIGN_MARGIN = 0.7
"""A muscle moves to the group whose sources explain ≥ this much more of its variance than its
primary group's do (:func:`reassign_primary`); ``inf``: never (the default until session 2026-12-24 f)."""
REASSIGN_PASSES = 5
"""... re-deciding after every pass (the sources' owners follow the moved muscles), at most this often."""
EXPLAINED_VARIANCE = 0.999
"""Number of sources: the principal components that explain this part of the variance."""
REWEIGHT_CLUSTERS = 2
"""Automatic N, second pass: muscles are weighted by their concentration over this many × N₁
source clusters (:func:`choose_n_groups`)."""
REWEIGHT_POWER = 2.0
"""... weighted by their largest cluster share to this power."""
GAP_FLOOR = 1e-3
"""Dendrogram heights below this count as this where gaps are taken as ratios (``log_heights``)."""
MAX_SAMPLES = 20_000
MAX_SOURCES = 400
DENSE_MAX_MUSCLES = 2000
"""Above this many muscles the principal components come from a randomized SVD of the data
(float32), not from the M × M covariance."""
MAX_ITER = 200
"""FastICA iterations (tolerance 1e-3): lengths are not exactly linear mixtures, so FastICA
rarely converges to its tolerance; 200 iterations give the same number of groups as 1000 on
700-muscle development bodies at a fifth of the time."""

ICA_SOLVERS = ("picard", "fastica")
"""The ICA solvers :func:`source_shares` runs."""
ICA_SOLVER = "picard"
"""The default ICA (issue 16, session 2026-12-23): Picard-O converges where FastICA's 200
iterations stop short of its tolerance, so its sources are a fixed point rather than wherever the
iterations stopped (which moved with the machine's BLAS). Chosen on development bodies: the same
scores with the number of groups given, the automatic N as often within 1, 1.3–3.5× faster up to
700 muscles; at 3000 muscles it is 13 % slower, and FastICA's shares gave an automatic N of 211
for 55 groups (Picard-O: 55). docs/results.md, issue 16."""
PICARD_MAX_ITER = 500
PICARD_TOL = 1e-4
"""Picard-O's gradient tolerance (python-picard's default is 1e-7)."""


class _LogCosh:
    """Picard-O's ``tanh`` density (``log 2cosh y``, up to a constant), as python-picard computes it.

    python-picard's own ``Tanh`` computes, where numexpr is not installed, an ``exp`` it then
    discards: about a quarter of every loss evaluation, and the loss is half of the ICA's time
    (musashi: 2.8 of 5.5 s). This is the same arithmetic without it, so the sources are the same to
    the last bit (``tests/test_overlap.py``), and the ICA is 1.17-1.19x faster
    (``scripts/bench/bench_ica.py``). (numexpr's path would be faster still but rounds
    otherwise, and the shares' fixed point then moves.)
    """

    @staticmethod
    def log_lik(Y: np.ndarray) -> np.ndarray:
        absY = np.abs(Y)
        return absY + np.log1p(np.exp(-2.0 * absY))

    @staticmethod
    def score_and_der(Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        score = np.tanh(Y)
        return score, 1.0 - score ** 2


def _standardize(X: np.ndarray) -> np.ndarray:
    X = np.asarray(X, dtype=np.float64)
    return (X - X.mean(axis=0)) / X.std(axis=0)


def source_shares(X: np.ndarray, explained_variance: float = EXPLAINED_VARIANCE,
                  max_samples: int = MAX_SAMPLES, max_sources: int = MAX_SOURCES,
                  max_iter: int = MAX_ITER, solver: str = ICA_SOLVER, random_state=None) -> np.ndarray:
    """``share`` (muscles × sources): the part of each muscle's variance each ICA source explains.

    Args:
        X: babbling lengths (samples × muscles), every column moving (see
            :func:`grouping.discovery.validate.split_unmoved`).
        explained_variance: keep the principal components explaining this part of the
            z-scored variance (at least 1, at most ``max_sources`` and the number of muscles).
        max_samples: ICA on a random subset of at most this many samples.
        max_sources: at most this many sources.
        max_iter: FastICA iterations (``solver="fastica"``).
        solver: ``"picard"`` (default: python-picard's Picard-O with the extended density,
            FastICA's fixed points reached by a quasi-Newton method, at most
            ``PICARD_MAX_ITER`` iterations) or ``"fastica"`` (scikit-learn's, ``max_iter``
            iterations, tolerance 1e-3).
        random_state: seed for the subset and the ICA.
    """
    if solver not in ICA_SOLVERS:
        raise ValueError(f"solver must be one of {', '.join(ICA_SOLVERS)}, got {solver!r}")
    if not 0 < explained_variance <= 1:
        raise ValueError(f"explained_variance must be in (0, 1], got {explained_variance}")
    rng = np.random.default_rng(random_state)
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[0] < 2 or X.shape[1] < 1:
        raise ValueError(f"expected a (samples × muscles) array, got shape {X.shape}")
    if len(X) > max_samples:
        X = X[np.sort(rng.choice(len(X), int(max_samples), replace=False))]
    Z = _standardize(X)
    m = Z.shape[1]
    if m == 1:
        return np.ones((1, 1))
    if m <= DENSE_MAX_MUSCLES:
        ev, V = np.linalg.eigh(np.cov(Z.T))
        ev, V = np.clip(ev[::-1], 0.0, None), V[:, ::-1]
        total = ev.sum()
    else:  # no M × M covariance (10,000 muscles: 800 MB): the leading components only, float32
        from sklearn.utils.extmath import randomized_svd

        Z = Z.astype(np.float32)
        k = int(min(max_sources, m - 1, len(Z) - 1))
        _, sv, Vt = randomized_svd(Z, k, n_iter=4, random_state=int(rng.integers(2**31 - 1)))
        ev, V = sv.astype(np.float64) ** 2 / (len(Z) - 1), Vt.T
        total = float(m)  # z-scored: every muscle has unit variance
    r = int(np.searchsorted(np.cumsum(ev) / total, explained_variance) + 1)
    r = int(np.clip(r, 1, min(m, max_sources, len(Z) - 1, len(ev))))
    ev, V = np.maximum(ev[:r], 1e-12), V[:, :r]
    Y = Z @ (V / np.sqrt(ev))  # whitened principal components
    # one BLAS thread: the ICA's products are small (r × samples), and on shared, busy cores
    # OpenBLAS threads spin against each other (musashi: 26 s with 2 threads, 3 s with 1)
    ica_seed = int(rng.integers(2**31 - 1))
    with warnings.catch_warnings(), threadpool_limits(1):
        warnings.simplefilter("ignore")  # FastICA's convergence warning: the shares are still usable
        if solver == "picard":
            from picard import picard

            _, W, _ = picard(Y.T, fun=_LogCosh(), check_fun=False, ortho=True, extended=True, whiten=False,
                             centering=False, max_iter=PICARD_MAX_ITER, tol=PICARD_TOL, random_state=ica_seed)
        else:
            from sklearn.decomposition import FastICA

            W = FastICA(r, whiten=False, random_state=ica_seed, max_iter=max_iter, tol=1e-3).fit(Y).components_
    # Z ≈ S · (V √ev · W⁻¹)ᵀ: the mixing matrix in muscle space (muscles × sources)
    A2 = ((V * np.sqrt(ev)) @ np.linalg.pinv(W)) ** 2
    return A2 / np.maximum(A2.sum(axis=1, keepdims=True), 1e-300)


def source_cosines(share: np.ndarray, muscle_weights: np.ndarray | None = None) -> np.ndarray:
    """``sources × sources``: the cosines of the sources' √share profiles over the muscles (each
    muscle's row times ``muscle_weights`` when given): how much two sources load on the same muscles."""
    P = np.sqrt(np.asarray(share, dtype=np.float64))
    if muscle_weights is not None:
        P = P * np.asarray(muscle_weights, dtype=np.float64)[:, None]
    P = P / np.maximum(np.linalg.norm(P, axis=0, keepdims=True), 1e-300)
    return P.T @ P


def source_linkage(share: np.ndarray, muscle_weights: np.ndarray | None = None) -> np.ndarray:
    """Average-linkage dendrogram (scipy ``Z``) of the sources on ``1 - cos`` of √share profiles
    (:func:`source_cosines`)."""
    from scipy.cluster.hierarchy import linkage
    from scipy.spatial.distance import squareform

    D = np.clip(1.0 - source_cosines(share, muscle_weights), 0.0, None)
    np.fill_diagonal(D, 0.0)
    D = (D + D.T) / 2
    return linkage(squareform(D, checks=False), method="average")


def _largest_gap(Z: np.ndarray, lo: int, hi: int, log_heights: bool = False) -> tuple[int, float, np.ndarray]:
    h = np.sort(Z[:, 2])[::-1]  # n_src - 1 heights
    h_ext = np.append(h, 0.0)  # cutting below every merge: n_src clusters
    if log_heights:  # the largest ratio of successive heights instead of the largest difference
        h_ext = np.log(np.maximum(h_ext, GAP_FLOOR))
    # N clusters <=> cut between h[N-2] and h[N-1]; N = 1 <=> above h[0]
    gaps = {n: float(h_ext[n - 2] - h_ext[n - 1]) for n in range(max(lo, 2), hi + 1)}
    if not gaps:
        return lo, 0.0, h
    n = max(gaps, key=lambda k: (gaps[k], -k))
    return int(n), gaps[n], h


def choose_n_groups(share: np.ndarray, max_groups: int | None = None, min_groups: int = 1,
                    reweight: bool = True, reweight_clusters: int = REWEIGHT_CLUSTERS,
                    reweight_power: float = REWEIGHT_POWER, log_heights: bool = False) -> tuple[int, dict]:
    """The number of groups: the largest drop in the sources' dendrogram heights.

    Cutting the dendrogram below its ``k`` highest merges leaves ``k + 1`` clusters; ``k`` is
    where ``h_k - h_{k+1}`` (heights in decreasing order, ``h_0`` the highest) is largest.

    With ``reweight`` (the default) this runs twice. Polyarticular muscles load on the sources
    of every group they span, so where many muscles are polyarticular the sources of adjacent
    groups look alike and merge (too few groups). The first pass gives ``N₁``; the sources are
    cut into ``reweight_clusters × N₁`` clusters (finer than the groups, so merged neighbours
    come apart), each muscle is weighted by ``(largest part of its variance in one cluster) **
    reweight_power`` — near 1 for a muscle that moves with one joint group, small for one spread
    over several — and the second pass on the weighted profiles gives N. ``log_heights`` takes
    the largest ratio of successive heights instead of their largest difference.

    Returns:
        (N, {"criterion": "ica_source_gap", "gap": ..., "heights": [...], "first_pass": N₁}).
    """
    from scipy.cluster.hierarchy import fcluster

    share = np.asarray(share, dtype=np.float64)
    n_src = share.shape[1]
    hi = n_src if max_groups is None else max(1, min(int(max_groups), n_src))
    lo = max(1, min(int(min_groups), hi))
    if n_src < 2 or hi <= 1:
        return 1, {"criterion": "ica_source_gap", "gap": 0.0, "heights": []}
    Z = source_linkage(share)
    n, gap, h = _largest_gap(Z, lo, hi, log_heights)
    crit = {"criterion": "ica_source_gap"}
    if reweight:
        crit["first_pass"] = n
        cl = fcluster(Z, min(n_src, int(reweight_clusters) * n), criterion="maxclust") - 1
        mass = np.stack([share[:, cl == k].sum(axis=1) for k in range(int(cl.max()) + 1)], axis=1)
        n, gap, h = _largest_gap(source_linkage(share, mass.max(axis=1) ** reweight_power), lo, hi, log_heights)
    crit.update(gap=round(gap, 4), heights=[round(float(x), 4) for x in h[: min(len(h), max(n + 5, 10))]])
    return int(n), crit


def overlap_memberships(share: np.ndarray, labels: np.ndarray, purity: float = SOURCE_PURITY) -> np.ndarray:
    """Membership strengths (muscles × groups, rows sum to 1) from the shares and a primary partition.

    A muscle none of whose sources is given to a group (all its sources mixed) gets membership 1
    in its primary group.
    """
    labels = np.asarray(labels, dtype=np.int64)
    share = np.asarray(share, dtype=np.float64)
    if share.shape[0] != len(labels):
        raise ValueError(f"share has {share.shape[0]} muscles, labels {len(labels)}")
    if not 0 <= purity <= 1:
        raise ValueError(f"purity must be in [0, 1], got {purity}")
    G = int(labels.max()) + 1 if len(labels) else 0
    onehot = np.eye(G)[labels]  # muscles × groups
    mass = onehot.T @ share  # groups × sources
    frac = mass / np.maximum(mass.sum(axis=0, keepdims=True), 1e-300)
    owner = frac.argmax(axis=0)
    given = frac.max(axis=0) >= purity
    memb = share @ (np.eye(G)[owner] * given[:, None])
    total = memb.sum(axis=1, keepdims=True)
    memb = np.where(total > 1e-12, memb / np.maximum(total, 1e-300), onehot)
    return memb


def reassign_primary(share: np.ndarray, labels: np.ndarray, margin: float = REASSIGN_MARGIN,
                     purity: float = SOURCE_PURITY, min_size: int = 1, max_passes: int = REASSIGN_PASSES, *,
                     distances: np.ndarray | None = None, max_distance: float = OVERLAP_DISTANCE,
                     lengths: np.ndarray | None = None, min_r2: float = OVERLAP_MIN_R2,
                     random_state=None) -> tuple[np.ndarray, int]:
    """The primary partition corrected by the memberships it induces.

    A spectral partition can put a polyarticular muscle in a group none of whose joints it
    crosses; its memberships (:func:`overlap_memberships`) then say so: the sources of that group
    explain little of its variance, another group's sources most of it. Each pass moves every
    muscle whose membership in some other group exceeds its membership in its primary group by at
    least ``margin`` to the group of its largest membership (weakest own membership first, never
    leaving a group with fewer than ``min_size`` members), then recomputes the memberships: a
    source's owner is the group holding most of its loading mass, which the moves change. Stops
    when a pass moves nothing, after ``max_passes`` passes.

    A move must pass the tests an extra membership passes (:func:`overlapping_groups`): with
    ``distances``, the muscle within ``max_distance`` of the new group's nearest member; with
    ``lengths``, the new group's members explaining ≥ ``min_r2`` of its variance
    (:func:`dependence_r2`). ICA leaves some sources mixed over neighbouring groups (kengoro's neck
    and scapulae), and those shares alone would move scapula muscles into the neck.

    Returns ``(labels, moves)``: the corrected labels (same group numbers; no group is emptied)
    and the number of moves made.
    """
    labels = np.array(labels, dtype=np.int64)
    if not margin >= 0:
        raise ValueError(f"margin must be ≥ 0 (inf: no reassignment), got {margin}")
    if min_size < 1:
        raise ValueError(f"min_size must be ≥ 1, got {min_size}")
    moves = 0
    if not np.isfinite(margin) or len(labels) == 0:
        return labels, moves
    rows = np.arange(len(labels))
    for _ in range(int(max_passes)):
        memb = overlap_memberships(share, labels, purity)
        own = memb[rows, labels]
        best = memb.argmax(axis=1)
        want = np.flatnonzero(memb[rows, best] >= own + margin + 1e-12)
        if distances is not None and np.isfinite(max_distance) and len(want):
            want = want[near_groups(distances, labels)[want, best[want]] <= max_distance]
        if lengths is not None and min_r2 > 0 and len(want):
            r2 = dependence_r2(lengths, labels, memb, zip(want, best[want]), random_state=random_state)
            want = np.array([i for i in want if r2[(int(i), int(best[i]))] >= min_r2], dtype=np.int64)
        counts = np.bincount(labels, minlength=memb.shape[1])
        moved = 0
        for i in want[np.argsort(own[want], kind="stable")]:
            if counts[labels[i]] <= min_size:
                continue
            counts[labels[i]] -= 1
            counts[best[i]] += 1
            labels[i] = best[i]
            moved += 1
        moves += moved
        if moved == 0:
            break
    return labels, moves


def near_groups(distances: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """``muscles × groups``: each muscle's distance to the nearest primary member of each group,
    in units of the typical within-group spacing (the median, over the muscles, of the distance
    to the nearest other member of their own primary group).

    A muscle's own group is 0. With no group of two or more members the unit is the median of
    all off-diagonal distances.
    """
    d = np.asarray(distances, dtype=np.float64)
    labels = np.asarray(labels, dtype=np.int64)
    m = len(labels)
    if d.shape != (m, m):
        raise ValueError(f"distances must be {m} × {m} (one row per moved muscle), got shape {d.shape}")
    G = int(labels.max()) + 1 if m else 0
    out = np.zeros((m, G))
    nn_own = np.full(m, np.nan)
    for g in range(G):
        idx = np.flatnonzero(labels == g)
        out[:, g] = d[:, idx].min(axis=1)
        if len(idx) > 1:
            block = d[np.ix_(idx, idx)].copy()
            np.fill_diagonal(block, np.inf)
            nn_own[idx] = block.min(axis=1)
    unit = np.nanmedian(nn_own) if np.isfinite(nn_own).any() else np.median(d[~np.eye(m, dtype=bool)]) if m > 1 else 1.0
    out[np.arange(m), labels] = 0.0
    return out / max(float(unit), 1e-12)


def dependence_r2(X: np.ndarray, labels: np.ndarray, memberships: np.ndarray, candidates,
                  max_samples: int = DEPENDENCE_SAMPLES, max_members: int = DEPENDENCE_MEMBERS,
                  shared: float = DEPENDENCE_SHARED, random_state=None) -> dict[tuple[int, int], float]:
    """How much of muscle ``i``'s length the members of group ``g`` explain, for each candidate (i, g).

    The regressors are the lengths and squared lengths (z-scored) of ``g``'s primary members whose
    membership in ``i``'s primary group is below ``shared`` — members that span ``i``'s own group
    would carry its variance into the regression —, at most ``max_members`` of them (the largest
    memberships in ``g``). The result is the least-squares R² minus its chance level ``k / n``
    (``k`` regressors, ``n`` samples): about 0 when ``i`` does not move with ``g``'s joints
    (posture babbling: then it is independent of those members), about its share of ``g``'s
    variance when it does.

    Where every primary member of ``g`` also spans ``i``'s group (none below ``shared``), the
    test asks instead what ``g``'s members explain *beyond* ``i``'s own group: the R² of the
    regression on the members of both groups minus the R² on ``i``'s group alone (its other
    members whose membership in ``g`` is below ``shared``), minus the chance level of the added
    regressors. A muscle that moves only with its own joints gains about 0 from ``g``'s members
    however much they share. ``inf`` where neither group has such a member (no evidence against).

    Args:
        X: babbling lengths (samples × muscles), the columns of ``labels``.
        labels: the primary partition.
        memberships: ``muscles × groups`` strengths (:func:`overlap_memberships`).
        candidates: ``(muscle, group)`` index pairs, ``group`` not the muscle's primary one.
        random_state: seed of the sample subset.
    """
    X = np.asarray(X)
    labels = np.asarray(labels, dtype=np.int64)
    memberships = np.asarray(memberships, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != len(labels) or memberships.shape[0] != len(labels):
        raise ValueError(f"X ({X.shape}), labels ({len(labels)}) and memberships ({memberships.shape}) "
                         "must describe the same muscles")
    candidates = [(int(i), int(g)) for i, g in candidates]
    out: dict[tuple[int, int], float] = {}
    if not candidates:
        return out
    rng = np.random.default_rng(random_state)
    rows = np.sort(rng.choice(len(X), min(len(X), int(max_samples)), replace=False))
    X = X[rows]  # one copy of the subset (samples × muscles), then columns from it
    by_pair: dict[tuple[int, int], list[int]] = {}
    for i, g in candidates:
        by_pair.setdefault((g, int(labels[i])), []).append(i)

    def zscore(cols):
        Z = np.asarray(X[:, cols], dtype=np.float64)
        Z -= Z.mean(axis=0)
        Z /= np.maximum(Z.std(axis=0), 1e-300)
        return Z

    def basis(cols):
        """An orthonormal basis of the z-scored lengths and squared lengths of ``cols``."""
        Z = zscore(cols)
        Q2 = Z ** 2
        Q2 -= Q2.mean(axis=0)
        Q2 /= np.maximum(Q2.std(axis=0), 1e-12)
        return np.linalg.qr(np.hstack([Z, Q2]))[0]

    def explained(Q, Y):
        return ((Q.T @ Y) ** 2).sum(axis=0) / len(rows)  # R² of each column of Y (unit variance)

    def strongest(members, group):
        return members[np.argsort(-memberships[members, group], kind="stable")[: int(max_members)]]

    for (g, h), muscles in by_pair.items():
        Y = zscore(muscles)
        members = np.flatnonzero((labels == g) & (memberships[:, h] < shared))
        if len(members):
            Q = basis(strongest(members, g))
            chance = Q.shape[1] / len(rows)
            out.update({(i, g): float(r2 - chance) for i, r2 in zip(muscles, explained(Q, Y))})
            continue
        # every member of g spans h: what do they add to h's own members (never the tested
        # muscles themselves)? One pair of bases for every muscle of the pair.
        own = np.flatnonzero((labels == h) & (memberships[:, g] < shared))
        base = strongest(np.setdiff1d(own, muscles), h)
        if len(base) == 0:
            out.update({(i, g): np.inf for i in muscles})
            continue
        members = strongest(np.flatnonzero(labels == g), g)
        Q_base, Q_both = basis(base), basis(np.concatenate([base, members]))
        chance = (Q_both.shape[1] - Q_base.shape[1]) / len(rows)
        gain = explained(Q_both, Y) - explained(Q_base, Y)
        out.update({(i, g): float(r2 - chance) for i, r2 in zip(muscles, gain)})
    return out


def extra_membership_candidates(memberships: np.ndarray, labels: np.ndarray,
                                threshold: float = OVERLAP_THRESHOLD, distances: np.ndarray | None = None,
                                max_distance: float = OVERLAP_DISTANCE) -> np.ndarray:
    """``muscles × groups`` mask of the extra memberships that pass the share and distance tests
    of :func:`overlapping_groups` (never a muscle's primary group); the dependence test comes after."""
    memberships = np.asarray(memberships, dtype=np.float64)
    labels = np.asarray(labels, dtype=np.int64)
    if not 0 < threshold <= 1:
        raise ValueError(f"threshold must be in (0, 1], got {threshold}")
    if not max_distance > 0:
        raise ValueError(f"max_distance must be > 0, got {max_distance}")
    ok = memberships >= threshold
    ok[np.arange(len(labels)), labels] = False
    if distances is not None and np.isfinite(max_distance):
        ok &= near_groups(distances, labels) <= max_distance
    return ok


def overlapping_groups(memberships: np.ndarray, labels: np.ndarray,
                       threshold: float = OVERLAP_THRESHOLD, distances: np.ndarray | None = None,
                       max_distance: float = OVERLAP_DISTANCE, lengths: np.ndarray | None = None,
                       min_r2: float = OVERLAP_MIN_R2, random_state=None,
                       r2_join: float = OVERLAP_R2_JOIN) -> list[list[int]]:
    """Muscle indices per group: its primary members plus every muscle with membership ≥ threshold
    (or, with ``r2_join``, whose length the group's members explain that well) that lies near the
    group and depends on its members.

    Args:
        memberships: ``muscles × groups`` strengths (:func:`overlap_memberships`).
        labels: the primary partition.
        threshold: the membership that makes a muscle a member of a group besides its primary one.
        distances: ``muscles × muscles`` path-centre distances; when given, an extra membership
            also needs the muscle within ``max_distance`` (:func:`near_groups` units: typical
            within-group spacings) of the group's nearest primary member — a muscle moves with
            a joint group only if its path passes that group's joints.
        max_distance: see ``distances``; ``inf`` turns the test off.
        lengths: the babbling lengths (samples × muscles); when given, an extra membership also
            needs :func:`dependence_r2` ≥ ``min_r2`` (0 turns the test off).
        random_state: seed of :func:`dependence_r2`'s sample subset.
        r2_join: with ``lengths``, a muscle near the group whose :func:`dependence_r2` is ≥ this
            is a member whatever its share: the sources can be owned by another group, or by
            none, while the group's members still explain the muscle (``inf``: the share alone).
    """
    memberships = np.asarray(memberships, dtype=np.float64)
    labels = np.asarray(labels, dtype=np.int64)
    if not 0 <= min_r2 <= 1:
        raise ValueError(f"min_r2 must be in [0, 1], got {min_r2}")
    if not r2_join > 0:
        raise ValueError(f"r2_join must be > 0 (inf: off), got {r2_join}")
    ok = extra_membership_candidates(memberships, labels, threshold, distances, max_distance)
    joins = lengths is not None and np.isfinite(r2_join)
    if lengths is not None and (min_r2 > 0 or joins):
        # with r2_join every near group is a candidate, whatever the share
        tested = extra_membership_candidates(np.ones_like(memberships), labels, 1.0, distances, max_distance) \
            if joins else ok
        r2 = dependence_r2(lengths, labels, memberships, zip(*np.nonzero(tested)), random_state=random_state)
        for (i, g), value in r2.items():
            depends = min_r2 <= 0 or value >= min_r2
            explained = joins and np.isfinite(value) and value >= r2_join  # inf: no evidence either way
            ok[i, g] = depends and (ok[i, g] or explained)
    return [np.flatnonzero((labels == g) | ok[:, g]).tolist() for g in range(memberships.shape[1])]
