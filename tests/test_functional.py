"""Functional (AutoEncoder, correlation, mutual information) and spatial connections."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from grouping.discovery.babbling import babble
from grouping.discovery.validate import BabblingError
from grouping.discovery.functional import AutoEncoderConnection, correlation_affinity, mutual_info_affinity, standardize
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
