"""The file schemas of group discovery: ground-truth ``groups.json``, grouping results.

Readers check the shape and name the file and field that is wrong; writing goes through
:mod:`musclegym.io` (atomic).
"""
from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from musclegym.io import read_json
from musclegym.model import did_you_mean

__all__ = [
    "GroupingFileError",
    "load_truth_json",
    "load_result_json",
    "best_trial_index",
    "load_groups",
    "Grouping",
    "read_grouping",
    "UNMOVED_GROUP",
    "validate_groups",
    "did_you_mean",
]

#: The ``format`` key of :meth:`grouping.discovery.estimator.MuscleGrouper.save` files.
GROUPS_FORMAT = "musclegym-groups"
#: The group that holds a grouping's unmoved muscles (their length never changed in babbling).
UNMOVED_GROUP = "unmoved"
_PARTITIONS = ("auto", "primary", "groups")



class GroupingFileError(ValueError):
    """A grouping/truth/result file or mapping is malformed; the message names file and field."""


def _read_json(path: str | os.PathLike) -> Any:
    return read_json(path, GroupingFileError)


def _check_group_mapping(groups: Any, where: str) -> dict[str, list[str]]:
    if not isinstance(groups, Mapping) or not groups:
        raise GroupingFileError(f"{where}: 'groups' must be a non-empty mapping of group name to muscle names")
    out: dict[str, list[str]] = {}
    for name, muscles in groups.items():
        if not isinstance(muscles, Sequence) or isinstance(muscles, (str, bytes)) or not muscles:
            raise GroupingFileError(f"{where}: group {name!r} must be a non-empty list of muscle names")
        if not all(isinstance(m, str) for m in muscles):
            raise GroupingFileError(f"{where}: group {name!r} holds a non-string muscle name")
        if len(set(muscles)) != len(muscles):
            dup = sorted({m for m in muscles if list(muscles).count(m) > 1})
            raise GroupingFileError(f"{where}: group {name!r} lists {', '.join(dup)} more than once")
        out[str(name)] = list(muscles)
    return out


def load_truth_json(path: str | os.PathLike) -> dict[str, list[str]]:
    """Read a ``groups.json`` ground truth: ``{"groups": {name: [muscles]}}``."""
    data = _read_json(path)
    if not isinstance(data, Mapping) or "groups" not in data or "trials" in data:
        raise GroupingFileError(f"{path}: not a ground-truth groups file (expected an object with a 'groups' key)")
    return _check_group_mapping(data["groups"], str(path))


def load_result_json(path: str | os.PathLike) -> dict[str, Any]:
    """Read a ``musclegym group`` result and check its shape."""
    data = _read_json(path)
    if not isinstance(data, Mapping):
        raise GroupingFileError(f"{path}: not a musclegym grouping result (top level is not an object)")
    for key in ("muscles", "trials"):
        if key not in data:
            raise GroupingFileError(f"{path}: not a musclegym grouping result (no {key!r} key)")
    muscles = data["muscles"]
    if not isinstance(muscles, list) or not all(isinstance(m, str) for m in muscles):
        raise GroupingFileError(f"{path}: 'muscles' must be a list of muscle names")
    if not isinstance(data["trials"], list) or not data["trials"]:
        raise GroupingFileError(f"{path}: 'trials' must be a non-empty list")
    for i, trial in enumerate(data["trials"]):
        if not isinstance(trial, Mapping) or not isinstance(trial.get("groups"), list):
            raise GroupingFileError(f"{path}: trial {i} has no 'groups' list")
    return dict(data)


def best_trial_index(result: Mapping[str, Any]) -> int:
    """The trial with the highest A0, then A1, A2, ARI (first on ties); trial 0 without metrics."""

    def key(i: int) -> tuple:
        metrics = result["trials"][i].get("metrics") or {}
        return tuple(float(metrics.get(k, float("-inf"))) for k in ("A0", "A1", "A2", "ARI"))

    return max(range(len(result["trials"])), key=lambda i: (key(i), -i))


def validate_groups(
    groups: Mapping[str, Sequence[str]],
    muscle_names: Sequence[str],
    *,
    allow_overlap: bool = False,
    where: str = "grouping",
) -> dict[str, list[str]]:
    """Check that ``groups`` covers exactly ``muscle_names``.

    Raises:
        GroupingFileError: a muscle missing from every group, a muscle the model does not have,
            or (unless ``allow_overlap``) a muscle in two groups — naming the muscle and groups.
    """
    groups = _check_group_mapping(groups, where)
    known = set(muscle_names)
    seen: dict[str, list[str]] = {}
    for name, muscles in groups.items():
        for m in muscles:
            if m not in known:
                raise GroupingFileError(f"{where}: group {name!r} names muscle {m!r}, which the model does not "
                                        f"have{did_you_mean(m, muscle_names)}")
            seen.setdefault(m, []).append(name)
    missing = [m for m in muscle_names if m not in seen]
    if missing:
        raise GroupingFileError(
            f"{where}: {len(missing)} muscle(s) in no group: {', '.join(missing[:10])}"
            + (" ..." if len(missing) > 10 else "")
        )
    if not allow_overlap:
        _check_partition(groups, where)
    return groups


