"""Gymnasium wrappers that split a musclegym env's observation and action by muscle group.

A musclegym env describes its observation with ``observation_structure`` (ordered block name →
size) and ``per_muscle_observations`` (the blocks holding one value per muscle in model order).
:class:`GroupLayout` turns that description and a grouping (group name → muscle names) into
index arrays; the wrappers and :mod:`grouping.learn.policies` only use those arrays.

Groupings
---------
A grouping is a plain mapping group name → muscle names, a grouping file (a ``musclegym group``
result JSON — its best trial unless ``trial`` is given —, a file written by
``MuscleGrouper.save`` — ``groups`` the partition, ``overlapping_groups`` beside it —, or a
``groups.json`` ground truth), a result-shaped mapping (``{"groups": ..., "primary": ...,
"unmoved": [...]}``) or a :class:`Grouping` from :func:`read_grouping`.

* **Unmoved muscles.** Muscles a result lists as ``unmoved`` (their length never changed during
  babbling, so they were set aside before grouping) form one more group of their own, named
  :data:`UNMOVED_GROUP` (``"unmoved"``), placed after the others. A muscle listed as unmoved
  and in a group is an error.
* **Primary partition.** A result whose ``groups`` overlap (a polyarticular muscle in each group
  it moves) also carries a ``primary`` partition (every muscle in exactly one group); the
  partition is used unless ``read_grouping(..., partition="groups")`` asks for the overlapping
  groups.

Overlap rules
-------------
A muscle listed in two groups is resolved by ``overlap``:

``"auto"`` (default)
    ``"error"`` for a partition (a plain mapping, a result's ``primary``), ``"first"`` for a
    grouping documented to overlap (a ``groups.json`` ground truth, a result's ``groups``
    read with ``partition="groups"``).
``"first"``
    the muscle belongs to the first group (in the grouping's order) that lists it, for both
    observations and actions; the later groups lose it.
``"duplicate"``
    the muscle's observations go to every group that lists it; its action still belongs to the
    first group (each muscle is actuated exactly once).
``"error"``
    a muscle in two groups raises :class:`ValueError` naming the muscle and the groups.

Order
-----
Groups keep the grouping's order everywhere: ``GroupLayout.group_names``, the keys of the
``Dict`` observation and action spaces (built from an ``OrderedDict``, so Gymnasium does *not*
sort them — ``group2`` stays before ``group10``), the dicts the wrappers return, and therefore
``gymnasium.spaces.flatten`` of a grouped observation: the groups in grouping order, then
:data:`SHARED_KEY`. Muscles inside a group are always ordered as in the model, so the layout does
not depend on the order in which a grouping file lists them.
"""
from __future__ import annotations

import logging
import os
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces

# the one grouping reader (its unmoved muscles, trials and formats) lives with the file schemas
from grouping.discovery.schemas import UNMOVED_GROUP, Grouping, read_grouping
from musclegym.model import did_you_mean

logger = logging.getLogger(__name__)

__all__ = [
    "OverlapRule",
    "SHARED_KEY",
    "UNMOVED_GROUP",
    "Grouping",
    "read_grouping",
    "GroupLayout",
    "resolve_groups",
    "GroupedObservation",
    "GroupedAction",
]

OverlapRule = Literal["auto", "first", "duplicate", "error"]
SHARED_KEY = "shared"
_OVERLAP_RULES = ("auto", "first", "duplicate", "error")


