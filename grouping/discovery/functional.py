"""Functional connections between muscles, learned from babbling data.

* :class:`AutoEncoderConnection` — the paper's AutoEncoder (sec. IV-A): ``M-300-Nz-300-M``,
  tanh, batch norm on every layer but the last, Adam, batch size 100, 80/20 train/test split,
  the model with the lowest test loss kept. Its functional weights are the product of the
  decoder weight matrices, ``W = W_3 W_4`` (``Nz × M``; in the paper's notation ``W_k`` maps
  layer ``k`` to ``k+1``, i.e. torch's ``layer.weight.T``): a bipartite x–z graph.
* :func:`correlation_affinity` and :func:`mutual_info_affinity` — simpler ``M × M``
  muscle–muscle affinities; Algorithm 1 uses them as functional edges among the muscles
  directly (no z vertices; CalcEval's mean runs over the other muscles of a group).

All of them z-score the data per muscle first (the paper: "all the obtained data is
normalized"); a constant or non-finite column is an error naming the muscle.
"""
from __future__ import annotations

import copy
import logging
from contextlib import contextmanager

import numpy as np

from grouping.discovery.validate import check_lengths

logger = logging.getLogger(__name__)

__all__ = [
    "standardize",
    "AutoEncoderConnection",
    "correlation_affinity",
    "mutual_info_affinity",
    "PAPER_SCHEDULE",
    "FAST_SCHEDULE",
    "FLOAT32_MIN_MUSCLES",
]

PAPER_SCHEDULE = dict(epochs=300, batch_size=100, lr=1e-3, patience=None, max_samples=None)
"""The paper's training schedule (100,000 samples: hours on 2 CPU cores)."""

FAST_SCHEDULE = dict(epochs=20, batch_size=100, lr=2e-3, patience=5, max_samples=None)
"""The default schedule: the paper's data, split and batch size, but 20 epochs at learning rate
2e-3 (early stopping after 5 epochs without a better test loss). On musashi (100,000 samples)
it takes ~35 s on 2 busy cores and reaches a test MSE of ~0.017-0.019, vs ~0.015 for the
paper's schedule at its best epoch (~8 min); see ``scripts/bench/bench_autoencoder.py``."""


def standardize(X: np.ndarray, muscle_names: list[str] | None = None) -> np.ndarray:
    """Per-muscle z-score of a (samples × muscles) array, after :func:`check_lengths`."""
    X = check_lengths(X, muscle_names)
    return (X - X.mean(axis=0)) / X.std(axis=0)


@contextmanager
def _torch_threads(n: int | None):
    import torch

    old = torch.get_num_threads()
    if n is not None:
        torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(old)


