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
muscle) and whether the muscle is polyarticular. A ``share<0.05`` miss is also split by what the
body itself says (``/ joints<0.05`` or ``/ joints>=0.05``): the part of the muscle's length
variance that G's own joint angles explain (:func:`_joint_shares`, from the generator's
``joints`` per group, on postures drawn apart from the babbling). Below 0.05 the joint group
hardly moves the muscle (a tiny moment arm): no method that reads lengths can list it there. Wrong proposed memberships are split into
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


def _joint_shares(model, muscles: list[int], joints: list[list[str]], seed: int, n: int = 5000) -> list[float]:
    """For each muscle (actuator index) and its joint names: R² of its length on a cubic in each of
    those joints' angles plus their pairwise products, on ``n`` postures drawn independently (under
    posture babbling the joints are independent, so this is the part of the length's variance the
    joints explain on their own)."""
    import mujoco

    from musclegym.kinematics import muscle_lengths_at, sample_postures
    from musclegym.model import muscle_actuator_ids

    rng = np.random.default_rng(seed + 7919)  # apart from the babbling's stream
    qpos = sample_postures(model, n, rng)
    lengths = muscle_lengths_at(model, qpos, muscle_actuator_ids(model))
    out = []
    for i, names in zip(muscles, joints):
        adr = [int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)]) for j in names]
        q = qpos[:, adr]
        cols = [q, q ** 2, q ** 3] + [q[:, [a]] * q[:, [b]] for a in range(len(adr)) for b in range(a + 1, len(adr))]
        A = np.column_stack([np.ones(n), *cols])
        y = lengths[:, i] - lengths[:, i].mean()
        resid = y - A @ np.linalg.lstsq(A, y, rcond=None)[0]
        out.append(float(1.0 - resid.var() / max(y.var(), 1e-300)))
    return out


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
    all_names = list(names)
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
    joints_of = dict(truth.get("joints", []))
    missed, found, pending, small = Counter(), 0, [], []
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
            elif cause == "share<0.05" and joints_of:
                small.append((m, g, f"{cause} / {primary} / {'poly' if poly else 'mono'}"))
            else:
                missed[f"{cause} / {primary} / {'poly' if poly else 'mono'}"] += 1
    if small:
        joints = [[j for part in g.split("+") for j in joints_of[part]] for _, g, _ in small]
        shares = _joint_shares(model, [all_names.index(m) for m, _, _ in small], joints, seed)
        for (_, _, key), share in zip(small, shares):
            missed[f"{key} / {'joints<0.05' if share < 0.05 else 'joints>=0.05'}"] += 1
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
