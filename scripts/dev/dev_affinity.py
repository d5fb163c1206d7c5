"""Development experiment: how should the functional and spatial connections be combined, at what
spatial scale, and how strict is the overlap's dependence test? (issue 8; docs/grouping.md §4.)

For each synthetic development body (seeds in 0–99 only) and, as a check that chooses nothing,
each bundled humanoid trial (posture and dynamic babbling), ``MuscleGrouper`` is fitted with each
candidate muscle affinity (its parameters ``combine``, ``spatial_floor``, ``spatial_scale``,
``source_weight``, ``source_floor``; the script rebuilds no stage by hand) and scored (PC, mA1, A0) on its partition (``primary_``) and
with the default ICA overlap on top (``groups_``), together with the eigengap λ_{N+1} − λ_N of each
affinity's normalized Laplacian (the textbook rule for a kernel scale: pick the largest gap).
Candidates: ``gated`` ``(|corr| + floor)·exp(-(d/σ)²)`` and ``additive``
``|corr| + floor·exp(-(d/σ)²)`` (σ in median distances), and |corr| alone. Prints a table per
p, the eigengap rule's pick and the humanoids' A0; then, for the default affinity, the overlap
with its dependence test at several ``min_r2`` (:func:`grouping.discovery.overlap.dependence_r2`;
0 = no test). Writes every row to ``--out``.

    python scripts/dev/dev_affinity.py --first-seed 30 --seeds 10 --out out/dev_affinity.json

The between-source term (session 2026-12-24 d; docs/grouping.md §4, "Fourth round") was chosen
with ``--first-seed 10 --seeds 4 --sizes 40 120 --presets hand shoulder generic --humanoid-modes
posture --candidates ...`` and ``--first-seed 30 --seeds 5 --sizes 50 200 --humanoids
--candidates ...``; there the humanoids' trials were a constraint (a candidate had to keep them
at A0 = 100 %), not only a check.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: name → MuscleGrouper parameters of the affinity; None: |corr| alone. The between-source term
#: (``source_weight``, ``source_floor``; :func:`grouping.discovery.affinity.add_source_affinity`)
#: is off in the rows that came before it (session 2026-12-24 d) and on in the rows that say so.
CANDIDATES: dict[str, dict | None] = {
    **{f"{c} {f} σ={k:g}": dict(combine=c, spatial_floor=f, spatial_scale=k, source_weight=0.0)
       for c, f, k in (("gated", 0.2, 1.0), ("gated", 0.2, 2.0), ("gated", 0.2, 4.0), ("gated", 0.2, 8.0))},
    "|corr|": None,
    **{f"additive {f} σ={k:g}": dict(combine="additive", spatial_floor=f, spatial_scale=k, source_weight=0.0)
       for f, k in ((0.2, 1.0), (0.1, 1.0), (0.05, 1.0), (0.1, 0.5), (0.1, 2.0), (0.4, 1.0), (0.8, 1.0), (0.4, 2.0))},
    **{f"additive 0.2 σ=1 + sources {w:g}/{f:g}": dict(combine="additive", spatial_floor=0.2, spatial_scale=1.0,
                                                       source_weight=w, source_floor=f)
       for w in (0.5, 0.75, 1.0, 1.5) for f in (0.1, 0.25, 0.5)},
    **{f"additive 0.2 σ=1 + sources {w:g}/{f:g} isolated": dict(combine="additive", spatial_floor=0.2,
                                                                spatial_scale=1.0, source_weight=w, source_floor=f,
                                                                source_floor_rule="isolated")
       for w in (0.75, 1.0, 1.5) for f in (0.25, 0.5, 1.0)},
}
DEFAULT = "additive 0.2 σ=1 + sources 1/0.25"
MIN_R2 = (0.0, 0.005, 0.01, 0.02, 0.05, 0.1)


@dataclass
class Args:
    first_seed: int = 30
    """First synthetic body seed (keep within the development range 0–99)."""
    seeds: int = 10
    sizes: tuple[int, ...] = (50, 200)
    p: tuple[float, ...] = (0.0, 0.2, 0.4, 0.6, 0.8)
    presets: tuple[str, ...] = ()
    """Bodies with real models' traits instead of the p grid (kinds of
    :func:`envs_assets.synthetic.realistic_spec`: hand, shoulder, generic); rows carry the kind as p."""
    samples: int = 20_000
    humanoids: tuple[str, ...] = ("musashi", "kengoro")
    """Bundled bodies to check (posture 100,000 and dynamic 3000 samples, seeds 0–2); () to skip."""
    humanoid_modes: tuple[str, ...] = ("posture", "dynamic")
    """Babbling modes of the humanoid checks."""
    candidates: tuple[str, ...] = ()
    """Only these candidates (names of ``CANDIDATES``; the default is always run); () = all."""
    n_jobs: int = 2
    out: str = "out/dev_affinity.json"


def _candidates(lengths: np.ndarray, distances: np.ndarray, n_groups: int, seed: int, truth: dict,
                names: list[str], overlap: bool = True, only: tuple[str, ...] = ()):
    """Every candidate affinity as the estimator fits it: one ``MuscleGrouper`` per candidate
    (its distance noise, affinity, spectral partition and, with ``overlap``, its ICA overlap),
    scored on ``primary_`` (the partition alone) and ``groups_`` (with the overlap)."""
    from scipy.linalg import eigh
    from scipy.sparse.csgraph import laplacian

    from grouping.discovery.estimator import MuscleGrouper
    from grouping.discovery.functional import correlation_affinity
    from grouping.discovery.metrics import all_rates

    # the estimator's |corr|, computed once a body and passed to every fit
    F = correlation_affinity(lengths)

    def fit(cand, **params):
        conn = dict(connections="func", source_weight=0.0) if cand is None else dict(connections="both", **cand)
        est = MuscleGrouper(n_groups, muscle_names=names, method="spectral", overlap="ica" if overlap else "none",
                            random_state=seed, **conn, **params)
        return est.fit(lengths, distances=None if cand is None else distances, functional_weights=F)

    def rates(groups: dict) -> dict:
        r = all_rates(truth, list(groups.values()), names)
        return {k: float(r[k]) for k in ("PC", "mA1", "A0")}

    out = {}
    for name, cand in CANDIDATES.items():
        if only and name not in only:
            continue
        est = fit(cand)
        W = est.affinity_ + 1e-9  # what the spectral partition embeds
        np.fill_diagonal(W, 0.0)
        ev = eigh(laplacian(W, normed=True), eigvals_only=True, subset_by_index=[0, n_groups])
        row = dict(**rates(est.primary_), gap=float(ev[n_groups] - ev[n_groups - 1]))
        if overlap:
            row.update({f"{k}_overlap": v for k, v in rates(est.groups_).items()})
        if overlap and name == DEFAULT:  # the dependence test's threshold: the estimator at each min_r2
            by_tau = {tau: (est if tau == est.overlap_min_r2 else fit(cand, overlap_min_r2=tau)).groups_
                      for tau in MIN_R2}
            row["min_r2"] = {str(tau): rates(groups) for tau, groups in by_tau.items()}

            def extra(groups: dict) -> set[str]:  # memberships beyond the primary partition
                return {f"{m} → group {g[len('group'):]}" for g, members in groups.items()
                        for m in set(members) - set(est.primary_[g])}

            row["candidates"] = len(extra(by_tau[0.0]))  # min_r2 = 0 keeps every candidate
            row["rejected_at_default"] = sorted(extra(by_tau[0.0]) - extra(by_tau[0.02]))
        out[name] = row
    return out


def _synthetic(p: float | str, size: int, seed: int, samples: int, only: tuple[str, ...] = ()) -> dict:
    from envs_assets.synthetic import benchmark_body
    from grouping.discovery.truth import identifiable_truth
    from grouping.discovery.babbling import babble
    from grouping.discovery.spatial import muscle_distances
    from grouping.discovery.validate import split_unmoved
    from musclegym.model import muscle_names

    logging.disable(logging.WARNING)
    model, truth = benchmark_body(p, size, seed)
    truth["groups"] = identifiable_truth(truth["groups"])[0]  # identical muscle sets count once
    names = muscle_names(model)
    X = babble(model, samples, seed=seed).lengths
    moved, _ = split_unmoved(X, names)
    d = muscle_distances(model)[np.ix_(moved, moved)]
    out = _candidates(X[:, moved], d, len(truth["groups"]), seed, truth["groups"], [names[i] for i in moved],
                      only=only)
    return dict(kind="synthetic", p=p, size=size, seed=seed, out=out)


def _humanoid(body: str, mode: str, seed: int, only: tuple[str, ...] = ()) -> dict:
    from grouping.discovery.babbling import babble
    from grouping.discovery.spatial import muscle_distances
    from musclegym.model import body_groups_path, load_model, muscle_names

    logging.disable(logging.WARNING)
    model = load_model(body)
    truth = json.loads(Path(body_groups_path(body)).read_text())["groups"]
    X = babble(model, None, mode=mode, seed=seed).lengths  # 100,000 postures or 3000 dynamic samples
    # dynamic babbling groups without overlap (its joints move together through the dynamics)
    out = _candidates(X, muscle_distances(model), len(truth), seed, truth, muscle_names(model),
                      overlap=mode == "posture", only=only)
    return dict(kind="humanoid", body=body, mode=mode, seed=seed, out=out)


def main(argv: list[str] | None = None) -> int:
    import tyro
    from joblib import Parallel, delayed

    from musclegym.io import atomic_write_json

    args = tyro.cli(Args, args=argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if args.first_seed < 0 or args.first_seed + args.seeds > 100:
        raise SystemExit("development seeds are 0–99: the report seeds (≥ 1000) must not choose anything")
    unknown = [c for c in args.candidates if c not in CANDIDATES]
    if unknown:
        raise SystemExit(f"--candidates: unknown {', '.join(map(repr, unknown))}; known: {', '.join(CANDIDATES)}")
    chosen = tuple(c for c in CANDIDATES if not args.candidates or c in args.candidates or c == DEFAULT)
    jobs = [delayed(_synthetic)(p, size, args.first_seed + k, args.samples, chosen)
            for size in args.sizes for p in (args.presets or args.p) for k in range(args.seeds)]
    jobs += [delayed(_humanoid)(body, mode, seed, chosen) for body in args.humanoids for mode in args.humanoid_modes
             for seed in range(3)]
    rows = Parallel(n_jobs=args.n_jobs)(jobs)
    synth = [r for r in rows if r["kind"] == "synthetic"]
    pick = lambda r: max(chosen, key=lambda k: r["out"][k]["gap"])
    for suffix, title in (("", "the spectral partition alone"), ("_overlap", "with the default ICA overlap on top")):
        print(f"mean PC / mA1 per p, {title}")
        for name in list(chosen) + ["eigengap pick"]:
            cells = []
            for p in (args.presets or args.p):
                cs = [r["out"][pick(r) if name == "eigengap pick" else name] for r in synth if r["p"] == p]
                cells.append(f"{np.mean([c['PC' + suffix] for c in cs]):.3f} / {np.mean([c['mA1' + suffix] for c in cs]):.2f}"
                             if cs else "–")
            print(f"  {name:20s} " + "  ".join(f"p={p}: {c}" for p, c in zip(args.presets or args.p, cells)))
    if synth:
        print("eigengap picks: " + ", ".join(f"{k} {np.mean([pick(r) == k for r in synth]):.0%}"
                                             for k in chosen if any(pick(r) == k for r in synth)))
    for r in rows:
        if r["kind"] == "humanoid":
            key = "A0_overlap" if r["mode"] == "posture" else "A0"
            print(f"{r['body']} {r['mode']} seed {r['seed']}: A0 ({'with overlap' if r['mode'] == 'posture' else 'partition'}) " +
                  "  ".join(f"{k}: {r['out'][k][key]:.2f}" for k in chosen) + f"  eigengap picks {pick(r)}")
    print(f"the overlap's dependence test on {DEFAULT}: mean PC / mA1 per p (synthetic), A0 (humanoids, posture)")
    for tau in map(str, MIN_R2):
        cells = [f"{np.mean([r['out'][DEFAULT]['min_r2'][tau]['PC'] for r in synth if r['p'] == p]):.3f} / "
                 f"{np.mean([r['out'][DEFAULT]['min_r2'][tau]['mA1'] for r in synth if r['p'] == p]):.3f}"
                 for p in (args.presets or args.p) if any(r["p"] == p for r in synth)]
        hum = [f"{r['body']} {r['seed']}: {r['out'][DEFAULT]['min_r2'][tau]['A0']:.2f}" for r in rows
               if r["kind"] == "humanoid" and r["mode"] == "posture"]
        print(f"  min_r2 {tau:5s} " + "  ".join(cells) + ("  |  " + ", ".join(hum) if hum else ""))
    rejected = [(r, n) for r in rows if "rejected_at_default" in r["out"][DEFAULT] for n in r["out"][DEFAULT]["rejected_at_default"]]
    print(f"rejected at min_r2 = 0.02: {sum(1 for r, _ in rejected if r['kind'] == 'synthetic')} extra memberships on "
          f"{len(synth)} synthetic bodies; humanoids: " +
          "; ".join(f"{r['body']} {r['seed']}: {n}" for r, n in rejected if r["kind"] == "humanoid"))
    atomic_write_json(args.out, {"args": dataclasses.asdict(args), "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
