"""Benchmark: Algorithm 1, vectorised (grouping.discovery.partition.paper_partition) vs a plain
per-vertex Python loop (paper_partition_reference, defined here: the pseudo-code as it reads, also
the reference tests/test_partition.py checks the library against), same seed → same labels.

    python scripts/bench/bench_partition.py [--body musashi] [--latent 30] [--iterations 30000]

Uses the body's real muscle distances and a quickly trained AutoEncoder's W (few epochs; the
speed of Algorithm 1 does not depend on how good W is). Prints per-variant times and ratios.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import tyro
import torch

from grouping.discovery.partition import RelationalGraph, _Draws, _initial_labels, _max_attempts, check_feasible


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


def paper_partition_reference(graph: RelationalGraph, n_groups: int, n_iter: int = 30000,
                              alpha: float = 10.0, min_x: int = 2, min_z: int = 1,
                              random_state=None) -> np.ndarray:
    """Algorithm 1 as a plain per-vertex Python loop, written as the pseudo-code reads.

    The benchmark's baseline and the test's reference (``tests/test_partition.py``): it draws
    from the same stream as :func:`~grouping.discovery.partition.paper_partition` (the
    library's ``_Draws`` and ``_initial_labels``), so for a seed both return the same labels.
    """
    rng = np.random.default_rng(random_state)
    n_x, n_z, G = graph.n_x, graph.n_z, int(n_groups)
    V = n_x + n_z
    check_feasible(n_x, n_z, G, min_x, min_z)
    labels = _initial_labels(rng, n_x, n_z, G, min_x).tolist()
    draws = _Draws(rng, V, G, n_iter)
    F = graph.func.tolist() if graph.func is not None else None
    S = graph.spac.tolist() if graph.spac is not None else None
    bipartite = graph.func_kind == "bipartite"

    def has_func_edge(v: int, w: int) -> bool:
        if v == w:
            return False
        return (v < n_x) != (w < n_x) if bipartite else (v < n_x and w < n_x)

    it = attempts = 0
    vs, us, gs = draws.next_block()
    k = 0
    while it < n_iter:
        if k == len(vs):
            vs, us, gs = draws.next_block()
            k = 0
        v, u, g_rand = vs[k], us[k], gs[k]
        k += 1
        attempts += 1
        if attempts > _max_attempts(n_iter):
            break
        cur = labels[v]
        members = [w for w in range(V) if labels[w] == cur]
        n_xv = sum(1 for w in members if w < n_x)
        n_zv = len(members) - n_xv
        if v < n_x and (n_xv <= min_x or n_xv <= n_zv + 1):
            continue
        if v >= n_x and n_zv <= min_z:
            continue
        if u < it / n_iter:
            best, best_g = -np.inf, 0
            for g in range(G):
                f_sum, f_n, s_sum = 0.0, 0, 0.0
                for w in range(V):
                    if labels[w] != g or w == v:
                        continue
                    if F is not None and has_func_edge(v, w):
                        f_sum += F[v][w]
                        f_n += 1
                    if S is not None and v < n_x and w < n_x:
                        s_sum += S[v][w]
                s = (f_sum / f_n if f_n else 0.0) if F is not None else 0.0
                s += alpha * s_sum if S is not None else 0.0
                if s > best:
                    best, best_g = s, g
            new = best_g
        else:
            new = g_rand
        labels[v] = new
        it += 1
    return np.asarray(labels, dtype=np.int64)


def main(argv: list[str] | None = None) -> None:
    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0],
                    config=(tyro.conf.FlagCreatePairsOff,))
    torch.set_num_threads(1)
    from grouping.discovery.babbling import babble
    from grouping.discovery.functional import AutoEncoderConnection
    from grouping.discovery.partition import build_graph, paper_partition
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
