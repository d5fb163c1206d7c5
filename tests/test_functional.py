"""Functional (AutoEncoder, correlation, mutual information) and spatial connections."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from grouping.discovery.babbling import babble
from grouping.discovery.validate import BabblingError
from grouping.discovery.functional import AutoEncoderConnection, correlation_affinity, mutual_info_affinity, standardize
from grouping.discovery.overlap import choose_n_groups
from grouping.discovery.spatial import (
    DistanceError,
    add_distance_noise,
    load_distances,
    muscle_distances,
    path_centers,
    spatial_beta,
    spatial_weights,
    validate_distances,
)
from musclegym.model import load_model

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def arm():
    return load_model("arm")


@pytest.fixture(scope="module")
def arm_lengths(arm):
    return babble(arm, 1500, seed=0).lengths


def _latent_data(n=1200, seed=0):
    """Two independent factors, each driving three columns."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(-1, 1, size=(n, 2))
    cols = [z[:, 0], -z[:, 0] * 2, np.tanh(z[:, 0]), z[:, 1], z[:, 1] ** 3 + z[:, 1], -z[:, 1]]
    return np.stack(cols, axis=1) + 0.01 * rng.normal(size=(n, 6))


def test_autoencoder_shapes_curves_and_determinism(arm_lengths):
    kw = dict(n_latent=5, hidden=32, epochs=4, patience=None, max_samples=None, random_state=0)
    a = AutoEncoderConnection(**kw).fit(arm_lengths)
    b = AutoEncoderConnection(**kw).fit(arm_lengths)
    assert a.weights_.shape == (5, 16)
    np.testing.assert_array_equal(a.weights_, b.weights_)
    assert len(a.train_loss_) == len(a.test_loss_) == 4
    assert a.best_epoch_ == int(np.argmin(a.test_loss_))
    assert a.test_loss_[-1] < a.test_loss_[0] + 1e-9 or a.best_epoch_ > 0
    c = AutoEncoderConnection(**{**kw, "random_state": 1}).fit(arm_lengths)
    assert not np.allclose(a.weights_, c.weights_)


def test_autoencoder_weights_are_decoder_product(arm_lengths):
    ae = AutoEncoderConnection(n_latent=4, hidden=16, epochs=2, random_state=0).fit(arm_lengths)
    linears = [m for m in ae.model_ if isinstance(m, torch.nn.Linear)]
    assert [tuple(m.weight.shape) for m in linears] == [(16, 16), (4, 16), (16, 4), (16, 16)]
    expected = linears[2].weight.detach().numpy().T @ linears[3].weight.detach().numpy().T
    np.testing.assert_allclose(ae.weights_, expected, rtol=1e-5)
    assert sum(isinstance(m, torch.nn.BatchNorm1d) for m in ae.model_) == 3
    assert not isinstance(ae.model_[-1], (torch.nn.BatchNorm1d, torch.nn.Tanh))


def test_autoencoder_early_stopping_and_subsampling(arm_lengths):
    ae = AutoEncoderConnection(n_latent=4, hidden=16, epochs=200, patience=2, max_samples=500,
                               lr=0.05, random_state=0).fit(arm_lengths)
    assert len(ae.test_loss_) < 200
    assert len(ae.test_loss_) - 1 - ae.best_epoch_ == 2


def test_autoencoder_weights_reflect_latent_structure():
    X = _latent_data()
    ae = AutoEncoderConnection(n_latent=2, hidden=32, epochs=30, patience=None, lr=3e-3,
                               random_state=0).fit(X)
    W = np.abs(ae.weights_)
    # each latent unit is dominated by one factor's columns
    share = W[:, :3].sum(axis=1) / W.sum(axis=1)
    assert share.max() > 0.6 and share.min() < 0.4


def test_bad_data_names_the_muscle():
    X = _latent_data(50)
    X[:, 3] = 1.0
    with pytest.raises(BabblingError, match="'m3'.*constant"):
        AutoEncoderConnection(epochs=1).fit(X, muscle_names=[f"m{i}" for i in range(6)])
    X = _latent_data(50)
    X[7, 0] = np.nan
    with pytest.raises(BabblingError, match="NaN"):
        correlation_affinity(X)


