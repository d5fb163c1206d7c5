"""The schema of a bundled body's sources: the skeleton dataclasses and the muscle table.

A body is described by

* a *skeleton* (:class:`Skeleton`, written in :mod:`envs_assets.skeletons`): links (MuJoCo
  bodies) with their hinge joints (ranges in degrees), capsule geoms, wrapping geoms with their
  side sites, and keyframes;
* a *muscle table* ``envs_assets/<name>/muscles.csv`` with one row per muscle (or per mirrored
  pair of muscles), read by :func:`read_muscle_table` into :class:`MuscleRow` s.

The generator (:mod:`envs_assets.build`) turns both into MJCF; this module only describes
them, so the skeleton tables and the generator both import it and not each other.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Joint", "Geom", "Wrap", "Link", "Skeleton", "MuscleRow", "Muscle", "read_muscle_table"]


@dataclass(frozen=True)
class Joint:
    """A hinge. ``axis`` in the link frame; ``range`` in degrees (must contain 0)."""

    name: str
    axis: tuple[float, float, float]
    range: tuple[float, float]


@dataclass(frozen=True)
class Geom:
    """A visual/collision geom of a link: capsule ``fromto`` (default), sphere or box at ``pos``."""

    kind: str  # "capsule" | "sphere" | "box" | "ellipsoid"
    size: tuple[float, ...]
    fromto: tuple[float, float, float, float, float, float] | None = None
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = ""


@dataclass(frozen=True)
class Wrap:
    """A wrapping geom (no contacts, not a part of the mass) and the side site that picks the
    side a tendon passes on. A cylinder's ``axis`` is its long axis in the link frame."""

    name: str
    link: str
    kind: str  # "cylinder" | "sphere"
    pos: tuple[float, float, float]
    radius: float
    side: tuple[float, float, float]
    axis: tuple[float, float, float] = (0.0, 1.0, 0.0)
    half_length: float = 0.03
    sided: bool = False  # mirror into left_/right_ copies even on a central link (hips on the pelvis)


@dataclass(frozen=True)
class Link:
    """A MuJoCo body. Its joints form the joint group ``group`` (``None``: no joints)."""

    name: str
    parent: str  # "world" for the root
    pos: tuple[float, float, float]
    joints: tuple[Joint, ...] = ()
    geoms: tuple[Geom, ...] = ()
    group: str | None = None
    sided: bool = False  # mirrored into left_/right_ copies (y -> -y)
    rgba: tuple[float, float, float, float] = (0.85, 0.76, 0.66, 0.5)  # translucent: tendons show


@dataclass(frozen=True)
class Skeleton:
    """A whole body: links in tree order (parents first), wraps, keyframes, physics options.

    Keyframes map joint names (as written, before mirroring; a sided joint ``x`` sets both
    ``left_x`` and ``right_x``) to degrees; joints not named are at 0.
    """

    name: str
    title: str
    description: str
    links: tuple[Link, ...]
    wraps: tuple[Wrap, ...] = ()
    keyframes: tuple[tuple[str, dict], ...] = ()
    sites: tuple[tuple[str, str, tuple[float, float, float]], ...] = ()  # (name, link, pos)
    timestep: float = 0.002
    damping: float = 1.0
    armature: float = 0.02
    density: float = 1000.0
    tendon_width: float = 0.004
    muscle_timeconst: tuple[float, float] = (0.01, 0.04)


@dataclass(frozen=True)
class MuscleRow:
    """One row of ``muscles.csv`` as written (before mirroring)."""

    name: str
    groups: tuple[str, ...]
    path: tuple  # of ("site", link, (x, y, z)) | ("wrap", wrap_name)
    force: float
    mirror: bool
    note: str = ""


@dataclass(frozen=True)
class Muscle:
    """A resolved muscle: full name, its groups, and its path on resolved links."""

    name: str
    groups: tuple[str, ...]
    path: tuple
    force: float
    note: str = ""

    @property
    def polyarticular(self) -> bool:
        return len(self.groups) > 1


def _parse_path(text: str, where: str) -> tuple:
    items = []
    for token in (t.strip() for t in text.split(";")):
        if not token:
            continue
        if token.startswith("@"):
            items.append(("wrap", token[1:].strip()))
            continue
        link, _, xyz = token.partition(":")
        parts = [p.strip() for p in xyz.split(",")]
        if len(parts) != 3:
            raise ValueError(f"{where}: path point {token!r} is not 'body:x,y,z'")
        items.append(("site", link.strip(), tuple(float(p) for p in parts)))
    if len(items) < 2 or items[0][0] != "site" or items[-1][0] != "site":
        raise ValueError(f"{where}: a path starts and ends with a point (origin; ...; insertion)")
    for a, b in zip(items, items[1:]):
        if a[0] == "wrap" and b[0] == "wrap":
            raise ValueError(f"{where}: two wrapping geoms need a via point between them")
    return tuple(items)


def read_muscle_table(path: Path) -> list[MuscleRow]:
    """Read ``muscles.csv``: columns ``name, groups, force, mirror, path, note``.

    * ``groups``: the joint groups the muscle spans, ``+``-separated (``upper_arm+forearm``);
    * ``force``: peak isometric force in N;
    * ``mirror``: ``yes`` writes a ``left_`` copy as given and a ``right_`` copy with y negated
      (sided links and groups get the same prefix); ``no`` writes the row once, as given;
    * ``path``: ``link:x,y,z`` points separated by ``;`` (origin; via points; insertion), with
      ``@wrap`` naming a wrapping geom of the skeleton between two points.

    Lines starting with ``#`` are comments.
    """
    rows = []
    with open(path, newline="") as fh:
        lines = [line for line in fh if line.strip() and not line.lstrip().startswith("#")]
    for k, rec in enumerate(csv.DictReader(lines, skipinitialspace=True)):
        where = f"{path.name} row {k + 1} ({rec.get('name')})"
        mirror = rec["mirror"].strip().lower()
        if mirror not in ("yes", "no"):
            raise ValueError(f"{where}: mirror must be yes or no")
        rows.append(MuscleRow(
            name=rec["name"].strip(),
            groups=tuple(g.strip() for g in rec["groups"].split("+")),
            path=_parse_path(rec["path"], where),
            force=float(rec["force"]),
            mirror=mirror == "yes",
            note=(rec.get("note") or "").strip(),
        ))
    return rows
