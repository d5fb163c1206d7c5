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
    of them span 3 where the tree has a chain that long;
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
The muscles are listed in a random order under neutral names (``m0000`` …), so the actuator
order says nothing about the groups.

Muscle length ranges come from a kinematic sweep of random postures
(:func:`musclegym.kinematics.sample_postures`, :func:`~musclegym.kinematics.muscle_lengths_at`),
as for the bundled bodies; ``<lengthrange mode="none"/>``, so compiling never simulates. An
unmoved muscle's length range is its constant length ±5 %.

Python::

    from envs_assets.synthetic import SyntheticBodySpec, make_synthetic_body, write_synthetic_body
    xml, truth = make_synthetic_body(SyntheticBodySpec(n_muscles=200, poly_fraction=0.4, seed=3))
    truth["groups"]     # {"link000": ["m0012", ...], ...}: a polyarticular muscle in each group it spans
    write_synthetic_body(SyntheticBodySpec(n_muscles=200), "out/")   # out/<name>.xml, out/groups.json

Command line::

    python -m envs_assets.synthetic --muscles 200 --poly 0.4 --seed 3 --out DIR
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

import mujoco
import numpy as np

logger = logging.getLogger(__name__)

__all__ = ["SyntheticBodySpec", "make_synthetic_body", "write_synthetic_body", "default_n_groups",
           "SynthArgs", "run", "main"]

BASE_CHILD_PROB = 0.15  # a link (other than link001) hangs from the base with this probability
MIN_AXIS_DISTANCE = 0.012  # m: sites keep at least this distance from the hinge axes they cross
WRAP_RADIUS = 0.008  # m
LENGTH_SWEEP_SAMPLES = 2000
LENGTH_MARGIN = 0.05
UNMOVED_MARGIN = 0.05  # an unmoved muscle's lengthrange: its length ± this fraction
MIN_SPAN = 1e-3  # m: a moved muscle's length must vary at least this much over the sweep
MIN_SEGMENT_SPAN = 4e-3  # m: each tendon segment must change length this much with its joint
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
    """Of the polyarticular muscles, the fraction spanning 3 groups (where a chain allows)."""
    n_unmoved: int = 0
    """Muscles that never change length (same-link tendons and muscles across a locked joint)."""
    wrapping: bool = False
    """Add a wrapping cylinder at every joint."""
    wrap_fraction: float = 0.5
    """With ``wrapping``: the fraction of muscles routed around a cylinder."""
    min_mono: int = 1
    """Each joint group keeps at least this many monoarticular muscles."""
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
    if not (isinstance(spec.force, (int, float)) and spec.force > 0 and math.isfinite(spec.force)):
        raise ValueError(f"force must be a positive number (N), got {spec.force!r}")
    if not _is_int(spec.seed):
        raise ValueError(f"seed must be an integer, got {spec.seed!r}")


def _counts(spec: SyntheticBodySpec, n_groups: int, n_pairs: int) -> tuple[int, int]:
    """(monoarticular, polyarticular) muscle counts; ValueError when the tree cannot hold them."""
    n_moved = spec.n_muscles - spec.n_unmoved
    n_poly = int(round(spec.poly_fraction * n_moved))
    n_mono = n_moved - n_poly
    if n_poly and not n_pairs:
        raise ValueError(f"poly_fraction={spec.poly_fraction} asks for {n_poly} polyarticular muscle(s), "
                         f"but a tree of n_groups={n_groups} has no two adjacent joint groups to span")
    if n_mono < spec.min_mono * n_groups:
        raise ValueError(
            f"poly_fraction={spec.poly_fraction} makes {n_poly} of {n_moved} moved muscles polyarticular, "
            f"leaving {n_mono} monoarticular for n_groups={n_groups} groups (min_mono={spec.min_mono} each): "
            "lower poly_fraction or n_groups, or set min_mono=0")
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


