"""Algorithm 1 (vectorised vs plain loop), constraints, planted groups, baselines, estimator."""
from __future__ import annotations

import numpy as np
import pytest

from grouping.discovery.affinity import muscle_affinity
from grouping.discovery.estimator import MuscleGrouper
from grouping.discovery.partition import (
    BASELINES,
    PartitionError,
    baseline_partition,
    build_graph,
    check_feasible,
    evaluate_objective,
    paper_partition,
)
from script_loader import load_script

# the per-vertex loop of the pseudo-code lives with its benchmark, scripts/bench/bench_partition.py
# (the library keeps the fast one)


@pytest.fixture(scope="module")
def paper_partition_reference():
    return load_script("bench/bench_partition.py").paper_partition_reference


def planted(n_groups=4, per_group=5, latents_per_group=2, seed=0, noise=0.1):
    """Block-structured W (latents ↔ their group's muscles) and block distances."""
    rng = np.random.default_rng(seed)
    m, nz = n_groups * per_group, n_groups * latents_per_group
    truth = np.repeat(np.arange(n_groups), per_group)
    ztruth = np.repeat(np.arange(n_groups), latents_per_group)
    W = noise * rng.normal(size=(nz, m))
    W[ztruth[:, None] == truth[None, :]] += rng.choice([-1, 1], size=(nz, m))[ztruth[:, None] == truth[None, :]]
    centres = rng.normal(size=(n_groups, 3)) * 2
    pos = centres[truth] + 0.1 * rng.normal(size=(m, 3))
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    return W, d, truth