def resolve_groups(
    groups: Mapping[str, Any] | str | os.PathLike | Grouping,
    muscle_names: Sequence[str],
    *,
    overlap: OverlapRule = "auto",
    trial: int | None = None,
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Validate ``groups`` against ``muscle_names`` and return (observation, action) indices.

    Unmoved muscles become the last group, :data:`UNMOVED_GROUP` (module docstring).

    Returns:
        Two dicts group name → muscle indices (sorted, model order), in grouping order. The first
        says which muscles each group *observes* (overlapping under ``overlap="duplicate"``);
        the second which muscles each group *actuates* (a partition of all muscles).

    Raises:
        ValueError: an unknown muscle, a muscle in no group, a muscle listed twice in a group, a
            group named ``"shared"``, a muscle both unmoved and grouped, or a muscle in two
            groups of a partition (``overlap="auto"`` on a partition, or ``"error"``); the
            message names the muscle and group(s).
    """
    if overlap not in _OVERLAP_RULES:
        raise ValueError(f"overlap must be one of {', '.join(_OVERLAP_RULES)}, not {overlap!r}")
    grouping = read_grouping(groups, trial=trial)
    mapping = grouping.with_unmoved()
    if overlap == "auto":
        overlap = "first" if grouping.overlapping else "error"
    if not mapping:
        raise ValueError(f"{grouping.source}: grouping is empty: it names no group")
    index = {name: i for i, name in enumerate(muscle_names)}
    if len(index) != len(muscle_names):
        raise ValueError("the env's muscle names are not unique")
    owners: dict[str, list[str]] = {}
    for group, muscles in mapping.items():
        if group == SHARED_KEY:
            raise ValueError(f"a group may not be named {SHARED_KEY!r}: that key holds the task observations")
        if isinstance(muscles, (str, bytes)):
            raise ValueError(f"group {group!r} must be a list of muscle names, not a string")
        for m in muscles:
            if m not in index:
                where = "" if grouping.source == "mapping" else f"{grouping.source}: "
                raise ValueError(f"{where}group {group!r} names muscle {m!r}, which the env does not have"
                                 + did_you_mean(m, muscle_names))
            if group in owners.get(m, []):
                raise ValueError(f"group {group!r} lists muscle {m!r} twice")
            owners.setdefault(m, []).append(group)
    missing = [m for m in muscle_names if m not in owners]
    if missing:
        raise ValueError(
            f"{len(missing)} muscle(s) in no group: {', '.join(missing[:10])}" + (" ..." if len(missing) > 10 else "")
        )
    shared = {m: g for m, g in owners.items() if len(g) > 1}
    if shared and overlap == "error":
        m, g = next(iter(shared.items()))
        raise ValueError(
            f"muscle {m!r} is in more than one group: {', '.join(g)} (a partition lists every muscle once; "
            "pass overlap='first' or 'duplicate' to allow overlapping groups)"
        )
    if shared:
        logger.info("%d muscle(s) in two groups; rule %r: %s", len(shared), overlap, ", ".join(sorted(shared)))

    obs_idx: dict[str, list[int]] = {g: [] for g in mapping}
    act_idx: dict[str, list[int]] = {g: [] for g in mapping}
    for m, gs in owners.items():
        act_idx[gs[0]].append(index[m])
        for g in gs if overlap == "duplicate" else gs[:1]:
            obs_idx[g].append(index[m])
    empty = [g for g in mapping if not act_idx[g]]
    if empty:
        logger.warning("group(s) %s lose all their muscles to earlier groups and are dropped", ", ".join(empty))
    keep = [g for g in mapping if act_idx[g]]
    return (
        {g: np.asarray(sorted(obs_idx[g]), dtype=np.int64) for g in keep},
        {g: np.asarray(sorted(act_idx[g]), dtype=np.int64) for g in keep},
    )


@dataclass(frozen=True)
class GroupLayout:
    """Where each group's values sit in an env's flat observation and action vectors.

    Attributes:
        group_names: groups in grouping order.
        muscle_names: the env's muscles in model order.
        group_indices: group → indices of the muscles it observes.
        action_indices: group → indices of the muscles it actuates (a partition).
        obs_indices: group → flat-observation indices of its per-muscle entries, block by block
            (all of block 1's muscles, then block 2's, ... in ``observation_structure`` order).
        shared_indices: flat-observation indices of the task-level (non per-muscle) blocks.
        obs_size: length of the flat observation.
    """

    group_names: tuple[str, ...]  # grouping order; the unmoved group, if any, last
    muscle_names: tuple[str, ...]
    group_indices: dict[str, np.ndarray]
    action_indices: dict[str, np.ndarray]
    obs_indices: dict[str, np.ndarray]
    shared_indices: np.ndarray
    obs_size: int

    @classmethod
    def from_structure(
        cls,
        groups: Mapping[str, Any] | str | os.PathLike | Grouping,
        muscle_names: Sequence[str],
        observation_structure: Mapping[str, int],
        per_muscle_observations: Sequence[str],
        *,
        overlap: OverlapRule = "auto",
        trial: int | None = None,
    ) -> "GroupLayout":
        muscle_names = tuple(muscle_names)
        n = len(muscle_names)
        group_idx, act_idx = resolve_groups(groups, muscle_names, overlap=overlap, trial=trial)
        per_muscle = set(per_muscle_observations)
        unknown = per_muscle - set(observation_structure)
        if unknown:
            raise ValueError(f"per_muscle_observations names block(s) {sorted(unknown)} absent from observation_structure")
        obs_parts: dict[str, list[np.ndarray]] = {g: [] for g in group_idx}
        shared: list[np.ndarray] = []
        offset = 0
        for block, size in observation_structure.items():
            size = int(size)
            if block in per_muscle:
                if size != n:
                    raise ValueError(f"per-muscle observation block {block!r} has size {size}, the env has {n} muscles")
                for g, idx in group_idx.items():
                    obs_parts[g].append(offset + idx)
            else:
                shared.append(np.arange(offset, offset + size, dtype=np.int64))
            offset += size
        empty = np.zeros(0, dtype=np.int64)
        return cls(
            group_names=tuple(group_idx),
            muscle_names=muscle_names,
            group_indices=group_idx,
            action_indices=act_idx,
            obs_indices={g: np.concatenate(p) if p else empty for g, p in obs_parts.items()},
            shared_indices=np.concatenate(shared) if shared else empty,
            obs_size=offset,
        )

    @classmethod
    def from_env(
        cls,
        env: gym.Env,
        groups: Mapping[str, Any] | str | os.PathLike | Grouping,
        *,
        overlap: OverlapRule = "auto",
        trial: int | None = None,
        check_observation: bool = True,
        check_action: bool = True,
    ) -> "GroupLayout":
        """The layout of a musclegym env (anything with the env contract's attributes).

        ``groups``, ``overlap``, ``trial``: see the module docstring and :func:`read_grouping`.
        ``check_observation`` / ``check_action``: verify that ``env``'s (possibly already
        wrapped) observation / action space is the flat one the layout describes.
        """
        base = env.unwrapped
        for attr in ("muscle_names", "observation_structure", "per_muscle_observations"):
            if not hasattr(base, attr):
                raise TypeError(f"{type(base).__name__} has no {attr!r}: not a musclegym env")
        layout = cls.from_structure(
            groups, base.muscle_names, base.observation_structure, base.per_muscle_observations, overlap=overlap,
            trial=trial,
        )
        obs_space = env.observation_space
        if check_observation and (not isinstance(obs_space, spaces.Box) or obs_space.shape != (layout.obs_size,)):
            raise ValueError(
                f"observation_structure sums to {layout.obs_size} but the observation space is {obs_space}"
            )
        act_space = env.action_space
        if check_action and (
            not isinstance(act_space, spaces.Box) or act_space.shape != (len(layout.muscle_names),)
        ):
            raise ValueError(f"action space {act_space} is not one value per muscle ({len(layout.muscle_names)})")
        return layout

    @property
    def n_groups(self) -> int:
        return len(self.group_names)

    def agent_obs_indices(self, group: str) -> np.ndarray:
        """Flat-observation indices a group's agent/sub-network sees: its muscles, then shared."""
        return np.concatenate([self.obs_indices[group], self.shared_indices])

    def policy_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for :mod:`grouping.learn.policies` (plain lists, so models pickle)."""
        return dict(
            group_names=list(self.group_names),
            obs_indices=[self.agent_obs_indices(g).tolist() for g in self.group_names],
            action_indices=[self.action_indices[g].tolist() for g in self.group_names],
        )

    def groups_by_name(self) -> dict[str, list[str]]:
        """The resolved grouping (action ownership) as group → muscle names."""
        return {g: [self.muscle_names[i] for i in self.action_indices[g]] for g in self.group_names}

    # -- per-muscle vectors <-> per-group parts (the wrappers and the multi-agent view use these)
    def scatter_action(self, grouped: Mapping[str, Any], dtype: Any = np.float32, *, what: str = "action for group"
                       ) -> np.ndarray:
        """The muscle activation vector (model order) from one array per group.

        Every group needs its array, of the shape of its action indices; an unknown group is an
        error (``what`` names the groups in the messages: ``"action for agent"`` in the
        multi-agent view).
        """
        unknown = [g for g in grouped if g not in self.action_indices]
        if unknown:
            raise ValueError(f"action for unknown group(s) {sorted(unknown)}; groups are {list(self.group_names)}")
        vec = np.empty(len(self.muscle_names), dtype=dtype)
        for g in self.group_names:
            if g not in grouped:
                raise ValueError(f"{what} {g!r} missing")
            idx = self.action_indices[g]
            value = np.asarray(grouped[g], dtype=dtype)
            if value.shape != idx.shape:
                raise ValueError(f"{what} {g!r} has shape {value.shape}, expected {idx.shape}")
            vec[idx] = value
        return vec

    def split_action(self, vector: np.ndarray) -> dict[str, np.ndarray]:
        """A muscle activation vector (model order) as one array per group (inverse of :meth:`scatter_action`)."""
        vector = np.asarray(vector)
        n = len(self.muscle_names)
        if vector.shape != (n,):
            raise ValueError(f"action vector has shape {vector.shape}, expected ({n},)")
        return {g: vector[self.action_indices[g]] for g in self.group_names}

    def group_sums(self, per_muscle: np.ndarray) -> np.ndarray:
        """Per-muscle values (``(..., M)``, e.g. ``info["muscle_reward"]``) summed over the muscles
        each group actuates: ``(..., G)`` in group order. A group's reward is its muscles' terms."""
        values = np.asarray(per_muscle, dtype=np.float64)
        n = len(self.muscle_names)
        if values.shape[-1:] != (n,):
            raise ValueError(f"per-muscle values have shape {values.shape}, expected (..., {n}) (one per muscle)")
        return np.stack([values[..., self.action_indices[g]].sum(axis=-1) for g in self.group_names], axis=-1)


def _box_part(box: spaces.Box, idx: np.ndarray) -> spaces.Box:
    return spaces.Box(low=box.low[idx], high=box.high[idx], dtype=box.dtype)


class GroupedObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Observation as a ``Dict``: one entry per group, plus ``"shared"`` if the env has task blocks.

    A group's entry is its slice of every per-muscle block (e.g. lengths, velocities, targets),
    concatenated in ``observation_structure`` order. ``"shared"`` concatenates every other block
    (Reach: target and hand positions); it is absent when the env has none — Pose envs, whose
    targets are per-muscle, have no ``"shared"`` key. Keys follow the grouping's order (unmoved
    group last, then ``"shared"``); Gymnasium does not sort them, so ``spaces.flatten`` of the
    ``Dict`` is the groups' entries in that order. :meth:`ungroup_observation` is the exact inverse.

    Args:
        env: a musclegym env (flat ``Box`` observation following the env contract).
        groups: a mapping, a grouping file or a :class:`Grouping` (module docstring).
        overlap: rule for muscles listed in two groups (module docstring).
        trial: trial of a result file (default: the best).
    """

    def __init__(self, env: gym.Env, groups: Any, *, overlap: OverlapRule = "auto", trial: int | None = None):
        gym.utils.RecordConstructorArgs.__init__(self, groups=groups, overlap=overlap, trial=trial)
        super().__init__(env)
        self.layout = GroupLayout.from_env(env, groups, overlap=overlap, trial=trial, check_action=False)
        self.group_indices = self.layout.group_indices
        box = env.observation_space
        parts = OrderedDict((g, _box_part(box, self.layout.obs_indices[g])) for g in self.layout.group_names)
        if self.layout.shared_indices.size:
            parts[SHARED_KEY] = _box_part(box, self.layout.shared_indices)
        self.observation_space = spaces.Dict(parts)  # an OrderedDict: Gymnasium keeps the order
        self._dtype = box.dtype

    def observation(self, observation: np.ndarray) -> dict[str, np.ndarray]:
        obs = np.asarray(observation)
        out = {g: obs[self.layout.obs_indices[g]] for g in self.layout.group_names}
        if self.layout.shared_indices.size:
            out[SHARED_KEY] = obs[self.layout.shared_indices]
        return out

    def ungroup_observation(self, grouped: Mapping[str, np.ndarray]) -> np.ndarray:
        """The flat observation back from a grouped one (exact inverse of :meth:`observation`)."""
        flat = np.empty(self.layout.obs_size, dtype=self._dtype)
        filled = np.zeros(self.layout.obs_size, dtype=bool)
        keys = list(self.layout.group_names) + ([SHARED_KEY] if self.layout.shared_indices.size else [])
        for key in keys:
            idx = self.layout.shared_indices if key == SHARED_KEY else self.layout.obs_indices[key]
            value = np.asarray(grouped[key])
            if value.shape != idx.shape:
                raise ValueError(f"grouped observation {key!r} has shape {value.shape}, expected {idx.shape}")
            flat[idx] = value
            filled[idx] = True
        assert filled.all(), "grouping does not cover the observation"  # guaranteed by GroupLayout
        return flat


class GroupedAction(gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """Action as a ``Dict``: one ``Box`` of activations per group, scattered into the muscle vector.

    Every muscle is actuated by exactly one group (overlaps are resolved by ``overlap``; a muscle
    in two groups of a partition raises). Keys follow the grouping's order, as in
    :class:`GroupedObservation`. :meth:`group_action` and :meth:`ungroup_action` convert between
    the two forms exactly.
    """

    def __init__(self, env: gym.Env, groups: Any, *, overlap: OverlapRule = "auto", trial: int | None = None):
        gym.utils.RecordConstructorArgs.__init__(self, groups=groups, overlap=overlap, trial=trial)
        super().__init__(env)
        self.layout = GroupLayout.from_env(env, groups, overlap=overlap, trial=trial, check_observation=False)
        self.group_indices = self.layout.action_indices
        box = env.action_space
        self.action_space = spaces.Dict(
            OrderedDict((g, _box_part(box, self.layout.action_indices[g])) for g in self.layout.group_names)
        )
        self._dtype = box.dtype
        self._n = box.shape[0]

    def action(self, action: Mapping[str, np.ndarray]) -> np.ndarray:
        return self.ungroup_action(action)

    def ungroup_action(self, grouped: Mapping[str, np.ndarray]) -> np.ndarray:
        """The muscle activation vector (model order) from one array per group."""
        return self.layout.scatter_action(grouped, self._dtype)

    def group_action(self, vector: np.ndarray) -> dict[str, np.ndarray]:
        """Split a muscle activation vector (model order) into one array per group."""
        return self.layout.split_action(vector)
