"""Synthetic muscle-driven bodies with a known ground-truth grouping (the issue-8 benchmark).

A body is a random kinematic tree, built with ``mujoco.MjSpec``:

* a fixed ``base`` and ``n_groups`` links ``link000`` … below it. Link ``k`` hangs from a
  random earlier link (from the base with probability :data:`BASE_CHILD_PROB`; ``link001``
  always hangs from ``link000``, so every tree with two or more links has an adjacent pair);
  its 1–3 hinges (orthogonal axes, ranges of ±30–80°) form the *joint group* ``link<k>``;
* ``n_muscles`` MuJoCo muscles (``ctrlrange 0 1``), each on a spatial tendon through sites:

  - *monoarticular*: from the parent link (near the joint) to the link;
  - *polyarticular* (a fraction ``poly_fraction`` of the moved muscles): from a link's
    grandparent (great-grandparent) through a via point on each link in between to the link,
    so it spans 2 (3) joint groups adjacent along the tree; :attr:`SyntheticBodySpec.triple_fraction`
    of them span 3 — or 3 to ``max_span`` — where the tree has a chain that long;
  - *unmoved* (``n_unmoved``): alternately a tendon whose both sites are on one link
    (``same_link``) and a tendon across a joint locked by a joint equality (``locked``, on an
    extra leaf link ``locked<k>``, which is no joint group);

* optional wrapping cylinders (``wrapping=True``): one per joint, on the parent at the joint
  centre, its axis the joint's first hinge, with two side sites; a fraction ``wrap_fraction``
  of the muscles wrap around the cylinder of the first joint they cross.

Every site is placed at least :data:`MIN_AXIS_DISTANCE` from the first hinge axis of the
joints its tendon segment crosses, and every segment must change length by at least
:data:`MIN_SEGMENT_SPAN` over random angles of its joint (else the route is drawn again), so a
muscle's length really changes with each group it is said to span; ``tests/test_synthetic.py`` checks the truth against the moment arms
(``grouping.discovery.truth.derive_truth``) and the unmoved muscles against babbled lengths.

**Real models' traits (issue 16).** All off by default (the defaults give the bodies above,
bit for bit); :func:`realistic_spec` turns them on together (presets ``"hand"``,
``"shoulder"``, ``"generic"``; CLI ``--preset``):

* ``chain_length`` (``--chain-length``): a palm ``link000`` with chains of that many links
  (fingers) instead of a random tree; ``root_dofs`` (``--root-dofs``): the palm's hinges.
* ``max_span`` (``--max-span``, 2–8): the long polyarticular muscles (``triple_fraction``,
  ``--long-fraction``) span 3 to ``max_span`` groups (finger flexors over wrist and fingers).
* ``no_mono_fraction`` (``--poly-only``): that share of the groups has no monoarticular
  muscle; ``max(1, min_mono)`` polyarticular muscles span each such group (drawn first).
* ``identical_pairs`` (``--identical-pairs``): that many parent–child pairs of groups crossed
  by exactly the same muscles: no muscle ends between them or starts at the child, none is
  monoarticular there (``grouping.discovery.truth.identical_groups`` finds them).
* ``aligned_fraction`` (``--aligned``): *DOF-aligned* muscles. At each joint such a muscle
  crosses, its segment is a chord in the plane through the joint centre perpendicular to one
  hinge axis (drawn per joint), :data:`ALIGNED_ARM` from the centre, so at the home posture it
  acts about that hinge only; as the other hinges turn it gains small moment arms about them
  (the same joint group, so the truth is unchanged). Its sites keep :data:`MIN_AXIS_DISTANCE`
  from that hinge's axis (rather than the first hinge's); an intermediate link holds two of
  them (the exit of one crossing, the entry of the next); it never wraps.
* ``small_arm_fraction`` (``--small-arms``): the same chords only :data:`SMALL_ARM` from the
  centre, their sites :data:`SMALL_REACH` from the axis (the one exception to
  :data:`MIN_AXIS_DISTANCE`; each segment must change length by :data:`SMALL_SEGMENT_SPAN`):
  tiny moment arms that change, even in sign, with the angle.

The options' cross-checks are ``ValueError`` s naming the values (more groups without
monoarticular muscles than polyarticular muscles can span, more identical pairs than the tree
has disjoint parent–child pairs, ...). :func:`grouping.discovery.body_stats.body_statistics`
measures each trait on the result (``scripts/dev/body_stats_table.py``: real models beside
these bodies).
The muscles are listed in a random order under neutral names (``m0000`` …), so the actuator
order says nothing about the groups.

Muscle length ranges come from a kinematic sweep of random postures
(:func:`musclegym.kinematics.sample_postures`, :func:`~musclegym.kinematics.muscle_lengths_at`),
as for the bundled bodies; ``<lengthrange mode="none"/>``, so compiling never simulates. An
unmoved muscle's length range is its constant length ±5 %.

Python::

    from envs_assets.synthetic import SyntheticBodySpec, make_synthetic_body, realistic_spec, write_synthetic_body
    xml, truth = make_synthetic_body(SyntheticBodySpec(n_muscles=200, poly_fraction=0.4, seed=3))
    truth["groups"]     # {"link000": ["m0012", ...], ...}: a polyarticular muscle in each group it spans
    write_synthetic_body(SyntheticBodySpec(n_muscles=200), "out/")   # out/<name>.xml, out/groups.json

    xml, truth = make_synthetic_body(realistic_spec(60, seed=1, kind="hand"))

Command line::

    python -m envs_assets.synthetic --muscles 200 --poly 0.4 --seed 3 --out DIR
    python -m envs_assets.synthetic --preset shoulder --muscles 120 --out DIR   # or: musclegym synth ...
"""
from __future__ import annotations

import colorsys
import dataclasses
import json
import logging
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np

logger = logging.getLogger(__name__)

__all__ = ["SyntheticBodySpec", "make_synthetic_body", "write_synthetic_body", "default_n_groups",
           "PRESETS", "realistic_spec", "benchmark_spec", "benchmark_body", "SynthArgs", "run", "main"]

BASE_CHILD_PROB = 0.15  # a link (other than link001) hangs from the base with this probability
MIN_AXIS_DISTANCE = 0.012  # m: sites keep at least this distance from the hinge axes they cross
WRAP_RADIUS = 0.008  # m
LENGTH_SWEEP_SAMPLES = 2000
LENGTH_MARGIN = 0.05
UNMOVED_MARGIN = 0.05  # an unmoved muscle's lengthrange: its length ± this fraction
MIN_SPAN = 1e-3  # m: a moved muscle's length must vary at least this much over the sweep
MIN_SEGMENT_SPAN = 4e-3  # m: each tendon segment must change length this much with its joint
ALIGNED_ARM = (0.012, 0.025)  # m: moment arm (at home) of a DOF-aligned crossing
ALIGNED_REACH = (0.02, 0.04)  # m: how far its sites sit from the chord's foot, either side
SMALL_ARM = (0.0005, 0.003)  # m: moment arm (at home) of a small-arm crossing
SMALL_REACH = (0.005, 0.009)  # m: ... its sites (nearer the axis than MIN_AXIS_DISTANCE)
SMALL_SEGMENT_SPAN = 1.5e-3  # m: ... and the length change each of its segments must reach
MAX_SPAN = 8  # the longest polyarticular span max_span may ask for
_SWEEP_CHUNK = 250


