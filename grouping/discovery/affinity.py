"""The affinity stage: functional and spatial connections → one ``M × M`` muscle affinity.

It sits between the connections (:mod:`grouping.discovery.functional` gives the functional
weights — ``|corr|``, mutual information or an AutoEncoder's ``W`` —,
:mod:`grouping.discovery.spatial` the muscle distances) and the partitioners
(:mod:`grouping.discovery.partition`, whose library baselines cut this matrix; Algorithm 1
reads the relational graph instead, :func:`grouping.discovery.partition.build_graph`).

* :func:`functional_affinity` — ``F``, scaled to a maximum of 1 (``|W|ᵀ|W|`` for a ``W``).
* :func:`spatial_kernel` — ``K = exp(−(d/σ)²)``, σ = ``spatial_scale`` × median distance.
* :func:`muscle_affinity` — ``F`` and ``K`` combined (``additive``, ``gated`` or ``mean``:
  :data:`COMBINES`), with the defaults :data:`SPATIAL_FLOOR` and :data:`SPATIAL_SCALE` that
  :class:`~grouping.discovery.estimator.MuscleGrouper`'s signature uses.
* :func:`source_factors` and :func:`add_source_affinity` — the *between-source* affinity:
  links between muscles driven by *different* independent sources (ICA of the lengths,
  :func:`grouping.discovery.overlap.source_shares`) that belong together, added to the
  affinity with the weight :data:`SOURCE_WEIGHT`.

Why the between-source term. Under posture babbling the ICA sources are (nearly) the joint
axes. Two muscles that each act about one axis of the same 3-DOF joint have uncorrelated
lengths, so ``F`` does not link them, and ``K`` links them only as much as it links any two
close muscles, including a neighbouring group's. The sources see more: two axes of one joint
load on muscles that lie at the same place (all of each source's muscles, not one pair), and
axes of one joint often share muscles. So the sources are linked to one another
(``C[c, c'] = cos(√share_c, √share_c') + source_floor · K̄[c, c']``, where ``K̄`` is the
spatial kernel averaged over the two sources' muscles, normalised to 1 on the diagonal), and
each pair of muscles inherits the links of its sources: ``Q C Qᵀ`` with ``Q`` the shares.
``C``'s diagonal is left out: a muscle pair driven by one source is linked by ``F`` already,
and doubling that link would split a joint's axes apart (measured: the bundled kengoro's
forearm rotation then becomes a group of its own).
"""
from __future__ import annotations

import numpy as np

from grouping.discovery.overlap import source_cosines

__all__ = [
    "COMBINES",
    "SPATIAL_FLOOR",
    "SPATIAL_SCALE",
    "functional_affinity",
    "spatial_kernel",
    "muscle_affinity",
    "SOURCE_WEIGHT",
    "SOURCE_FLOOR",
    "SOURCE_MIN_MASS",
    "source_factors",
    "add_source_affinity",
]

COMBINES = ("additive", "gated", "mean")

#: Defaults of :func:`muscle_affinity`, shared with :class:`grouping.discovery.estimator.MuscleGrouper`
#: (and through it the pipeline and the CLI), so they are written once.
SPATIAL_FLOOR = 0.2
SPATIAL_SCALE = 1.0
#: Weight of the between-source affinity (:func:`add_source_affinity`), its sources' spatial
#: floor, and the fewest muscles' worth of variance (the sum of a source's shares) a source must
#: explain to count: chosen on development bodies only (docs/grouping.md §4).
SOURCE_WEIGHT = 1.0
SOURCE_FLOOR = 0.25
SOURCE_MIN_MASS = 0.5


def functional_affinity(functional_weights: np.ndarray) -> np.ndarray:
    """``M × M`` functional affinity scaled to a maximum of 1, zero diagonal.

    For AutoEncoder weights ``W`` (``Nz × M``) it is the shared-latent strength ``|W|ᵀ|W|``; an
    ``M × M`` affinity (correlation, mutual information) is used as it is. Always a new float64
    array (one ``M × M`` allocation; ``W`` may be float32).
    """
    W = np.asarray(functional_weights)
    if _square_affinity(W):
        A = np.abs(W, dtype=np.float64)
    else:
        Wa = np.abs(W, dtype=np.float64)
        A = Wa.T @ Wa  # one operand twice: numpy uses syrk (an exactly symmetric product)
    np.fill_diagonal(A, 0.0)
    A /= max(float(A.max()), 1e-12)
    return A


