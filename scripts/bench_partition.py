"""Benchmark: Algorithm 1, vectorised (grouping.discovery.partition.paper_partition) vs a plain
per-vertex Python loop (paper_partition_reference), same seed → same labels.

    python scripts/bench_partition.py [--body musashi] [--latent 30] [--iterations 30000]

Uses the body's real muscle distances and a quickly trained AutoEncoder's W (few epochs; the
speed of Algorithm 1 does not depend on how good W is). Prints per-variant times and ratios.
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
    """bundled body or MJCF path (falls back to arm if absent)."""
    latent: int = 30
    """N_z."""
    groups: int | None = None
    """N_g (default: number of ground-truth groups)."""
    iterations: int = 30000
    """N_iter."""
    repeats: int = 3
    """timing repeats of the vectorised version (best kept)."""
    seed: int = 0


def main(argv: list[str] | None = None) -> None:
    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0],
                    config=(tyro.conf.FlagCreatePairsOff,))
    torch.set_num_threads(1)
    from grouping.discovery.babbling import babble
    from grouping.discovery.functional import AutoEncoderConnection
    from grouping.discovery.partition import build_graph, paper_partition, paper_partition_reference
    from grouping.discovery.spatial import add_distance_noise, muscle_distances, spatial_weights
    from grouping.discovery.truth import bundled_truth, derive_truth
    from musclegym.model import available_bodies, load_model

    body = args.body if args.body in available_bodies() or "/" in args.body else "arm"
    model = load_model(body)
    truth = bundled_truth(body) or derive_truth(model)
    groups = args.groups or len(truth)
    data = babble(model, 5000, seed=args.seed)
    m = data.n_muscles
    nz = min(args.latent, m - groups)
    W = AutoEncoderConnection(n_latent=nz, epochs=3, max_samples=None, random_state=args.seed).fit(data.lengths).weights_
    S, _ = spatial_weights(add_distance_noise(muscle_distances(model), 0.1, args.seed), np.abs(W))
    print(f"{body}: {m} muscles, N_z={nz}, N_g={groups}, N_iter={args.iterations}")
    print(f"{'variant':<6} {'vectorised s':>13} {'python loop s':>14} {'speed-up':>9} {'same labels':>12}")
    for conn in ("both", "func", "spac"):
        graph = build_graph(W, S, conn)
        best = np.inf
        for _ in range(args.repeats):
            t = time.perf_counter()
            fast = paper_partition(graph, groups, args.iterations, random_state=args.seed)
            best = min(best, time.perf_counter() - t)
        t = time.perf_counter()
        slow = paper_partition_reference(graph, groups, args.iterations, random_state=args.seed)
        ref = time.perf_counter() - t
        print(f"{conn:<6} {best:>13.4f} {ref:>14.3f} {ref / best:>8.1f}x {str(np.array_equal(fast, slow)):>12}")


if __name__ == "__main__":
    main()
