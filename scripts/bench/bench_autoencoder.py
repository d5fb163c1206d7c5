"""Benchmark: the AutoEncoder's fast default schedule vs the paper's schedule.

    python scripts/bench/bench_autoencoder.py [--body musashi] [--paper-epochs 20]

Paper: all 100,000 samples (80/20 split), 300 epochs, Adam lr 1e-3, batch 100, best test
loss kept. Fast (the default of MuscleGrouper / musclegym group): the same data, 20 epochs,
lr 2e-3, early stopping with patience 5. The paper's schedule is run for
``--paper-epochs`` epochs only (its 300 would take ~half an hour on 2 cores); the script prints
wall time and the MSE of both on a common held-out set (a separate babbling seed), and the
paper schedule's extrapolated full time.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import tyro
import torch


@dataclass
class Args:
    body: str = "musashi"
    """bundled body or MJCF path."""
    samples: int = 100_000
    """babbling samples (the paper: 100,000)."""
    latent: int = 30
    """N_z."""
    paper_epochs: int = 20
    """epochs of the paper schedule to actually run."""
    seed: int = 0


def heldout_mse(ae, X_train_raw, X_eval_raw) -> float:
    mu, sd = X_train_raw.mean(axis=0), X_train_raw.std(axis=0)
    x = torch.from_numpy(((X_eval_raw - mu) / sd).astype(np.float32))
    with torch.no_grad():
        return float(torch.nn.functional.mse_loss(ae.model_(x), x))


def main(argv: list[str] | None = None) -> None:
    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0],
                    config=(tyro.conf.FlagCreatePairsOff,))
    torch.set_num_threads(1)
    from grouping.discovery.babbling import babble
    from grouping.discovery.functional import FAST_SCHEDULE, PAPER_SCHEDULE, AutoEncoderConnection

    X = babble(args.body, args.samples, seed=args.seed).lengths
    X_eval = babble(args.body, 10_000, seed=args.seed + 1000).lengths
    print(f"{args.body}: {X.shape[0]} samples × {X.shape[1]} muscles, N_z={args.latent}")
    rows = []
    for name, sched in (("fast", FAST_SCHEDULE), ("paper", {**PAPER_SCHEDULE, "epochs": args.paper_epochs})):
        t = time.perf_counter()
        ae = AutoEncoderConnection(n_latent=args.latent, random_state=args.seed, **sched).fit(X)
        dt = time.perf_counter() - t
        rows.append((name, dt, len(ae.test_loss_), ae.best_epoch_, ae.best_test_loss_, heldout_mse(ae, X, X_eval)))
    print(f"{'schedule':<8} {'wall s':>8} {'epochs':>7} {'best':>5} {'own test':>9} {'held-out':>9}")
    for r in rows:
        print(f"{r[0]:<8} {r[1]:>8.1f} {r[2]:>7d} {r[3]:>5d} {r[4]:>9.5f} {r[5]:>9.5f}")
    fast, paper = rows
    per_epoch = paper[1] / paper[2]
    print(f"paper schedule: {per_epoch:.1f} s/epoch → 300 epochs ≈ {300 * per_epoch / 60:.0f} min; "
          f"fast/paper({paper[2]} epochs) wall ratio {fast[1] / paper[1]:.2f}, "
          f"held-out MSE ratio {fast[5] / paper[5]:.2f}")


if __name__ == "__main__":
    main()
