"""The file schemas of group discovery: ground-truth ``groups.json``, grouping results.

Readers check the shape and name the file and field that is wrong; writing goes through
:mod:`musclegym.io` (atomic).
"""
from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any


from musclegym.model import did_you_mean

__all__ = [
    "GroupingFileError",
    "load_truth_json",
    "load_result_json",
    "best_trial_index",
    "load_groups",
    "validate_groups",
    "did_you_mean",
]

#: The ``format`` key of :meth:`grouping.discovery.estimator.MuscleGrouper.save` files.
GROUPS_FORMAT = "musclegym-groups"



class GroupingFileError(ValueError):
    """A grouping/truth/result file or mapping is malformed; the message names file and field."""


def _read_json(path: str | os.PathLike) -> Any:
    path = Path(path)
    if not path.is_file():
        raise GroupingFileError(f"{path}: no such file")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise GroupingFileError(f"{path}: not valid JSON ({err.msg} at line {err.lineno} column {err.colno})") from None
    except UnicodeDecodeError:
        raise GroupingFileError(f"{path}: not a text JSON file") from None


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


def load_groups(
    source: str | os.PathLike | Mapping[str, Sequence[str]],
    trial: int | None = None,
    muscle_names: Sequence[str] | None = None,
) -> dict[str, list[str]]:
    """Groups (name → muscle names) from a result JSON, a ``groups.json`` or a mapping.

    Args:
        source: a ``musclegym group`` result file (trial ``trial``, default the best one; its
            groups are named ``group0``, ``group1``, ...), a file written by
            :meth:`MuscleGrouper.save <grouping.discovery.estimator.MuscleGrouper.save>`, a
            ground-truth ``groups.json`` (polyarticular muscles may appear in two groups: the
            one documented overlapping grouping), or a plain mapping. All but the ground
            truth are partitions: a muscle listed in two groups is an error. A result whose
            groups overlap gives its ``primary`` partition; its ``unmoved`` muscles are in no
            group (and not required by ``muscle_names``).
        trial: which trial of a result file; ``None`` picks :func:`best_trial_index`.
        muscle_names: if given, validate coverage against them (see :func:`validate_groups`);
            overlap is allowed only for ground-truth files.
    """
    allow_overlap = False
    unmoved: set[str] = set()  # a result's muscles that never moved: in no group
    if isinstance(source, Mapping):
        where = "grouping mapping"
        groups = _check_group_mapping(source, where)
    else:
        where = str(source)
        data = _read_json(source)
        if isinstance(data, Mapping) and "trials" in data:
            result = load_result_json(source)
            n = len(result["trials"])
            if trial is None:
                trial = best_trial_index(result)
            if not -n <= trial < n:
                raise GroupingFileError(f"{source}: trial {trial} requested, file has {n} trial(s)")
            chosen = result["trials"][trial]
            lists = chosen.get("primary") or chosen["groups"]  # overlapping results carry a primary partition
            unmoved = set(chosen.get("unmoved") or ())
            groups = _check_group_mapping({f"group{i}": g for i, g in enumerate(lists)}, f"{source} trial {trial}")
        elif isinstance(data, Mapping) and data.get("format") == GROUPS_FORMAT:
            groups = _check_group_mapping(data.get("groups"), where)
            saved = data.get("muscles")
            if not isinstance(saved, list) or not all(isinstance(m, str) for m in saved):
                raise GroupingFileError(f"{where}: 'muscles' must be a list of muscle names")
            unmoved = set(data.get("unmoved") or ())
            validate_groups(groups, [m for m in saved if m not in unmoved], where=where)
        elif isinstance(data, Mapping) and "groups" in data:
            groups = load_truth_json(source)
            allow_overlap = True
        else:
            raise GroupingFileError(
                f"{source}: neither a musclegym grouping result (with 'trials') nor a groups.json (with 'groups')"
            )
    if muscle_names is not None:
        groups = validate_groups(groups, [m for m in muscle_names if m not in unmoved],
                                 allow_overlap=allow_overlap, where=where)
    elif not allow_overlap:
        _check_partition(groups, where)
    return groups