def _same_partition(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return np.array_equal(a[:, None] == a[None, :], b[:, None] == b[None, :])


def test_affinity_stage_names_stay_importable_from_partition():
    import grouping
    from grouping.discovery import affinity, partition

    # the names that lived in partition before the affinity stage had its own module
    moved = ("COMBINES", "SPATIAL_FLOOR", "SPATIAL_SCALE", "functional_affinity", "muscle_affinity", "spatial_kernel")
    assert set(moved) <= set(affinity.__all__)
    for name in moved:
        assert getattr(partition, name) is getattr(affinity, name), name
    assert grouping.muscle_affinity is affinity.muscle_affinity
    assert not hasattr(partition, "paper_partition_reference")  # the loop lives with its benchmark


@pytest.mark.parametrize("connections", ["both", "func", "spac"])
def test_vectorised_equals_reference(connections, paper_partition_reference):
    W, d, _ = planted(seed=1, noise=0.5)
    S = -np.abs(W).mean() / d.mean() * d
    graph = build_graph(W, S, connections)
    for seed in range(3):
        fast = paper_partition(graph, 4, n_iter=2000, random_state=seed)
        slow = paper_partition_reference(graph, 4, n_iter=2000, random_state=seed)
        np.testing.assert_array_equal(fast, slow)


def test_vectorised_equals_reference_muscle_affinity(paper_partition_reference):
    W, d, _ = planted(seed=2, noise=0.5)
    A = muscle_affinity(W, None, "func")
    graph = build_graph(A, -d / d.mean(), "both")
    assert graph.func_kind == "muscle" and graph.n_z == 0
    np.testing.assert_array_equal(paper_partition(graph, 4, n_iter=2000, random_state=0),
                                  paper_partition_reference(graph, 4, n_iter=2000, random_state=0))


def test_constraints_hold_and_seed_repeats():
    W, d, _ = planted(n_groups=5, per_group=4, latents_per_group=2, noise=1.0, seed=3)
    graph = build_graph(W, -d / d.mean(), "both")
    labels = paper_partition(graph, 5, n_iter=5000, random_state=9)
    np.testing.assert_array_equal(labels, paper_partition(graph, 5, n_iter=5000, random_state=9))
    nx = np.bincount(labels[:20], minlength=5)
    nz = np.bincount(labels[20:], minlength=5)
    assert nx.min() >= 2 and nz.min() >= 1


@pytest.mark.parametrize("connections", ["both", "func", "spac"])
def test_planted_groups_are_recovered(connections):
    W, d, truth = planted(seed=4)
    S = -np.abs(W).mean() / d.mean() * d * 0.2
    graph = build_graph(W, S, connections)
    best = max((paper_partition(graph, 4, n_iter=6000, random_state=s) for s in range(3)),
               key=lambda lab: evaluate_objective(graph, lab))
    assert _same_partition(best[:20], truth)


def test_use_abs_option():
    W, d, _ = planted()
    assert np.all(build_graph(W, None, "func").func >= 0)
    assert build_graph(W, None, "func", use_abs=False).func.min() < 0


def test_infeasible_requests_are_explained():
    with pytest.raises(PartitionError, match="at least 28 muscles"):
        check_feasible(20, 0, 14)
    with pytest.raises(PartitionError, match="latent units"):
        check_feasible(40, 10, 14)
    with pytest.raises(PartitionError, match="lower the latent size"):
        check_feasible(40, 30, 14)
    W, d, _ = planted()
    with pytest.raises(PartitionError):
        paper_partition(build_graph(W, None, "func"), 11)
    with pytest.raises(ValueError, match="needs spatial weights"):
        build_graph(W, None, "both")


@pytest.mark.parametrize("method", sorted(BASELINES))
def test_baselines_return_labels(method):
    W, d, truth = planted(seed=5)
    A = muscle_affinity(W, d, "both")
    labels = baseline_partition(method, A, 4, random_state=0)
    assert labels.shape == (20,)
    assert len(np.unique(labels)) == 4
    if method in ("spectral", "agglomerative", "kmedoids"):  # balanced planted blocks: easy
        assert _same_partition(labels, truth)


def test_unknown_method():
    with pytest.raises(ValueError, match="unknown partition method"):
        baseline_partition("magic", np.eye(3), 2)


def test_estimator_on_planted_data():
    rng = np.random.default_rng(0)
    z = rng.uniform(-1, 1, size=(2000, 4))
    truth = np.repeat(np.arange(4), 5)
    X = np.stack([np.sin(z[:, g] * (1 + k / 5)) + 0.3 * k * z[:, g] for g, k in zip(truth, range(20))], axis=1)
    X += 0.01 * rng.normal(size=X.shape)
    pos = np.repeat(rng.normal(size=(4, 3)) * 2, 5, axis=0) + 0.1 * rng.normal(size=(20, 3))
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    names = [f"m{i}" for i in range(20)]
    est = MuscleGrouper(n_groups=4, functional="correlation", method="paper", n_iter=4000, n_restarts=3,
                        beta_scale=0.2, distance_noise_std=0.0, random_state=0)
    est.set_params(muscle_names=names).fit(X, distances=d)
    assert _same_partition(est.labels_, truth)
    assert sorted(m for g in est.groups_.values() for m in g) == sorted(names)
    assert est.spatial_weights_.shape == (20, 20) and est.functional_weights_.shape == (20, 20)
    again = MuscleGrouper(**est.get_params()).fit(X, distances=d)
    np.testing.assert_array_equal(again.labels_, est.labels_)
    ae = MuscleGrouper(n_groups=4, n_latent=4, epochs=3, hidden=16, n_iter=2000, connections="func",
                       functional="autoencoder", method="paper",
                       muscle_names=names, random_state=0).fit(X)
    assert ae.functional_weights_.shape == (4, 20) and ae.latent_labels_.shape == (4,)
    base = MuscleGrouper(n_groups=4, functional="correlation", method="spectral", random_state=0).fit(X, distances=d)
    assert base.labels_.shape == (20,) and base.groups_["group0"][0] == 0  # column indices without names
    cons = MuscleGrouper(n_groups=4, functional="correlation", method="paper", n_iter=3000, n_restarts=3,
                         restart_select="consensus", random_state=0).fit(X, distances=d)
    assert len(np.unique(cons.labels_)) == 4


def test_estimator_checks():
    X = np.random.default_rng(0).normal(size=(50, 6))
    with pytest.raises(ValueError, match="needs the muscle distance matrix"):
        MuscleGrouper(n_groups=2, functional="correlation").fit(X)
    with pytest.raises(PartitionError):
        MuscleGrouper(n_groups=4, functional="correlation", connections="func").fit(X)
    with pytest.raises(ValueError, match="connections"):
        MuscleGrouper(n_groups=2, connections="all").fit(X)


def test_default_estimator_recovers_planted_groups_with_uncorrelated_axes():
    # Each group has two independent axes (like a 2-DOF joint): muscles of one axis are
    # uncorrelated with those of the other, so function alone splits the group; the spatial
    # floor of the default (additive) affinity must join them, and the far group must stay apart.
    rng = np.random.default_rng(1)
    z = rng.uniform(-1, 1, size=(3000, 6))
    axis = np.repeat(np.arange(6), 3)  # 18 muscles, 3 per axis, 2 axes per group
    truth = axis // 2
    X = np.stack([np.sin(z[:, a] * (1 + k / 7)) for k, a in enumerate(axis)], axis=1)
    X += 0.01 * rng.normal(size=X.shape)
    pos = np.repeat(np.array([[0.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0]]), 6, axis=0) + 0.1 * rng.normal(size=(18, 3))
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    est = MuscleGrouper(n_groups=3, distance_noise_std=0.0, random_state=0).fit(X, distances=d)
    assert est.method == "spectral" and est.combine == "auto"
    assert _same_partition(est.labels_, truth)
    gated = MuscleGrouper(n_groups=3, combine="gated", distance_noise_std=0.0, random_state=0).fit(X, distances=d)
    assert _same_partition(gated.labels_, truth)
    func_only = MuscleGrouper(n_groups=3, connections="func", random_state=0).fit(X, distances=d)
    assert not _same_partition(func_only.labels_, truth)  # function alone cannot tell


def test_normalized_cut_prefers_the_planted_cut():
    from grouping.discovery.partition import normalized_cut

    A = np.full((6, 6), 0.05)
    A[:3, :3] = A[3:, 3:] = 1.0
    np.fill_diagonal(A, 0)
    good, bad = np.array([0, 0, 0, 1, 1, 1]), np.array([0, 0, 1, 1, 1, 1])
    assert normalized_cut(A, good) < normalized_cut(A, bad)


def test_gated_affinity_damps_far_functional_links():
    F = np.array([[0, 1.0, 1.0], [1.0, 0, 0], [1.0, 0, 0]])
    d = np.array([[0, 0.1, 5.0], [0.1, 0, 5.0], [5.0, 5.0, 0]])
    A = muscle_affinity(F, d, "both", combine="gated", spatial_floor=0.2)
    M = muscle_affinity(F, d, "both", combine="mean")
    # same function, far apart: gating damps the far link more than the mean does
    assert A[0, 1] / A[0, 2] > 2 and A[0, 1] / A[0, 2] > 1.2 * M[0, 1] / M[0, 2]
    assert 0 < A[1, 2] < A[0, 2]  # space alone still joins (the floor), less than function


def test_additive_affinity_keeps_far_functional_links():
    # posture babbling: a correlation comes from a shared joint however far apart the paths are
    F = np.array([[0, 1.0, 1.0], [1.0, 0, 0], [1.0, 0, 0]])
    d = np.array([[0, 0.1, 5.0], [0.1, 0, 5.0], [5.0, 5.0, 0]])
    A = muscle_affinity(F, d, "both", combine="additive", spatial_floor=0.2)
    G = muscle_affinity(F, d, "both", combine="gated", spatial_floor=0.2)
    assert A[0, 2] >= 1.0 > G[0, 2]  # the far link keeps its function; gating damps it
    assert A[0, 1] == pytest.approx(1.2, rel=0.01) and A[0, 1] > A[0, 2]  # the near one gains the floor
    assert 0 < A[1, 2] < 0.2  # uncorrelated and far: a part of the floor only


# ----------------------------------------------------------------------------- scale (issue 8 item 7)

@pytest.mark.parametrize("seed", [0, 3])
def test_spectral_equals_scikit_learn_spectral_clustering(seed):
    """One embedding, LU in place: the labels of SpectralClustering(cluster_qr) on A + 1e-9."""
    import warnings

    from sklearn.cluster import SpectralClustering

    W, d, _ = planted(n_groups=5, per_group=8, seed=seed, noise=0.8)
    A = muscle_affinity(W, d)
    before = A.copy()
    for rs, k in ((0, 5), (7, 3), (1, 40)):  # k = M: scipy's dense eigh fallback
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            ref = SpectralClustering(n_clusters=k, affinity="precomputed", random_state=rs,
                                     assign_labels="cluster_qr").fit_predict(A + 1e-9)
        np.testing.assert_array_equal(baseline_partition("spectral", A, k, rs), ref)
    np.testing.assert_array_equal(A, before)  # the affinity is not changed


def test_spectral_is_fitted_once():
    W, d, truth = planted(n_groups=3, per_group=6, seed=4, noise=0.3)
    X = np.random.default_rng(0).normal(size=(50, len(truth)))
    est = MuscleGrouper(n_groups=3, connections="both", method="spectral", n_restarts=10,
                        distance_noise_std=0.0, overlap="none", random_state=0)
    est.fit(X, distances=d, functional_weights=muscle_affinity(W, None, "func"))
    assert len(est.restart_scores_) == 1


def test_muscle_affinity_in_place_equals_the_formula():
    from grouping.discovery.affinity import functional_affinity, spatial_kernel

    rng = np.random.default_rng(5)
    for m in (2, 7, 1500):  # 1500 > one symmetrisation block
        F = np.abs(rng.normal(size=(m, m)))
        np.fill_diagonal(F, 0.0)
        c = rng.normal(size=(m, 3))
        d = np.linalg.norm(c[:, None] - c[None], axis=-1)
        Fc, dc = F.copy(), d.copy()
        f = F / F.max()
        sigma = np.median(d[~np.eye(m, dtype=bool)])
        K = np.exp(-((d / sigma) ** 2))
        for combine, expect in (("additive", f + 0.2 * K), ("gated", (f + 0.2) * K),
                                ("mean", 0.5 * (f + (1 - d / d.max())))):
            expect = (expect + expect.T) / 2
            np.fill_diagonal(expect, 0.0)
            np.testing.assert_array_equal(muscle_affinity(F, d, "both", combine), np.clip(expect, 0, None))
        np.testing.assert_array_equal(spatial_kernel(d), K)
        np.testing.assert_array_equal(functional_affinity(F), f)
        np.testing.assert_array_equal(F, Fc)
        np.testing.assert_array_equal(d, dc)


@pytest.mark.parametrize("m", [1, 2, 5, 600])
def test_distance_noise_is_one_draw_of_the_upper_triangle(m):
    """Row-by-row noise = the old one-shot draw over np.triu_indices (same seeded results)."""
    from grouping.discovery.spatial import add_distance_noise, muscle_distances  # noqa: F401

    rng = np.random.default_rng(m)
    c = rng.normal(size=(m, 3))
    d = np.linalg.norm(c[:, None] - c[None], axis=-1)
    noise = np.zeros_like(d)
    iu = np.triu_indices(m, 1)
    noise[iu] = np.random.default_rng(11).normal(0.0, 0.3, size=len(iu[0]))
    expect = np.clip(d + noise + noise.T, 0.0, None)
    np.fill_diagonal(expect, 0.0)
    out = add_distance_noise(d, 0.3, 11)
    np.testing.assert_array_equal(out, expect)
    np.testing.assert_array_equal(out, out.T)
    np.testing.assert_array_equal(add_distance_noise(d, 0.0, 11), d)


def test_correlation_float32_path_matches_float64(monkeypatch):
    from grouping.discovery import functional
    from grouping.discovery.validate import BabblingError

    rng = np.random.default_rng(2)
    X = rng.normal(size=(400, 30)) @ rng.normal(size=(30, 30))
    names = [f"m{i}" for i in range(30)]
    exact = functional.correlation_affinity(X, names)
    monkeypatch.setattr(functional, "FLOAT32_MIN_MUSCLES", 5)
    fast = functional.correlation_affinity(X.astype(np.float32), names)
    assert fast.dtype == np.float32 and fast.shape == (30, 30)
    np.testing.assert_allclose(fast, exact, atol=2e-5)
    X[:, 17] = 1.5
    with pytest.raises(BabblingError, match="'m17' has constant length"):
        functional.correlation_affinity(X, names)


def _best_single_move(A, labels, min_size):
    """Brute force: the normalized cut after the best single move (or the cut as it is)."""
    from grouping.discovery.partition import normalized_cut

    best = normalized_cut(A, labels)
    for i in range(len(labels)):
        if (labels == labels[i]).sum() <= min_size:
            continue
        for g in range(labels.max() + 1):
            if g != labels[i]:
                moved = labels.copy()
                moved[i] = g
                best = min(best, normalized_cut(A, moved))
    return best


def test_refine_makes_the_best_single_move_and_stops_at_a_local_minimum():
    from grouping.discovery.partition import normalized_cut, refine_normalized_cut

    rng = np.random.default_rng(0)
    for _ in range(60):
        m = int(rng.integers(4, 20))
        A = rng.random((m, m))
        A = (A + A.T) / 2
        if rng.random() < 0.5:
            np.fill_diagonal(A, 0.0)
        G = int(rng.integers(2, 5))
        labels = np.concatenate([np.arange(G), rng.integers(0, G, m - G)])
        one, moves = refine_normalized_cut(A, labels, min_size=1, max_moves=1)
        assert moves <= 1 and normalized_cut(A, one) == pytest.approx(_best_single_move(A, labels, 1), abs=1e-12)
        done, _ = refine_normalized_cut(A, labels, min_size=2)
        assert normalized_cut(A, done) <= normalized_cut(A, labels) + 1e-12
        assert normalized_cut(A, done) == pytest.approx(_best_single_move(A, done, 2), abs=1e-12)  # no move left
        sizes_before = np.bincount(labels, minlength=G)
        sizes_after = np.bincount(done, minlength=G)
        assert np.all(sizes_after >= np.minimum(sizes_before, 2))  # never below min_size (or emptied)


def test_refine_moves_the_muscle_left_on_the_wrong_side():
    """Two planted blocks; muscle 0 belongs to block A but is labelled B: one move puts it back."""
    from grouping.discovery.estimator import MuscleGrouper
    from grouping.discovery.partition import refine_normalized_cut

    A = np.full((8, 8), 0.05)
    A[:4, :4] = A[4:, 4:] = 1.0
    np.fill_diagonal(A, 0.0)
    wrong = np.array([1, 0, 0, 0, 1, 1, 1, 1])
    labels, moves = refine_normalized_cut(A, wrong)
    assert moves == 1 and labels.tolist() == [0, 0, 0, 0, 1, 1, 1, 1]
    right, moves = refine_normalized_cut(A, labels)
    assert moves == 0 and right.tolist() == labels.tolist()
    # through the estimator: the same affinity given as functional weights, function only
    X = np.random.default_rng(0).normal(size=(50, 8))
    grouper = MuscleGrouper(2, connections="func", refine=True, overlap="none", random_state=0)
    grouper.fit(X, functional_weights=A)
    assert grouper.refine_moves_ == 0 and sorted(map(sorted, grouper.primary_.values())) == [[0, 1, 2, 3], [4, 5, 6, 7]]


def test_spectral_embedding_is_scikit_learns_with_lu_in_place(monkeypatch):
    """The embedding equals sklearn.manifold.spectral_embedding on A + 1e-9 (to the bit with the
    current numpy, SciPy and scikit-learn; to round-off with the version floors, which round
    otherwise), and the Laplacian reaches LAPACK in Fortran order (a C-ordered one is copied:
    800 MB at 10,000 muscles)."""
    import warnings

    import scipy.linalg
    from sklearn.manifold import spectral_embedding as sklearn_embedding

    from grouping.discovery.partition import spectral_embedding

    lu_inputs = []
    lu_factor = scipy.linalg.lu_factor

    def recording_lu_factor(a, **kwargs):
        lu_inputs.append(a)
        lu, piv = lu_factor(a, **kwargs)
        assert np.shares_memory(lu, a)  # factorised in place
        return lu, piv

    monkeypatch.setattr(scipy.linalg, "lu_factor", recording_lu_factor)
    W, d, _ = planted(n_groups=5, per_group=8, seed=5, noise=0.8)
    A = muscle_affinity(W, d)
    for rs, k in ((0, 5), (7, 3)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            ref = sklearn_embedding(A + 1e-9, n_components=k, eigen_solver="arpack", random_state=rs,
                                    drop_first=False)
        np.testing.assert_allclose(spectral_embedding(A, k, rs), ref, rtol=0, atol=1e-10)
    assert len(lu_inputs) == 2 and all(a.flags.f_contiguous for a in lu_inputs)


@pytest.mark.parametrize("m", [3, 7, 600])
def test_affinity_built_in_the_distances_memory_equals_the_allocating_path(m):
    """``overwrite_distances``: the same affinity to the bit, in the distances' own memory; and
    the median of an exactly symmetric matrix from its upper triangle equals the full one's."""
    from grouping.discovery.affinity import _off_diagonal_median
    from grouping.discovery.spatial import add_distance_noise

    rng = np.random.default_rng(m)
    c = rng.normal(size=(m, 3))
    d = add_distance_noise(np.linalg.norm(c[:, None] - c[None], axis=-1), 0.1, 3)
    F = np.abs(np.corrcoef(rng.normal(size=(50, m)), rowvar=False)).astype(np.float32)
    np.fill_diagonal(F, 0.0)
    off = d[~np.eye(m, dtype=bool)]
    assert _off_diagonal_median(d) == np.median(off)
    skew = d.copy()
    skew[0, 1] += 0.5  # not symmetric: the full copy
    assert _off_diagonal_median(skew) == np.median(skew[~np.eye(m, dtype=bool)])
    for combine in ("additive", "gated"):
        expect = muscle_affinity(F, d, "both", combine)
        work = d.copy()
        got = muscle_affinity(F, work, "both", combine, overwrite_distances=True)
        assert got is work
        np.testing.assert_array_equal(got, expect)


def test_spectral_embedding_in_place_equals_the_copy_and_spares_asymmetric_input():
    from grouping.discovery.partition import spectral_embedding, spectral_labels

    W, d, _ = planted(n_groups=5, per_group=8, seed=2, noise=0.8)
    A = muscle_affinity(W, d)
    expect = spectral_embedding(A, 5, 0)
    work = A.copy()
    np.testing.assert_array_equal(spectral_embedding(work, 5, 0, overwrite_a=True), expect)
    assert not np.array_equal(work, A)  # factorised in place
    np.testing.assert_array_equal(spectral_labels(A.copy(), 5, 0, overwrite_a=True), baseline_partition("spectral", A, 5, 0))
    skew = A.copy()
    skew[0, 1] += 1e-3
    kept = skew.copy()
    spectral_embedding(skew, 5, 0, overwrite_a=True)
    np.testing.assert_array_equal(skew, kept)  # not exactly symmetric: worked on a copy


def test_estimator_with_spectral_in_place_gives_the_same_fit(monkeypatch):
    """Above INPLACE_SPECTRAL_MIN_MUSCLES the affinity is factorised in place and built again:
    the same labels, affinity and scores as the copying path."""
    import grouping.discovery.estimator as estimator_module

    W, d, truth = planted(n_groups=3, per_group=6, seed=4, noise=0.3)
    X = np.random.default_rng(0).normal(size=(300, len(truth)))
    fits = []
    for threshold in (10**9, 0):
        monkeypatch.setattr(estimator_module, "INPLACE_SPECTRAL_MIN_MUSCLES", threshold)
        fits.append(MuscleGrouper(n_groups=3, overlap="none", random_state=0).fit(X, distances=d))
    a, b = fits
    np.testing.assert_array_equal(a.labels_, b.labels_)
    np.testing.assert_array_equal(a.affinity_, b.affinity_)
    assert a.score_ == b.score_ and a.restart_scores_ == b.restart_scores_
    np.testing.assert_array_equal(a.distances_, b.distances_)


def _two_axis_sources():
    """Shares of 7 muscles over 3 sources: sources 0 and 1 are the two axes of one joint (muscles
    0-1 on axis 0, 2-3 on axis 1, muscle 4 on both), source 2 another joint's (muscles 5-6)."""
    share = np.zeros((7, 3))
    share[[0, 1], 0] = share[[2, 3], 1] = share[[5, 6], 2] = 1.0
    share[4, :2] = 0.5
    pos = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0.1, 0.1, 0], [0.05, 0.05, 0], [3, 0, 0], [3.1, 0, 0]])
    return share, np.linalg.norm(pos[:, None] - pos[None], axis=-1)