def _check_partition(groups: Mapping[str, Sequence[str]], where: str) -> None:
    """A partition lists every muscle once, across all groups."""
    seen: dict[str, list[str]] = {}
    for name, muscles in groups.items():
        for m in muscles:
            seen.setdefault(m, []).append(name)
    for m, names in seen.items():
        if len(names) > 1:
            raise GroupingFileError(f"{where}: muscle {m!r} is in more than one group: {', '.join(names)} "
                                    "(a partition lists each muscle once)")


@dataclass(frozen=True)
class Grouping:
    """A grouping as read from a mapping or a file.

    Attributes:
        groups: group name → muscle names, in the grouping's order (without the unmoved group).
        unmoved: muscles set aside as unmoved; they become the :data:`UNMOVED_GROUP` group.
        overlapping: the source documents overlapping groups (a ground truth, a result's
            ``groups``), so ``overlap="auto"`` resolves them with ``"first"``.
        source: where it came from (a path, or ``"mapping"``), for messages.
    """

    groups: dict[str, list[str]]
    unmoved: tuple[str, ...] = ()
    overlapping: bool = False
    source: str = "mapping"

    def with_unmoved(self) -> dict[str, list[str]]:
        """``groups`` plus the unmoved group (last) when there are unmoved muscles."""
        out = {g: list(m) for g, m in self.groups.items()}
        if self.unmoved:
            if UNMOVED_GROUP in out:
                raise GroupingFileError(
                    f"{self.source}: a group is named {UNMOVED_GROUP!r} and the grouping also lists unmoved muscles; "
                    "rename the group"
                )
            in_groups = {m: g for g, ms in out.items() for m in ms}
            for m in self.unmoved:
                if m in in_groups:
                    raise GroupingFileError(f"{self.source}: muscle {m!r} is listed as unmoved and in group {in_groups[m]!r}")
            if len(set(self.unmoved)) != len(self.unmoved):
                dup = sorted({m for m in self.unmoved if self.unmoved.count(m) > 1})
                raise GroupingFileError(f"{self.source}: 'unmoved' lists {', '.join(dup)} more than once")
            out[UNMOVED_GROUP] = list(self.unmoved)
        return out


def _name_lists(value: Any, where: str, key: str) -> dict[str, list[str]]:
    """A result's ``groups``/``primary``: a list of muscle lists (named group0, group1, ...) or a mapping."""
    if isinstance(value, Mapping):
        return {str(k): list(v) for k, v in value.items()}
    if isinstance(value, Sequence) and not isinstance(value, (str, bytes)):
        if not all(isinstance(g, Sequence) and not isinstance(g, (str, bytes)) for g in value):
            raise GroupingFileError(f"{where}: {key!r} must be a list of muscle-name lists or a mapping")
        return {f"group{i}": list(g) for i, g in enumerate(value)}
    raise GroupingFileError(f"{where}: {key!r} must be a list of muscle-name lists or a mapping, not {type(value).__name__}")


def _unmoved_list(value: Any, where: str) -> tuple[str, ...]:
    if value is None:
        return ()
    if isinstance(value, Mapping):  # `musclegym synth`'s groups.json: {muscle: why it does not move}
        value = list(value)
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or not all(isinstance(m, str) for m in value):
        raise GroupingFileError(f"{where}: 'unmoved' must be a list of muscle names")
    return tuple(value)


def _from_structured(data: Mapping[str, Any], where: str, partition: str, *, truth: bool,
                     outer: Mapping[str, Any] | None = None) -> Grouping:
    """A result trial (or a result-shaped mapping) or a ground truth: groups / primary / unmoved."""
    unmoved = _unmoved_list(data.get("unmoved", (outer or {}).get("unmoved")), where)
    if data.get("overlapping_groups") is not None:  # MuscleGrouper.save: "groups" is the partition
        data = {"primary": data.get("groups"), "groups": data["overlapping_groups"]}
        if data["primary"] is None:
            raise GroupingFileError(f"{where}: 'overlapping_groups' without 'groups' (the partition)")
    has_primary = data.get("primary") is not None
    if partition == "primary" and not has_primary:
        raise GroupingFileError(f"{where}: partition='primary' requested but there is no 'primary' partition")
    if partition != "groups" and has_primary:
        groups, overlapping = _name_lists(data["primary"], where, "primary"), False
    else:
        if data.get("groups") is None:
            raise GroupingFileError(f"{where}: no 'groups'")
        groups = _name_lists(data["groups"], where, "groups")
        # a truth documents overlap; so does a result that says so by carrying a primary partition
        overlapping = truth or has_primary or bool(data.get("overlapping", False))
    return Grouping(groups=groups, unmoved=unmoved, overlapping=overlapping, source=where)


