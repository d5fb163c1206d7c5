"""Development experiment: does the spatial term of the gated affinity help, and can its scale
be chosen from the data? (issue 8; the negative result of docs/grouping.md §4.)

For each synthetic development body (seeds in 0–99 only) and, as a check that chooses nothing,
each bundled humanoid trial, the spectral partition of the gated affinity
``(|corr| + 0.2)·exp(-(d/σ)²)`` at σ = 1, 2, 4 × the median distance and of |corr| alone is
scored (PC, mA1, A0), together with the eigengap λ_{N+1} − λ_N of each affinity's normalized
Laplacian (the textbook rule for a kernel scale: pick the largest gap). Prints a table per
p, the rule's pick and its scores; writes every row to ``--out``.

    python scripts/dev_spatial_scale.py --first-seed 20 --seeds 10 --out out/dev_spatial_scale.json
"""
from __future__ import annotations

import dataclasses
import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SCALES = (1.0, 2.0, 4.0, 8.0, None)  # None: |corr| alone


@dataclass
class Args:
    first_seed: int = 20
    """First synthetic body seed (keep within the development range 0–99)."""
    seeds: int = 10
    sizes: tuple[int, ...] = (50, 200)
    p: tuple[float, ...] = (0.0, 0.2, 0.4, 0.6, 0.8)
    samples: int = 20_000
    humanoids: tuple[str, ...] = ("musashi", "kengoro")
    """Bundled bodies to check (posture, 100,000 samples, seeds 0–2); () to skip."""
    n_jobs: int = 2
    out: str = "out/dev_spatial_scale.json"


def _candidates(lengths: np.ndarray, distances: np.ndarray, n_groups: int, seed: int, truth: dict, names: list[str]):
    from scipy.linalg import eigh
    from scipy.sparse.csgraph import laplacian

    from grouping.discovery.metrics import all_rates
    from grouping.discovery.overlap import overlap_memberships, overlapping_groups, source_shares
    from grouping.discovery.partition import baseline_partition, muscle_affinity
    from grouping.discovery.spatial import add_distance_noise

    d = add_distance_noise(distances, 0.1, seed)  # as the estimator does by default
    F = np.abs(np.corrcoef(lengths.T))
    # the default overlap on top of each partition (one ICA a body: the shares do not depend on σ)
    share = source_shares(lengths, random_state=seed)
    out = {}
    for scale in SCALES:
        A = muscle_affinity(F, d if scale else None, "both" if scale else "func", combine="gated",
                            spatial_floor=0.2, spatial_scale=scale or 1.0)
        W = A + 1e-9  # what the spectral partition embeds
        np.fill_diagonal(W, 0.0)
        ev = eigh(laplacian(W, normed=True), eigvals_only=True, subset_by_index=[0, n_groups])
        labels = baseline_partition("spectral", A, n_groups, random_state=seed)
        groups = [[names[i] for i in np.flatnonzero(labels == g)] for g in np.unique(labels)]
        rates = all_rates(truth, groups, names)
        over = overlapping_groups(overlap_memberships(share, labels), labels, distances=distances)
        rates_ov = all_rates(truth, [[names[i] for i in idx] for idx in over], names)
        out[str(scale)] = dict(PC=float(rates["PC"]), mA1=float(rates["mA1"]), A0=float(rates["A0"]),
                               PC_overlap=float(rates_ov["PC"]), mA1_overlap=float(rates_ov["mA1"]),
                               A0_overlap=float(rates_ov["A0"]), gap=float(ev[n_groups] - ev[n_groups - 1]))
    return out


