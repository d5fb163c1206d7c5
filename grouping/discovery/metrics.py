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

For polyarticular bodies, where A_k alone is fooled (one small proposed group can "match"
many true groups at once), two more measures:

* *pair consistency* (PC, :func:`pair_consistency`): balanced accuracy over the muscle pairs
  the truth decides. A *positive* pair is two monoarticular muscles of one true group: they
  must share a proposed group. A *negative* pair is two muscles that share no true group
  (a muscle of no true group is negative with every other): they must share no proposed
  group. Every other pair (a polyarticular muscle with a member of one of its groups) is
  free. "Share" means any common group, so overlapping proposals are judged fairly.
  PC = ½ (positives kept together / positives + negatives kept apart / negatives); with only
  one kind of pair it is that kind's rate. One big group scores exactly 0.5, all singletons
  0.5 too.
* *matched A_k* (mA_k, :func:`matched_accuracy`): A_k where each proposed group serves at
  most one true group. The one-to-one matching minimises the total difference count (the
  A_k difference above: missing monoarticular muscles + intruders) with
  ``scipy.optimize.linear_sum_assignment``; with fewer proposed groups than true ones, the
  true groups left without a partner count as misses.

For overlapping proposals, how many of the memberships a polyarticular muscle has are found
(issue 16): :func:`membership_rates` — under the same one-to-one matching, *membership recall*
(MR) is the share of true memberships ``(muscle, G)`` with the muscle in G's partner, *membership
precision* (MP) the share of proposed memberships ``(muscle, P)`` whose P is matched to a true
group holding the muscle (memberships of an unmatched proposed group are all wrong), and polyMR
is MR over the polyarticular muscles' memberships only. :func:`group_table` is the per-group
account behind all of it: for each proposed group its partner, the true groups it covers, and
which muscles are missing or extra.

Arguments follow scikit-learn's order: ``(truth_groups, proposed_groups)``; proposed groups are
lists of muscle names (or a label array with ``muscle_names``), or a mapping name → muscles
(a muscle may be in several groups).
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from grouping.discovery.truth import muscle_groups

__all__ = ["group_differences", "accuracy", "adjusted_rand", "consistency_rates", "as_groups",
           "pair_consistency", "matched_differences", "matched_accuracy", "polyarticular_rates",
           "membership_rates", "group_table", "merged_groups", "all_rates"]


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
    return {m: set(gs) for m, gs in muscle_groups(truth).items()}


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


def _universe(truth_groups: Mapping[str, Sequence[str]], proposed: list[list[str]],
              muscle_names: Sequence[str] | None) -> list[str]:
    if muscle_names is not None:
        names = [str(m) for m in muscle_names]
        if len(set(names)) != len(names):
            dup = next(m for m in names if names.count(m) > 1)
            raise ValueError(f"muscle_names lists muscle {dup!r} twice")
        known = set(names)
        for g, ms in truth_groups.items():
            for m in ms:
                if m not in known:
                    raise ValueError(f"true group {g!r} holds muscle {m!r}, not in muscle_names")
        for p in proposed:
            for m in p:
                if m not in known:
                    raise ValueError(f"a proposed group holds muscle {m!r}, not in muscle_names")
        return names
    seen: dict[str, None] = {}
    for ms in truth_groups.values():
        seen.update(dict.fromkeys(ms))
    for p in proposed:
        seen.update(dict.fromkeys(p))
    return list(seen)


def _indicator(groups: list[Sequence[str]], index: dict[str, int]):
    """Sparse ``muscles × groups`` 0/1 membership matrix (float32)."""
    from scipy import sparse

    rows, cols = [], []
    for k, g in enumerate(groups):
        for m in set(g):
            rows.append(index[m])
            cols.append(k)
    data = np.ones(len(rows), dtype=np.float32)
    return sparse.csr_matrix((data, (rows, cols)), shape=(len(index), len(groups)), dtype=np.float32)