@dataclass(frozen=True)
class SyntheticBodySpec:
    """What to generate. Every field has a default; ``seed`` fixes everything random."""

    n_muscles: int = 200
    """Muscles in all (moved + unmoved), 1 to 10,000 or more."""
    poly_fraction: float = 0.0
    """Fraction p (0–1) of the moved muscles that span 2–3 adjacent joint groups."""
    n_groups: int | None = None
    """Joint groups (jointed links); default :func:`default_n_groups` (≈ √(moved muscles))."""
    dofs: tuple[int, int] = (1, 3)
    """Fewest and most hinge DOFs of a joint group (1 ≤ min ≤ max ≤ 3), drawn uniformly."""
    triple_fraction: float = 0.25
    """Of the polyarticular muscles, the fraction spanning 3 groups or more, up to ``max_span``
    (where a chain allows)."""
    n_unmoved: int = 0
    """Muscles that never change length (same-link tendons and muscles across a locked joint)."""
    wrapping: bool = False
    """Add a wrapping cylinder at every joint."""
    wrap_fraction: float = 0.5
    """With ``wrapping``: the fraction of muscles routed around a cylinder."""
    min_mono: int = 1
    """Each joint group keeps at least this many monoarticular muscles; a group picked by
    ``no_mono_fraction`` / ``identical_pairs`` has none, and this many (at least one)
    polyarticular muscles span it instead."""
    max_span: int = 3
    """Most joint groups one polyarticular muscle spans (2–8); the ``triple_fraction`` long
    muscles span 3 to ``max_span`` (drawn uniformly among the spans the tree allows)."""
    chain_length: int | None = None
    """Tree shape: None, a random tree; else *chains* — ``link000`` (a palm) hangs from the
    base and the other links form chains of this many links hanging from it (fingers; the last
    one may be shorter)."""
    root_dofs: int | None = None
    """Hinge DOFs of ``link000`` (1–3; default drawn like the others from ``dofs``)."""
    no_mono_fraction: float = 0.0
    """Fraction (0–1) of the joint groups with no monoarticular muscle: spanned only by
    polyarticular ones (each such group gets at least one). The groups of ``identical_pairs``
    count towards it."""
    identical_pairs: int = 0
    """Parent–child pairs of joint groups crossed by exactly the same muscles: every muscle
    crossing the parent continues through the child, every muscle crossing the child comes
    through the parent, neither has a monoarticular muscle (two joints of one finger under the
    same tendons). Pairs share no group."""
    aligned_fraction: float = 0.0
    """Fraction (0–1) of the moved muscles that are *DOF-aligned*: at each joint they cross,
    their two sites lie in the plane through the joint centre perpendicular to one hinge axis
    (drawn per joint), so at the home posture they act about that hinge only, with small,
    posture-dependent moment arms about the joint's other hinges."""
    small_arm_fraction: float = 0.0
    """Fraction (0–1) of the moved muscles with tiny, posture-dependent moment arms: each
    crossing is a chord :data:`SMALL_ARM` (0.5–3 mm) from the joint centre, perpendicular to one
    hinge (so these are DOF-aligned too), its sites :data:`SMALL_REACH` (5–9 mm) from the axis
    — nearer than :data:`MIN_AXIS_DISTANCE`, or the arm would grow past 5 mm as the joint
    turns; it changes with the angle (it may change sign)."""
    force: float = 30.0
    """Peak isometric force of each muscle (N)."""
    seed: int = 0
    name: str | None = None
    """Model name and file stem; default ``synthetic_m<M>_p<100p>_s<seed>``."""

    def resolved_name(self) -> str:
        return self.name or f"synthetic_m{self.n_muscles}_p{round(100 * self.poly_fraction):02d}_s{self.seed}"


def default_n_groups(n_moved: int) -> int:
    """The default number of joint groups for ``n_moved`` moved muscles: ``round(√n)``, ≥ 2
    (1 for a body of fewer than 4 muscles)."""
    return max(1 if n_moved < 4 else 2, int(round(math.sqrt(n_moved))))


PRESETS = ("hand", "shoulder", "generic")


