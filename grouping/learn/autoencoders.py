"""The paper's before/after-grouping AutoEncoder experiment (sec. IV-B, Fig. "loss-divide").

*Before* grouping: one AutoEncoder over all ``M`` muscles, ``M-h-Nz-h-M`` (``h = 300``).
*After* grouping: one AutoEncoder per group, ``M_g-h_g-z_g-h_g-M_g``. The latent size is split in
proportion to group size (``z_g ≈ Nz·M_g/M``, at least 1) and the hidden widths are chosen in
proportion to group size too (``h_g = α·M_g``, at least 1) with ``α`` set so that the total
number of *weights* (the linear layers' matrices, ``2·h·(M + Nz)`` for one network) is the same
as the full network's — to within rounding, reported exactly by :func:`split_sizes`.

Both sides are trained with :class:`grouping.discovery.functional.AutoEncoderConnection` (same code,
normalisation, schedule and seed, so the same 80/20 split of samples); the loss after
grouping is the average of the groups' losses weighted by their muscle counts, which is the
mean squared error over all muscles — directly comparable with the full network's.
Per-group networks are independent learners and can be trained concurrently
(:func:`grouping.learn.parallel.run_parallel`).
"""
from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

logger = logging.getLogger(__name__)

__all__ = [
    "autoencoder_weight_count",
    "split_sizes",
    "fit_autoencoder",
    "fit_group_autoencoders",
    "SplitComparison",
    "compare_split_autoencoders",
]


def autoencoder_weight_count(n_in: int, hidden: int, n_latent: int) -> int:
    """Weights (no biases, no batch-norm) of an ``n_in-hidden-n_latent-hidden-n_in`` AutoEncoder."""
    return 2 * int(hidden) * (int(n_in) + int(n_latent))


def split_sizes(group_sizes: Sequence[int], n_latent: int = 30, hidden: int = 300) -> list[tuple[int, int]]:
    """``(h_g, z_g)`` per group so that the groups' networks hold as many weights as the full one.

    ``z_g = max(1, round(n_latent·M_g/M))``; ``h_g ∝ M_g`` scaled to the full weight count, then
    adjusted one unit at a time (largest error reduction first) to match it as closely as
    integer widths allow.
    """
    sizes = [int(s) for s in group_sizes]
    if not sizes or min(sizes) < 1:
        raise ValueError(f"every group needs at least one muscle, got sizes {sizes}")
    m = sum(sizes)
    target = autoencoder_weight_count(m, hidden, n_latent)
    z = [max(1, int(round(n_latent * s / m))) for s in sizes]
    per_unit = [2 * (s + zg) for s, zg in zip(sizes, z)]  # weights per hidden unit of group g
    alpha = target / sum(s * pu for s, pu in zip(sizes, per_unit))
    h = [max(1, int(round(alpha * s))) for s in sizes]
    total = sum(hg * pu for hg, pu in zip(h, per_unit))
    for _ in range(10 * len(sizes)):  # greedy integer correction
        gap = target - total
        best = min(range(len(sizes)), key=lambda g: abs(gap - np.sign(gap) * per_unit[g]))
        step = int(np.sign(gap))
        if step == 0 or abs(gap - step * per_unit[best]) >= abs(gap) or h[best] + step < 1:
            break
        h[best] += step
        total += step * per_unit[best]
    return list(zip(h, z))


def fit_autoencoder(X: np.ndarray, params: Mapping[str, Any]) -> dict[str, Any]:
    """Train one :class:`~grouping.discovery.functional.AutoEncoderConnection` on ``X``; return its curves.

    Module-level so it can run in a worker process.
    """
    from grouping.discovery.functional import AutoEncoderConnection

    ae = AutoEncoderConnection(**params).fit(X)
    n_weights = sum(int(mod.weight.numel()) for mod in ae.model_ if type(mod).__name__ == "Linear")
    n_params = sum(int(p.numel()) for p in ae.model_.parameters())
    return dict(
        train_loss=list(map(float, ae.train_loss_)),
        test_loss=list(map(float, ae.test_loss_)),
        best_test_loss=float(ae.best_test_loss_),
        best_epoch=int(ae.best_epoch_),
        n_weights=n_weights,
        n_params=n_params,
    )


def _params(hidden: int, n_latent: int, epochs: int, batch_size: int, lr: float, seed: int) -> dict[str, Any]:
    return dict(
        n_latent=int(n_latent), hidden=int(hidden), epochs=int(epochs), batch_size=int(batch_size), lr=float(lr),
        patience=None, max_samples=None, test_fraction=0.2, n_threads=1, progress=False, random_state=int(seed),
    )


