"""Partitioning the relational graph: the paper's Algorithm 1 and library baselines.

Algorithm 1 (paper sec. II-C), as implemented by :func:`paper_partition`:

* Vertices: the ``M`` muscles (x, indices ``0..M-1``) and, when the functional connections are
  an AutoEncoder's ``W`` (``Nz × M``), its ``Nz`` latent units (z, indices ``M..M+Nz-1``).
  Functional edges are x–z (bipartite, weight ``W[z, x]``) — or x–x for an ``M × M`` affinity
  (correlation, mutual information; then there are no z vertices). Spatial edges are x–x,
  weight ``-β d``. By default the functional weights are ``|W|``: the sign of a latent unit is
  arbitrary, and the paper reads "the larger the value, the stronger" (``use_abs=False``
  keeps the signed ``W``).
* InitializeGroup: a random assignment that satisfies the constraints (z units spread evenly,
  then each group given ``max(N_x^min, N_z+1)`` muscles, the rest at random).
* Each iteration draws a vertex ``v``; it is skipped (and, as in the pseudo-code, the iteration
  counter does *not* advance) if ``v`` is a muscle whose group has ``N_x ≤ N_x^min`` or
  ``N_x ≤ N_z + 1`` muscles, or a latent unit whose group has ``N_z ≤ N_z^min``.
* CalcEval(v, g) = mean functional weight of the edges from ``v`` to the vertices of ``g`` (0
  when there are none) + α · sum of the spatial weights from ``v`` to ``g``; ``v`` itself is
  excluded (no self edges). A latent unit has no spatial term.
* ChangeGroup: with probability ``n = n_iter / N_iter`` ``v`` joins the group with the highest
  evaluation (ties: lowest index; its current group included), otherwise a uniformly random
  group.
* Func uses only the functional term, Spac only the spatial term (and no z vertices: Spac has
  no functional edges, so latent units would be isolated vertices), Both the sum.

The random numbers come from :class:`_Draws` (blocks of vertex, uniform and group draws), so
the vectorised :func:`paper_partition` and the plain per-vertex Python loop of the pseudo-code
(``paper_partition_reference`` in ``scripts/bench/bench_partition.py``, the benchmark that
times it; ``tests/test_partition.py`` checks the two agree) see the same stream and return
identical labels for the same seed.

Speed: the evaluation of ``v`` against all groups is one ``(2 × V) @ (V × G)`` product of its
weight rows with the maintained one-hot group matrix; group sizes are plain integers.

Baselines (:func:`baseline_partition`), all from libraries, on the ``M × M`` muscle affinity of
:func:`grouping.discovery.affinity.muscle_affinity` (the affinity stage, its own module;
its names are re-exported here): recursive Stoer–Wagner minimum cut (networkx), Kruskal minimum
spanning tree with the weakest links cut (scipy), spectral clustering, agglomerative
clustering (scikit-learn), and K-medoids (FasterPAM of the ``kmedoids`` package on
``1 - affinity``).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

# the affinity stage has its own module; its names stay importable from here
from grouping.discovery.affinity import (  # noqa: F401
    COMBINES,
    SPATIAL_FLOOR,
    SPATIAL_SCALE,
    _exactly_symmetric,
    functional_affinity,
    muscle_affinity,
    spatial_kernel,
)

logger = logging.getLogger(__name__)

__all__ = [
    "PartitionError",
    "RelationalGraph",
    "build_graph",
    "check_feasible",
    "paper_partition",
    "evaluate_objective",
    "muscle_affinity",
    "normalized_cut",
    "refine_normalized_cut",
    "functional_affinity",
    "spatial_kernel",
    "spectral_embedding",
    "spectral_labels",
    "baseline_partition",
    "BASELINES",
    "labels_to_groups",
    "SPATIAL_FLOOR",
    "SPATIAL_SCALE",
]

CONNECTIONS = ("func", "spac", "both")


class PartitionError(ValueError):
    """The requested partition cannot exist (too few muscles/latents for the groups, ...)."""


@dataclass
class RelationalGraph:
    """Vertices ``0..n_x-1`` are muscles, ``n_x..n_x+n_z-1`` latent units.

    ``func`` (``V × V``, symmetric) holds functional weights (zero where there is no edge),
    ``func_kind`` is ``"bipartite"`` (x–z), ``"muscle"`` (x–x) or None; ``spac`` (``V × V``)
    holds spatial weights among the muscles (zero elsewhere) or is None.
    """

    n_x: int
    n_z: int
    func: np.ndarray | None
    func_kind: str | None
    spac: np.ndarray | None

    @property
    def n_vertices(self) -> int:
        return self.n_x + self.n_z


def build_graph(functional_weights: np.ndarray | None, spatial_weights: np.ndarray | None,
                connections: str = "both", use_abs: bool = True) -> RelationalGraph:
    """The relational graph for Func / Spac / Both.

    Args:
        functional_weights: ``W`` (``Nz × M``, bipartite) or an ``M × M`` affinity (muscle
            edges; pass a square matrix with a zero diagonal).
        spatial_weights: ``M × M`` spatial weights (``-β d``).
        connections: ``"func"``, ``"spac"`` or ``"both"``.
        use_abs: use ``|W|`` as the functional weights.
    """
    if connections not in CONNECTIONS:
        raise ValueError(f"connections must be one of {', '.join(CONNECTIONS)}, got {connections!r}")
    W = None if functional_weights is None else np.asarray(functional_weights, dtype=float)
    S = None if spatial_weights is None else np.asarray(spatial_weights, dtype=float)
    if connections in ("func", "both") and W is None:
        raise ValueError(f"connections={connections!r} needs functional weights")
    if connections in ("spac", "both") and S is None:
        raise ValueError(f"connections={connections!r} needs spatial weights")
    if connections == "spac":
        W = None
    if connections == "func":
        S = None
    if W is not None and use_abs:
        W = np.abs(W)
    if W is not None and W.ndim != 2:
        raise ValueError(f"functional weights must be 2-D, got shape {W.shape}")
    m = S.shape[0] if S is not None else (W.shape[0] if W.shape[0] == W.shape[1] else W.shape[1])
    if S is not None and S.shape != (m, m):
        raise ValueError(f"spatial weights must be ({m}, {m}), got {S.shape}")
    func = kind = None
    n_z = 0
    if W is not None:
        if W.shape == (m, m) and np.allclose(np.diag(W), 0) and np.allclose(W, W.T):
            kind, func = "muscle", W.copy()
        elif W.shape[1] == m:
            kind, n_z = "bipartite", W.shape[0]
            func = np.zeros((m + n_z, m + n_z))
            func[m:, :m] = W
            func[:m, m:] = W.T
        else:
            raise ValueError(f"functional weights of shape {W.shape} do not match {m} muscles")
    spac = None
    if S is not None:
        spac = np.zeros((m + n_z, m + n_z))
        spac[:m, :m] = S
        np.fill_diagonal(spac, 0.0)
    return RelationalGraph(m, n_z, func, kind, spac)


def check_feasible(n_x: int, n_z: int, n_groups: int, min_x: int = 2, min_z: int = 1) -> None:
    """Raise :class:`PartitionError` unless every group can have ``N_x ≥ min_x``,
    ``N_z ≥ min_z`` (when there are latent units) and ``N_x > N_z``."""
    if n_groups < 1:
        raise PartitionError(f"the number of groups must be ≥ 1, got {n_groups}")
    if n_x < min_x * n_groups:
        raise PartitionError(
            f"{n_groups} groups need at least {min_x * n_groups} muscles (N_x^min={min_x} each), "
            f"the model has {n_x}; use at most {n_x // min_x} groups")
    if n_z:
        if n_z < min_z * n_groups:
            raise PartitionError(
                f"{n_groups} groups need at least {min_z * n_groups} latent units (N_z^min={min_z} "
                f"each), got N_z={n_z}; raise the latent size or lower the number of groups")
        if n_x < n_z + n_groups:
            raise PartitionError(
                f"N_x > N_z in every group needs at least N_z + N_g = {n_z + n_groups} muscles, "
                f"the model has {n_x}; lower the latent size N_z")


class _Draws:
    """The random stream of Algorithm 1: blocks of (vertex, uniform, random group) draws."""

    def __init__(self, rng: np.random.Generator, n_vertices: int, n_groups: int, block: int):
        self.rng, self.V, self.G, self.block = rng, n_vertices, n_groups, max(1, int(block))

    def next_block(self) -> tuple[list, list, list]:
        v = self.rng.integers(0, self.V, self.block).tolist()
        u = self.rng.random(self.block).tolist()
        g = self.rng.integers(0, self.G, self.block).tolist()
        return v, u, g


def _initial_labels(rng: np.random.Generator, n_x: int, n_z: int, G: int, min_x: int) -> np.ndarray:
    z_count = np.full(G, n_z // G)
    z_count[rng.permutation(G)[: n_z % G]] += 1
    x_count = np.full(G, int(min_x))
    if n_z:
        x_count = np.maximum(x_count, z_count + 1)
    extra = n_x - int(x_count.sum())
    if extra > 0:
        x_count += np.bincount(rng.integers(0, G, extra), minlength=G)
    labels = np.empty(n_x + n_z, dtype=np.int64)
    labels[rng.permutation(n_x)] = np.repeat(np.arange(G), x_count)
    if n_z:
        labels[n_x + rng.permutation(n_z)] = np.repeat(np.arange(G), z_count)
    return labels


def _max_attempts(n_iter: int) -> int:
    return 50 * n_iter + 10_000


def paper_partition(graph: RelationalGraph, n_groups: int, n_iter: int = 30000, alpha: float = 10.0,
                    min_x: int = 2, min_z: int = 1, random_state=None) -> np.ndarray:
    """Algorithm 1; returns labels for all ``V`` vertices (muscles first)."""
    rng = np.random.default_rng(random_state)
    n_x, n_z, G = graph.n_x, graph.n_z, int(n_groups)
    V = n_x + n_z
    check_feasible(n_x, n_z, G, min_x, min_z)
    labels = _initial_labels(rng, n_x, n_z, G, min_x)
    draws = _Draws(rng, V, G, n_iter)
    # rows[v] = [functional weights of v; α · spatial weights of v]
    rows = np.zeros((V, 2, V))
    if graph.func is not None:
        rows[:, 0, :] = graph.func
    if graph.spac is not None:
        rows[:, 1, :] = alpha * graph.spac
    use_func = graph.func is not None
    onehot = np.zeros((V, G))
    onehot[np.arange(V), labels] = 1.0
    lab = labels.tolist()
    nx = np.bincount(labels[:n_x], minlength=G).astype(float)
    nz = np.bincount(labels[n_x:], minlength=G).astype(float)
    nx_l, nz_l = nx.astype(int).tolist(), nz.astype(int).tolist()
    bipartite = graph.func_kind == "bipartite"
    one = np.ones(G)
    it = attempts = 0
    limit = _max_attempts(n_iter)
    vs, us, gs = draws.next_block()
    k = 0
    N = float(n_iter)
    while it < n_iter:
        if k == len(vs):
            vs, us, gs = draws.next_block()
            k = 0
        v, u, g_rand = vs[k], us[k], gs[k]
        k += 1
        attempts += 1
        if attempts > limit:
            logger.warning("Algorithm 1 stopped after %d attempts (%d moves): every vertex is "
                           "pinned by the size constraints", attempts, it)
            break
        cur = lab[v]
        if v < n_x:
            if nx_l[cur] <= min_x or nx_l[cur] <= nz_l[cur] + 1:
                continue
        elif nz_l[cur] <= min_z:
            continue
        if u < it / N:
            r = rows[v] @ onehot
            if use_func:
                if bipartite:
                    cnt = nz if v < n_x else nx
                else:
                    cnt = nx - onehot[v]
                score = r[0] / np.maximum(cnt, one) + r[1]
            else:
                score = r[1]
            new = int(score.argmax())
        else:
            new = g_rand
        if new != cur:
            lab[v] = new
            onehot[v, cur] = 0.0
            onehot[v, new] = 1.0
            if v < n_x:
                nx_l[cur] -= 1
                nx_l[new] += 1
                nx[cur] -= 1.0
                nx[new] += 1.0
            else:
                nz_l[cur] -= 1
                nz_l[new] += 1
                nz[cur] -= 1.0
                nz[new] += 1.0
        it += 1
    return np.asarray(lab, dtype=np.int64)


def evaluate_objective(graph: RelationalGraph, labels: np.ndarray, alpha: float = 10.0) -> float:
    """Mean over vertices of CalcEval(v, own group): Algorithm 1's objective (higher is better)."""
    labels = np.asarray(labels)
    V = graph.n_vertices
    G = int(labels.max()) + 1
    onehot = np.zeros((V, G))
    onehot[np.arange(V), labels] = 1.0
    total = np.zeros(V)
    own = onehot.astype(bool)
    if graph.func is not None:
        sums = (graph.func @ onehot)[own]
        if graph.func_kind == "bipartite":
            nx = onehot[: graph.n_x].sum(axis=0)
            nz = onehot[graph.n_x:].sum(axis=0)
            cnt = np.where(np.arange(V) < graph.n_x, nz[labels], nx[labels])
        else:
            cnt = onehot[: graph.n_x].sum(axis=0)[labels] - (np.arange(V) < graph.n_x)
        total += sums / np.maximum(cnt, 1)
    if graph.spac is not None:
        total += alpha * (graph.spac @ onehot)[own]
    return float(total.mean())