def realistic_spec(n_muscles: int = 200, seed: int = 0, kind: str = "generic", **overrides) -> SyntheticBodySpec:
    """A body with real models' traits (issue 16); ``overrides`` replace any field.

    * ``"hand"``: a palm (``link000``, 2 hinges) and fingers — chains of three 1-hinge links,
      about one finger per 10 muscles —; 60 % polyarticular, half of them long (3–4 groups:
      flexors and extensors over the wrist and every finger joint), 40 % of the groups with no
      muscle of their own, one identical pair (two finger joints under the same tendons) per
      two fingers, every muscle DOF-aligned, 20 % with tiny moment arms;
    * ``"shoulder"``: a random tree of 2–3-hinge joints (``link000`` has 3), about 8 muscles per
      group, 35 % polyarticular (a fifth of them over 3 groups), 90 % DOF-aligned muscles (each
      acts mainly on one hinge of its joint), 10 % of the groups without own muscles, 15 % tiny
      moment arms;
    * ``"generic"``: a random tree of 1–3-hinge joints, about 5 muscles per group, 50 %
      polyarticular (35 % of them over 3–4 groups), 70 % DOF-aligned, 20 % of the groups without
      own muscles, one identical pair per 12 groups (at least one), 20 % tiny moment arms.

    Every preset asks for ``min_mono=2`` (a group has two muscles of its own, or two
    polyarticular muscles spanning it, at least), or 1 where the monoarticular muscles are too
    few for 2 (a small body) and ``min_mono`` is not among the overrides.

    Raises:
        ValueError: an unknown ``kind``, or a body the traits do not fit (too few muscles).
    """
    if kind not in PRESETS:
        raise ValueError(f"kind must be one of {', '.join(PRESETS)}, got {kind!r}")
    if not _is_int(n_muscles) or n_muscles < 1:
        raise ValueError(f"n_muscles must be a positive integer, got {n_muscles!r}")
    name = f"synthetic_{kind}_m{n_muscles}_s{seed}"
    if kind == "hand":
        n_fingers = max(2, int(round(n_muscles / 10)))
        spec = SyntheticBodySpec(
            n_muscles=n_muscles, poly_fraction=0.6, n_groups=1 + 3 * n_fingers, dofs=(1, 1), root_dofs=2,
            chain_length=3, triple_fraction=0.5, max_span=4, no_mono_fraction=0.4, min_mono=2,
            identical_pairs=max(1, n_fingers // 2), aligned_fraction=1.0, small_arm_fraction=0.2,
            seed=seed, name=name)
    elif kind == "shoulder":
        spec = SyntheticBodySpec(
            n_muscles=n_muscles, poly_fraction=0.35, n_groups=max(2, int(round(n_muscles / 8))), dofs=(2, 3),
            root_dofs=3, triple_fraction=0.2, max_span=3, no_mono_fraction=0.1, min_mono=2,
            aligned_fraction=0.9, small_arm_fraction=0.15, seed=seed, name=name)
    else:
        n_groups = max(3, int(round(n_muscles / 5)))
        spec = SyntheticBodySpec(
            n_muscles=n_muscles, poly_fraction=0.5, n_groups=n_groups, dofs=(1, 3), triple_fraction=0.35,
            max_span=4, no_mono_fraction=0.2, min_mono=2, identical_pairs=max(1, n_groups // 12),
            aligned_fraction=0.7, small_arm_fraction=0.2, seed=seed, name=name)
    spec = dataclasses.replace(spec, **overrides)
    if "min_mono" not in overrides and _is_int(spec.n_unmoved) and 0 <= spec.n_unmoved < n_muscles:
        n_moved = n_muscles - spec.n_unmoved
        n_groups = spec.n_groups if spec.n_groups is not None else default_n_groups(n_moved)
        n_mono = n_moved - int(round(spec.poly_fraction * n_moved))
        if n_mono < 2 * (n_groups - _n_no_mono(spec, n_groups)):
            spec = dataclasses.replace(spec, min_mono=1)  # a small body: one own muscle a group
    return spec


def benchmark_spec(cell: float | str, n_muscles: int, seed: int, **overrides) -> SyntheticBodySpec:
    """The body of one benchmark cell: the generator's defaults at polyarticular fraction
    ``cell`` (a number), or the :func:`realistic_spec` preset ``cell`` (a kind name)."""
    if isinstance(cell, str):
        return realistic_spec(n_muscles, seed, kind=cell, **overrides)
    return SyntheticBodySpec(n_muscles=n_muscles, poly_fraction=cell, seed=seed, **overrides)


def benchmark_body(cell: float | str, n_muscles: int, seed: int) -> tuple[mujoco.MjModel, dict]:
    """The compiled body of one grouping-benchmark cell (:func:`benchmark_spec`) and its
    ``groups.json`` document, with one unmoved muscle per 50 (at least one), as
    ``scripts/bench/bench_synthetic.py`` and the development scripts score it."""
    xml, truth = make_synthetic_body(benchmark_spec(cell, n_muscles, seed, n_unmoved=max(1, n_muscles // 50)))
    return mujoco.MjModel.from_xml_string(xml), truth  # the generated body references no files


# --------------------------------------------------------------------------------------------
# Checks
# --------------------------------------------------------------------------------------------


def _is_int(x) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, bool)


def _check(spec: SyntheticBodySpec) -> None:
    if not _is_int(spec.n_muscles) or spec.n_muscles < 1:
        raise ValueError(f"n_muscles must be a positive integer, got {spec.n_muscles!r}")
    for field in ("poly_fraction", "triple_fraction", "wrap_fraction"):
        v = getattr(spec, field)
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not 0.0 <= float(v) <= 1.0:
            raise ValueError(f"{field} must be in [0, 1], got {v!r}")
    if not _is_int(spec.n_unmoved) or not 0 <= spec.n_unmoved < spec.n_muscles:
        raise ValueError(f"n_unmoved must be an integer in [0, n_muscles={spec.n_muscles}) "
                         f"(at least one muscle must move), got {spec.n_unmoved!r}")
    if spec.n_groups is not None and (not _is_int(spec.n_groups) or spec.n_groups < 1):
        raise ValueError(f"n_groups must be a positive integer or None, got {spec.n_groups!r}")
    lo_hi = tuple(spec.dofs)
    if len(lo_hi) != 2 or not all(_is_int(d) for d in lo_hi) or not 1 <= lo_hi[0] <= lo_hi[1] <= 3:
        raise ValueError(f"dofs must be (min, max) with 1 <= min <= max <= 3, got {spec.dofs!r}")
    if not _is_int(spec.min_mono) or spec.min_mono < 0:
        raise ValueError(f"min_mono must be a non-negative integer, got {spec.min_mono!r}")
    for field in ("no_mono_fraction", "aligned_fraction", "small_arm_fraction"):
        v = getattr(spec, field)
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not 0.0 <= float(v) <= 1.0:
            raise ValueError(f"{field} must be in [0, 1], got {v!r}")
    if not _is_int(spec.max_span) or not 2 <= spec.max_span <= MAX_SPAN:
        raise ValueError(f"max_span must be an integer in [2, {MAX_SPAN}], got {spec.max_span!r}")
    if spec.chain_length is not None and (not _is_int(spec.chain_length) or spec.chain_length < 1):
        raise ValueError(f"chain_length must be a positive integer or None, got {spec.chain_length!r}")
    if spec.root_dofs is not None and (not _is_int(spec.root_dofs) or not 1 <= spec.root_dofs <= 3):
        raise ValueError(f"root_dofs must be 1, 2, 3 or None, got {spec.root_dofs!r}")
    if not _is_int(spec.identical_pairs) or spec.identical_pairs < 0:
        raise ValueError(f"identical_pairs must be a non-negative integer, got {spec.identical_pairs!r}")
    if not (isinstance(spec.force, (int, float)) and spec.force > 0 and math.isfinite(spec.force)):
        raise ValueError(f"force must be a positive number (N), got {spec.force!r}")
    if not _is_int(spec.seed):
        raise ValueError(f"seed must be an integer, got {spec.seed!r}")


def _n_no_mono(spec: SyntheticBodySpec, n_groups: int) -> int:
    """How many joint groups get no monoarticular muscle (``no_mono_fraction``, at least the
    ``identical_pairs``' groups)."""
    return max(int(round(spec.no_mono_fraction * n_groups)), 2 * spec.identical_pairs)


def _counts(spec: SyntheticBodySpec, n_groups: int, n_pairs: int) -> tuple[int, int]:
    """(monoarticular, polyarticular) muscle counts; ValueError when the tree cannot hold them."""
    n_moved = spec.n_muscles - spec.n_unmoved
    n_poly = int(round(spec.poly_fraction * n_moved))
    n_mono = n_moved - n_poly
    if n_poly and not n_pairs:
        raise ValueError(f"poly_fraction={spec.poly_fraction} asks for {n_poly} polyarticular muscle(s), "
                         f"but a tree of n_groups={n_groups} has no two adjacent joint groups to span")
    n_bare = _n_no_mono(spec, n_groups)
    if n_bare > n_groups:
        raise ValueError(f"identical_pairs={spec.identical_pairs} needs {n_bare} joint groups without "
                         f"monoarticular muscles, but there are only n_groups={n_groups}")
    if n_bare and not n_pairs:
        raise ValueError(f"no_mono_fraction={spec.no_mono_fraction} / identical_pairs={spec.identical_pairs} ask "
                         f"for {n_bare} group(s) spanned only by polyarticular muscles, but a tree of "
                         f"n_groups={n_groups} has no two adjacent joint groups to span")
    n_own = n_groups - n_bare
    if n_mono < spec.min_mono * n_own:
        bare = (f" ({n_bare} of them without monoarticular muscles: no_mono_fraction={spec.no_mono_fraction}, "
                f"identical_pairs={spec.identical_pairs})" if n_bare else "")
        raise ValueError(
            f"poly_fraction={spec.poly_fraction} makes {n_poly} of {n_moved} moved muscles polyarticular, "
            f"leaving {n_mono} monoarticular for n_groups={n_groups} groups{bare} (min_mono={spec.min_mono} each): "
            "lower poly_fraction or n_groups, or set min_mono=0")
    if n_mono and not n_own:
        raise ValueError(f"no_mono_fraction={spec.no_mono_fraction} leaves no joint group for the {n_mono} "
                         "monoarticular muscle(s): lower it or raise poly_fraction to 1")
    return n_mono, n_poly


# --------------------------------------------------------------------------------------------
# Geometry
# --------------------------------------------------------------------------------------------

def _r(x, nd: int = 4):
    if isinstance(x, (tuple, list, np.ndarray)):
        return [_r(v, nd) for v in x]
    v = round(float(x), nd)
    return 0.0 if v == 0 else v


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _perp(rng: np.random.Generator, d: np.ndarray) -> np.ndarray:
    """A random unit vector perpendicular to ``d``."""
    while True:
        v = rng.normal(size=3)
        v -= v.dot(d) * d
        n = np.linalg.norm(v)
        if n > 1e-6:
            return v / n


def _axis_distance(p: np.ndarray, centre: np.ndarray, axis: np.ndarray) -> float:
    r = p - centre
    return float(np.linalg.norm(r - r.dot(axis) * axis))


@dataclass
class _Link:
    name: str
    parent: int  # -1: the base
    pos: np.ndarray  # joint centre, in the parent's frame (= world orientation at home)
    direction: np.ndarray
    length: float
    axes: np.ndarray  # dofs × 3
    ranges: np.ndarray  # dofs × 2, radians
    locked: bool = False
    probes: np.ndarray | None = None  # random orientations to test tendon segments against


@dataclass
class _Muscle:
    kind: str  # "mono" | "poly" | "same_link" | "locked"
    links: tuple[int, ...]  # the links its sites are on, origin first (-1 = base)
    points: list  # per path item: ("site", link, xyz) or ("wrap", joint link index, side)
    groups: tuple[int, ...]  # joint groups (link indices) it spans
    style: str = "random"  # "random" (sites around the joint) | "aligned" | "small" (_crossing)


def _tree(rng: np.random.Generator, n_groups: int, dofs: tuple[int, int],
          chain_length: int | None = None, root_dofs: int | None = None) -> list[_Link]:
    links: list[_Link] = []
    for k in range(n_groups):
        if k == 0:
            parent = -1
        elif chain_length is not None:  # chains of chain_length links hanging from link000
            parent = 0 if (k - 1) % chain_length == 0 else k - 1
        elif k == 1:
            parent = 0
        else:
            parent = -1 if rng.random() < BASE_CHILD_PROB else int(rng.integers(0, k))
        if parent < 0:
            direction = _unit(rng.normal(size=3))
            pos = 0.06 * direction
        elif chain_length is not None:
            p = links[parent]
            direction = _unit(p.direction + 0.5 * _unit(rng.normal(size=3)))
            pos = p.length * p.direction
            if parent == 0:  # the fingers' bases spread across the palm's end
                pos = pos + rng.uniform(0.0, 0.03) * _perp(rng, p.direction)
        else:
            p = links[parent]
            direction = _unit(p.direction + 0.9 * _unit(rng.normal(size=3)))
            pos = p.length * p.direction
        length = float(rng.uniform(0.10, 0.18))
        n = root_dofs if (k == 0 and root_dofs is not None) else int(rng.integers(dofs[0], dofs[1] + 1))
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        axes = q.T[:n]
        lo = np.radians(rng.uniform(-80, -30, size=n))
        hi = np.radians(rng.uniform(30, 80, size=n))
        links.append(_Link(f"link{k:03d}", parent, pos, direction, length, axes, np.stack([lo, hi], 1)))
        links[-1].probes = _probe_rotations(rng, links[-1])
    return links


def _frame_origin(links: list[_Link], k: int) -> np.ndarray:
    """World position (at home) of link ``k``'s frame (-1: the base, at the origin)."""
    out = np.zeros(3)
    while k >= 0:
        out = out + links[k].pos
        k = links[k].parent
    return out


def _sample(rng, make, ok, tries: int = 50):
    for _ in range(tries):
        p = make()
        if ok(p):
            return p
    raise RuntimeError("could not place a site clear of the joint axes (generator bug)")


def _near_joint_on_parent(rng, links: list[_Link], k: int) -> np.ndarray:
    """A point on link ``k``'s parent (its frame), near and clear of joint ``k``'s first axis."""
    link = links[k]
    c, a = link.pos, link.axes[0]
    if link.parent < 0:
        back = link.direction
        span = (0.03, 0.07)
    else:
        back = links[link.parent].direction
        span = (0.25 * links[link.parent].length, 0.8 * links[link.parent].length)

    def make():
        return c - rng.uniform(*span) * back + rng.uniform(0.015, 0.035) * _perp(rng, back)
    return _sample(rng, make, lambda p: _axis_distance(p, c, a) >= MIN_AXIS_DISTANCE)


def _on_link(rng, links: list[_Link], k: int, clear_of: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """A point on link ``k`` (its frame) clear of the given ``(centre, axis)`` lines."""
    d, ell = links[k].direction, links[k].length

    def make():
        return rng.uniform(0.2, 0.8) * ell * d + rng.uniform(0.015, 0.035) * _perp(rng, d)
    return _sample(rng, make, lambda p: all(_axis_distance(p, c, a) >= MIN_AXIS_DISTANCE for c, a in clear_of))


def _chain(links: list[_Link], k: int, n: int) -> list[int] | None:
    """``[ancestor, ..., k]`` covering ``n`` joint groups ending at ``k`` (None if too short)."""
    out = [k]
    for _ in range(n - 1):
        if links[out[0]].parent < 0:
            return None
        out.insert(0, links[out[0]].parent)
    return out


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    x, y, z = axis
    c, s_, C = math.cos(angle), math.sin(angle), 1 - math.cos(angle)
    return np.array([[c + x * x * C, x * y * C - z * s_, x * z * C + y * s_],
                     [y * x * C + z * s_, c + y * y * C, y * z * C - x * s_],
                     [z * x * C - y * s_, z * y * C + x * s_, c + z * z * C]])


def _probe_rotations(rng, link: _Link, n: int = 12) -> np.ndarray:
    """``n`` random orientations (``n × 3 × 3``) of a link relative to its parent, its hinges
    applied in order at angles uniform in their ranges."""
    out = np.empty((n, 3, 3))
    for i in range(n):
        R = np.eye(3)
        for axis, (lo, hi) in zip(link.axes, link.ranges):
            R = R @ _rotation(axis, rng.uniform(lo, hi))
        out[i] = R
    return out


def _segment_span(link: _Link, a: np.ndarray, b: np.ndarray) -> float:
    """How much the straight segment from ``a`` (parent frame) to ``b`` (link frame) changes
    length over the link's probe orientations (the joint at ``link.pos``)."""
    lengths = np.linalg.norm(link.pos + link.probes @ b - a, axis=1)
    return float(lengths.max() - lengths.min())


def _route(rng, links: list[_Link], chain: list[int], wrap: bool, tries: int = 100) -> list:
    """Sites for a muscle spanning the joints of ``chain`` (origin on the first link's parent).

    Each tendon segment crosses one joint; a route is kept only if every segment changes
    length by at least :data:`MIN_SEGMENT_SPAN` over random angles of that joint, so the
    muscle really moves with every group it spans (and has a usable length range).
    """
    for _ in range(tries):
        items = _route_once(rng, links, chain, wrap)
        points = [it for it in items if it[0] == "site"]
        if all(_segment_span(links[k], points[j][2], points[j + 1][2]) >= MIN_SEGMENT_SPAN
               for j, k in enumerate(chain)):
            return items
    raise RuntimeError(f"could not route a muscle over {[links[k].name for k in chain]} (generator bug)")


def _route_once(rng, links: list[_Link], chain: list[int], wrap: bool) -> list:
    first = chain[0]
    origin = _near_joint_on_parent(rng, links, first)
    items: list = [("site", links[first].parent, origin)]
    if wrap:
        c, a = links[first].pos, links[first].axes[0]
        if _axis_distance(origin, c, a) >= 2 * WRAP_RADIUS:
            r = origin - c
            side = 1 if (r - r.dot(a) * a).dot(_wrap_side(links[first])) >= 0 else -1
            items.append(("wrap", first, side))
    for j, k in enumerate(chain):
        # a point on k clear of k's joint (through k's origin) and of the next joint
        clear = [(np.zeros(3), links[k].axes[0])]
        if j + 1 < len(chain):
            nxt = links[chain[j + 1]]
            clear.append((nxt.pos, nxt.axes[0]))
        items.append(("site", k, _on_link(rng, links, k, clear)))
    if wrap and len(items) > 2 and items[1][0] == "wrap":
        # the wrap sits between the origin and the first point on `first`: that point must clear it too
        if _axis_distance(items[2][2], np.zeros(3), links[first].axes[0]) < 2 * WRAP_RADIUS:
            items.pop(1)
    return items


def _wrap_side(link: _Link) -> np.ndarray:
    a = link.axes[0]
    v = np.cross(a, link.direction)
    if np.linalg.norm(v) < 1e-6:
        v = np.cross(a, [1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.cross(a, [0.0, 1.0, 0.0])
    return _unit(v)


# --------------------------------------------------------------------------------------------
# The body
# --------------------------------------------------------------------------------------------

def _crossing(rng, links: list[_Link], k: int, small: bool, tries: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """The two sites of a DOF-aligned tendon segment across joint ``k``: ``a`` on the parent
    (its frame), ``b`` on link ``k`` (its frame). The segment is a chord in the plane through
    the joint centre perpendicular to one hinge axis (drawn), its foot ``ρ`` from the centre
    (:data:`ALIGNED_ARM`, or :data:`SMALL_ARM` for ``small``), pointing roughly along the link;
    kept when it changes length by :data:`MIN_SEGMENT_SPAN` (``small``: :data:`SMALL_SEGMENT_SPAN`)
    over the link's probe orientations."""
    link = links[k]
    arm, reach = (SMALL_ARM, SMALL_REACH) if small else (ALIGNED_ARM, ALIGNED_REACH)
    need = SMALL_SEGMENT_SPAN if small else MIN_SEGMENT_SPAN
    for _ in range(tries):
        u = link.axes[int(rng.integers(0, len(link.axes)))]
        f = link.direction - link.direction.dot(u) * u
        f = f / np.linalg.norm(f) if np.linalg.norm(f) > 0.3 else _perp(rng, u)
        f = _unit(f + 0.6 * _perp(rng, u))  # still perpendicular to u
        n = np.cross(u, f) * (1 if rng.random() < 0.5 else -1)
        rho = rng.uniform(*arm)
        back, ahead = rng.uniform(*reach, size=2)
        a = link.pos + rho * n - back * f
        b = rho * n + ahead * f
        if _segment_span(link, a, b) >= need:
            return a, b
    raise RuntimeError(f"could not route a {'small-arm' if small else 'DOF-aligned'} segment across "
                       f"{link.name} (generator bug)")


def _route_crossings(rng, links: list[_Link], chain: list[int], small: bool) -> list:
    """Sites of a DOF-aligned muscle over ``chain``: one :func:`_crossing` per joint, so an
    intermediate link holds two sites (the exit of one crossing, the entry of the next)."""
    items: list = []
    for k in chain:
        a, b = _crossing(rng, links, k, small)
        items += [("site", links[k].parent, a), ("site", k, b)]
    return items


def _keeps_pairs(chain: list[int], frozen: list[tuple[int, int]]) -> bool:
    """Whether a muscle over ``chain`` keeps every identical pair ``(k, c)`` identical: it
    crosses both or neither (k directly followed by c)."""
    for k, c in frozen:
        if k in chain and (chain.index(k) + 1 == len(chain) or chain[chain.index(k) + 1] != c):
            return False
        if c in chain and (chain.index(c) == 0 or chain[chain.index(c) - 1] != k):
            return False
    return True


def _chains_by_span(links: list[_Link], n_groups: int, max_span: int,
                    frozen: list[tuple[int, int]]) -> dict[int, list[int]]:
    """Span → the insertion links (ascending) of the polyarticular chains of that span that the
    tree has and that keep the identical pairs."""
    out = {}
    for span in range(2, max_span + 1):
        out[span] = [k for k in range(n_groups)
                     if (ch := _chain(links, k, span)) is not None and _keeps_pairs(ch, frozen)]
    return out


def _identical_pairs(rng, links: list[_Link], n_groups: int, n: int) -> list[tuple[int, int]]:
    """``n`` parent–child pairs of joint groups sharing no group: random, or (if 20 random
    tries fall short) a maximum matching of the tree, found from the leaves up."""
    if not n:
        return []
    edges = [(links[c].parent, c) for c in range(n_groups) if links[c].parent >= 0]
    for _ in range(20):
        used: set[int] = set()
        got = []
        for i in rng.permutation(len(edges)):
            k, c = edges[i]
            if k not in used and c not in used:
                got.append((k, c))
                used |= {k, c}
                if len(got) == n:
                    return sorted(got)
    used, got = set(), []
    for c in range(n_groups - 1, 0, -1):  # a child's index is above its parent's
        k = links[c].parent
        if k >= 0 and k not in used and c not in used:
            got.append((k, c))
            used |= {k, c}
    if len(got) < n:
        raise ValueError(f"identical_pairs={n}, but the tree of n_groups={n_groups} has at most {len(got)} "
                         "parent-child pairs of joint groups that share no group: lower identical_pairs "
                         "or raise n_groups")
    return sorted(got[:n])


def _plan(spec: SyntheticBodySpec):
    rng = np.random.default_rng(spec.seed)
    n_moved = spec.n_muscles - spec.n_unmoved
    n_groups = spec.n_groups if spec.n_groups is not None else default_n_groups(n_moved)
    links = _tree(rng, n_groups, tuple(spec.dofs), spec.chain_length, spec.root_dofs)
    pairs = [k for k, l in enumerate(links) if l.parent >= 0]  # insertion links of 2-spans
    n_mono, n_poly = _counts(spec, n_groups, len(pairs))
    wrap = (lambda: bool(spec.wrapping and rng.random() < spec.wrap_fraction))

    # groups without monoarticular muscles: the identical pairs, then random ones; each is
    # spanned by a polyarticular muscle drawn first ("forced")
    frozen = _identical_pairs(rng, links, n_groups, spec.identical_pairs)
    chains = _chains_by_span(links, n_groups, spec.max_span, frozen)  # default: [2] pairs, [3] triples
    bare = [g for pair in frozen for g in pair]
    n_more = _n_no_mono(spec, n_groups) - len(bare)
    if n_more > 0:
        coverable = sorted({g for span, ks in chains.items() for k in ks for g in _chain(links, k, span)}
                           - set(bare))
        if len(coverable) < n_more:
            raise ValueError(f"no_mono_fraction={spec.no_mono_fraction} asks for {n_more + len(bare)} group(s) "
                             f"spanned only by polyarticular muscles, but only {len(coverable) + len(bare)} of "
                             f"the n_groups={n_groups} can be spanned")
        bare += sorted(int(g) for g in rng.choice(coverable, size=n_more, replace=False))
    forced: list[list[int]] = []
    covered = dict.fromkeys(bare, 0)
    for g in bare:  # each spanned by max(1, min_mono) polyarticular muscles at least
        options = [ch for span in sorted(chains) for k in chains[span] if g in (ch := _chain(links, k, span))]
        while covered[g] < max(1, spec.min_mono):
            forced.append(options[int(rng.integers(len(options)))])
            for h in forced[-1]:
                if h in covered:
                    covered[h] += 1
    if len(forced) > n_poly:
        raise ValueError(f"no_mono_fraction={spec.no_mono_fraction} and identical_pairs={spec.identical_pairs} "
                         f"need at least {len(forced)} polyarticular muscles to span the {len(bare)} group(s) "
                         f"without monoarticular muscles, but poly_fraction={spec.poly_fraction} gives {n_poly}")

    muscles: list[_Muscle] = []
    # monoarticular: min_mono per group first, the rest uniformly over groups
    if bare:
        own = [k for k in range(n_groups) if k not in bare]
        mono_links = [k for k in own for _ in range(spec.min_mono)]
        if n_mono > len(mono_links):
            mono_links += [int(k) for k in rng.choice(own, size=n_mono - len(mono_links))]
    else:
        mono_links = [k for k in range(n_groups) for _ in range(spec.min_mono)]
        mono_links += rng.integers(0, n_groups, size=n_mono - len(mono_links)).tolist()
    n_routed = n_mono + n_poly
    styled = {}
    for field in ("aligned_fraction", "small_arm_fraction"):
        flags = np.zeros(n_routed, dtype=bool)
        if getattr(spec, field) > 0:
            flags[rng.permutation(n_routed)[:int(round(getattr(spec, field) * n_routed))]] = True
        styled[field] = flags

    def style(i: int) -> str:
        return ("small" if styled["small_arm_fraction"][i] else
                "aligned" if styled["aligned_fraction"][i] else "random")

    def route(i: int, chain: list[int]) -> list:
        if style(i) != "random":
            return _route_crossings(rng, links, chain, small=style(i) == "small")
        return _route(rng, links, chain, wrap())

    for i, k in enumerate(mono_links):
        muscles.append(_Muscle("mono", (), route(i, [k]), (k,), style(i)))
    long_spans = [span for span in sorted(chains) if span >= 3 and chains[span]]
    n_triple = int(round(spec.triple_fraction * n_poly)) if long_spans else 0
    n_triple -= sum(len(ch) >= 3 for ch in forced)
    for j in range(n_poly):
        if j < len(forced):
            chain = forced[j]
        else:
            long = j - len(forced) < n_triple
            span = (long_spans[0] if len(long_spans) == 1 else int(rng.choice(long_spans))) if long else 2
            chain = _chain(links, int(rng.choice(chains[span])), span)
        muscles.append(_Muscle("poly", (), route(n_mono + j, chain), tuple(chain), style(n_mono + j)))
    # unmoved: alternately both sites on one link, and across a locked joint
    n_locked = spec.n_unmoved // 2
    n_same = spec.n_unmoved - n_locked
    for _ in range(n_same):
        k = int(rng.integers(0, n_groups))
        a = _on_link(rng, links, k, [])
        b = _on_link(rng, links, k, [])
        while np.linalg.norm(a - b) < 0.02:
            b = _on_link(rng, links, k, [])
        muscles.append(_Muscle("same_link", (), [("site", k, a), ("site", k, b)], ()))
    if n_locked:
        host = int(rng.integers(0, n_groups))
        h = links[host]
        locked = _Link("locked000", host, h.length * h.direction, _unit(h.direction + 0.9 * _unit(rng.normal(size=3))),
                       0.08, _unit(rng.normal(size=3))[None], np.radians([[-45.0, 45.0]]), locked=True)
        locked.probes = _probe_rotations(rng, locked)  # routed as if it moved: only the lock holds it
        links.append(locked)
        kl = len(links) - 1
        for _ in range(n_locked):
            muscles.append(_Muscle("locked", (), _route(rng, links, [kl], False), ()))
    order = rng.permutation(len(muscles))
    return links, [muscles[i] for i in order], n_groups, frozen, sorted(bare)


def _muscle_rgba(k: int, n: int) -> list[float]:
    h = (k * 0.618033988749895) % 1.0  # golden-ratio hues: neighbours differ
    r, g, b = colorsys.hsv_to_rgb(h, 0.75, 0.9)
    return _r([r, g, b, 1.0], 3)


def _build_spec(spec: SyntheticBodySpec, links: list[_Link], muscles: list[_Muscle], names: list[str]) -> mujoco.MjSpec:
    ms = mujoco.MjSpec()
    ms.modelname = spec.resolved_name()
    ms.compiler.degree = False
    ms.compiler.autolimits = True
    ms.compiler.LRopt.mode = mujoco.mjtLRMode.mjLRMODE_NONE
    ms.option.timestep = 0.002
    ms.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    d = ms.default
    try:  # MuJoCo 4: joint damping is a polynomial
        d.joint.damping = [1.0, 0.0, 0.0]
    except TypeError:
        d.joint.damping = 1.0
    d.joint.armature = 0.02
    d.geom.density = 1000.0
    d.geom.contype = 0  # a fixed-base body without contacts: nothing to collide with
    d.geom.conaffinity = 0
    d.site.size = [0.004, 0.004, 0.004]
    d.site.group = 4
    d.site.rgba = [0.9, 0.9, 0.2, 1.0]
    d.tendon.width = 0.003
    d.actuator.ctrlrange = [0.0, 1.0]
    d.actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE

    rgba = [0.85, 0.76, 0.66, 0.5]
    base = ms.worldbody.add_body(name="base", pos=[0.0, 0.0, 1.2])
    base.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.05, 0.0, 0.0], rgba=rgba)
    bodies = {-1: base}
    for k, link in enumerate(links):
        body = bodies[link.parent].add_body(name=link.name, pos=_r(link.pos))
        bodies[k] = body
        for j, (axis, (lo, hi)) in enumerate(zip(link.axes, link.ranges)):
            body.add_joint(name=f"{link.name}_j{j}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=_r(axis, 6),
                           range=_r([lo, hi], 6))
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.012, 0.0, 0.0],
                      fromto=_r([0.0, 0.0, 0.0, *(link.length * link.direction)]), rgba=rgba)
        if link.locked:
            for j in range(len(link.axes)):
                ms.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=f"{link.name}_j{j}",
                                name=f"lock_{link.name}_j{j}")
    wraps_needed = sorted({it[1] for m in muscles for it in m.points if it[0] == "wrap"})
    for k in wraps_needed:
        link, parent = links[k], bodies[links[k].parent]
        side = _wrap_side(link)
        for s, sign in (("p", 1), ("n", -1)):
            parent.add_site(name=f"{link.name}_wrap_{s}", pos=_r(link.pos + sign * 2.5 * WRAP_RADIUS * side),
                            group=3, rgba=[0.2, 0.9, 0.9, 1.0])
        parent.add_geom(name=f"{link.name}_wrap", type=mujoco.mjtGeom.mjGEOM_CYLINDER, pos=_r(link.pos),
                        quat=_quat_z_to(link.axes[0]), size=[WRAP_RADIUS, 0.02, 0.0], group=3,
                        mass=0.0, rgba=[0.5, 0.5, 0.9, 0.3])
    for i, (m, name) in enumerate(zip(muscles, names)):
        tendon = ms.add_tendon(name=name, rgba=_muscle_rgba(i, len(muscles)))
        n_sites = sum(1 for it in m.points if it[0] == "site")
        k_site = 0
        for it in m.points:
            if it[0] == "wrap":
                wl = links[it[1]].name
                tendon.wrap_geom(f"{wl}_wrap", f"{wl}_wrap_{'p' if it[2] > 0 else 'n'}")
                continue
            sname = (f"{name}_origin" if k_site == 0 else
                     f"{name}_insertion" if k_site == n_sites - 1 else f"{name}_via{k_site}")
            k_site += 1
            bodies[it[1]].add_site(name=sname, pos=_r(it[2]))
            tendon.wrap_site(sname)
        act = ms.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_TENDON)
        act.set_to_muscle(timeconst=[0.01, 0.04], tausmooth=0.0, force=float(spec.force))
    return ms


def _quat_z_to(axis) -> list[float]:
    a = _unit(np.asarray(axis, dtype=float))
    c = float(a[2])
    if c > 1 - 1e-12:
        return [1.0, 0.0, 0.0, 0.0]
    if c < -1 + 1e-12:
        return [0.0, 1.0, 0.0, 0.0]
    q = np.array([1.0 + c, *np.cross([0.0, 0.0, 1.0], a)])
    return _r(q / np.linalg.norm(q), 6)


def _set_lengthranges(ms: mujoco.MjSpec, unmoved: np.ndarray, names: list[str], seed: int) -> None:
    """Length ranges from a sweep: uniform postures and, as many, *corner* postures (every hinge
    at one end of its range), where lengths of multi-DOF joints take their extremes."""
    from musclegym.kinematics import apply_joint_equalities, muscle_lengths_at, sample_postures

    model = ms.compile()
    rng = np.random.default_rng(seed)
    ids = np.arange(model.nu)
    lo = np.full(model.nu, np.inf)
    hi = np.full(model.nu, -np.inf)
    data = mujoco.MjData(model)
    adr = model.jnt_qposadr  # every joint is a limited hinge
    for start in range(0, LENGTH_SWEEP_SAMPLES, _SWEEP_CHUNK):
        n = min(_SWEEP_CHUNK, LENGTH_SWEEP_SAMPLES - start)
        if start % (2 * _SWEEP_CHUNK) == 0:
            q = sample_postures(model, n, rng)
        else:
            q = np.tile(model.qpos0, (n, 1))
            ends = rng.integers(0, 2, size=(n, model.njnt))
            q[:, adr] = np.where(ends == 1, model.jnt_range[:, 1], model.jnt_range[:, 0])
            q = apply_joint_equalities(model, q)
        if start == 0:
            q = np.concatenate([model.qpos0[None], q])
        lengths = muscle_lengths_at(model, q, ids, data=data)
        np.minimum(lo, lengths.min(axis=0), out=lo)
        np.maximum(hi, lengths.max(axis=0), out=hi)
    span = hi - lo
    actuators = ms.actuators  # (each access lists them all)
    for k in range(model.nu):
        if unmoved[k]:
            if span[k] > 1e-9:
                raise RuntimeError(f"unmoved muscle {names[k]} changes length by {span[k]:.3g} m (generator bug)")
            a, b = lo[k] * (1 - UNMOVED_MARGIN), hi[k] * (1 + UNMOVED_MARGIN)
        else:
            if span[k] < MIN_SPAN:
                raise RuntimeError(f"muscle {names[k]}: length varies by {span[k]:.3g} m only (generator bug)")
            a, b = lo[k] - LENGTH_MARGIN * span[k], hi[k] + LENGTH_MARGIN * span[k]
        actuators[k].lengthrange = [math.floor(a * 1e4) / 1e4, math.ceil(b * 1e4) / 1e4]


def _xml(ms: mujoco.MjSpec, spec: SyntheticBodySpec) -> str:
    text = ms.to_xml()
    old = '  <compiler angle="radian" autolimits="true"/>\n'
    if old not in text:
        old = '  <compiler angle="radian"/>\n'
        if old not in text:
            raise RuntimeError("unexpected <compiler> line in MjSpec.to_xml() output")
    fields = ", ".join(f"{f.name}={getattr(spec, f.name)!r}" for f in dataclasses.fields(spec))
    note = (f"  <!-- Generated by envs_assets/synthetic.py with MuJoCo {mujoco.__version__}: "
            f"SyntheticBodySpec({fields}) -->\n")
    new = note + ('  <compiler angle="radian" autolimits="true">\n'
                  '    <lengthrange mode="none"/>\n'
                  '  </compiler>\n')
    return text.replace(old, new, 1)


def make_synthetic_body(spec: SyntheticBodySpec) -> tuple[str, dict]:
    """Build a body: ``(mjcf_xml, truth)``.

    ``truth`` is the ``groups.json`` document (the bundled bodies' schema, plus the unmoved
    muscles): ``groups`` (joint group → muscles, a polyarticular muscle in each group it
    spans; unmoved muscles in none), ``links`` and ``joints`` of each group, ``muscles``
    (every muscle in actuator order → its groups, ``[]`` if unmoved), ``polyarticular``,
    ``unmoved`` (muscle → reason), the issue-16 traits (``no_mono_groups``,
    ``identical_pairs`` as ``[parent, child]``, the ``aligned`` and ``small_arm`` muscles;
    empty by default), counts, and ``spec`` (the generator's arguments).

    Raises:
        ValueError: a bad argument, naming the field and value (``poly_fraction`` outside
            [0, 1], no muscles, more polyarticular muscles than the tree's adjacent groups
            and ``min_mono`` allow, ...).
    """
    _check(spec)
    links, muscles, n_groups, frozen, bare = _plan(spec)
    width = max(4, len(str(len(muscles) - 1)))
    names = [f"m{i:0{width}d}" for i in range(len(muscles))]
    ms = _build_spec(spec, links, muscles, names)
    unmoved = np.array([m.kind in ("same_link", "locked") for m in muscles])
    _set_lengthranges(ms, unmoved, names, spec.seed)
    xml = _xml(ms, spec)
    reasons = {"same_link": "both ends on one link", "locked": "crosses only a locked joint (joint equality)"}
    group_names = [l.name for l in links[:n_groups]]
    members: dict[str, list[str]] = {g: [] for g in group_names}
    for m, name in zip(muscles, names):
        for k in m.groups:
            members[group_names[k]].append(name)
    groups = {g: ms_ for g, ms_ in members.items() if ms_}
    truth = {
        "body": spec.resolved_name(),
        "description": "Ground-truth joint groups of a synthetic body (envs_assets/synthetic.py): one group = "
                       "the hinges of one link; a polyarticular muscle is listed in each of the 2 or more "
                       "adjacent groups it spans; unmoved muscles are in no group.",
        "groups": groups,
        "links": {g: g for g in groups},
        "joints": {g: [f"{g}_j{j}" for j in range(len(links[group_names.index(g)].axes))] for g in groups},
        "muscles": {name: [group_names[k] for k in m.groups] for m, name in zip(muscles, names)},
        "polyarticular": [name for m, name in zip(muscles, names) if len(m.groups) > 1],
        "unmoved": {name: reasons[m.kind] for m, name in zip(muscles, names) if m.kind in reasons},
        "no_mono_groups": [group_names[k] for k in bare],
        "identical_pairs": [[group_names[k], group_names[c]] for k, c in frozen],
        "aligned": [name for m, name in zip(muscles, names) if m.style == "aligned"],
        "small_arm": [name for m, name in zip(muscles, names) if m.style == "small"],
        "n_muscles": len(muscles),
        "n_groups": len(groups),
        "n_polyarticular": sum(len(m.groups) > 1 for m in muscles),
        "n_unmoved": int(unmoved.sum()),
        "spec": {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)},
    }
    truth["spec"]["dofs"] = list(spec.dofs)
    logger.info("synthetic body %s: %d muscles (%d polyarticular, %d unmoved), %d groups",
                truth["body"], truth["n_muscles"], truth["n_polyarticular"], truth["n_unmoved"], len(groups))
    return xml, truth


def write_synthetic_body(spec: SyntheticBodySpec, out_dir: str | os.PathLike) -> list[Path]:
    """Write ``<out_dir>/<name>.xml`` and ``<out_dir>/groups.json`` (atomically); their paths."""
    from musclegym.io import atomic_write_text

    xml, truth = make_synthetic_body(spec)
    out_dir = Path(out_dir)
    return [atomic_write_text(out_dir / f"{truth['body']}.xml", xml),
            atomic_write_text(out_dir / "groups.json", json.dumps(truth, indent=2) + "\n")]


# --------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------

@dataclass
class SynthArgs:
    """Generate a synthetic muscle-driven body and its ground-truth groups.json."""

    out: Path
    """Folder to write <name>.xml and groups.json into."""
    preset: Literal["hand", "shoulder", "generic"] | None = None
    """A body with real models' traits (realistic_spec); a flag left at its default takes the preset's value."""
    muscles: int = 200
    """Number of muscles (moved + unmoved)."""
    poly: float = 0.0
    """Fraction of the moved muscles spanning 2 or more adjacent joint groups (0-1)."""
    groups: int | None = None
    """Number of joint groups (default: about the square root of the moved muscles)."""
    dofs_min: int = 1
    """Fewest hinge DOFs of a joint group."""
    dofs_max: int = 3
    """Most hinge DOFs of a joint group."""
    unmoved: int = 0
    """Muscles that never change length (one-link tendons, muscles across a locked joint)."""
    wrapping: bool = False
    """Add wrapping cylinders at the joints."""
    min_mono: int = 1
    """Fewest monoarticular muscles per joint group (0 allows --poly 1)."""
    long_fraction: float = 0.25
    """Of the polyarticular muscles, the fraction spanning 3 to --max-span groups."""
    max_span: int = 3
    """Most joint groups one polyarticular muscle spans (2-8)."""
    chain_length: int | None = None
    """Tree of chains: a palm (link000) with chains of this many links (fingers); default a random tree."""
    root_dofs: int | None = None
    """Hinge DOFs of link000 (default: drawn from --dofs-min/max)."""
    poly_only: float = 0.0
    """Fraction of the joint groups without monoarticular muscles (spanned only by polyarticular ones)."""
    identical_pairs: int = 0
    """Parent-child pairs of joint groups crossed by exactly the same muscles."""
    aligned: float = 0.0
    """Fraction of the moved muscles acting (at home) about one hinge only of each joint they cross."""
    small_arms: float = 0.0
    """Fraction of the moved muscles with tiny (0.5-3 mm at home), posture-dependent moment arms."""
    seed: int = 0
    """Seed of everything random."""
    name: str | None = None
    """Model name and file stem (default synthetic_m<M>_p<100p>_s<seed>, with --preset synthetic_<preset>_m<M>_s<seed>)."""

    def to_spec(self) -> SyntheticBodySpec:
        flags = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        fields = {_FLAG_FIELDS[k]: v for k, v in flags.items() if k in _FLAG_FIELDS}
        fields["dofs"] = (self.dofs_min, self.dofs_max)
        if self.preset is None:
            return SyntheticBodySpec(**fields)
        defaults = {f.name: f.default for f in dataclasses.fields(SynthArgs) if f.name in _FLAG_FIELDS}
        changed = {_FLAG_FIELDS[k]: flags[k] for k, d in defaults.items() if flags[k] != d}
        if (self.dofs_min, self.dofs_max) != (1, 3):
            changed["dofs"] = fields["dofs"]
        changed.pop("n_muscles", None)
        changed.pop("seed", None)
        return realistic_spec(self.muscles, self.seed, self.preset, **changed)


#: SynthArgs flag → SyntheticBodySpec field (``dofs`` is built from dofs_min/dofs_max).
_FLAG_FIELDS = {
    "muscles": "n_muscles", "poly": "poly_fraction", "groups": "n_groups", "unmoved": "n_unmoved",
    "wrapping": "wrapping", "min_mono": "min_mono", "long_fraction": "triple_fraction", "max_span": "max_span",
    "chain_length": "chain_length", "root_dofs": "root_dofs", "poly_only": "no_mono_fraction",
    "identical_pairs": "identical_pairs", "aligned": "aligned_fraction", "small_arms": "small_arm_fraction",
    "seed": "seed", "name": "name",
}


def run(args: SynthArgs) -> list[Path]:
    """Write the body ``args`` describes; the written paths."""
    return write_synthetic_body(args.to_spec(), args.out)


def main(argv: list[str] | None = None) -> int:
    import sys

    import tyro

    args = tyro.cli(SynthArgs, args=argv, prog="python -m envs_assets.synthetic")
    try:
        paths = run(args)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for p in paths:
        print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