def pair_consistency(truth_groups: Mapping[str, Sequence[str]], proposed_groups,
                     muscle_names: Sequence[str] | None = None, *, chunk: int = 512) -> float:
    """Pair consistency (PC): balanced accuracy over the pairs the truth decides (module doc).

    ``muscle_names`` is the set of muscles judged (default: every muscle named in the truth or
    the proposal); a label array as ``proposed_groups`` needs it. Pairs are counted in row
    blocks of ``chunk`` muscles, so memory stays ``O(chunk × n)`` for 10,000 muscles.
    Raises ``ValueError`` if the truth decides no pair at all.
    """
    proposed = as_groups(proposed_groups, muscle_names)
    names = _universe(truth_groups, proposed, muscle_names)
    index = {m: i for i, m in enumerate(names)}
    T = _indicator([list(ms) for ms in truth_groups.values()], index)
    P = _indicator(proposed, index)
    n_true = np.asarray(T.sum(axis=1)).ravel()
    Td, Pd = T.toarray(), P.toarray()
    mono = np.where(n_true == 1, Td.argmax(axis=1), -1)  # the one true group of a monoarticular
    pos = pos_ok = neg = neg_ok = 0
    iu_all = np.arange(len(names))
    for a in range(0, len(names), chunk):
        b = min(a + chunk, len(names))
        upper = iu_all[None, :] > iu_all[a:b, None]  # each pair once, no diagonal
        share_t = (Td[a:b] @ Td.T) > 0
        share_p = (Pd[a:b] @ Pd.T) > 0
        m = mono[a:b, None]
        positive = upper & (m >= 0) & (m == mono[None, :])
        negative = upper & ~share_t
        pos += int(positive.sum())
        pos_ok += int((positive & share_p).sum())
        neg += int(negative.sum())
        neg_ok += int((negative & ~share_p).sum())
    rates = [x / n for x, n in ((pos_ok, pos), (neg_ok, neg)) if n]
    if not rates:
        raise ValueError("pair consistency: the truth decides no muscle pair "
                         f"({len(names)} muscle(s), no two monoarticular in one group, none apart)")
    return float(np.mean(rates))


def matched_differences(truth_groups: Mapping[str, Sequence[str]], proposed_groups,
                        muscle_names: Sequence[str] | None = None) -> dict[str, tuple[int | None, int | None]]:
    """One-to-one matching of true to proposed groups: ``{true group: (proposed index, diff)}``.

    ``diff`` is the A_k difference count (missing monoarticular muscles + intruders); the
    matching minimises the total over the matched pairs (``linear_sum_assignment``). With
    fewer proposed groups than true ones, the true groups left over get ``(None, None)``:
    they are matched to nothing and count as misses in :func:`matched_accuracy`.
    """
    from scipy.optimize import linear_sum_assignment

    proposed = as_groups(proposed_groups, muscle_names)
    if not truth_groups:
        return {}
    names = _universe(truth_groups, proposed, muscle_names)
    index = {m: i for i, m in enumerate(names)}
    tnames = list(truth_groups)
    T = _indicator([list(truth_groups[g]) for g in tnames], index)
    P = _indicator(proposed, index)
    n_true = np.asarray(T.sum(axis=1)).ravel()
    Tmono = T.multiply((n_true == 1)[:, None].astype(np.float32)).tocsc()
    mono_size = np.asarray(Tmono.sum(axis=0)).ravel()
    p_size = np.asarray(P.sum(axis=0)).ravel()
    mono_in = (Tmono.T @ P).toarray()  # |mono(G) ∩ P|
    all_in = (T.T.tocsr() @ P).toarray()  # |G ∩ P|
    diff = (mono_size[:, None] - mono_in) + (p_size[None, :] - all_in)
    rows, cols = linear_sum_assignment(diff)
    out: dict[str, tuple[int | None, int | None]] = {g: (None, None) for g in tnames}
    for r, c in zip(rows, cols):
        out[tnames[r]] = (int(c), int(round(diff[r, c])))
    return out


def matched_accuracy(truth_groups: Mapping[str, Sequence[str]], proposed_groups, k: int = 0,
                     muscle_names: Sequence[str] | None = None) -> float:
    """Matched ``A_k`` (mA_k): fraction of true groups whose one-to-one partner differs by ≤ k."""
    diffs = matched_differences(truth_groups, proposed_groups, muscle_names)
    return float(np.mean([d is not None and d <= k for _, d in diffs.values()])) if diffs else 0.0


