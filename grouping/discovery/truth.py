"""The geometric ground-truth grouping, derived from any MJCF.

"This grouping can be created by selecting a joint and then selecting all the muscles that
contribute to the joint" (paper sec. V-A). Automatically:

1. Joints are gathered by the body they move: all joints of one body form a joint group.
2. Joint groups are merged through active joint equality couplings (``joint1`` driven by
   ``joint2`` → one group). Locked joints (a joint equality without ``joint2``) never move and
   are dropped, as are joints with an empty range.
3. A muscle belongs to every joint group where its moment arm — its tendon Jacobian
   ``∂l/∂q`` with respect to any DOF of the group — is non-zero (``|J| > rtol · max|J|`` of
   that muscle) at any of ``n_postures`` random postures. Root free/slide joints move the
   whole body rigidly, so their moment arms vanish and they drop out by themselves.
4. Joint groups holding no muscle are dropped; a group is named after its body (the
   lowest-numbered body of a merged group).

A polyarticular muscle is listed in each of its groups. Muscles of no group (a tendon that
no joint lengthens) are reported by :func:`derive_truth` with a warning.

**The identifiable grouping** (:func:`identifiable_truth`). A grouping is a set of muscle sets,
so two joint groups crossed by exactly the same muscles (two joints of one finger under the
same tendons) are one group to any method that groups muscles, whatever data it sees: the
second copy of the set carries nothing. The identifiable truth merges every such family into
one group named ``"a+b"``; its size is the *identifiable N* (:func:`identifiable_n`), which
``--groups auto`` is scored against, beside the geometric N (the joint groups).
"""
from __future__ import annotations

import logging

import mujoco
import numpy as np

from musclegym.kinematics import joint_dofs, spanned_dofs
from musclegym.model import MuscleInfo, body_groups_path

logger = logging.getLogger(__name__)

__all__ = ["joint_groups", "derive_truth", "bundled_truth", "same_grouping",
           "polyarticular", "muscle_groups", "identical_groups", "identifiable_truth", "identifiable_n"]


def _body_name(model: mujoco.MjModel, b: int) -> str:
    return model.body(b).name or f"body{b}"


def joint_groups(model: mujoco.MjModel) -> list[tuple[str, list[int]]]:
    """Joint groups ``(name, [joint ids])``: joints by body, merged through couplings (the
    connected components of the body graph whose edges are the active joint couplings)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    locked: set[int] = set()
    edges: list[tuple[int, int]] = []
    for e in range(model.neq):
        if int(model.eq_type[e]) != int(mujoco.mjtEq.mjEQ_JOINT) or not model.eq_active0[e]:
            continue
        j1, j2 = int(model.eq_obj1id[e]), int(model.eq_obj2id[e])
        if j2 < 0:
            locked.add(j1)
            continue
        edges.append((int(model.jnt_bodyid[j1]), int(model.jnt_bodyid[j2])))
    rows, cols = (np.asarray(x, dtype=int) for x in zip(*edges)) if edges else (np.zeros(0, int),) * 2
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(model.nbody, model.nbody))
    _, component = connected_components(graph, directed=False)
    root = {}  # component -> its lowest-numbered body, which names the group
    for b in range(model.nbody):
        root.setdefault(int(component[b]), b)
    groups: dict[int, list[int]] = {}
    for j in range(model.njnt):
        if j in locked:
            continue
        if model.jnt_limited[j] and model.jnt_range[j, 1] <= model.jnt_range[j, 0]:
            continue
        groups.setdefault(root[int(component[int(model.jnt_bodyid[j])])], []).append(j)
    return [(_body_name(model, r), joints) for r, joints in sorted(groups.items())]


def derive_truth(model: mujoco.MjModel, n_postures: int = 200, rtol: float = 1e-3,
                 seed: int = 0) -> dict[str, list[str]]:
    """Ground-truth groups ``{group name: [muscle names]}`` of any model (see module doc)."""
    info = MuscleInfo.from_model(model)
    jgroups = joint_groups(model)
    active = spanned_dofs(model, info.tendon_ids, n_postures, rtol, seed)
    out: dict[str, list[str]] = {}
    for name, joints in jgroups:
        dofs = [d for j in joints for d in joint_dofs(model, j)]
        members = [info.names[i] for i in np.flatnonzero(active[:, dofs].any(axis=1))] if dofs else []
        if members:
            key, k = name, 1
            while key in out:
                k += 1
                key = f"{name}_{k}"
            out[key] = members
    # Free/slide roots: their DOFs move everything rigidly; a muscle "active" only there
    # would be numerical noise, so moment arms of root free joints are ignored above only
    # through the tolerance. Report muscles left without a group.
    grouped = {m for ms in out.values() for m in ms}
    orphans = [m for m in info.names if m not in grouped]
    if orphans:
        logger.warning("no joint changes the length of %d muscle(s): %s", len(orphans), ", ".join(orphans))
    return out


def bundled_truth(body: str) -> dict[str, list[str]] | None:
    """The committed ``groups.json`` of a bundled body (None for other models)."""
    path = body_groups_path(body)
    if path is None or not path.is_file():
        return None
    from grouping.discovery.schemas import load_truth_json

    return load_truth_json(path)


def same_grouping(a: dict[str, list[str]], b: dict[str, list[str]]) -> bool:
    """True if two groupings hold the same member sets (group names ignored)."""
    return sorted(sorted(g) for g in a.values()) == sorted(sorted(g) for g in b.values())


def muscle_groups(truth: dict[str, list[str]]) -> dict[str, list[str]]:
    """Muscle → the groups it is listed in (truth order), for every muscle of the truth."""
    where: dict[str, list[str]] = {}
    for g, ms in truth.items():
        for m in ms:
            if g not in where.setdefault(m, []):
                where[m].append(g)
    return where


def polyarticular(truth: dict[str, list[str]]) -> dict[str, list[str]]:
    """Muscle → the groups it is listed in, for muscles listed in more than one group."""
    return {m: gs for m, gs in muscle_groups(truth).items() if len(gs) > 1}


def identical_groups(truth: dict[str, list[str]]) -> list[list[str]]:
    """Families (2 or more) of true groups with exactly the same muscle set, in truth order."""
    by_set: dict[frozenset, list[str]] = {}
    for g, ms in truth.items():
        by_set.setdefault(frozenset(ms), []).append(g)
    return [gs for gs in by_set.values() if len(gs) > 1]


def identifiable_truth(truth: dict[str, list[str]]) -> tuple[dict[str, list[str]], list[dict]]:
    """The truth with every family of identical muscle sets merged (module doc).

    Returns ``(groups, merged)``: ``groups`` keeps the truth's order (a merged group sits where
    its first member was, named ``"a+b"``); ``merged`` lists ``{"group", "joint_groups",
    "reason"}`` for each merge, empty when every group is identifiable."""
    families = {g: gs for gs in identical_groups(truth) for g in gs}
    groups: dict[str, list[str]] = {}
    merged: list[dict] = []
    for g, ms in truth.items():
        family = families.get(g)
        if family is None:
            groups[g] = list(ms)
        elif family[0] == g:
            name = "+".join(family)
            groups[name] = list(ms)
            merged.append({"group": name, "joint_groups": list(family),
                           "reason": f"crossed by exactly the same {len(ms)} muscle(s): no grouping "
                                     "of muscles can tell them apart"})
    return groups, merged


def identifiable_n(truth: dict[str, list[str]]) -> int:
    """The number of distinct muscle sets among the true groups (the identifiable N)."""
    return len({frozenset(ms) for ms in truth.values()})
