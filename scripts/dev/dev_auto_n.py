"""Development experiment: which criterion makes ``--groups auto`` land on the identifiable N?
(issue 16, item 2; docs/results.md, "Groups on heavily polyarticular bodies".)

For each development body — the realistic presets (``envs_assets.synthetic.realistic_spec``:
hand, shoulder, generic) and the default generator at polyarticular fractions ``--p`` — the
default ``MuscleGrouper`` is fitted once with ``n_groups="auto"`` on its posture babbling, which
leaves the ICA source shares (``source_shares_``); then only the choice of N
(:func:`grouping.discovery.overlap.choose_n_groups`) is re-run for each candidate setting of its
second pass (source clusters per group, the power of the muscle weights, or none) and of its
gap (difference or ratio of successive dendrogram heights); two more candidates read N off the
fitted affinity instead (the eigengap of its normalized Laplacian). Each N is compared with the body's
identifiable N (:func:`grouping.discovery.truth.identifiable_truth`).

Prints, per candidate and body family, the share of bodies within 1 of the identifiable N and
the mean signed error; writes every row to ``--out``. Keep the seeds in the development ranges
(presets 10–99, default generator 0–99); the report seeds are 1000 and up.

    python scripts/dev/dev_auto_n.py --out out/dev_auto_n.json
"""
from __future__ import annotations

import dataclasses
import logging
import os
from dataclasses import dataclass

import numpy as np

#: (name, choose_n_groups keywords); the first is the shipped default
CANDIDATES = (
    ("default (2 clusters, power 2)", {}),
    ("no second pass", {"reweight": False}),
    ("2 clusters, power 4", {"reweight_power": 4.0}),
    ("3 clusters, power 2", {"reweight_clusters": 3, "reweight_power": 2.0}),
    ("4 clusters, power 2", {"reweight_clusters": 4, "reweight_power": 2.0}),
    ("2 clusters, power 1", {"reweight_power": 1.0}),
    ("2 clusters, power 3", {"reweight_power": 3.0}),
    ("2 clusters, power 6", {"reweight_power": 6.0}),
    ("2 clusters, power 8", {"reweight_power": 8.0}),
    ("3 clusters, power 4", {"reweight_clusters": 3, "reweight_power": 4.0}),
    ("default, ratio gap", {"log_heights": True}),
    ("3 clusters, ratio gap", {"reweight_clusters": 3, "log_heights": True}),
    ("no second pass, ratio gap", {"reweight": False, "log_heights": True}),
)


@dataclass
class Args:
    first_seed: int = 10
    """First body seed (development: below 100)."""
    seeds: int = 4
    presets: tuple[str, ...] = ("hand", "shoulder", "generic")
    preset_sizes: tuple[int, ...] = (40, 120)
    p: tuple[float, ...] = (0.2, 0.4, 0.6, 0.8)
    """Polyarticular fractions of the default generator's bodies (none: leave them out)."""
    default_sizes: tuple[int, ...] = (50, 200)
    samples: int = 20_000
    n_jobs: int = 1
    out: str = "out/dev_auto_n.json"


#: candidates read from the fitted affinity instead of the ICA sources: the largest gap between
#: successive eigenvalues of its normalized Laplacian (the textbook spectral-clustering rule),
#: as a difference or as a ratio
AFFINITY_CANDIDATES = ("affinity eigengap", "affinity eigengap, ratio")


def _affinity_eigengaps(affinity: np.ndarray, max_groups: int) -> dict[str, int]:
    from scipy.linalg import eigh
    from scipy.sparse.csgraph import laplacian

    hi = max(2, min(int(max_groups), len(affinity) - 1))
    ev = eigh(laplacian(np.asarray(affinity, dtype=np.float64), normed=True), eigvals_only=True,
              subset_by_index=[0, hi])
    ks = np.arange(2, hi + 1)  # N = k: the gap between eigenvalues k − 1 and k (0-based, ascending)
    diff = ev[ks] - ev[ks - 1]
    ratio = ev[ks] / np.maximum(ev[ks - 1], 1e-3)
    return {AFFINITY_CANDIDATES[0]: int(ks[np.argmax(diff)]), AFFINITY_CANDIDATES[1]: int(ks[np.argmax(ratio)])}