def polyarticular_rates(truth_groups: Mapping[str, Sequence[str]], proposed_groups,
                        muscle_names: Sequence[str] | None = None, *, matched: dict | None = None) -> dict[str, float]:
    """``{"PC", "mA0", "mA1", "mA2"}`` for a proposed grouping (overlapping or not); ``matched``:
    its :func:`matched_differences`, when the caller has it already."""
    if matched is None:
        matched = matched_differences(truth_groups, proposed_groups, muscle_names)
    diffs = np.array([np.inf if d is None else d for _, d in matched.values()])
    out = {"PC": pair_consistency(truth_groups, proposed_groups, muscle_names)}
    out.update({f"mA{k}": float(np.mean(diffs <= k)) if diffs.size else 0.0 for k in (0, 1, 2)})
    return out


def membership_rates(truth_groups: Mapping[str, Sequence[str]], proposed_groups,
                     muscle_names: Sequence[str] | None = None, *, matched: dict | None = None) -> dict[str, float]:
    """``{"MP", "MR", "polyMR"}``: membership precision, recall, and the recall of the
    polyarticular muscles' memberships, under :func:`matched_differences`' matching (module doc;
    ``matched``: that matching, when the caller has it already).
    A rate with nothing to count (no proposed membership, no polyarticular muscle) is 1.0."""
    proposed = [set(p) for p in as_groups(proposed_groups, muscle_names)]
    if matched is None:
        matched = matched_differences(truth_groups, proposed_groups, muscle_names)
    where = _membership(truth_groups)
    partner = {g: (proposed[c] if c is not None else set()) for g, (c, _) in matched.items()}
    true_of = {c: set(truth_groups[g]) for g, (c, _) in matched.items() if c is not None}
    found = [(m in partner[g], len(where[m]) > 1) for g, ms in truth_groups.items() for m in set(ms)]
    n_proposed = sum(len(p) for p in proposed)
    right = sum(len(p & true_of.get(c, set())) for c, p in enumerate(proposed))
    poly = [ok for ok, is_poly in found if is_poly]
    return {"MP": right / n_proposed if n_proposed else 1.0,
            "MR": float(np.mean([ok for ok, _ in found])) if found else 1.0,
            "polyMR": float(np.mean(poly)) if poly else 1.0}


def _holds_half(pset: set, members: set) -> bool:
    return bool(members) and 2 * len(pset & members) >= len(members)


def group_table(truth_groups: Mapping[str, Sequence[str]], proposed_groups,
                muscle_names: Sequence[str] | None = None,
                proposed_names: Sequence[str] | None = None) -> list[dict]:
    """Why each group scored as it did: one row per proposed group, then one per true group
    left without a partner.

    A proposed group's row: ``group`` (its name), ``size``, ``match`` (its one-to-one partner,
    or None), ``difference`` (the A_k count to it), ``covers`` (every true group it holds at
    least half of — of its own, monoarticular muscles, or of all its muscles for a group with
    none of its own; more than one means it merged them), ``missing`` (the partner's monoarticular
    muscles it lacks: they count in the difference), ``missing_shared`` (the partner's
    polyarticular muscles it lacks: free for A_k, missed memberships for MR), ``extra`` (its
    muscles the partner does not hold). A row for an unmatched true group has ``group`` None,
    ``match`` that group and all its muscles missing.
    """
    proposed = as_groups(proposed_groups, muscle_names)
    names = list(proposed_names) if proposed_names is not None else [f"group{k}" for k in range(len(proposed))]
    if len(names) != len(proposed):
        raise ValueError(f"{len(names)} proposed_names for {len(proposed)} proposed groups")
    matched = matched_differences(truth_groups, proposed, muscle_names)
    partner_of = {c: g for g, (c, _) in matched.items() if c is not None}
    where = _membership(truth_groups)

    def lacking(g: str, pset: set) -> dict[str, list[str]]:
        gone = [m for m in truth_groups[g] if m not in pset]
        return {"missing": [m for m in gone if len(where[m]) == 1],
                "missing_shared": [m for m in gone if len(where[m]) > 1]}

    own = {g: {m for m in ms if len(where[m]) == 1} for g, ms in truth_groups.items()}
    rows = []
    for c, members in enumerate(proposed):
        pset = set(members)
        g = partner_of.get(c)
        gset = set(truth_groups[g]) if g is not None else set()
        covers = [t for t in truth_groups if _holds_half(pset, own[t] or set(truth_groups[t]))]
        rows.append({"group": names[c], "size": len(pset), "match": g,
                     "difference": matched[g][1] if g is not None else None, "covers": covers,
                     **(lacking(g, pset) if g is not None else {"missing": [], "missing_shared": []}),
                     "extra": [m for m in members if m not in gset]})
    for g, (c, _) in matched.items():
        if c is None:
            rows.append({"group": None, "size": 0, "match": g, "difference": None, "covers": [],
                         **lacking(g, set()), "extra": []})
    return rows


