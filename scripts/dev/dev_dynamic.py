"""Development experiment: dynamic babbling's data collection and affinity (issue 16 item 6).

For each synthetic development body (realistic presets, seeds 10–13 by default; never the report
seeds ≥ 1000 nor ``../shared/models``), posture babbling (``--posture-samples``, the default
grouper) is the reference; each dynamic babbling variant (:data:`BABBLING`, overrides of
:class:`~grouping.discovery.babbling.DynamicConfig`) is recorded once and grouped by each grouper
variant (:data:`GROUPERS`, ``MuscleGrouper`` parameters), with the identifiable N given. Babbling
is cached under ``--cache`` (one ``.npy`` per body × variant × samples). Prints PC / mA1 per
preset and the gap to posture; writes every row to ``--out``.

The session of record (docs/results.md, "Dynamic babbling (item 6)") ran, each with
``--out runs/dev_dynamic/<name>.jsonl``::

    python scripts/dev/dev_dynamic.py --babbling default --groupers gated_none additive_none additive_ica gated_ica
    python scripts/dev/dev_dynamic.py --babbling default noise0 posture_noise0 posture_noise1mm --groupers gated_none additive_ica
    python scripts/dev/dev_dynamic.py --seeds 2 --babbling full_tension low_tension full_r10 low_r10 mid_r10 --groupers gated_none additive_ica
    python scripts/dev/dev_dynamic.py --seeds 2 --babbling full_r25 full_r10_m0 full_r10_kp2 --groupers additive_ica
    python scripts/dev/dev_dynamic.py --seeds 2 --babbling floor0_r10_m0 --groupers additive_ica gated_none
    python scripts/dev/dev_dynamic.py --seeds 2 --babbling floor002_full_r10_m0 --groupers additive_ica
"""
from __future__ import annotations

import json
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: name → DynamicConfig overrides; ``"mode": "posture"`` (with ``"noise_std"``) records postures
#: instead, to separate what the sample count and the noise cost from what the dynamics cost
BABBLING: dict[str, dict] = {
    "default": {},
    "noise0": dict(noise_std=0.0),
    "tp0.1": dict(target_period=0.1),
    "r10": dict(readings=10),
    "tp0.1_r5": dict(target_period=0.1, readings=5),
    "low_tension": dict(min_tension=0.0, max_tension=0.2, kp=1.0),
    "full_tension": dict(min_tension=0.0, max_tension=1.0),
    "full_r10": dict(min_tension=0.0, max_tension=1.0, readings=10),
    "full_r25": dict(min_tension=0.0, max_tension=1.0, readings=25),
    "full_r10_m0": dict(min_tension=0.0, max_tension=1.0, readings=10, range_margin=0.0),
    "full_r10_kp2": dict(min_tension=0.0, max_tension=1.0, readings=10, kp=2.0),
    "floor0_r10_m0": dict(min_tension=0.0, readings=10, range_margin=0.0),
    "floor002_full_r10_m0": dict(min_tension=0.02, max_tension=1.0, readings=10, range_margin=0.0),
    "low_r10": dict(min_tension=0.0, max_tension=0.2, kp=1.0, readings=10),
    "mid_r10": dict(min_tension=0.0, max_tension=0.4, kp=2.0, readings=10),
    "posture_noise0": dict(mode="posture", noise_std=0.0),
    "posture_noise1mm": dict(mode="posture", noise_std=0.001),
}
#: name → MuscleGrouper parameters (the first four without the between-source affinity: they
#: were measured before it existed)
GROUPERS: dict[str, dict] = {
    "gated_none": dict(combine="gated", overlap="none", source_weight=0.0),
    "additive_none": dict(combine="additive", overlap="none", source_weight=0.0),
    "additive_ica": dict(combine="additive", overlap="ica", source_weight=0.0),
    "gated_ica": dict(combine="gated", overlap="ica", source_weight=0.0),
    # with the between-source affinity (session 2026-12-24 d; gated_none_sources: the dynamic default since)
    "gated_none_sources": dict(combine="gated", overlap="none", source_weight=1.0),
    "additive_ica_sources": dict(combine="additive", overlap="ica", source_weight=1.0),
}