def test_source_factors_link_the_axes_of_one_joint():
    from grouping.discovery.affinity import source_factors

    share, d = _two_axis_sources()
    Q, C = source_factors(share, None, spatial_floor=0.0)
    np.testing.assert_array_equal(Q, share)
    assert np.all(np.diag(C) == 0) and np.allclose(C, C.T)
    assert C[0, 1] > 0.1 and C[0, 2] == 0 and C[1, 2] == 0  # a shared muscle links the axes, nothing else
    _, Cs = source_factors(share, d, spatial_floor=0.5)
    assert Cs[0, 1] > C[0, 1] and Cs[0, 1] > 5 * Cs[0, 2]  # place adds most between axes at one place
    # a source explaining less than min_mass muscles' worth of variance is left out
    weak = np.hstack([share, np.full((7, 1), 0.01)])
    weak /= weak.sum(axis=1, keepdims=True)
    Qw, Cw = source_factors(weak, d, min_mass=0.5)
    assert Qw.shape == (7, 3) and Cw.shape == (3, 3)
    with pytest.raises(ValueError, match="distances"):
        source_factors(share, d[:5, :5])


def test_source_factors_isolated_floor_places_what_nothing_functional_links():
    """floor_rule="isolated": a pair's floor is scaled by 1 − the largest cosine of the more
    isolated of its two sources; a source sharing no muscle (the far joint's) keeps the full floor."""
    from grouping.discovery.affinity import source_factors

    share, d = _two_axis_sources()
    _, cos = source_factors(share, None, spatial_floor=0.0)
    _, every = source_factors(share, d, spatial_floor=0.5)
    _, isolated = source_factors(share, d, spatial_floor=0.5, floor_rule="isolated")
    assert 0.1 < cos[0, 1] < 1 and np.allclose(isolated, isolated.T) and np.all(np.diag(isolated) == 0)
    # the two axes share muscle 4: their place counts 1 − cos less
    assert isolated[0, 1] - cos[0, 1] == pytest.approx((1 - cos[0, 1]) * (every[0, 1] - cos[0, 1]))
    # the far joint's source shares nothing with anyone: every pair with it keeps the full floor
    assert isolated[0, 2] == pytest.approx(every[0, 2]) and isolated[1, 2] == pytest.approx(every[1, 2])
    assert isolated[0, 2] > 0
    with pytest.raises(ValueError, match="floor_rule"):
        source_factors(share, d, floor_rule="some")


