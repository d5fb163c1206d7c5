"""Skeleton tables of the bundled bodies (read by :mod:`envs_assets.build`).

Conventions: metres, degrees; +x forward, +y left, +z up. A ``sided`` link is written once,
as the LEFT one (+y), and mirrored into ``left_``/``right_`` copies; its joints, group, geoms
and wrapping geoms get the same prefix, and its joint axes are mirrored so that equal angles
on both sides give mirror-symmetric postures (flexion, abduction, ... mean the same thing).
Every joint range contains 0, the ``home`` posture.
"""
from __future__ import annotations

from envs_assets.schema import Geom, Joint, Link, Skeleton, Wrap

__all__ = ["ARM", "HUMANOID_LINKS", "HUMANOID_WRAPS", "MUSASHI", "KENGORO", "SKELETONS"]

SKIN = (0.85, 0.76, 0.66, 0.5)  # translucent so that the tendons inside show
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
        Wrap("humeral_head", "shoulder_base", "sphere", (0.0, 0.0, 0.0), 0.04, side=(0.0, 0.06, 0.06)),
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


# --------------------------------------------------------------------------------------------
# humanoids: fixed pelvis, 14 joint groups (Musashi and Kengoro share this skeleton)
# --------------------------------------------------------------------------------------------
# Standing, 1.66 m tall, pelvis at 0.95 m. Every link's origin is its proximal joint centre.
# Sided links are the LEFT ones (+y) and are mirrored. The shoulder centre lies at
# SHOULDER in the scapula frame; the hip centre at HIP in the pelvis frame.

SHOULDER = (-0.02, 0.14, 0.04)
HIP = (0.0, 0.09, -0.05)

HUMANOID_LINKS = (
    Link("pelvis", "world", (0.0, 0.0, 0.95), geoms=(
        capsule((0.0, -0.085, 0.0), (0.0, 0.085, 0.0), 0.085),
        capsule((-0.01, -0.06, 0.07), (-0.01, 0.06, 0.07), 0.07),
    )),
    Link("torso", "pelvis", (0.0, 0.0, 0.1), group="waist", joints=(
        Joint("waist_flexion", (0.0, 1.0, 0.0), (-25.0, 60.0)),
        Joint("waist_lateral_flexion", (-1.0, 0.0, 0.0), (-30.0, 30.0)),
        Joint("waist_rotation", (0.0, 0.0, 1.0), (-35.0, 35.0)),
    ), geoms=(
        capsule((0.0, 0.0, 0.04), (0.0, 0.0, 0.24), 0.115),
        capsule((-0.01, -0.1, 0.3), (-0.01, 0.1, 0.3), 0.075),
    )),
    Link("head", "torso", (0.0, 0.0, 0.42), group="neck", joints=(
        Joint("neck_flexion", (0.0, 1.0, 0.0), (-40.0, 50.0)),
        Joint("neck_lateral_flexion", (-1.0, 0.0, 0.0), (-35.0, 35.0)),
        Joint("neck_rotation", (0.0, 0.0, 1.0), (-60.0, 60.0)),
    ), geoms=(
        capsule((0.0, 0.0, 0.0), (0.0, 0.0, 0.05), 0.045),
        Geom("sphere", (0.095,), pos=(0.01, 0.0, 0.1)),
    )),
    Link("scapula", "torso", (0.0, 0.04, 0.33), group="scapula", sided=True, joints=(
        Joint("scapula_elevation", (1.0, 0.0, 0.0), (-10.0, 30.0)),
        Joint("scapula_protraction", (0.0, 0.0, -1.0), (-25.0, 25.0)),
    ), geoms=(capsule((0.0, 0.0, 0.0), SHOULDER, 0.03),)),
    Link("upper_arm", "scapula", SHOULDER, group="upper_arm", sided=True, joints=(
        Joint("shoulder_flexion", (0.0, -1.0, 0.0), (-45.0, 120.0)),
        Joint("shoulder_abduction", (1.0, 0.0, 0.0), (-15.0, 90.0)),
        Joint("shoulder_rotation", (0.0, 0.0, 1.0), (-60.0, 60.0)),
    ), geoms=(capsule((0.0, 0.0, -0.03), (0.0, 0.0, -0.26), 0.04),)),
    Link("forearm", "upper_arm", (0.0, 0.0, -0.29), group="forearm", sided=True, joints=(
        Joint("elbow_flexion", (0.0, -1.0, 0.0), (0.0, 145.0)),
        Joint("forearm_pronation", (0.0, 0.0, -1.0), (-80.0, 80.0)),
    ), geoms=(
        capsule((0.0, 0.0, -0.02), (0.0, 0.0, -0.23), 0.032),
        Geom("box", (0.04, 0.012, 0.05), pos=(0.0, 0.0, -0.31), name="hand"),
    )),
    Link("thigh", "pelvis", HIP, group="hip", sided=True, joints=(
        Joint("hip_flexion", (0.0, -1.0, 0.0), (-20.0, 120.0)),
        Joint("hip_abduction", (1.0, 0.0, 0.0), (-20.0, 45.0)),
        Joint("hip_rotation", (0.0, 0.0, 1.0), (-40.0, 40.0)),
    ), geoms=(capsule((0.0, 0.0, -0.03), (0.0, 0.0, -0.39), 0.06),)),
    Link("shank", "thigh", (0.0, 0.0, -0.42), group="knee", sided=True, joints=(
        Joint("knee_flexion", (0.0, 1.0, 0.0), (0.0, 135.0)),
    ), geoms=(capsule((0.0, 0.0, -0.03), (0.0, 0.0, -0.37), 0.045),)),
    Link("foot", "shank", (0.0, 0.0, -0.41), group="ankle", sided=True, joints=(
        Joint("ankle_flexion", (0.0, -1.0, 0.0), (-45.0, 25.0)),
        Joint("ankle_inversion", (-1.0, 0.0, 0.0), (-20.0, 30.0)),
    ), geoms=(capsule((-0.04, 0.0, -0.04), (0.15, 0.0, -0.04), 0.025),)),
)


