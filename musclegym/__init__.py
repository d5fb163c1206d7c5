"""musclegym: Gymnasium environments of MuJoCo tendon-driven bodies that observe raw muscle lengths.

Importing ``musclegym`` registers the environment ids (cheap: no env module is imported before ``gym.make``)::

    import gymnasium as gym
    import musclegym  # noqa: F401
    env = gym.make("musclegym/ArmPose-v0")

Ids: ``musclegym/{Arm,Musashi,Kengoro}{Babble,Pose,Reach}-v0`` (one body each: they refuse
another ``body=``) and the generic ``musclegym/{Babble,Pose,Reach}-v0``, which take ``body=``
(a bundled body or an MJCF path); ``Reach-v1`` (both forms) is Reach with targets the body can
reach and hold (:data:`VERSIONS`).
The main classes and functions are importable from here; they are loaded on first use.
"""
from __future__ import annotations

import functools
import importlib
from typing import Any

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

#: Bundled bodies with their registered name prefix.
BODIES = {"arm": "Arm", "musashi": "Musashi", "kengoro": "Kengoro"}
#: Task name → (entry point, max_episode_steps for arm, for the humanoids / generic id).
TASKS = {
    "Babble": ("musclegym.envs.babble:BabbleEnv", 1000, 1000),
    "Pose": ("musclegym.envs.pose:PoseEnv", 100, 200),
    "Reach": ("musclegym.envs.reach:ReachEnv", 100, 200),
}
#: Later versions of a task: (task, version) → (the task's keyword defaults, episode steps for
#: arm, for the other bodies / the generic id). Episode steps count env steps of the version's
#: own ``frame_skip``.
VERSIONS = {
    # Reach-v1: targets from postures within 30 % of each joint's range around the reset
    # posture (the model-based oracle holds them), the hand-target error and the muscle
    # velocities observed, a larger success bonus, a 0.05 s control step and 2.5 s episodes
    # (see ReachEnv's docstring)
    ("Reach", 1): (
        {"target_range": 0.3, "observe_error": True, "observe_velocity": True, "success_bonus": 0.5,
         "frame_skip": 25},
        50, 50,
    ),
}


def _make_body_env(entry_point: str, env_id: str, task: str, registered_body: str, /, **kwargs: Any):
    """Entry point of a body-specific id: the env of its body, refusing another ``body=``."""
    body = registered_body
    given = kwargs.get("body", body)
    if str(given) != body:
        raise ValueError(
            f"{env_id} is the {body!r} body's id and does not take body={given!r} (its episode "
            f"length and name are {body}'s); use the generic id: "
            f"gym.make('musclegym/{task}-{env_id.rsplit('-', 1)[1]}', body={str(given)!r})"
        )
    from gymnasium.envs.registration import load_env_creator

    return load_env_creator(entry_point)(**{**kwargs, "body": body})


def _register_all() -> None:
    versions = [(task, 0, {}, arm, other) for task, (_, arm, other) in TASKS.items()]
    versions += [(task, v, kw, arm, other) for (task, v), (kw, arm, other) in VERSIONS.items()]
    for task, version, defaults, arm_steps, other_steps in versions:
        entry_point = TASKS[task][0]
        for body, prefix in BODIES.items():
            env_id = f"musclegym/{prefix}{task}-v{version}"
            if env_id not in registry:
                register(
                    id=env_id,
                    entry_point=functools.partial(_make_body_env, entry_point, env_id, task, body),
                    max_episode_steps=arm_steps if body == "arm" else other_steps,
                    kwargs={**defaults, "body": body},
                )
        env_id = f"musclegym/{task}-v{version}"
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point, max_episode_steps=other_steps, kwargs=dict(defaults))


_register_all()

_LAZY = {
    "MuscleEnv": "musclegym.envs.base",
    "BabbleEnv": "musclegym.envs.babble",
    "PoseEnv": "musclegym.envs.pose",
    "ReachEnv": "musclegym.envs.reach",
    "ModelLoadError": "musclegym.model",
    "NoMusclesError": "musclegym.model",
    "available_bodies": "musclegym.model",
    "load_model": "musclegym.model",
    "load_spec": "musclegym.model",
    "muscle_names": "musclegym.model",
    "MuscleInfo": "musclegym.model",
}

__all__ = ["__version__", "BODIES", "TASKS", "VERSIONS", "registered_ids", *_LAZY]


def registered_ids() -> list[str]:
    """Every environment id musclegym registers."""
    return sorted(i for i in registry if i.startswith("musclegym/"))


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'musclegym' has no attribute {name!r}")
