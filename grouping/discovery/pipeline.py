"""One call from a body to scored groupings: babble → connections → partition → metrics.

:func:`run_grouping` is what ``musclegym group`` runs; it works on a bundled body or any MJCF
path with no configuration beyond the model-loading fixes. Trial ``t`` uses seed ``seed + t``
for babbling, the AutoEncoder, the distance noise and Algorithm 1.
"""
from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from grouping.discovery.babbling import DynamicConfig, babble
from grouping.discovery.babbling_data import BabblingData, load_babbling
from grouping.discovery.estimator import MuscleGrouper
from grouping.discovery.metrics import consistency_rates
from grouping.discovery.spatial import load_distances, muscle_distances
from grouping.discovery.truth import bundled_truth, derive_truth
from musclegym.model import available_bodies, load_model, muscle_names

logger = logging.getLogger(__name__)

__all__ = ["GroupingConfig", "run_grouping", "write_result"]


@dataclass
class GroupingConfig:
    """Everything ``musclegym group`` can set (defaults = the CLI's)."""

    trials: int = 1
    """Number of trials; trial t uses seed ``seed + t``."""
    seed: int = 0
    mode: str = "posture"
    """Babbling mode: ``posture`` or ``dynamic``."""
    samples: int | None = None
    """Babbling samples (default 100,000 posture / 3000 dynamic)."""
    data: str | None = None
    """Use this babbling ``.npz`` (all trials) instead of babbling."""
    distances: str | None = None
    """A user distance matrix (``.npy``/``.csv``) instead of the model's path centres."""
    truth: str | None = None
    """A ground-truth ``groups.json`` to score against (default: the bundled one, or derived)."""
    connections: str = "both"
    method: str = "spectral"
    functional: str = "correlation"
    combine: str = "gated"
    """How non-paper partitioners join the connections (see ``MuscleGrouper``)."""
    spatial_floor: float = 0.2
    spatial_scale: float = 1.0
    n_groups: int | None = None
    """Default: the number of ground-truth groups."""
    n_latent: int | None = None
    """Default: 30, or ``M - N_g`` when the body is too small for 30 (Algorithm 1 needs
    ``N_g ≤ N_z ≤ M - N_g``)."""
    n_iter: int = 30000
    alpha: float = 10.0
    n_restarts: int = 10
    restart_select: str = "objective"
    distance_noise_std: float = 0.1
    beta_scale: float = 0.3
    use_abs: bool = True
    """Functional weights |W| (True) or the signed W."""
    epochs: int | None = None
    """AutoEncoder epochs (default: ~16,000 updates, 20 epochs at 100,000 samples)."""
    patience: int | None = 5
    max_samples: int | None = None
    lr: float = 2e-3
    batch_size: int = 100
    model_kwargs: dict = field(default_factory=dict)
    progress: bool = True


def _truth_for(body: str, model) -> tuple[dict[str, list[str]], str]:
    if body in available_bodies():
        truth = bundled_truth(body)
        if truth is not None:
            return truth, "groups.json"
    return derive_truth(model), "derived"