@dataclass
class Args:
    first_seed: int = 10
    """First synthetic body seed (development: below 1000)."""
    seeds: int = 4
    presets: tuple[str, ...] = ("hand", "shoulder", "generic")
    size: int = 80
    samples: int = 3000
    posture_samples: int = 20_000
    babbling: tuple[str, ...] = ("default",)
    groupers: tuple[str, ...] = ("gated_none", "additive_none", "additive_ica")
    cache: str = "runs/dev_dynamic/cache"
    out: str = "runs/dev_dynamic/rows.jsonl"


def _body(kind: str, size: int, seed: int):
    from envs_assets.synthetic import benchmark_body
    from grouping.discovery.truth import identifiable_truth

    model, truth = benchmark_body(kind, size, seed)
    return model, identifiable_truth(truth["groups"])[0]


def _lengths(model, kind, size, seed, variant, samples, cache: Path) -> tuple[np.ndarray, float]:
    from grouping.discovery.babbling import DynamicConfig, babble

    path = cache / f"{kind}_m{size}_s{seed}_{variant}_n{samples}.npy"
    if path.is_file():
        return np.load(path), float("nan")
    start = time.perf_counter()
    cfg = dict(BABBLING.get(variant, {}))
    if variant == "posture" or cfg.get("mode") == "posture":
        X = babble(model, samples, seed=seed, noise_std=cfg.get("noise_std", 0.0)).lengths
    else:
        X = babble(model, samples, mode="dynamic", seed=seed, dynamic=DynamicConfig(**cfg)).lengths
    seconds = time.perf_counter() - start
    path.parent.mkdir(parents=True, exist_ok=True)
    np.save(path, X)
    return X, seconds


def _fit(X, distances, truth, names, seed, params) -> dict:
    from grouping.discovery.estimator import MuscleGrouper
    from grouping.discovery.metrics import all_rates

    est = MuscleGrouper(len(truth), muscle_names=names, random_state=seed, **params)
    est.fit(X, distances=distances)
    r = all_rates(truth, list(est.groups_.values()), names)
    return {k: float(r[k]) for k in ("PC", "mA1", "MR", "MP")}


def main(argv=None) -> int:
    import tyro

    from grouping.discovery.spatial import muscle_distances
    from musclegym.model import muscle_names

    args = tyro.cli(Args, args=argv)
    logging.basicConfig(level=logging.WARNING)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if args.first_seed + args.seeds > 1000:
        raise SystemExit("development seeds only (< 1000)")
    cache, out = Path(args.cache), Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    with open(out, "a") as log:
        for kind in args.presets:
            for seed in range(args.first_seed, args.first_seed + args.seeds):
                model, truth = _body(kind, args.size, seed)
                names, distances = muscle_names(model), muscle_distances(model)
                X, _ = _lengths(model, kind, args.size, seed, "posture", args.posture_samples, cache)
                ref = _fit(X, distances, truth, names, seed, {})
                row = {"kind": kind, "seed": seed, "size": args.size, "samples": args.samples,
                       "posture": ref, "dynamic": {}}
                for b in args.babbling:
                    X, sec = _lengths(model, kind, args.size, seed, b, args.samples, cache)
                    for g in args.groupers:
                        row["dynamic"][f"{b}/{g}"] = {**_fit(X, distances, truth, names, seed, GROUPERS[g]),
                                                      "babble_s": sec}
                rows.append(row)
                log.write(json.dumps(row) + "\n")
                log.flush()
                print(kind, seed, f"posture PC={ref['PC']:.3f} mA1={ref['mA1']:.2f} |",
                      " ".join(f"{k} {v['PC']:.3f}/{v['mA1']:.2f}" for k, v in row["dynamic"].items()), flush=True)
    print("\nmean PC / mA1 (gap to posture PC)")
    keys = list(rows[0]["dynamic"])
    for kind in args.presets:
        rs = [r for r in rows if r["kind"] == kind]
        post = np.mean([r["posture"]["PC"] for r in rs])
        print(f"{kind}: posture {post:.3f} / {np.mean([r['posture']['mA1'] for r in rs]):.2f}")
        for k in keys:
            pc = np.mean([r["dynamic"][k]["PC"] for r in rs])
            print(f"   {k:40s} {pc:.3f} / {np.mean([r['dynamic'][k]['mA1'] for r in rs]):.2f}  ({pc - post:+.3f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