def _synthetic(p: float, size: int, seed: int, samples: int) -> dict:
    import mujoco

    from envs_assets.synthetic import SyntheticBodySpec, make_synthetic_body
    from grouping.discovery.babbling import babble
    from grouping.discovery.spatial import muscle_distances
    from grouping.discovery.validate import split_unmoved
    from musclegym.model import muscle_names

    logging.disable(logging.WARNING)
    xml, truth = make_synthetic_body(SyntheticBodySpec(n_muscles=size, poly_fraction=p, n_unmoved=max(1, size // 50),
                                                       seed=seed))
    model = mujoco.MjModel.from_xml_string(xml)  # the generated body references no files
    names = muscle_names(model)
    X = babble(model, samples, seed=seed).lengths
    moved, _ = split_unmoved(X, names)
    d = muscle_distances(model)[np.ix_(moved, moved)]
    out = _candidates(X[:, moved], d, len(truth["groups"]), seed, truth["groups"], [names[i] for i in moved])
    return dict(kind="synthetic", p=p, size=size, seed=seed, out=out)


def _humanoid(body: str, seed: int) -> dict:
    from grouping.discovery.babbling import babble
    from grouping.discovery.spatial import muscle_distances
    from musclegym.model import body_groups_path, load_model, muscle_names

    logging.disable(logging.WARNING)
    model = load_model(body)
    truth = json.loads(Path(body_groups_path(body)).read_text())["groups"]
    X = babble(model, 100_000, seed=seed).lengths
    out = _candidates(X, muscle_distances(model), len(truth), seed, truth, muscle_names(model))
    return dict(kind="humanoid", body=body, seed=seed, out=out)


def main(argv: list[str] | None = None) -> int:
    import tyro
    from joblib import Parallel, delayed

    from musclegym.io import atomic_write_json

    args = tyro.cli(Args, args=argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if args.first_seed < 0 or args.first_seed + args.seeds > 100:
        raise SystemExit("development seeds are 0–99: the report seeds (≥ 1000) must not choose anything")
    jobs = [delayed(_synthetic)(p, size, args.first_seed + k, args.samples)
            for size in args.sizes for p in args.p for k in range(args.seeds)]
    jobs += [delayed(_humanoid)(body, seed) for body in args.humanoids for seed in range(3)]
    rows = Parallel(n_jobs=args.n_jobs)(jobs)
    keys = [str(s) for s in SCALES]
    pick = lambda r: max(keys, key=lambda k: r["out"][k]["gap"])
    print("mean PC / mA1 of the spectral partition; 'None' = |corr| alone; 'eigengap' = the largest-gap pick")
    for p in args.p:
        rs = [r for r in rows if r["kind"] == "synthetic" and r["p"] == p]
        cells = [f"σ={k}: {np.mean([r['out'][k]['PC'] for r in rs]):.3f} / {np.mean([r['out'][k]['mA1'] for r in rs]):.2f}"
                 for k in keys]
        picked = [r["out"][pick(r)] for r in rs]
        print(f"p={p:.1f} ({len(rs)} bodies)  " + "  ".join(cells) +
              f"  eigengap: {np.mean([c['PC'] for c in picked]):.3f} / {np.mean([c['mA1'] for c in picked]):.2f}")
    print("with the default overlap (ICA memberships) on top of each partition")
    for p in args.p:
        rs = [r for r in rows if r["kind"] == "synthetic" and r["p"] == p]
        print(f"p={p:.1f} ({len(rs)} bodies)  " + "  ".join(
            f"σ={k}: {np.mean([r['out'][k]['PC_overlap'] for r in rs]):.3f} / "
            f"{np.mean([r['out'][k]['mA1_overlap'] for r in rs]):.2f}" for k in keys))
    synth = [r for r in rows if r["kind"] == "synthetic"]
    print(f"eigengap picks |corr| alone on {np.mean([pick(r) == 'None' for r in synth]):.0%} of the synthetic bodies")
    for r in rows:
        if r["kind"] == "humanoid":
            print(f"{r['body']} seed {r['seed']}: A0 (overlapping) " +
                  "  ".join(f"σ={k}: {r['out'][k]['A0']:.2f} ({r['out'][k]['A0_overlap']:.2f})" for k in keys) +
                  f"  eigengap picks σ={pick(r)}")
    atomic_write_json(args.out, {"args": dataclasses.asdict(args), "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