class AutoEncoderConnection:
    """The paper's AutoEncoder; ``fit(X)`` sets ``weights_`` (``n_latent × M``).

    Args:
        n_latent: bottleneck size ``Nz``.
        hidden: width of the two hidden layers (300).
        epochs: maximum epochs (paper: 300).
        batch_size: mini-batch size (paper: 100).
        lr: Adam learning rate (paper: Adam's default 1e-3).
        patience: stop after this many epochs without a lower test loss (None: never).
        max_samples: train on a random subset of at most this many samples (None: all).
        test_fraction: held-out fraction (paper: 0.2).
        fold_batchnorm: multiply in the decoder's batch-norm scales (``γ/σ``) between the
            decoder matrices; False (default) is the paper's plain ``W_3 W_4``.
        n_threads: torch CPU threads during fit (restored after); None leaves torch's setting.
        progress: show a tqdm bar over epochs.
        random_state: seeds the split, subsampling, initialisation and shuffling.

    Attributes:
        weights_: ``W`` (``n_latent × M``), latent unit × muscle.
        train_loss_, test_loss_: per-epoch mean squared error on standardised data.
        best_epoch_: the epoch whose model was kept (lowest test loss).
        model_: the kept torch module (eval mode).
    """

    def __init__(self, n_latent: int = 30, hidden: int = 300, epochs: int = 20,
                 batch_size: int = 100, lr: float = 2e-3, patience: int | None = 5,
                 max_samples: int | None = None, test_fraction: float = 0.2,
                 fold_batchnorm: bool = False, n_threads: int | None = 1,
                 progress: bool = False, random_state: int | None = None):
        self.n_latent = n_latent
        self.hidden = hidden
        self.epochs = epochs
        self.batch_size = batch_size
        self.lr = lr
        self.patience = patience
        self.max_samples = max_samples
        self.test_fraction = test_fraction
        self.fold_batchnorm = fold_batchnorm
        self.n_threads = n_threads
        self.progress = progress
        self.random_state = random_state

    def _build(self, n_in: int):
        from torch import nn

        h, z = int(self.hidden), int(self.n_latent)
        return nn.Sequential(
            nn.Linear(n_in, h), nn.BatchNorm1d(h), nn.Tanh(),
            nn.Linear(h, z), nn.BatchNorm1d(z), nn.Tanh(),
            nn.Linear(z, h), nn.BatchNorm1d(h), nn.Tanh(),
            nn.Linear(h, n_in),
        )

    def fit(self, X: np.ndarray, y=None, muscle_names: list[str] | None = None) -> "AutoEncoderConnection":
        import torch
        from tqdm.auto import tqdm

        if int(self.n_latent) < 1 or int(self.hidden) < 1:
            raise ValueError(f"n_latent and hidden must be ≥ 1, got {self.n_latent}, {self.hidden}")
        if not 0 < self.test_fraction < 1:
            raise ValueError(f"test_fraction must be in (0, 1), got {self.test_fraction}")
        Xs = standardize(X, muscle_names).astype(np.float32)
        rng = np.random.default_rng(self.random_state)
        seed = int(rng.integers(2**31 - 1))
        if self.max_samples is not None and len(Xs) > self.max_samples:
            Xs = Xs[np.sort(rng.choice(len(Xs), int(self.max_samples), replace=False))]
        order = rng.permutation(len(Xs))
        n_test = max(1, int(round(self.test_fraction * len(Xs))))
        if len(Xs) - n_test < 2:
            raise ValueError(f"too few samples ({len(Xs)}) to train an AutoEncoder")
        test, train = Xs[order[:n_test]], Xs[order[n_test:]]
        with _torch_threads(self.n_threads):
            torch.manual_seed(seed)
            gen = torch.Generator().manual_seed(seed)
            net = self._build(Xs.shape[1])
            opt = torch.optim.Adam(net.parameters(), lr=self.lr)
            loss_fn = torch.nn.MSELoss()
            xt, xv = torch.from_numpy(train), torch.from_numpy(test)
            best, best_state, best_epoch, waited = np.inf, None, -1, 0
            self.train_loss_, self.test_loss_ = [], []
            bs = int(self.batch_size)
            bar = tqdm(range(int(self.epochs)), desc="autoencoder", unit="epoch", disable=not self.progress)
            for epoch in bar:
                net.train()
                perm = torch.randperm(len(xt), generator=gen)
                total = 0.0
                for start in range(0, len(xt), bs):
                    idx = perm[start:start + bs]
                    if len(idx) < 2:  # batch norm needs two samples
                        continue
                    batch = xt[idx]
                    opt.zero_grad()
                    loss = loss_fn(net(batch), batch)
                    loss.backward()
                    opt.step()
                    total += loss.item() * len(idx)
                net.eval()
                with torch.no_grad():
                    test_loss = float(loss_fn(net(xv), xv))
                self.train_loss_.append(total / len(xt))
                self.test_loss_.append(test_loss)
                bar.set_postfix(test=f"{test_loss:.4f}")
                if test_loss < best:
                    best, best_epoch, waited = test_loss, epoch, 0
                    best_state = copy.deepcopy(net.state_dict())
                else:
                    waited += 1
                    if self.patience is not None and waited >= self.patience:
                        logger.info("autoencoder: early stop at epoch %d (best %d, test loss %.5f)",
                                    epoch, best_epoch, best)
                        break
            bar.close()
            net.load_state_dict(best_state)
            net.eval()
        self.model_ = net
        self.best_epoch_ = best_epoch
        self.best_test_loss_ = best
        self.weights_ = self._decoder_product(net)
        return self

    def _decoder_product(self, net) -> np.ndarray:
        w3 = net[6].weight.detach().numpy().T.astype(float)  # (Nz × hidden): z → hidden
        w4 = net[9].weight.detach().numpy().T.astype(float)  # (hidden × M): hidden → x
        if self.fold_batchnorm:
            bn = net[7]
            gamma = bn.weight.detach().numpy().astype(float)
            scale = gamma / np.sqrt(bn.running_var.detach().numpy().astype(float) + bn.eps)
            w3 = w3 * scale[None, :]
        return w3 @ w4

    def fit_transform(self, X, y=None):
        return self.fit(X).weights_