def run_grouping(body: str | os.PathLike, config: GroupingConfig | None = None) -> dict[str, Any]:
    """Run all trials; return the result mapping of the ``musclegym group`` JSON contract."""
    cfg = config or GroupingConfig()
    body = str(body)
    if cfg.trials < 1:
        raise ValueError(f"--trials must be ≥ 1, got {cfg.trials}")
    model = load_model(body, **cfg.model_kwargs)
    names = muscle_names(model)
    if cfg.truth is not None:
        from grouping.discovery.schemas import load_truth_json

        truth, truth_source = load_truth_json(cfg.truth), str(cfg.truth)
    else:
        truth, truth_source = _truth_for(body, model)
    known = set(names)
    for g, ms in truth.items():
        bad = [m for m in ms if m not in known]
        if bad:
            raise ValueError(f"{body}: ground-truth group {g!r} names muscle(s) the model lacks: {', '.join(bad)}")
    n_groups = cfg.n_groups
    if n_groups is None:
        n_groups = len(truth)
        if len(names) < 2 * n_groups:  # N_x^min = 2 holds for every partitioner
            n_groups = max(1, len(names) // 2)
            logger.warning("%s: %d muscles cannot fill %d ground-truth groups with ≥ 2 muscles "
                           "each; using %d groups", body, len(names), len(truth), n_groups)
    n_latent = cfg.n_latent
    if n_latent is None:
        n_latent = 30
        if cfg.connections != "spac" and cfg.functional == "autoencoder" and len(names) < n_latent + n_groups:
            n_latent = max(n_groups, len(names) - n_groups)
            logger.info("%s: latent size N_z=%d (30 needs ≥ %d muscles)", body, n_latent, 30 + n_groups)
    estimator = MuscleGrouper(
        n_groups=n_groups, connections=cfg.connections, functional=cfg.functional,
        n_latent=n_latent, method=cfg.method, combine=cfg.combine, spatial_floor=cfg.spatial_floor,
        spatial_scale=cfg.spatial_scale, n_iter=cfg.n_iter, alpha=cfg.alpha,
        distance_noise_std=cfg.distance_noise_std, beta_scale=cfg.beta_scale, use_abs=cfg.use_abs, n_restarts=cfg.n_restarts,
        restart_select=cfg.restart_select, epochs=cfg.epochs,
        patience=cfg.patience, max_samples=cfg.max_samples, lr=cfg.lr, batch_size=cfg.batch_size,
        progress=cfg.progress)
    estimator.check_feasible(len(names))  # fail before any babbling
    data: BabblingData | None = None
    if cfg.data is not None:
        data = load_babbling(cfg.data, muscle_names=names)
    if cfg.distances is not None:
        distances = load_distances(cfg.distances, len(names))
    else:
        distances = muscle_distances(model)
    trials = []
    from tqdm.auto import tqdm

    for t in tqdm(range(cfg.trials), desc="trials", unit="trial", disable=not cfg.progress or cfg.trials == 1):
        seed = int(cfg.seed) + t
        start = time.perf_counter()
        trial_data = data if data is not None else babble(
            model, cfg.samples, mode=cfg.mode, seed=seed, progress=cfg.progress, model_name=body,
            dynamic=DynamicConfig() if cfg.mode == "dynamic" else None)
        babble_s = time.perf_counter() - start
        est = MuscleGrouper(**{**estimator.get_params(), "random_state": seed})
        est.fit(trial_data.lengths, distances, names)
        seconds = time.perf_counter() - start
        metrics = consistency_rates(truth, est.groups_)
        logger.info("trial %d (seed %d): A0=%.2f A1=%.2f A2=%.2f ARI=%.3f in %.1f s", t, seed,
                    metrics["A0"], metrics["A1"], metrics["A2"], metrics["ARI"], seconds)
        trial = {"seed": seed, "groups": est.groups_, "metrics": metrics, "seconds": round(seconds, 3),
                 "babbling_seconds": round(babble_s, 3), "score": est.score_}
        if est.connection_ is not None:
            trial["autoencoder"] = {"best_epoch": est.connection_.best_epoch_,
                                    "best_test_loss": est.connection_.best_test_loss_,
                                    "epochs_run": len(est.connection_.test_loss_)}
        trials.append(trial)
    config = {k: v for k, v in cfg.__dict__.items() if k != "progress"}
    config.update(n_groups=n_groups, n_latent=n_latent, epochs=estimator.epochs if estimator.epochs is not None else "auto", samples=None if data is not None else (
        cfg.samples if cfg.samples is not None else (100_000 if cfg.mode == "posture" else 3000)),
        truth_source=truth_source, estimator=repr(estimator))
    return {"body": body, "muscles": names, "truth": {"groups": truth}, "trials": trials, "config": config}


def write_result(result: dict[str, Any], out: str | os.PathLike, model=None, plot: bool = True) -> tuple[Path, Path | None]:
    """Write the result JSON (atomically) and, beside it, ``<stem>.png``."""
    from musclegym.io import atomic_write_json

    out = Path(out)
    path = atomic_write_json(out, result)
    png = None
    if plot:
        from grouping.discovery.plotting import plot_result

        png = plot_result(result, out.with_suffix(".png"), model=model)
    return path, png

