"""Control groupings: what a grouped learner gets when the groups carry no structure.

A comparison that credits the groups must beat the same learner on groupings that keep
everything but the groups' meaning:

* :func:`random_groups_like` — the same number of groups of the same sizes, muscles assigned
  at random (seeded): the same parameter count and action layout, no functional relation.
* :func:`singleton_groups` — one muscle per group: per-muscle networks and commands, no
  sharing at all.
* :func:`whole_body_group` — the other extreme: one group of every muscle. Under group commands
  (:class:`~grouping.learn.commands.GroupCommandAction`) it gives whole-body PCA synergies, the
  synergy action space without any grouping (a dense policy over them is the "synergies, no
  groups" baseline).

Both return plain ``group → muscles`` partitions in model order, which every grouped wrapper
and policy accepts.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

__all__ = ["GROUPING_CONTROLS", "random_groups_like", "singleton_groups", "whole_body_group", "control_groups"]

#: The control groupings :func:`control_groups` builds.
GROUPING_CONTROLS = ("none", "random", "singletons", "whole")


def random_groups_like(groups: Mapping[str, Sequence[str]], seed: int = 0) -> dict[str, list[str]]:
    """The muscles of the partition ``groups`` shuffled into groups of the same sizes and names."""
    names = [g for g in groups]
    sizes = [len(groups[g]) for g in names]
    muscles = [m for g in names for m in groups[g]]
    if len(set(muscles)) != len(muscles):
        raise ValueError("random_groups_like needs a partition (a muscle is listed in two groups)")
    perm = np.random.default_rng(seed).permutation(len(muscles))
    shuffled = [muscles[i] for i in perm]
    out, start = {}, 0
    for g, k in zip(names, sizes):
        out[g] = shuffled[start:start + k]
        start += k
    return out


def singleton_groups(muscle_names: Sequence[str]) -> dict[str, list[str]]:
    """One group per muscle, named after it."""
    return {m: [m] for m in muscle_names}


def whole_body_group(muscle_names: Sequence[str]) -> dict[str, list[str]]:
    """One group, ``"whole_body"``, of every muscle in model order."""
    return {"whole_body": list(muscle_names)}


def control_groups(control: str, groups: Mapping[str, Sequence[str]], muscle_names: Sequence[str],
                   seed: int = 0) -> dict[str, list[str]]:
    """``groups`` itself (``"none"``), or the control grouping named by ``control``."""
    if control == "none":
        return {g: list(m) for g, m in groups.items()}
    if control == "random":
        return random_groups_like(groups, seed)
    if control == "singletons":
        return singleton_groups(muscle_names)
    if control == "whole":
        return whole_body_group(muscle_names)
    raise ValueError(f"unknown grouping control {control!r}: choose from {', '.join(GROUPING_CONTROLS)}")