#: Above this many muscles :func:`correlation_affinity` works in float32 (z-scores and the
#: ``M × M`` product: half the memory and time at 10,000 muscles; |corr| to ~1e-6).
FLOAT32_MIN_MUSCLES = 2000


def correlation_affinity(X: np.ndarray, muscle_names: list[str] | None = None) -> np.ndarray:
    """``|corr(l_i, l_j)|`` (``M × M``, zero diagonal); float32 above :data:`FLOAT32_MIN_MUSCLES` muscles."""
    X = np.asarray(X)
    if X.ndim != 2 or X.shape[1] <= FLOAT32_MIN_MUSCLES:
        Xs = standardize(X, muscle_names)
        C = np.abs(Xs.T @ Xs / len(Xs))
        np.fill_diagonal(C, 0.0)
        return np.clip(C, 0.0, 1.0)
    m = X.shape[1]
    names = list(muscle_names) if muscle_names is not None else [f"muscle {i}" for i in range(m)]
    if len(names) != m:
        check_lengths(X, names)  # the error for mismatched names
    Xs = np.empty(X.shape, dtype=np.float32)
    for a in range(0, m, 1000):  # checked and z-scored in column blocks (no float64 copy of X)
        block = check_lengths(X[:, a:a + 1000], names[a:a + 1000])
        Xs[:, a:a + 1000] = (block - block.mean(axis=0)) / block.std(axis=0)
    C = Xs.T @ Xs
    del Xs
    C /= len(X)
    np.abs(C, out=C)
    np.fill_diagonal(C, 0.0)
    return np.clip(C, 0.0, 1.0, out=C)


def mutual_info_affinity(X: np.ndarray, muscle_names: list[str] | None = None, *, n_bins: int = 16,
                         max_samples: int = 5000, random_state: int | None = 0) -> np.ndarray:
    """Normalised mutual information ``I(i;j)/sqrt(H(i)H(j))`` of quantile-binned lengths.

    Each muscle is cut into ``n_bins`` equally populated bins; all joint histograms come from
    one one-hot matrix product. At most ``max_samples`` random samples are used.
    """
    Xs = standardize(X, muscle_names)
    rng = np.random.default_rng(random_state)
    if len(Xs) > max_samples:
        Xs = Xs[rng.choice(len(Xs), max_samples, replace=False)]
    n, m = Xs.shape
    ranks = np.argsort(np.argsort(Xs, axis=0, kind="stable"), axis=0, kind="stable")
    bins = np.minimum(ranks * n_bins // n, n_bins - 1)
    onehot = np.zeros((n, m * n_bins))
    onehot[np.arange(n)[:, None], np.arange(m)[None, :] * n_bins + bins] = 1.0
    joint = (onehot.T @ onehot / n).reshape(m, n_bins, m, n_bins).transpose(0, 2, 1, 3)
    p = joint.sum(axis=3)[np.arange(m), np.arange(m)]  # (m, n_bins) marginals
    with np.errstate(divide="ignore", invalid="ignore"):
        outer = p[:, None, :, None] * p[None, :, None, :]
        terms = np.where(joint > 0, joint * np.log(joint / outer), 0.0)
        mi = terms.sum(axis=(2, 3))
        h = -np.where(p > 0, p * np.log(p), 0.0).sum(axis=1)
        nmi = mi / np.sqrt(np.outer(h, h))
    nmi = np.nan_to_num(nmi)
    np.fill_diagonal(nmi, 0.0)
    return np.clip((nmi + nmi.T) / 2, 0.0, 1.0)