def test_add_source_affinity_is_the_formula_in_blocks():
    from grouping.discovery.affinity import add_source_affinity, source_factors

    share, d = _two_axis_sources()
    Q, C = source_factors(share, d)
    base = np.random.default_rng(0).uniform(size=(7, 7))
    base = (base + base.T) / 2
    np.fill_diagonal(base, 0.0)
    expected = base + 0.75 * Q @ C @ Q.T
    np.fill_diagonal(expected, 0.0)
    for block in (1, 3, 1024):
        np.testing.assert_allclose(add_source_affinity(base.copy(), Q, C, 0.75, block=block), expected, rtol=1e-12)
    np.testing.assert_array_equal(add_source_affinity(base.copy(), Q, C, 0.0), base)
    # muscles of the two axes (0 and 2) are linked; the far joint's muscles gain nothing from them
    added = expected - base
    assert added[0, 2] > 0.2 and added[0, 5] < 0.05 * added[0, 2]


def test_estimator_adds_the_between_source_affinity_by_default():
    """source_weight="auto" is the estimator's affinity plus 1 · Q C Qᵀ of its own ICA shares;
    source_weight=0 is the affinity without it (as before the term existed)."""
    from grouping.discovery.affinity import SOURCE_WEIGHT, source_factors

    rng = np.random.default_rng(3)
    z = rng.uniform(-1, 1, size=(2000, 4))
    axis = np.repeat(np.arange(4), 3)
    X = np.stack([np.sin(z[:, a] * (1 + k / 7)) for k, a in enumerate(axis)], axis=1) + 0.01 * rng.normal(size=(2000, 12))
    pos = np.repeat(np.array([[0.0, 0, 0], [0.2, 0, 0], [2, 0, 0], [2.2, 0, 0]]), 3, axis=0) + 0.05 * rng.normal(size=(12, 3))
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    on = MuscleGrouper(n_groups=2, distance_noise_std=0.0, random_state=0).fit(X, distances=d)
    off = MuscleGrouper(n_groups=2, distance_noise_std=0.0, source_weight=0.0, random_state=0).fit(X, distances=d)
    assert on.source_weight == "auto" and SOURCE_WEIGHT == 1.0
    Q, C = source_factors(on.source_shares_, d)
    expected = off.affinity_ + SOURCE_WEIGHT * Q @ C @ Q.T
    np.fill_diagonal(expected, 0.0)
    np.testing.assert_allclose(on.affinity_, expected, rtol=1e-10, atol=1e-12)
    assert _same_partition(on.labels_, axis // 2)  # the two axes at each place make one group
    # Algorithm 1 reads no affinity, and too few samples give no usable sources: no term
    few = MuscleGrouper(n_groups=2, distance_noise_std=0.0, overlap="none", random_state=0).fit(X[:100], distances=d)
    few_off = MuscleGrouper(n_groups=2, distance_noise_std=0.0, overlap="none", source_weight=0.0,
                            random_state=0).fit(X[:100], distances=d)
    np.testing.assert_array_equal(few.affinity_, few_off.affinity_)
