"""Skeleton tables of the bundled bodies (read by :mod:`envs_assets.build`).

Conventions: metres, degrees; +x forward, +y left, +z up. A ``sided`` link is written once,
as the LEFT one (+y), and mirrored into ``left_``/``right_`` copies; its joints, group, geoms
and wrapping geoms get the same prefix, and its joint axes are mirrored so that equal angles
on both sides give mirror-symmetric postures (flexion, abduction, ... mean the same thing).
Every joint range contains 0, the ``home`` posture.
"""
from __future__ import annotations

from envs_assets.build import Geom, Joint, Link, Skeleton, Wrap

__all__ = ["ARM", "HUMANOID_LINKS", "MUSASHI", "KENGORO", "SKELETONS"]

SKIN = (0.85, 0.76, 0.66, 1.0)
STUB = (0.55, 0.58, 0.62, 1.0)


def capsule(a, b, r, name=""):
    return Geom("capsule", (r,), fromto=tuple(a) + tuple(b), name=name)


# --------------------------------------------------------------------------------------------
# arm: one left arm on a fixed shoulder base (torso stub)
# --------------------------------------------------------------------------------------------
# Frames: every link's origin is its proximal joint centre; with all joints at 0 the arm hangs
# down (-z) with the thumb forward (+x) and the palm facing the body (-y).

ARM = Skeleton(
    name="arm",
    title="arm: a 3-group, 16-muscle arm on a fixed shoulder",
    description="""
One human-sized left arm (upper arm 0.29 m, forearm 0.25 m, hand 0.09 m) hanging from a fixed
shoulder base with a torso stub. Three joint groups: `shoulder` (flexion, abduction),
`elbow` (flexion), `wrist` (flexion, radial/ulnar deviation). Sixteen muscles: thirteen
monoarticular (three deltoid heads, pectoralis, latissimus, infraspinatus and subscapularis;
brachialis and triceps lateral head; wrist flexors/extensors on the radial and ulnar sides) and
three polyarticular:
biceps and triceps long head (shoulder + elbow) and a finger-flexor-like muscle
(elbow + wrist). Elbow and wrist flexors/extensors wrap around cylinders at the joint axes, so
their moment arms keep their sign over the whole range; the deltoid wraps over a sphere at the
humeral head. The two cuff muscles keep the shoulder's flexion hinge controllable near 90°
abduction, where flexion spins the humerus about its own axis. Site `hand` marks the palm.
""",
    links=(
        Link("shoulder_base", "world", (0.0, 0.0, 1.4), geoms=(
            capsule((0.0, -0.2, -0.32), (0.0, -0.2, 0.02), 0.11),
            capsule((0.0, -0.2, 0.02), (0.0, -0.02, 0.02), 0.045),
        ), rgba=STUB),
        Link("upper_arm", "shoulder_base", (0.0, 0.0, 0.0), group="shoulder", joints=(
            Joint("shoulder_flexion", (0.0, -1.0, 0.0), (-45.0, 120.0)),
            Joint("shoulder_abduction", (1.0, 0.0, 0.0), (-15.0, 90.0)),
        ), geoms=(capsule((0.0, 0.0, -0.03), (0.0, 0.0, -0.27), 0.035),), rgba=SKIN),
        Link("forearm", "upper_arm", (0.0, 0.0, -0.29), group="elbow", joints=(
            Joint("elbow_flexion", (0.0, -1.0, 0.0), (0.0, 145.0)),
        ), geoms=(capsule((0.0, 0.0, -0.02), (0.0, 0.0, -0.23), 0.028),), rgba=SKIN),
        Link("hand", "forearm", (0.0, 0.0, -0.25), group="wrist", joints=(
            Joint("wrist_flexion", (-1.0, 0.0, 0.0), (-70.0, 70.0)),
            Joint("wrist_deviation", (0.0, -1.0, 0.0), (-35.0, 20.0)),
        ), geoms=(Geom("box", (0.04, 0.012, 0.045), pos=(0.0, 0.0, -0.05)),), rgba=SKIN),
    ),
    wraps=(
        Wrap("humeral_head", "shoulder_base", "sphere", (0.0, 0.0, 0.0), 0.025, side=(0.0, 0.06, 0.06)),
        Wrap("elbow_extensor", "upper_arm", "cylinder", (0.0, 0.0, -0.29), 0.018,
             side=(-0.05, 0.0, -0.29), axis=(0.0, 1.0, 0.0)),
        Wrap("elbow_flexor", "upper_arm", "cylinder", (0.0, 0.0, -0.29), 0.016,
             side=(0.05, 0.0, -0.29), axis=(0.0, 1.0, 0.0)),
        Wrap("wrist_palmar", "forearm", "cylinder", (0.0, 0.0, -0.25), 0.01,
             side=(0.0, -0.04, -0.25), axis=(1.0, 0.0, 0.0)),
        Wrap("wrist_dorsal", "forearm", "cylinder", (0.0, 0.0, -0.25), 0.01,
             side=(0.0, 0.04, -0.25), axis=(1.0, 0.0, 0.0)),
    ),
    sites=(("hand", "hand", (0.0, -0.015, -0.06)),),
    keyframes=(
        ("home", {"elbow_flexion": 10.0}),
        ("spread", {"shoulder_abduction": 90.0}),
    ),
    damping=0.5,
    armature=0.01,
)

SKELETONS = {"arm": ARM}