def test_correlation_and_mutual_information():
    X = _latent_data()
    for A in (correlation_affinity(X), mutual_info_affinity(X, n_bins=8)):
        assert A.shape == (6, 6)
        np.testing.assert_allclose(A, A.T)
        assert np.all(np.diag(A) == 0) and A.min() >= 0 and A.max() <= 1
        within = A[:3, :3][~np.eye(3, dtype=bool)].min()
        across = A[:3, 3:].max()
        assert within > across
    Xs = standardize(X)
    np.testing.assert_allclose(Xs.mean(axis=0), 0, atol=1e-12)


def test_distances_and_noise(arm):
    d = muscle_distances(arm)
    assert d.shape == (16, 16) and np.allclose(d, d.T) and np.all(np.diag(d) == 0)
    assert path_centers(arm, center="midpoint").shape == (16, 3)
    n1 = add_distance_noise(d, 0.1, 7)
    n2 = add_distance_noise(d, 0.1, 7)
    np.testing.assert_array_equal(n1, n2)
    assert np.allclose(n1, n1.T) and np.all(np.diag(n1) == 0) and n1.min() >= 0
    assert not np.allclose(n1, d)
    np.testing.assert_array_equal(add_distance_noise(d, 0.0, 7), d)


def test_beta_aligns_means(arm):
    d = muscle_distances(arm)
    W = np.random.default_rng(0).normal(size=(5, 16))
    S, beta = spatial_weights(d, W)
    off = ~np.eye(16, dtype=bool)
    assert beta == pytest.approx(spatial_beta(W, d))
    assert -S[off].mean() == pytest.approx(np.abs(W).mean())
    assert np.all(S[off] <= 0) and np.all(np.diag(S) == 0)


def test_validate_user_distances(tmp_path):
    good = np.array([[0, 1, 2], [1, 0, 3], [2, 3, 0]], dtype=float)
    np.testing.assert_array_equal(validate_distances(good, 3), good)
    with pytest.raises(DistanceError, match=r"shape \(4, 4\)"):
        validate_distances(good, 4)
    bad = good.copy(); bad[0, 1] = 5
    with pytest.raises(DistanceError, match="symmetric"):
        validate_distances(bad, 3)
    bad = good.copy(); bad[0, 2] = bad[2, 0] = np.nan
    with pytest.raises(DistanceError, match="non-finite"):
        validate_distances(bad, 3)
    bad = good.copy(); bad[0, 2] = bad[2, 0] = -1
    with pytest.raises(DistanceError, match="negative"):
        validate_distances(bad, 3)
    np.savetxt(tmp_path / "d.csv", good, delimiter=",")
    np.testing.assert_array_equal(load_distances(tmp_path / "d.csv", 3), good)
    np.save(tmp_path / "d.npy", good)
    np.testing.assert_array_equal(load_distances(tmp_path / "d.npy", 3), good)
    (tmp_path / "x.csv").write_text("a,b\n1,2\n")
    with pytest.raises(DistanceError, match="cannot read"):
        load_distances(tmp_path / "x.csv", 2)


def _mixed_scales(n=700, m=9, seed=1):
    """Lengths of very different offsets and scales, some columns correlated, some not."""
    rng = np.random.default_rng(seed)
    z = rng.normal(size=(n, 3))
    X = z @ rng.normal(size=(3, m)) + 0.5 * rng.normal(size=(n, m))
    return X * rng.uniform(1e-3, 10, m) + rng.uniform(-5, 5, m)


def test_correlation_affinity_is_numpys_abs_corrcoef():
    X = _mixed_scales()
    expected = np.abs(np.corrcoef(X, rowvar=False))
    np.fill_diagonal(expected, 0.0)
    np.testing.assert_allclose(correlation_affinity(X), expected, rtol=0, atol=1e-12)