def labels_to_groups(labels: np.ndarray, n_groups: int | None = None) -> list[list[int]]:
    """Muscle indices per group, empty groups dropped, ordered by their first muscle."""
    labels = np.asarray(labels)
    groups: dict[int, list[int]] = {}
    for i, g in enumerate(labels.tolist()):
        groups.setdefault(g, []).append(i)
    return [groups[g] for g in groups]


# ----------------------------------------------------------------------------- baselines

def _stoer_wagner(A: np.ndarray, n_groups: int, random_state=None) -> np.ndarray:
    import networkx as nx

    labels = np.zeros(len(A), dtype=np.int64)
    groups = [list(range(len(A)))]
    while len(groups) < n_groups:
        groups.sort(key=len, reverse=True)
        big = groups.pop(0)
        if len(big) < 2:
            groups.append(big)
            break
        graph = nx.Graph()
        graph.add_nodes_from(big)
        for a_i, i in enumerate(big):
            for j in big[a_i + 1:]:
                graph.add_edge(i, j, weight=float(A[i, j]) + 1e-12)
        _, (left, right) = nx.stoer_wagner(graph)
        groups += [sorted(left), sorted(right)]
    for g, members in enumerate(groups):
        labels[members] = g
    return labels


def _kruskal(A: np.ndarray, n_groups: int, random_state=None) -> np.ndarray:
    from scipy.sparse.csgraph import connected_components, minimum_spanning_tree

    # maximum spanning tree of the affinity == minimum spanning tree of (max + ε - A)
    cost = float(A.max()) + 1e-9 - A
    np.fill_diagonal(cost, 0.0)
    tree = minimum_spanning_tree(cost).toarray()
    edges = np.argwhere(tree > 0)
    weights = tree[tree > 0]
    keep = np.ones(len(weights), dtype=bool)
    keep[np.argsort(-weights, kind="stable")[: n_groups - 1]] = False  # weakest links
    pruned = np.zeros_like(tree)
    for (i, j), w, k in zip(edges, weights, keep):
        if k:
            pruned[i, j] = w
    _, labels = connected_components(pruned, directed=False)
    return labels.astype(np.int64)


