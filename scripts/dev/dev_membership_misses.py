"""Development diagnostic: why are true memberships missed, and where do the wrong ones come from?
(issue 16, overlap recall; docs/grouping.md §4, seventh round.)

For each synthetic development body (seeds 0–99 only; ``--p`` takes polyarticular fractions of the
default generator and the realistic presets' names), ``MuscleGrouper`` is fitted with its defaults
(the identifiable N, scored against the identifiable truth) and every true membership
``(muscle, G)`` is looked up in G's one-to-one partner
(:func:`grouping.discovery.metrics.matched_differences`, as MR counts it). A missed one is put
down to the first test it fails, in the order the estimator applies them:

* ``unmoved``: the muscle never moved during babbling and is in no group;
* ``unmatched``: G has no partner at all;
* ``share<0.05`` / ``share0.05-<threshold>``: the partner's sources explain too little of the
  muscle's variance (``memberships_``);
* ``distance``: the share is enough, but the muscle's path centre is farther than
  ``overlap_distance`` spacings from the partner (:func:`grouping.discovery.overlap.near_groups`);
* ``dependence``: the partner's members do not explain it (``dependence_r2`` < ``overlap_min_r2``);
* ``other``: it passes all three (the ``min_x`` guard of the reassignment, say).

Each is split by whether the muscle's primary group is right (``prim_ok``: its partner holds the
muscle) and whether the muscle is polyarticular. Wrong proposed memberships are split into
primary ones (the muscle's own group) and extra ones. Prints the counts per p (or preset); writes
them to ``--out``.

    python scripts/dev/dev_membership_misses.py --p hand shoulder generic --sizes 40 120 --first-seed 10 --seeds 4
"""
from __future__ import annotations

import dataclasses
import logging
import os
from collections import Counter
from dataclasses import dataclass

import numpy as np


@dataclass
class Args:
    first_seed: int = 10
    """First synthetic body seed (keep within the development range 0–99)."""
    seeds: int = 4
    sizes: tuple[int, ...] = (40, 120)
    p: tuple[float | str, ...] = ("hand", "shoulder", "generic")
    """Polyarticular fractions of the default generator, or realistic preset names."""
    samples: int = 20_000
    overlap_distance: float | None = None
    """The estimator's overlap_distance (default: its default)."""
    n_jobs: int = 2
    out: str = "out/dev_membership_misses.json"


def _cause(share: float, near: float, est) -> str | None:
    """The first of the share and distance tests a membership fails (None: it passes both)."""
    if share < 0.05:
        return "share<0.05"
    if share < est.overlap_threshold:
        return f"share0.05-{est.overlap_threshold:g}"
    if near > est.overlap_distance:
        return "distance"
    return None


def _body(p: float | str, size: int, seed: int, samples: int, overlap_distance: float | None = None) -> dict:
    from envs_assets.synthetic import benchmark_body
    from grouping.discovery.babbling import babble
    from grouping.discovery.estimator import MuscleGrouper
    from grouping.discovery.metrics import all_rates, matched_differences
    from grouping.discovery.overlap import dependence_r2, near_groups
    from grouping.discovery.spatial import muscle_distances
    from grouping.discovery.truth import identifiable_truth
    from grouping.discovery.validate import split_unmoved
    from musclegym.model import muscle_names

    logging.disable(logging.WARNING)
    model, truth = benchmark_body(p, size, seed)
    true_groups = identifiable_truth(truth["groups"])[0]
    names = muscle_names(model)
    X = babble(model, samples, seed=seed).lengths
    moved, _ = split_unmoved(X, names)
    X, names = X[:, moved], [names[i] for i in moved]
    d = muscle_distances(model)[np.ix_(moved, moved)]
    kwargs = {} if overlap_distance is None else {"overlap_distance": float(overlap_distance)}
    est = MuscleGrouper(len(true_groups), muscle_names=names, random_state=seed, **kwargs).fit(X, distances=d)
    index = {n: i for i, n in enumerate(names)}
    labels = est.labels_
    groups = [{index[m] for m in ms} for ms in est.groups_.values()]
    matched = matched_differences(true_groups, [[names[i] for i in g] for g in groups], names)
    partner_of = {c: g for g, (c, _) in matched.items() if c is not None}
    where: dict[str, set] = {}
    for g, ms in true_groups.items():
        for m in ms:
            if m in index:
                where.setdefault(m, set()).add(g)
    near = near_groups(d, labels)
    missed, found, pending = Counter(), 0, []
    for g, ms in true_groups.items():
        c = matched[g][0]
        for m in ms:
            if m not in index:
                missed["unmoved"] += 1  # left out before grouping: in no group
                continue
            i, poly = index[m], len(where[m]) > 1
            if c is not None and i in groups[c]:
                found += 1
                continue
            if c is None:
                missed[f"unmatched / {'poly' if poly else 'mono'}"] += 1
                continue
            primary = "prim_ok" if partner_of.get(int(labels[i])) in where[m] else "prim_wrong"
            cause = _cause(float(est.memberships_[i, c]), float(near[i, c]), est)
            if cause is None:
                pending.append((i, c, primary, poly))
            else:
                missed[f"{cause} / {primary} / {'poly' if poly else 'mono'}"] += 1
    if pending:
        r2 = dependence_r2(X, labels, est.memberships_, [(i, c) for i, c, _, _ in pending], random_state=seed)
        for i, c, primary, poly in pending:
            cause = "dependence" if r2[(i, c)] < est.overlap_min_r2 else "other"
            missed[f"{cause} / {primary} / {'poly' if poly else 'mono'}"] += 1
    wrong = Counter()
    for c, members in enumerate(groups):
        for i in members:
            if partner_of.get(c) not in where[names[i]]:
                wrong["primary" if labels[i] == c else "extra"] += 1
    rates = all_rates(true_groups, list(est.groups_.values()), names)
    return dict(p=p, size=size, seed=seed, found=found, missed=dict(missed), wrong=dict(wrong),
                MR=float(rates["MR"]), MP=float(rates["MP"]))


def main(argv: list[str] | None = None) -> int:
    import tyro
    from joblib import Parallel, delayed

    from musclegym.io import atomic_write_json

    args = tyro.cli(Args, args=argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if args.first_seed < 0 or args.first_seed + args.seeds > 100:
        raise SystemExit("development seeds are 0–99: the report seeds (≥ 1000) must not choose anything")
    rows = Parallel(n_jobs=args.n_jobs)(delayed(_body)(p, size, args.first_seed + k, args.samples, args.overlap_distance)
                                        for p in args.p for size in args.sizes for k in range(args.seeds))
    for p in args.p:
        cell = [r for r in rows if r["p"] == p]
        missed, wrong = Counter(), Counter()
        for r in cell:
            missed.update(r["missed"])
            wrong.update(r["wrong"])
        found = sum(r["found"] for r in cell)
        total = found + sum(missed.values())
        label = p if isinstance(p, str) else f"p={p:.1f}"
        print(f"{label}: {total} true memberships, {found} found ({found / max(total, 1):.3f}); "
              f"wrong: {dict(wrong)}")
        for cause, n in missed.most_common():
            print(f"  {n:5d}  {cause}")
    atomic_write_json(args.out, {"args": dataclasses.asdict(args), "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