def fit_group_autoencoders(
    X: np.ndarray,
    group_indices: Sequence[np.ndarray],
    sizes: Sequence[tuple[int, int]],
    *,
    epochs: int = 300,
    batch_size: int = 100,
    lr: float = 1e-3,
    seed: int = 0,
    n_jobs: int = 1,
    progress: bool = False,
) -> tuple[list[dict[str, Any]], list[float]]:
    """Train one AutoEncoder per group (``(h_g, z_g)`` from ``sizes``), concurrently if ``n_jobs > 1``.

    Returns per-group results of :func:`fit_autoencoder` and each job's seconds.
    """
    from grouping.learn.parallel import run_parallel

    jobs = [
        ((np.ascontiguousarray(X[:, idx]), _params(h, z, epochs, batch_size, lr, seed)), {})
        for idx, (h, z) in zip(group_indices, sizes)
    ]
    costs = [autoencoder_weight_count(len(idx), h, z) for idx, (h, z) in zip(group_indices, sizes)]
    out = run_parallel(fit_autoencoder, jobs, n_jobs=n_jobs, progress=progress,
                       desc="group autoencoders", costs=costs)
    return [r for r, _ in out], [s for _, s in out]


@dataclass
class SplitComparison:
    """Result of :func:`compare_split_autoencoders` (all losses: MSE on z-scored lengths)."""

    muscle_names: list[str]
    groups: dict[str, list[str]]
    sizes: dict[str, tuple[int, int]]  # group -> (h_g, z_g)
    full: dict[str, Any]
    per_group: dict[str, dict[str, Any]]
    grouped_train_loss: list[float]  # per epoch, weighted by group size
    grouped_test_loss: list[float]
    grouped_best_test_loss: float  # weighted average of each group's best (kept) model
    full_weights: int
    grouped_weights: int
    full_params: int
    grouped_params: int
    seconds_full: float
    seconds_groups: float
    config: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        from dataclasses import asdict

        return asdict(self)


def compare_split_autoencoders(
    X: np.ndarray,
    muscle_names: Sequence[str],
    groups: Mapping[str, Sequence[str]],
    *,
    n_latent: int = 30,
    hidden: int = 300,
    epochs: int = 300,
    batch_size: int = 100,
    lr: float = 1e-3,
    seed: int = 0,
    n_jobs: int = 1,
    progress: bool = False,
) -> SplitComparison:
    """Train the full AutoEncoder and the per-group ones on the same samples and split.

    ``groups`` must partition ``muscle_names`` (resolve overlaps first, e.g. with
    :func:`grouping.learn.wrappers.resolve_groups`).
    """
    from grouping.learn.wrappers import resolve_groups

    X = np.asarray(X, dtype=float)
    names = list(muscle_names)
    if X.ndim != 2 or X.shape[1] != len(names):
        raise ValueError(f"lengths have shape {X.shape}, expected (n_samples, {len(names)})")
    _, act_idx = resolve_groups(groups, names, overlap="error")
    group_names = list(act_idx)
    idx = [act_idx[g] for g in group_names]
    counts = np.array([len(i) for i in idx], dtype=float)
    sizes = split_sizes(counts.astype(int), n_latent, hidden)
    config = dict(n_samples=int(len(X)), n_latent=n_latent, hidden=hidden, epochs=epochs, batch_size=batch_size,
                  lr=lr, seed=seed, n_jobs=n_jobs, test_fraction=0.2)

    start = time.perf_counter()
    full = fit_autoencoder(X, _params(hidden, n_latent, epochs, batch_size, lr, seed))
    seconds_full = time.perf_counter() - start
    logger.info("full autoencoder: best test loss %.5f (%d weights)", full["best_test_loss"], full["n_weights"])

    start = time.perf_counter()
    results, _ = fit_group_autoencoders(X, idx, sizes, epochs=epochs, batch_size=batch_size, lr=lr, seed=seed,
                                        n_jobs=n_jobs, progress=progress)
    seconds_groups = time.perf_counter() - start
    w = counts / counts.sum()
    train = np.sum([w[g] * np.asarray(r["train_loss"]) for g, r in enumerate(results)], axis=0)
    test = np.sum([w[g] * np.asarray(r["test_loss"]) for g, r in enumerate(results)], axis=0)
    best = float(np.sum([w[g] * r["best_test_loss"] for g, r in enumerate(results)]))
    logger.info("grouped autoencoders: best test loss %.5f (%d weights)", best, sum(r["n_weights"] for r in results))
    return SplitComparison(
        muscle_names=names,
        groups={g: [names[i] for i in act_idx[g]] for g in group_names},
        sizes={g: tuple(map(int, s)) for g, s in zip(group_names, sizes)},
        full=full,
        per_group=dict(zip(group_names, results)),
        grouped_train_loss=train.tolist(),
        grouped_test_loss=test.tolist(),
        grouped_best_test_loss=best,
        full_weights=int(full["n_weights"]),
        grouped_weights=int(sum(r["n_weights"] for r in results)),
        full_params=int(full["n_params"]),
        grouped_params=int(sum(r["n_params"] for r in results)),
        seconds_full=seconds_full,
        seconds_groups=seconds_groups,
        config=config,
    )