def _cluster_qr(vectors: np.ndarray) -> np.ndarray:
    """Labels from a spectral embedding by column-pivoted QR (Damle, Minden & Ying 2019; the
    ``cluster_qr`` of scikit-learn's spectral clustering): deterministic, no restarts needed."""
    from scipy.linalg import qr, svd

    k = vectors.shape[1]
    _, _, piv = qr(vectors.T, pivoting=True)
    ut, _, v = svd(vectors[piv[:k], :].T)
    return np.abs(vectors @ (ut @ v.conj())).argmax(axis=1)


def spectral_embedding(A: np.ndarray, n_components: int, random_state=None, eps: float = 1e-9,
                       overwrite_a: bool = False) -> np.ndarray:
    """The spectral embedding (``M × n_components``) of a dense affinity, as
    :class:`sklearn.cluster.SpectralClustering` computes it for ``affinity="precomputed"`` on
    ``A + eps`` (ARPACK shift-invert on the normalized Laplacian, ``v0`` from ``random_state``,
    rows divided by √degree, deterministic signs) — with one ``M × M`` work matrix: ``eps`` is
    added in it, not in a copy of ``A``, and the Laplacian is LU-factorised in place (scikit-learn
    holds ``A + eps``, its Laplacian, ``L + 1e-5 I`` and its LU: 4 copies, 3.2 GB at 10,000 muscles).
    The work matrix is in Fortran order, LAPACK's: a C-ordered one is copied by ``lu_factor``
    (another 800 MB at 10,000 muscles), whatever its ``overwrite_a`` says. With ``overwrite_a``
    and an exactly symmetric, C-ordered float64 ``A`` the work matrix is ``A`` itself (its
    transpose, Fortran-ordered, holds the same numbers): no ``M × M`` copy, and ``A`` is
    destroyed. The embedding is the same either way (tested).
    """
    from scipy.linalg import lu_factor, lu_solve
    from scipy.sparse.linalg import LinearOperator, eigsh
    from sklearn.utils import check_random_state

    A = np.asarray(A, dtype=np.float64)
    m = len(A)
    # the degrees of A + eps (zero diagonal) summed row after row, as the column sums of a
    # C-ordered array are (scipy.sparse.csgraph.laplacian(normed=True), dense): those of the
    # Fortran-ordered work matrix would be summed pairwise and round otherwise
    w = np.zeros(m)
    row = np.empty(m)
    for i in range(m):
        np.add(A[i], eps, out=row)
        row[i] = 0.0
        w += row
    if overwrite_a and A.flags.c_contiguous and A.flags.writeable and _exactly_symmetric(A):
        L = A.T
    else:
        L = np.array(A, dtype=np.float64, order="F", copy=True)
    L += eps
    np.fill_diagonal(L, 0.0)
    isolated = w == 0
    w = np.where(isolated, 1.0, np.sqrt(w))
    L /= w
    L /= w[:, None]
    L *= -1
    L.flat[:: m + 1] = 1.0  # scikit-learn's _set_diag(1)
    v0 = check_random_state(random_state).uniform(-1, 1, m)
    if int(n_components) >= m:  # ARPACK needs k < M; scipy's eigsh then takes every eigenpair
        from scipy.linalg import eigh

        _, vectors = eigh(L)
    else:
        sigma = -1e-5  # scikit-learn's shift: the smallest eigenvalues of L
        L.flat[:: m + 1] -= sigma
        lu = lu_factor(L, overwrite_a=True, check_finite=False)
        del L
        op_inv = LinearOperator((m, m), matvec=lambda x: lu_solve(lu, x, check_finite=False), dtype=np.float64)
        shape_only = LinearOperator((m, m), matvec=lambda x: np.full_like(x, np.nan), dtype=np.float64)
        _, vectors = eigsh(shape_only, k=int(n_components), sigma=sigma, which="LM", tol=0, v0=v0, OPinv=op_inv)
    emb = vectors.T[: int(n_components)] / w
    rows = np.arange(len(emb))
    emb *= np.sign(emb[rows, np.abs(emb).argmax(axis=1)])[:, None]
    return emb.T