def _exactly_symmetric(d: np.ndarray, block: int = 512) -> bool:
    """``d == dᵀ`` entry for entry, row block by row block (no ``M × M`` temporary)."""
    m = len(d)
    return all(np.array_equal(d[a:a + block], d[:, a:a + block].T) for a in range(0, m, block))


def _off_diagonal_median(d: np.ndarray) -> float:
    """Median of the off-diagonal entries, row block by row block of one copy (no ``M × M`` mask).

    An exactly symmetric ``d`` holds every value twice, and the median of that doubled list is
    the median of the upper triangle's values, to the bit: then only the upper triangle is
    copied (400 MB instead of 800 MB at 10,000 muscles)."""
    m = len(d)
    if m < 2:
        return float("nan")
    if _exactly_symmetric(d):
        off = np.empty(m * (m - 1) // 2, dtype=np.float64)
        pos = 0
        for i in range(m - 1):
            off[pos:pos + m - 1 - i] = d[i, i + 1:]
            pos += m - 1 - i
        return float(np.median(off, overwrite_input=True))
    off = np.empty(m * (m - 1), dtype=np.float64)
    pos = 0
    for i in range(m):
        off[pos:pos + i] = d[i, :i]
        off[pos + i:pos + m - 1] = d[i, i + 1:]
        pos += m - 1
    return float(np.median(off, overwrite_input=True))


def spatial_kernel(distances: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """``exp(-(d/σ)²)`` with ``σ = scale × median`` off-diagonal distance (unit-free).

    Computed in one ``M × M`` float64 array (a new one; ``distances`` is not changed).
    """
    d = np.asarray(distances, dtype=float)
    return _kernel_rows(d, _kernel_sigma(d, scale))


def _kernel_sigma(d: np.ndarray, scale: float) -> float:
    return float(scale) * _off_diagonal_median(d) if len(d) > 1 else 1.0


def _kernel_rows(d: np.ndarray, sigma: float, out: np.ndarray | None = None) -> np.ndarray:
    """``exp(-(d/σ)²)`` of some rows of ``d`` (into ``out`` if given)."""
    K = np.divide(d, max(sigma, 1e-12), out=out)
    np.square(K, out=K)
    np.negative(K, out=K)
    return np.exp(K, out=K)


def _symmetrize_(A: np.ndarray, block: int = 1024) -> np.ndarray:
    """``A ← (A + Aᵀ) / 2`` in place, block by block (the same numbers as the expression)."""
    m = len(A)
    for i in range(0, m, block):
        for j in range(i, m, block):
            s = A[i:i + block, j:j + block] + A[j:j + block, i:i + block].T
            s /= 2
            A[i:i + block, j:j + block] = s
            A[j:j + block, i:i + block] = s.T
    return A


def _square_affinity(W: np.ndarray) -> bool:
    """An ``M × M`` affinity (zero diagonal) rather than latent weights ``Nz × M``."""
    return W.ndim == 2 and W.shape[0] == W.shape[1] and np.allclose(np.diag(W), 0)


def _combine_into_distances(W: np.ndarray, d: np.ndarray, sigma: float, floor: float, combine: str,
                            block: int = 256) -> np.ndarray:
    """``muscle_affinity``'s additive or gated affinity of an ``M × M`` functional affinity ``W``,
    built in ``d``'s memory, row block by row block: a block's kernel reads only its own rows of
    ``d``, which are then overwritten. ``W`` is scaled as :func:`functional_affinity` scales it."""
    m = len(d)
    top = 0.0  # functional_affinity's scale: the largest |W| off the diagonal
    for a in range(0, m, block):
        F = np.abs(W[a:a + block], dtype=np.float64)
        F[np.arange(len(F)), np.arange(a, a + len(F))] = 0.0
        top = max(top, float(F.max()))
    top = max(top, 1e-12)
    for a in range(0, m, block):
        F = np.abs(W[a:a + block], dtype=np.float64)
        F[np.arange(len(F)), np.arange(a, a + len(F))] = 0.0
        F /= top
        K = _kernel_rows(d[a:a + block], sigma)
        if combine == "gated":
            F += floor
            K *= F
        else:
            K *= floor
            K += F
        d[a:a + block] = K
    _symmetrize_(d)
    np.fill_diagonal(d, 0.0)
    return np.clip(d, 0.0, None, out=d)


def muscle_affinity(functional_weights: np.ndarray | None, distances: np.ndarray | None,
                    connections: str = "both", combine: str = "additive",
                    spatial_floor: float = SPATIAL_FLOOR, spatial_scale: float = SPATIAL_SCALE,
                    overwrite_distances: bool = False) -> np.ndarray:
    """A non-negative, symmetric ``M × M`` muscle affinity (zero diagonal) for the partitioners.

    Functional part ``F``: :func:`functional_affinity`. Spatial part: with ``"additive"`` and
    ``"gated"`` the kernel ``K = exp(-(d/σ)²)`` (σ = ``spatial_scale`` × median distance);
    with ``"mean"`` ``1 - d / max(d)``. Both connections:

    * ``"additive"`` (default): ``A = F + spatial_floor · K``. Space *adds* weak links between
      close muscles, which joins muscles of one group whose lengths happen to be uncorrelated
      (two axes of a ball joint sampled independently), and leaves functional links as they
      are. For posture babbling, where a correlation can only come from a shared joint.
    * ``"gated"``: ``A = (F + spatial_floor) · K``. Space also *gates* function: a functional
      link between far-apart muscles (a dynamic coupling through the whole body) is damped.
      For dynamic babbling; under posture babbling the gate cuts the real links of a muscle
      spanning several joint groups to the far ones (docs/grouping.md §4).
    * ``"mean"``: the mean of the two parts, each scaled to [0, 1].

    Memory: the parts are combined in place (the gated kernel row block by row block), so
    beside the inputs the default holds one ``M × M`` float64 array (800 MB at 10,000 muscles)
    plus, briefly, the off-diagonal distances for their median. With ``overwrite_distances``
    (writeable, C-ordered float64 distances) the affinity is built in the distances' own memory
    and returned in it: nothing ``M × M`` beside the inputs. The numbers are the same either way
    (tested).
    """
    if combine not in COMBINES:
        raise ValueError(f"combine must be one of {', '.join(COMBINES)}, got {combine!r}")
    F = K = None
    if connections in ("func", "both") and functional_weights is None:
        raise ValueError(f"connections={connections!r} needs functional weights")
    if connections in ("spac", "both") and distances is None:
        raise ValueError(f"connections={connections!r} needs distances")
    if connections == "both" and combine in ("additive", "gated"):
        # F + floor · K or (F + floor) · K row block by row block, into one M × M array: the
        # distances themselves with overwrite_distances, else a copy of them (no kernel beside F)
        d = np.asarray(distances, dtype=float)
        sigma = _kernel_sigma(d, spatial_scale)  # before any M × M array: its median copy is freed first
        W = np.asarray(functional_weights)
        if not _square_affinity(W):  # latent weights: |W|ᵀ|W| scaled to 1, which the blocks scale by 1
            W = functional_affinity(W)
        if W.shape != d.shape:
            raise ValueError(f"functional affinity {W.shape} and distances {d.shape} differ in size")
        in_place = overwrite_distances and d is distances and d.flags.c_contiguous and d.flags.writeable
        work = d if in_place else np.array(d, dtype=np.float64, order="C")
        return _combine_into_distances(W, work, sigma, float(spatial_floor), combine)
    if connections in ("func", "both"):
        F = functional_affinity(functional_weights)
    if connections in ("spac", "both"):
        d = np.asarray(distances, dtype=float)
        if combine in ("additive", "gated"):
            K = spatial_kernel(d, spatial_scale)
        else:
            K = np.divide(d, -max(float(d.max()), 1e-12))
            K += 1.0
    if F is None and K is None:
        raise ValueError(f"unknown connections {connections!r}")
    if F is None:
        A = K
    elif K is None:
        A = F
    else:
        A = F
        A += K
        A *= 0.5
    del F, K
    _symmetrize_(A)
    np.fill_diagonal(A, 0.0)
    return np.clip(A, 0.0, None, out=A)


def source_factors(share: np.ndarray, distances: np.ndarray | None, spatial_floor: float = SOURCE_FLOOR,
                   spatial_scale: float = SPATIAL_SCALE, min_mass: float = SOURCE_MIN_MASS,
                   block: int = 512, floor_rule: str = "all") -> tuple[np.ndarray, np.ndarray]:
    """``(Q, C)``: the loadings ``Q`` (muscles × sources kept) and the between-source affinity
    ``C`` (sources × sources, zero diagonal) whose product ``Q C Qᵀ`` is the between-source
    muscle affinity (module doc).

    Args:
        share: ``muscles × sources`` variance shares (rows sum to 1).
        distances: ``muscles × muscles`` distances, or None (then ``C`` has no spatial part).
        spatial_floor: weight of the sources' averaged spatial kernel in ``C``.
        spatial_scale: σ of the kernel in median distances, as :func:`spatial_kernel`.
        min_mass: sources whose shares sum to less (less than that many muscles' worth of
            variance: noise, small non-linear terms) are left out; all are kept if none passes.
        floor_rule: ``all``: every pair of sources gets the floor; ``isolated``: a pair gets it
            scaled by how little the more isolated of the two shares muscles with any other
            source (1 − its largest cosine), so place links the sources that nothing functional
            links, and less so sources already tied by shared muscles.

    The kernel is read row block by row block (nothing ``M × M`` is allocated).
    """
    share = np.asarray(share, dtype=np.float64)
    if share.ndim != 2:
        raise ValueError(f"share must be a (muscles × sources) array, got shape {share.shape}")
    if not min_mass >= 0 or not spatial_floor >= 0:
        raise ValueError(f"min_mass and spatial_floor must be ≥ 0, got {min_mass}, {spatial_floor}")
    mass = share.sum(axis=0)
    keep = mass >= min_mass
    if not keep.any():
        keep[:] = True
    Q = np.ascontiguousarray(share[:, keep])
    C = source_cosines(Q)
    if distances is not None and spatial_floor > 0:
        d = np.asarray(distances, dtype=np.float64)
        if d.shape != (len(Q), len(Q)):
            raise ValueError(f"distances {d.shape} do not match {len(Q)} muscles")
        sigma = _kernel_sigma(d, spatial_scale)
        Wt = Q / np.maximum(Q.sum(axis=0, keepdims=True), 1e-300)  # each source's muscles, weights sum to 1
        KW = np.empty_like(Wt)
        for a in range(0, len(d), block):  # K W, one row block of the kernel at a time
            KW[a:a + block] = _kernel_rows(d[a:a + block], sigma) @ Wt
        Kbar = Wt.T @ KW
        diag = np.sqrt(np.maximum(np.diag(Kbar), 1e-300))
        floor = spatial_floor * (Kbar / np.outer(diag, diag))
        if floor_rule == "isolated":
            off = C - np.diag(np.diag(C))
            isolation = np.clip(1.0 - off.max(axis=1), 0.0, 1.0)
            floor *= np.maximum(isolation[:, None], isolation[None, :])
        elif floor_rule != "all":
            raise ValueError(f"floor_rule must be 'all' or 'isolated', got {floor_rule!r}")
        C += floor
    np.fill_diagonal(C, 0.0)
    C = (C + C.T) / 2
    return Q, C


def add_source_affinity(A: np.ndarray, Q: np.ndarray, C: np.ndarray, weight: float = SOURCE_WEIGHT,
                        block: int = 1024) -> np.ndarray:
    """``A ← A + weight · Q C Qᵀ`` in place (zero diagonal kept), row block by row block."""
    if weight == 0:
        return A
    if A.shape != (len(Q), len(Q)) or C.shape != (Q.shape[1], Q.shape[1]):
        raise ValueError(f"affinity {A.shape}, loadings {Q.shape} and source affinity {C.shape} do not fit")
    QC = (Q @ C).astype(A.dtype, copy=False)
    Qt = Q.T.astype(A.dtype, copy=False)
    for a in range(0, len(A), block):
        rows = QC[a:a + block] @ Qt
        rows *= weight
        A[a:a + block] += rows
    np.fill_diagonal(A, 0.0)
    return A