def _add(a, b):
    return tuple(round(x + y, 6) for x, y in zip(a, b))


HUMANOID_WRAPS = (
    Wrap("humeral_head", "scapula", "sphere", SHOULDER, 0.04, side=_add(SHOULDER, (0.0, 0.06, 0.06))),
    Wrap("elbow_flexor", "upper_arm", "cylinder", (0.0, 0.0, -0.29), 0.016, side=(0.05, 0.0, -0.29)),
    Wrap("elbow_extensor", "upper_arm", "cylinder", (0.0, 0.0, -0.29), 0.015, side=(-0.05, 0.0, -0.29)),
    Wrap("forearm_anterior", "forearm", "cylinder", (0.0, 0.0, -0.08), 0.018, side=(0.06, 0.0, -0.08),
         axis=(0.0, 0.0, 1.0), half_length=0.06),
    Wrap("hip_flexor", "pelvis", "cylinder", HIP, 0.03, side=_add(HIP, (0.08, 0.0, 0.0)), sided=True),
    Wrap("hip_extensor", "pelvis", "cylinder", HIP, 0.04, side=_add(HIP, (-0.08, 0.0, 0.0)), sided=True),
    Wrap("femur_posterior", "thigh", "cylinder", (0.0, 0.0, -0.05), 0.03, side=(-0.08, 0.0, -0.05),
         axis=(0.0, 0.0, 1.0), half_length=0.05),
    Wrap("knee_extensor", "thigh", "cylinder", (0.0, 0.0, -0.42), 0.04, side=(0.09, 0.0, -0.42)),
    Wrap("knee_flexor", "thigh", "cylinder", (0.0, 0.0, -0.42), 0.025, side=(-0.08, 0.0, -0.42)),
)

HUMANOID_KEYFRAMES = (
    ("home", {"elbow_flexion": 10.0}),
    ("spread", {"shoulder_abduction": 90.0, "elbow_flexion": 10.0, "hip_abduction": 30.0}),
)

HUMANOID_SITES = (("hand", "forearm", (0.0, -0.015, -0.31)), ("head_top", "head", (0.01, 0.0, 0.195)))

_HUMANOID_GROUPS = """Fourteen joint groups, one per link: `neck` (head: flexion, lateral flexion,
rotation), `waist` (torso: the same three), and per side `scapula` (elevation, protraction),
`upper_arm` (shoulder flexion, abduction, rotation), `forearm` (elbow flexion, pronation; the
hand is a rigid part of the forearm with site `<side>_hand`), `hip` (flexion, abduction,
rotation), `knee` (flexion), `ankle` (flexion, inversion). The pelvis is fixed to the world
(no free joint) at 0.95 m; standing height 1.66 m."""

MUSASHI = Skeleton(
    name="musashi",
    title="musashi: a 74-muscle humanoid after the musculoskeletal humanoid Musashi",
    description="""
A fixed-base, human-proportioned humanoid whose muscle layout follows the idea of the
musculoskeletal humanoid Musashi (Kawaharazuka et al., 2019): mostly monoarticular muscles,
several per joint group, plus four biarticular ones (biceps and a hamstring on each side).
74 muscles, 4 polyarticular. It is not a model of the robot's actual geometry.

""" + _HUMANOID_GROUPS,
    links=HUMANOID_LINKS,
    wraps=HUMANOID_WRAPS,
    keyframes=HUMANOID_KEYFRAMES,
    sites=HUMANOID_SITES,
)

KENGORO = Skeleton(
    name="kengoro",
    title="kengoro: a 116-muscle humanoid after the musculoskeletal humanoid Kengoro",
    description="""
A fixed-base, human-proportioned humanoid whose muscle layout follows the idea of the
musculoskeletal humanoid Kengoro (Asano et al., 2016): closer to human anatomy than `musashi`,
with many biarticular muscles. 116 muscles, 26 polyarticular (13 per side): biceps and triceps
long head (upper_arm + forearm), rectus femoris, sartorius and three hamstrings (hip + knee),
two gastrocnemius heads (knee + ankle), upper trapezius and levator scapulae (neck + scapula),
pectoralis major (scapula + upper_arm) and latissimus dorsi (waist + scapula; it inserts on
the scapula here, because a pelvis-to-humerus path would cross three joint groups). Same
skeleton as `musashi`; it is not a model of the robot's actual geometry.

""" + _HUMANOID_GROUPS,
    links=HUMANOID_LINKS,
    wraps=HUMANOID_WRAPS,
    keyframes=HUMANOID_KEYFRAMES,
    sites=HUMANOID_SITES,
)

SKELETONS = {"arm": ARM, "musashi": MUSASHI, "kengoro": KENGORO}