def spectral_labels(A: np.ndarray, n_groups: int, random_state=None, overwrite_a: bool = False) -> np.ndarray:
    """The labels of :func:`_spectral`; with ``overwrite_a`` the embedding may factorise ``A`` in
    place (:func:`spectral_embedding`), so ``A`` must be rebuilt before it is read again."""
    if n_groups < 1 or n_groups > len(A):
        raise PartitionError(f"cannot split {len(A)} muscles into {n_groups} groups")
    return _cluster_qr(spectral_embedding(A, n_groups, random_state, overwrite_a=overwrite_a)).astype(np.int64)


def _spectral(A: np.ndarray, n_groups: int, random_state=None) -> np.ndarray:
    """Spectral clustering of the affinity: :func:`spectral_embedding` with ``n_groups``
    components, labels by :func:`_cluster_qr` — the labels of scikit-learn's
    ``SpectralClustering(affinity="precomputed", assign_labels="cluster_qr")`` on ``A + 1e-9``.
    ``random_state`` seeds only ARPACK's start vector; the estimator runs it once (see
    :data:`RANDOMIZED_BASELINES`)."""
    return _cluster_qr(spectral_embedding(A, n_groups, random_state)).astype(np.int64)


def _agglomerative(A: np.ndarray, n_groups: int, random_state=None) -> np.ndarray:
    from sklearn.cluster import AgglomerativeClustering

    D = 1.0 - A / max(float(A.max()), 1e-12)
    np.fill_diagonal(D, 0.0)
    model = AgglomerativeClustering(n_clusters=n_groups, metric="precomputed", linkage="average")
    return model.fit_predict(D).astype(np.int64)