def test_mutual_info_affinity_is_sklearns_normalized_mutual_information():
    """On equally populated quantile bins (ranks by scipy), I(i;j)/sqrt(H(i)H(j)) is sklearn's
    normalized_mutual_info_score with the geometric mean."""
    from scipy.stats import rankdata
    from sklearn.metrics import normalized_mutual_info_score

    X = _mixed_scales(n=640)
    n, m = X.shape
    n_bins = 8
    bins = [np.minimum((rankdata(X[:, j], method="ordinal").astype(int) - 1) * n_bins // n, n_bins - 1)
            for j in range(m)]
    assert all(np.bincount(b).tolist() == [n // n_bins] * n_bins for b in bins)  # equally populated
    expected = np.array([[0.0 if i == j else normalized_mutual_info_score(bins[i], bins[j], average_method="geometric")
                          for j in range(m)] for i in range(m)])
    got = mutual_info_affinity(X, n_bins=n_bins, max_samples=n)  # all samples: no subset
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-10)


def test_large_body_float32_correlation_path(monkeypatch):
    """Above FLOAT32_MIN_MUSCLES (2000) the |corr| is computed in float32 column blocks: lowered
    to 4 here, it must match float64 to float32 precision and still name a bad muscle."""
    import grouping.discovery.functional as functional

    X = _mixed_scales(m=12)
    exact = correlation_affinity(X)
    monkeypatch.setattr(functional, "FLOAT32_MIN_MUSCLES", 4)
    fast = correlation_affinity(X)
    assert fast.dtype == np.float32
    np.testing.assert_allclose(fast, exact, rtol=0, atol=2e-6)
    assert np.all(np.diag(fast) == 0) and fast.min() >= 0 and fast.max() <= 1
    names = [f"m{i}" for i in range(12)]
    X[5, 9] = np.nan
    with pytest.raises(BabblingError, match="'m9'.*NaN"):
        correlation_affinity(X, names)


def test_large_body_randomized_svd_sources_and_float32_pipeline(monkeypatch):
    """The > 2000-muscle paths with their thresholds lowered to a few muscles: ICA on randomized-SVD
    components (overlap.DENSE_MAX_MUSCLES), float32 babbling (pipeline.FLOAT32_MIN_MUSCLES) and
    the float32 |corr| find the same groups as the dense float64 paths on a 3-group arm."""
    import grouping.discovery.functional as functional
    import grouping.discovery.overlap as overlap
    import grouping.discovery.pipeline as pipeline
    from grouping.discovery.pipeline import GroupingConfig, run_grouping

    def run():
        cfg = GroupingConfig(samples=3000, progress=False)
        return run_grouping("arm", cfg)["trials"][0]

    dense = run()
    dtypes = []
    real_fit = pipeline.MuscleGrouper.fit

    def fit(self, X, *args, **kwargs):
        dtypes.append(np.asarray(X).dtype)
        return real_fit(self, X, *args, **kwargs)

    monkeypatch.setattr(pipeline.MuscleGrouper, "fit", fit)
    for module, name in ((overlap, "DENSE_MAX_MUSCLES"), (pipeline, "FLOAT32_MIN_MUSCLES"),
                         (functional, "FLOAT32_MIN_MUSCLES")):
        monkeypatch.setattr(module, name, 4)
    large = run()
    assert dtypes == [np.float32]
    assert sorted(map(sorted, large["primary"])) == sorted(map(sorted, dense["primary"]))
    assert large["metrics"]["A0"] == dense["metrics"]["A0"] == 1.0
    # the shares themselves: per muscle, the randomized-SVD ICA puts its variance in the same
    # group's sources as the dense one (on 10,000 samples both keep the same 11 sources; on 3000
    # the randomized SVD's eigenvalues keep 10, and the automatic N of seed 0 is then 4 with Picard-O)
    X = babble(load_model("arm"), 10_000, seed=0).lengths
    monkeypatch.setattr(overlap, "DENSE_MAX_MUSCLES", 2000)
    s_dense = overlap.source_shares(X, random_state=0)
    monkeypatch.setattr(overlap, "DENSE_MAX_MUSCLES", 4)
    s_large = overlap.source_shares(X, random_state=0)
    assert s_large.shape == s_dense.shape == (X.shape[1], 11)
    np.testing.assert_allclose(s_large.sum(axis=1), 1.0)
    assert choose_n_groups(s_large, max_groups=8)[0] == choose_n_groups(s_dense, max_groups=8)[0]
