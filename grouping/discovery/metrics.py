"""Consistency of a proposed grouping with the geometric ground truth (paper sec. V-A).

``A_k`` is the fraction (0–1; the paper prints percent) of true groups ``G`` for which some
proposed group ``P`` differs by at most ``k`` muscles, counting

* the *monoarticular* muscles of ``G`` (listed in no other true group) missing from ``P``, and
* the muscles in ``P`` that do not belong to ``G`` (neither monoarticular in ``G`` nor a
  polyarticular muscle that lists ``G``);

a polyarticular muscle of ``G`` may be in ``P`` or not without penalty ("for muscles that
span two groups, it is acceptable to belong to either group"). ``k`` = 0, 1, 2.

The adjusted Rand index (scikit-learn) needs one true label per muscle: a polyarticular
muscle takes whichever of its true groups overlaps most with the proposed group holding it
(ties: the first listed), so it is never penalised for either choice; a muscle of no true
group gets a label of its own.

Arguments follow scikit-learn's order: ``(truth_groups, proposed_groups)``; proposed groups are
lists of muscle names (or a label array with ``muscle_names``).
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

__all__ = ["group_differences", "accuracy", "adjusted_rand", "consistency_rates", "as_groups"]


def as_groups(proposed, muscle_names: Sequence[str] | None = None) -> list[list[str]]:
    """Proposed groups as lists of names, from lists of names/indices, a mapping, or labels."""
    if isinstance(proposed, Mapping):
        return [[str(m) for m in g] for g in proposed.values()]
    items = list(proposed)
    if items and all(np.isscalar(x) and not isinstance(x, str) for x in items):  # a label array
        if muscle_names is None:
            raise ValueError("a label array needs muscle_names")
        if len(items) != len(muscle_names):
            raise ValueError(f"{len(items)} labels for {len(muscle_names)} muscles")
        out: dict = {}
        for name, g in zip(muscle_names, items):
            out.setdefault(g, []).append(str(name))
        return list(out.values())
    groups = []
    for g in items:
        if isinstance(g, str):
            raise ValueError("proposed groups must be lists of muscles, not strings")
        names = [m if isinstance(m, str) else muscle_names[int(m)] if muscle_names is not None else m
                 for m in g]
        if not all(isinstance(m, str) for m in names):
            raise ValueError("groups of muscle indices need muscle_names")
        groups.append(names)
    return groups


def _membership(truth: Mapping[str, Sequence[str]]) -> dict[str, set[str]]:
    where: dict[str, set[str]] = {}
    for g, ms in truth.items():
        for m in ms:
            where.setdefault(m, set()).add(g)
    return where


def group_differences(truth_groups: Mapping[str, Sequence[str]], proposed_groups) -> dict[str, int]:
    """For each true group, the smallest difference count over the proposed groups."""
    proposed = [set(p) for p in as_groups(proposed_groups)]
    where = _membership(truth_groups)
    out = {}
    for g, members in truth_groups.items():
        members = set(members)
        mono = {m for m in members if len(where[m]) == 1}
        best = None
        for p in proposed:
            diff = len(mono - p) + len(p - members)
            best = diff if best is None else min(best, diff)
        out[g] = best if best is not None else len(mono)
    return out


def accuracy(truth_groups: Mapping[str, Sequence[str]], proposed_groups, k: int = 0) -> float:
    """``A_k``: fraction of true groups matched with at most ``k`` differences."""
    diffs = group_differences(truth_groups, proposed_groups)
    return float(np.mean([d <= k for d in diffs.values()])) if diffs else 0.0


def adjusted_rand(truth_groups: Mapping[str, Sequence[str]], proposed_groups) -> float:
    """Adjusted Rand index with polyarticular muscles given their best-overlapping true group."""
    from sklearn.metrics import adjusted_rand_score

    proposed = [list(p) for p in as_groups(proposed_groups)]
    where = _membership(truth_groups)
    order = list(truth_groups)
    truth_sets = {g: set(ms) for g, ms in truth_groups.items()}
    y_true, y_pred = [], []
    for k, p in enumerate(proposed):
        pset = set(p)
        for m in p:
            gs = [g for g in order if g in where.get(m, ())]
            if not gs:
                label = f"__none__{m}"
            else:
                label = max(gs, key=lambda g: (len(truth_sets[g] & pset), -order.index(g)))
            y_true.append(label)
            y_pred.append(k)
    return float(adjusted_rand_score(y_true, y_pred))


def consistency_rates(truth_groups: Mapping[str, Sequence[str]], proposed_groups) -> dict[str, float]:
    """``{"A0", "A1", "A2", "ARI"}`` for a proposed grouping."""
    diffs = group_differences(truth_groups, proposed_groups)
    vals = np.array(list(diffs.values()))
    out = {f"A{k}": float(np.mean(vals <= k)) for k in (0, 1, 2)}
    out["ARI"] = adjusted_rand(truth_groups, proposed_groups)
    return out