def _body(cell, size: int, seed: int, samples: int) -> dict:
    from envs_assets.synthetic import benchmark_body
    from grouping.discovery.babbling import babble
    from grouping.discovery.estimator import MuscleGrouper
    from grouping.discovery.overlap import choose_n_groups
    from grouping.discovery.spatial import muscle_distances
    from grouping.discovery.truth import identifiable_truth
    from musclegym.model import muscle_names

    logging.disable(logging.WARNING)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    model, truth = benchmark_body(cell, size, seed)
    names = muscle_names(model)
    X = babble(model, samples, seed=seed).lengths
    est = MuscleGrouper("auto", muscle_names=names, random_state=seed).fit(X, distances=muscle_distances(model))
    m = est.source_shares_.shape[0]
    max_groups = max(1, m // int(est.min_x))
    ns = {name: int(choose_n_groups(est.source_shares_, max_groups=max_groups, **kw)[0]) for name, kw in CANDIDATES}
    ns.update(_affinity_eigengaps(est.affinity_, max_groups))
    if ns[CANDIDATES[0][0]] != est.n_groups_:
        raise RuntimeError(f"{cell}/{size}/{seed}: the default candidate gives {ns[CANDIDATES[0][0]]}, "
                           f"the estimator chose {est.n_groups_}")
    return {"cell": cell, "size": size, "seed": seed, "N_ident": len(identifiable_truth(truth["groups"])[0]),
            "N_true": len(truth["groups"]), "N": ns}


def main(argv: list[str] | None = None) -> list[dict]:
    import tyro
    from joblib import Parallel, delayed
    from tqdm.auto import tqdm

    from musclegym.io import atomic_write_json

    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])
    if args.first_seed + args.seeds > 100:
        raise SystemExit(f"--first-seed {args.first_seed} --seeds {args.seeds}: keep development seeds below 100")
    jobs = [(c, n, s) for c in args.presets for n in args.preset_sizes for s in range(args.first_seed, args.first_seed + args.seeds)]
    jobs += [(p, n, s) for p in args.p for n in args.default_sizes for s in range(args.first_seed, args.first_seed + args.seeds)]
    rows = Parallel(n_jobs=args.n_jobs)(delayed(_body)(c, n, s, args.samples) for c, n, s in tqdm(jobs, desc="bodies"))
    families = sorted({str(r["cell"]) if isinstance(r["cell"], str) else "default generator" for r in rows},
                      key=lambda f: (f == "default generator", f))
    header = "| candidate | " + " | ".join(f"{f}: within 1, N − N_ident" for f in families) + " | all: within 1 |"
    lines = [header, "|---" * (len(families) + 2) + "|"]
    for name in [c for c, _ in CANDIDATES] + list(AFFINITY_CANDIDATES):
        cells = []
        for f in families:
            fam = [r for r in rows if (r["cell"] if isinstance(r["cell"], str) else "default generator") == f]
            err = np.array([r["N"][name] - r["N_ident"] for r in fam])
            cells.append(f"{np.mean(np.abs(err) <= 1):.0%}, {err.mean():+.1f} ± {err.std():.1f}")
        every = np.mean([abs(r["N"][name] - r["N_ident"]) <= 1 for r in rows])
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {every:.0%} |")
    print("\n".join(lines))
    atomic_write_json(args.out, {"args": dataclasses.asdict(args), "candidates": {**dict(CANDIDATES), **{c: "affinity" for c in AFFINITY_CANDIDATES}}, "rows": rows,
                                 "table": "\n".join(lines)})
    return rows


if __name__ == "__main__":
    main()