def _tree(rng: np.random.Generator, n_groups: int, dofs: tuple[int, int]) -> list[_Link]:
    links: list[_Link] = []
    for k in range(n_groups):
        if k == 0:
            parent = -1
        elif k == 1:
            parent = 0
        else:
            parent = -1 if rng.random() < BASE_CHILD_PROB else int(rng.integers(0, k))
        if parent < 0:
            direction = _unit(rng.normal(size=3))
            pos = 0.06 * direction
        else:
            p = links[parent]
            direction = _unit(p.direction + 0.9 * _unit(rng.normal(size=3)))
            pos = p.length * p.direction
        length = float(rng.uniform(0.10, 0.18))
        n = int(rng.integers(dofs[0], dofs[1] + 1))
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

def _plan(spec: SyntheticBodySpec):
    rng = np.random.default_rng(spec.seed)
    n_moved = spec.n_muscles - spec.n_unmoved
    n_groups = spec.n_groups if spec.n_groups is not None else default_n_groups(n_moved)
    links = _tree(rng, n_groups, tuple(spec.dofs))
    pairs = [k for k, l in enumerate(links) if l.parent >= 0]  # insertion links of 2-spans
    triples = [k for k in pairs if links[links[k].parent].parent >= 0]
    n_mono, n_poly = _counts(spec, n_groups, len(pairs))
    wrap = (lambda: bool(spec.wrapping and rng.random() < spec.wrap_fraction))

    muscles: list[_Muscle] = []
    # monoarticular: min_mono per group first, the rest uniformly over groups
    mono_links = [k for k in range(n_groups) for _ in range(spec.min_mono)]
    mono_links += rng.integers(0, n_groups, size=n_mono - len(mono_links)).tolist()
    for k in mono_links:
        muscles.append(_Muscle("mono", (), _route(rng, links, [k], wrap()), (k,)))
    n_triple = int(round(spec.triple_fraction * n_poly)) if triples else 0
    for j in range(n_poly):
        k = int(rng.choice(triples)) if j < n_triple else int(rng.choice(pairs))
        chain = _chain(links, k, 3 if j < n_triple else 2)
        muscles.append(_Muscle("poly", (), _route(rng, links, chain, wrap()), tuple(chain)))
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
    return links, [muscles[i] for i in order], n_groups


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
    ``unmoved`` (muscle → reason), counts, and ``spec`` (the generator's arguments).

    Raises:
        ValueError: a bad argument, naming the field and value (``poly_fraction`` outside
            [0, 1], no muscles, more polyarticular muscles than the tree's adjacent groups
            and ``min_mono`` allow, ...).
    """
    _check(spec)
    links, muscles, n_groups = _plan(spec)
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
                       "the hinges of one link; a polyarticular muscle is listed in each of the 2-3 adjacent "
                       "groups it spans; unmoved muscles are in no group.",
        "groups": groups,
        "links": {g: g for g in groups},
        "joints": {g: [f"{g}_j{j}" for j in range(len(links[group_names.index(g)].axes))] for g in groups},
        "muscles": {name: [group_names[k] for k in m.groups] for m, name in zip(muscles, names)},
        "polyarticular": [name for m, name in zip(muscles, names) if len(m.groups) > 1],
        "unmoved": {name: reasons[m.kind] for m, name in zip(muscles, names) if m.kind in reasons},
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
    """Folder to write ``<name>.xml`` and ``groups.json`` into."""
    muscles: int = 200
    """Number of muscles (moved + unmoved)."""
    poly: float = 0.0
    """Fraction of the moved muscles spanning 2-3 adjacent joint groups (0-1)."""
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
    seed: int = 0
    """Seed of everything random."""
    name: str | None = None
    """Model name and file stem (default synthetic_m<M>_p<100p>_s<seed>)."""

    def to_spec(self) -> SyntheticBodySpec:
        return SyntheticBodySpec(n_muscles=self.muscles, poly_fraction=self.poly, n_groups=self.groups,
                                 dofs=(self.dofs_min, self.dofs_max), n_unmoved=self.unmoved,
                                 wrapping=self.wrapping, min_mono=self.min_mono, seed=self.seed, name=self.name)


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