def _kmedoids(A: np.ndarray, n_groups: int, random_state=None, max_iter: int = 100) -> np.ndarray:
    """K-medoids on the dissimilarity ``1 - A / max(A)``: FasterPAM (``kmedoids`` package) from
    random medoids; the estimator's restarts vary the start."""
    import kmedoids

    D = 1.0 - A / max(float(A.max()), 1e-12)
    np.fill_diagonal(D, 0.0)
    seed = int(np.random.default_rng(random_state).integers(0, 2**31 - 1))
    result = kmedoids.fasterpam(D, int(n_groups), max_iter=max_iter, init="random", random_state=seed, n_cpu=1)
    return np.asarray(result.labels, dtype=np.int64)


BASELINES = {
    "stoer_wagner": _stoer_wagner,
    "kruskal": _kruskal,
    "spectral": _spectral,
    "agglomerative": _agglomerative,
    "kmedoids": _kmedoids,
}


#: Baselines whose result depends on their random state (restarts help them). Spectral
#: clustering is not restarted: its labels come from cluster_qr (deterministic) of the
#: embedding, and its random state only seeds ARPACK's start vector. On small bodies the
#: restarts gave the same labels; on a 10,000-muscle synthetic body each recomputed the dense
#: M × M factorisation (1,408 s for 10) and the lowest normalized cut among them scored PC
#: 0.747, one run 0.982.
RANDOMIZED_BASELINES = ("kmedoids",)