def _mean_abs_corr(Z: np.ndarray, a: list[int], b: list[int]) -> float | None:
    """Mean |correlation| between the standardised columns ``a`` and ``b`` of ``Z``."""
    block = np.abs(Z[:, a].T @ Z[:, b]) / max(len(Z), 1)
    if a == b:
        block = block[~np.eye(len(a), dtype=bool)]
    return float(block.mean()) if block.size else None


def merged_groups(truth_groups: Mapping[str, Sequence[str]], table: Sequence[Mapping],
                  lengths: np.ndarray | None = None,
                  muscle_names: Sequence[str] | None = None) -> list[dict]:
    """The proposed groups of a :func:`group_table` that cover two or more true groups, each
    with why its true groups may look alike in the data: ``{"group", "true_groups", "reason"}``.

    The reason names what the truth alone shows (muscles the true groups share, a true group
    with no muscle of its own) and, given the babbled ``lengths`` (samples × muscles, columns
    in ``muscle_names`` order), how strongly the true groups' own (monoarticular) muscles'
    lengths correlate across the groups against within them."""
    where = _membership(truth_groups)
    X = None
    index = {}
    if lengths is not None:
        if muscle_names is None:
            raise ValueError("lengths need muscle_names (their column order)")
        X = np.asarray(lengths)
        index = {m: i for i, m in enumerate(muscle_names)}
    out = []
    for row in table:
        covered = list(row["covers"])
        if row["group"] is None or len(covered) < 2:
            continue
        sets = [set(truth_groups[g]) for g in covered]
        shared = set.intersection(*sets)
        union = set.union(*sets)
        own = {g: [m for m in truth_groups[g] if len(where[m]) == 1] for g in covered}
        parts = [f"they share {len(shared)} of their {len(union)} muscles" if shared
                 else "they share no muscle"]
        ownless = [g for g in covered if not own[g]]
        if ownless:
            verb = "has no muscle of its own" if len(ownless) == 1 else "have no muscle of their own"
            parts.append(f"{', '.join(ownless)} {verb} (every muscle that moves "
                         f"{'it' if len(ownless) == 1 else 'them'} moves another group too)")
        if X is not None:
            idx = {g: [index[m] for m in own[g] if m in index] for g in covered}
            full = [g for g in covered if idx[g]]
            cols = sorted({i for g in full for i in idx[g]})
            Z = X[:, cols].astype(np.float64)  # only the columns compared: 10,000 muscles stay cheap
            sd = Z.std(axis=0)
            Z = (Z - Z.mean(axis=0)) / np.where(sd > 0, sd, 1.0)
            at = {c: k for k, c in enumerate(cols)}
            idx = {g: [at[i] for i in idx[g]] for g in full}
            across = [_mean_abs_corr(Z, idx[a], idx[b]) for i, a in enumerate(full) for b in full[i + 1:]]
            within = [w for g in full if (w := _mean_abs_corr(Z, idx[g], idx[g])) is not None]
            if across:
                parts.append(f"their own muscles' lengths correlate |r| {np.mean(across):.2f} across the "
                             f"groups" + (f" ({np.mean(within):.2f} within)" if within else ""))
        out.append({"group": row["group"], "true_groups": covered, "reason": "; ".join(parts)})
    return out


def all_rates(truth_groups: Mapping[str, Sequence[str]], proposed_groups,
              muscle_names: Sequence[str] | None = None) -> dict[str, float]:
    """The paper's A0/A1/A2 and ARI (:func:`consistency_rates`), PC and mA0/mA1/mA2, and the
    membership rates MP/MR/polyMR (:func:`membership_rates`)."""
    groups = as_groups(proposed_groups, muscle_names)
    out = consistency_rates(truth_groups, groups)
    matched = matched_differences(truth_groups, groups, muscle_names)  # one matching for both
    out.update(polyarticular_rates(truth_groups, groups, muscle_names, matched=matched))
    out.update(membership_rates(truth_groups, groups, muscle_names, matched=matched))
    return out
