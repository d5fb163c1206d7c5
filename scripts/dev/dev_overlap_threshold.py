"""Development experiment: which share makes a polyarticular muscle a member of a second group, and
when should the memberships move a muscle's primary group? (issue 16, overlap recall;
docs/grouping.md §4 and §5.)

For each synthetic development body (seeds 0–99 only; ``--p`` takes polyarticular fractions of
the default generator and the realistic presets' names, ``hand``, ``shoulder``, ``generic``),
``MuscleGrouper`` is fitted once with its defaults (the identifiable N, scored against the
identifiable truth: joint groups with identical muscle sets count once) with its primary
reassignment off (``reassign_margin=inf``); then the overlap stage alone is re-run for each
candidate ``reassign_margin`` × ``overlap_threshold`` × ``overlap_min_r2`` × ``overlap_distance``: the spectral partition
corrected by :func:`grouping.discovery.overlap.reassign_primary` (its moves under the same distance
and dependence tests as the extra memberships), then
:func:`grouping.discovery.overlap.overlapping_groups` with the fitted ICA shares, the path
distances and the lengths — its distance and dependence tests as in the estimator. Each grouping
is scored on membership recall and precision (MR, MP, polyMR) and PC / mA1
(:func:`grouping.discovery.metrics.all_rates`). Prints the means per candidate and polyarticular
fraction (or preset); writes every row to ``--out``.

    python scripts/dev/dev_overlap_threshold.py --first-seed 40 --seeds 6 --out out/dev_overlap.json
    python scripts/dev/dev_overlap_threshold.py --p hand shoulder generic --sizes 40 120 --first-seed 10 \
        --seeds 8 --margins inf 0.3 0.5 --thresholds 0.1 0.3 --min-r2s 0.02 0.05 --distances 3 inf
"""
from __future__ import annotations

import dataclasses
import itertools
import logging
import os
from dataclasses import dataclass

import numpy as np

from grouping.discovery.overlap import SOURCE_PURITY

THRESHOLDS = (0.05, 0.1, 0.15, 0.2, 0.3)
SCORES = ("MR", "polyMR", "MP", "PC", "mA1")


@dataclass
class Args:
    first_seed: int = 40
    """First synthetic body seed (keep within the development range 0–99)."""
    seeds: int = 6
    sizes: tuple[int, ...] = (50, 200)
    p: tuple[float | str, ...] = (0.2, 0.4, 0.6, 0.8)
    """Polyarticular fractions of the default generator, or realistic preset names."""
    samples: int = 20_000
    thresholds: tuple[float, ...] = THRESHOLDS
    margins: tuple[float, ...] = (float("inf"),)
    """Candidate ``reassign_margin`` values (inf: the spectral partition as it is)."""
    min_r2s: tuple[float, ...] = (0.02,)
    """Candidate ``overlap_min_r2`` values."""
    purities: tuple[float, ...] = (SOURCE_PURITY,)
    """Candidate ``source_purity`` values (a source counts for a group holding ≥ this part of its loading mass)."""
    r2_joins: tuple[float, ...] = (float("inf"),)
    """Candidate ``overlap_r2_join`` values (inf: the share alone decides)."""
    distances: tuple[float, ...] = (3.0,)
    """Candidate ``overlap_distance`` values (inf: no distance test), for the reassignment and the
    extra memberships alike, as in the estimator."""
    n_jobs: int = 2
    out: str = "out/dev_overlap.json"


def _candidate(margin: float, threshold: float, min_r2: float, distance: float, r2_join: float = float("inf"),
               purity: float = SOURCE_PURITY) -> str:
    join = "" if r2_join == float("inf") else f" / r2_join {r2_join:g}"
    pure = "" if purity == SOURCE_PURITY else f" / purity {purity:g}"  # the default's names stay short
    return f"margin {margin:g} / threshold {threshold:g} / min_r2 {min_r2:g} / distance {distance:g}{join}{pure}"


def _body(p: float | str, size: int, seed: int, samples: int, thresholds, margins=(float("inf"),),
          min_r2s=(0.02,), distances=(3.0,), r2_joins=(float("inf"),), purities=(SOURCE_PURITY,)) -> dict:
    from envs_assets.synthetic import benchmark_body
    from grouping.discovery.babbling import babble
    from grouping.discovery.estimator import MuscleGrouper
    from grouping.discovery.metrics import all_rates
    from grouping.discovery.overlap import overlap_memberships, overlapping_groups, reassign_primary
    from grouping.discovery.spatial import muscle_distances
    from grouping.discovery.truth import identifiable_truth
    from grouping.discovery.validate import split_unmoved
    from musclegym.model import muscle_names

    logging.disable(logging.WARNING)
    model, truth = benchmark_body(p, size, seed)
    truth = {"groups": identifiable_truth(truth["groups"])[0]}  # identical muscle sets count once
    names = muscle_names(model)
    X = babble(model, samples, seed=seed).lengths
    moved, _ = split_unmoved(X, names)
    X, names = X[:, moved], [names[i] for i in moved]
    d = muscle_distances(model)[np.ix_(moved, moved)]
    est = MuscleGrouper(len(truth["groups"]), muscle_names=names, random_state=seed,
                        reassign_margin=float("inf")).fit(X, distances=d)
    out = {}
    for margin, min_r2, distance, purity in itertools.product(margins, min_r2s, distances, purities):
        labels, moves = reassign_primary(est.source_shares_, est.labels_, float(margin), float(purity),
                                         min_size=int(est.min_x), distances=d, max_distance=float(distance),
                                         lengths=X, min_r2=float(min_r2), random_state=seed)
        memb = overlap_memberships(est.source_shares_, labels, float(purity))
        for t, r2_join in itertools.product(thresholds, r2_joins):
            groups = overlapping_groups(memb, labels, float(t), distances=d, max_distance=float(distance),
                                        lengths=X, min_r2=float(min_r2), random_state=seed, r2_join=float(r2_join))
            r = all_rates(truth["groups"], [[names[i] for i in g] for g in groups], names)
            out[_candidate(margin, t, min_r2, distance, r2_join, purity)] = {**{k: float(r[k]) for k in SCORES},
                                                                     "moves": int(moves)}
    return dict(p=p, size=size, seed=seed, out=out)


def main(argv: list[str] | None = None) -> int:
    import tyro
    from joblib import Parallel, delayed

    from musclegym.io import atomic_write_json

    args = tyro.cli(Args, args=argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if args.first_seed < 0 or args.first_seed + args.seeds > 100:
        raise SystemExit("development seeds are 0–99: the report seeds (≥ 1000) must not choose anything")
    rows = Parallel(n_jobs=args.n_jobs)(delayed(_body)(p, size, args.first_seed + k, args.samples, args.thresholds,
                                                       args.margins, args.min_r2s, args.distances, args.r2_joins,
                                                       args.purities)
                                        for size in args.sizes for p in args.p for k in range(args.seeds))
    print("mean " + " / ".join(SCORES) + " per candidate and p (synthetic development bodies)")
    for name in rows[0]["out"]:
        cells = []
        for p in args.p:
            cs = [r["out"][name] for r in rows if r["p"] == p]
            cells.append(" / ".join(f"{np.mean([c[k] for c in cs]):.3f}" for k in SCORES))
        print(f"  {name}   " + "   ".join(f"{p if isinstance(p, str) else f'p={p:.1f}'}: {c}"
                                          for p, c in zip(args.p, cells)))
    atomic_write_json(args.out, {"args": dataclasses.asdict(args), "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