def read_grouping(
    source: Mapping[str, Any] | str | os.PathLike | Grouping,
    *,
    trial: int | None = None,
    partition: Literal["auto", "primary", "groups"] = "auto",
) -> Grouping:
    """Read a grouping from a mapping, a result JSON, a ``groups.json`` or a :class:`Grouping`.

    Args:
        source: a plain mapping group → muscles; a result-shaped mapping (with ``"trials"``, or
            with ``"groups"`` / ``"primary"`` / ``"unmoved"`` holding lists); a file path.
        trial: trial of a result (default: the best one, :func:`grouping.discovery.schemas.best_trial_index`).
        partition: ``"auto"`` — the ``primary`` partition when present, else ``groups``;
            ``"primary"`` — require it; ``"groups"`` — the (possibly overlapping) groups.

    Raises:
        ValueError: malformed content, naming the file (or ``mapping``) and the field.
    """
    if partition not in _PARTITIONS:
        raise GroupingFileError(f"partition must be one of {', '.join(_PARTITIONS)}, not {partition!r}")
    if isinstance(source, Grouping):
        return source
    if isinstance(source, (str, os.PathLike)):
        where = str(source)
        data = _read_json(source)
        if isinstance(data, Mapping) and "trials" in data:
            data = load_result_json(source)  # checks the result's shape, naming file and field
        elif not (isinstance(data, Mapping) and "groups" in data):
            raise GroupingFileError(f"{where}: neither a musclegym grouping result (with 'trials') nor a groups.json "
                                    "(with 'groups')")
        truth = "trials" not in data and "overlapping_groups" not in data and "unmoved" not in data \
            and data.get("format") != GROUPS_FORMAT
        if data.get("format") == GROUPS_FORMAT:  # MuscleGrouper.save: its groups cover its moved muscles
            saved = data.get("muscles")
            if not isinstance(saved, list) or not all(isinstance(m, str) for m in saved):
                raise GroupingFileError(f"{where}: 'muscles' must be a list of muscle names")
            moved = set(saved) - set(_unmoved_list(data.get("unmoved"), where))
            validate_groups(_check_group_mapping(data.get("groups"), where), [m for m in saved if m in moved],
                            where=where)
    elif isinstance(source, Mapping):
        where, data, truth = "mapping", source, False
        structured = "trials" in data or any(
            k in data and not (isinstance(data[k], Sequence) and all(isinstance(m, str) for m in data[k]))
            for k in ("groups", "primary")
        )
        if not structured:
            return Grouping(groups={str(k): list(v) if not isinstance(v, (str, bytes)) else v for k, v in data.items()})
    else:
        raise TypeError(
            f"groups must be a mapping of group name to muscle names, a grouping file or a Grouping, not {type(source).__name__}"
        )
    if "trials" in data:
        trials = data["trials"]
        if not isinstance(trials, Sequence) or not trials:
            raise GroupingFileError(f"{where}: 'trials' must be a non-empty list")
        n = len(trials)
        if trial is None:
            trial = best_trial_index(data)
        if not -n <= trial < n:
            raise GroupingFileError(f"{where}: trial {trial} requested, file has {n} trial(s)")
        return _from_structured(trials[trial], f"{where} trial {trial}", partition, truth=False, outer=data)
    if trial is not None:
        raise GroupingFileError(f"{where}: trial {trial} requested, but this is not a result with trials")
    return _from_structured(data, where, partition, truth=truth)


def load_groups(
    source: str | os.PathLike | Mapping[str, Sequence[str]],
    trial: int | None = None,
    muscle_names: Sequence[str] | None = None,
) -> dict[str, list[str]]:
    """Groups (name → muscle names) from a result JSON, a ``groups.json`` or a mapping: what
    :func:`read_grouping` reads, as the mapping the grouped wrappers take.

    Args:
        source: a ``musclegym group`` result file (trial ``trial``, default the best one; its
            groups are named ``group0``, ``group1``, ...), a file written by
            :meth:`MuscleGrouper.save <grouping.discovery.estimator.MuscleGrouper.save>`, a
            ground-truth ``groups.json`` (polyarticular muscles may appear in two groups: the
            one documented overlapping grouping), or a plain mapping. All but the ground
            truth are partitions: a muscle listed in two groups is an error. A result whose
            groups overlap gives its ``primary`` partition. Unmoved muscles (a result's or a
            saved grouper's ``unmoved``) form the last group, :data:`UNMOVED_GROUP`, as in
            the wrappers, so the mapping covers every muscle.
        trial: which trial of a result file; ``None`` picks :func:`best_trial_index`.
        muscle_names: if given, validate coverage against them (see :func:`validate_groups`);
            overlap is allowed only for ground-truth files.
    """
    grouping = read_grouping(source, trial=trial)
    where = "grouping mapping" if grouping.source == "mapping" else grouping.source
    groups = _check_group_mapping(grouping.with_unmoved(), where)
    if muscle_names is not None:
        return validate_groups(groups, muscle_names, allow_overlap=grouping.overlapping, where=where)
    if not grouping.overlapping:
        _check_partition(groups, where)
    return groups