def normalized_cut(affinity: np.ndarray, labels: np.ndarray) -> float:
    """Shi–Malik normalized cut ``Σ_g cut(g, rest) / vol(g)`` (lower is better).

    Spectral clustering solves a relaxation of it, so among restarts of a randomized
    partitioner the labels with the lowest normalized cut are kept.
    """
    A = np.asarray(affinity, dtype=float)
    labels = np.asarray(labels)
    degree = A.sum(axis=1)
    total = 0.0
    for g in np.unique(labels):
        inside = labels == g
        total += float(A[np.ix_(inside, ~inside)].sum()) / max(float(degree[inside].sum()), 1e-12)
    return total


def refine_normalized_cut(affinity: np.ndarray, labels: np.ndarray, min_size: int = 2,
                          max_moves: int | None = None) -> tuple[np.ndarray, int]:
    """Lower the normalized cut of a partition by moving one muscle at a time; labels and moves.

    Spectral clustering minimises a continuous relaxation of the normalized cut, and rounding
    its embedding to labels can leave a muscle on the wrong side of a boundary (a muscle whose
    strongest links are all in another group). Each step here makes the single move — one
    muscle to another group — that lowers :func:`normalized_cut` the most, until no move lowers
    it, a group would drop below ``min_size`` members (groups already smaller are never
    emptied) or ``max_moves`` (default: the number of muscles) is reached. With
    ``ncut = Σ_g (1 − assoc_g / vol_g)``, the change of every candidate move comes from the
    ``M × G`` sums of each muscle's affinity to each group, so a step costs ``O(M·G)``.
    """
    A = np.asarray(affinity, dtype=float)
    labels = np.asarray(labels, dtype=np.int64).copy()
    m, G = len(labels), int(labels.max()) + 1
    if G < 2:
        return labels, 0
    onehot = np.zeros((m, G))
    onehot[np.arange(m), labels] = 1.0
    to_group = A @ onehot  # S[i, g] = Σ_{j ∈ g} A_ij
    degree = A.sum(axis=1)
    self_link = np.diag(A).copy()
    vol = onehot.T @ degree
    assoc = (onehot * to_group).sum(axis=0)
    sizes = onehot.sum(axis=0).astype(np.int64)
    rows = np.arange(m)
    moves, limit = 0, m if max_moves is None else int(max_moves)
    while moves < limit:
        a = labels
        ratio = assoc / np.maximum(vol, 1e-12)
        # leaving a: its association loses the muscle's links to the group (twice) but its self link
        assoc_a = assoc[a] - 2 * to_group[rows, a] + self_link
        vol_a = vol[a] - degree
        gain_a = assoc_a / np.maximum(vol_a, 1e-12) - ratio[a]
        # joining b
        assoc_b = assoc[None, :] + 2 * to_group + self_link[:, None]
        vol_b = vol[None, :] + degree[:, None]
        gain_b = assoc_b / np.maximum(vol_b, 1e-12) - ratio[None, :]
        change = -(gain_a[:, None] + gain_b)  # the normalized cut's change, muscle × target group
        change[rows, a] = np.inf
        change[sizes[a] <= min_size] = np.inf
        i, b = np.unravel_index(int(np.argmin(change)), change.shape)
        if not change[i, b] < -1e-12:
            break
        src = labels[i]
        to_group[:, src] -= A[:, i]
        to_group[:, b] += A[:, i]
        assoc[src], vol[src] = assoc_a[i], vol_a[i]
        assoc[b], vol[b] = assoc_b[i, b], vol_b[i, b]
        sizes[src] -= 1
        sizes[b] += 1
        labels[i] = b
        moves += 1
    return labels, moves


def baseline_partition(method: str, affinity: np.ndarray, n_groups: int, random_state=None) -> np.ndarray:
    """Labels (``M``) from a library baseline on a muscle affinity (:func:`muscle_affinity`)."""
    if method not in BASELINES:
        raise ValueError(f"unknown partition method {method!r}; choose paper or one of {', '.join(BASELINES)}")
    A = np.asarray(affinity, dtype=float)
    if n_groups < 1 or n_groups > len(A):
        raise PartitionError(f"cannot split {len(A)} muscles into {n_groups} groups")
    return BASELINES[method](A, int(n_groups), random_state)
