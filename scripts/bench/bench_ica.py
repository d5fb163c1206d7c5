"""Benchmark: the ICA of the overlap and the automatic N, FastICA against Picard-O, on the same lengths.

For each body it babbles once (posture mode, the default sample count of ``musclegym group``),
then runs :func:`grouping.discovery.overlap.source_shares` with each solver in turn
(``--repeats`` times, best kept, one BLAS thread as the estimator runs it) and prints the
seconds, their ratio, the automatic N each one's shares give
(:func:`grouping.discovery.overlap.choose_n_groups`) and how alike the two sets of shares are
(each source matched to its most similar one by the Hungarian method on the cosine of their
``√share`` profiles over the muscles). It also times Picard-O with python-picard's own ``tanh``
density in place of ``overlap``'s (the same arithmetic and sources, without an ``exp`` that
python-picard's numpy path computes and discards) and checks that the shares are the same::

    python scripts/bench/bench_ica.py                       # musashi, kengoro
    python scripts/bench/bench_ica.py --bodies musashi path/to/model.xml --synthetic 700
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from unittest import mock

import numpy as np
import tyro
from scipy.optimize import linear_sum_assignment

from grouping.discovery import overlap
from grouping.discovery.babbling import babble
from grouping.discovery.overlap import ICA_SOLVERS, choose_n_groups, source_shares
from grouping.discovery.pipeline import default_samples
from musclegym.model import load_model


@dataclass
class Args:
    bodies: tuple[str, ...] = ("musashi", "kengoro")
    """Bundled body names or MJCF paths."""
    synthetic: tuple[int, ...] = ()
    """Also synthetic bodies of these muscle counts (the generator's defaults, p = 0.4)."""
    samples: int | None = None
    """Babbling samples (default: musclegym group's, 100,000 postures)."""
    repeats: int = 2
    """Timing repeats per solver (the best is kept)."""
    seed: int = 0
    """Babbling and ICA seed."""


def _matched_cosine(a: np.ndarray, b: np.ndarray) -> float:
    """Mean cosine of matched √share columns (sources) of two share matrices."""
    pa, pb = np.sqrt(a), np.sqrt(b)
    pa, pb = pa / np.linalg.norm(pa, axis=0), pb / np.linalg.norm(pb, axis=0)
    cos = pa.T @ pb
    rows, cols = linear_sum_assignment(-cos)
    return float(cos[rows, cols].mean())


def _models(args: Args):
    for body in args.bodies:
        yield body, load_model(body)
    for size in args.synthetic:
        import mujoco

        from envs_assets.synthetic import benchmark_spec, make_synthetic_body

        xml, _ = make_synthetic_body(benchmark_spec(0.4, size, args.seed))
        yield f"synthetic {size}", mujoco.MjModel.from_xml_string(xml)


def _best_time(X: np.ndarray, solver: str, args: Args) -> tuple[float, np.ndarray]:
    """The best of ``args.repeats`` timings of :func:`source_shares` with ``solver``, and its shares."""
    best = np.inf
    for _ in range(args.repeats):
        start = time.perf_counter()
        shares = source_shares(X, solver=solver, random_state=args.seed)
        best = min(best, time.perf_counter() - start)
    return best, shares


def main(argv: list[str] | None = None) -> list[dict]:
    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])
    rows = []
    for name, model in _models(args):
        X = babble(model, args.samples or default_samples("posture", model.nu), seed=args.seed).lengths
        row: dict = {"body": name, "muscles": X.shape[1]}
        shares = {}
        for solver in ICA_SOLVERS:
            row[f"{solver}_s"], shares[solver] = _best_time(X, solver, args)
            # at most M // 2 groups: MuscleGrouper's bound at its default min_x = 2
            row[f"{solver}_n"] = choose_n_groups(shares[solver], max_groups=max(1, X.shape[1] // 2))[0]
        from picard.densities import Tanh

        with mock.patch.object(overlap, "_LogCosh", Tanh):  # the baseline: python-picard's density
            row["picard_tanh_s"], own_tanh = _best_time(X, "picard", args)
        row["picard_tanh_same"] = bool(np.array_equal(own_tanh, shares["picard"]))
        row["sources"] = shares["fastica"].shape[1]
        row["matched_cosine"] = _matched_cosine(shares["fastica"], shares["picard"])
        rows.append(row)
        print(f"{name:>14}: {row['muscles']} muscles, {row['sources']} sources; FastICA {row['fastica_s']:.2f} s "
              f"(auto N {row['fastica_n']}), Picard-O {row['picard_s']:.2f} s (auto N {row['picard_n']}); "
              f"FastICA / Picard-O = {row['fastica_s'] / row['picard_s']:.2f}x; "
              f"matched sources' cosine {row['matched_cosine']:.3f}; Picard-O with python-picard's tanh "
              f"{row['picard_tanh_s']:.2f} s ({row['picard_tanh_s'] / row['picard_s']:.2f}x, the same shares: "
              f"{row['picard_tanh_same']})", flush=True)
    return rows


if __name__ == "__main__":
    main()
