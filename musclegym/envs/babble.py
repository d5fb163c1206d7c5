"""``BabbleEnv``: a muscle body with no task, for collecting random-babbling data."""
from __future__ import annotations

import os
from typing import Any

from gymnasium import utils

from musclegym.envs.base import MuscleEnv

__all__ = ["BabbleEnv"]


class BabbleEnv(MuscleEnv):
    """
    ## Description
    A tendon-driven body (a bundled body or any MJCF model with muscles) with no task: the
    environment only simulates the body under the muscle activations it is given and returns
    what the body's sensors measure. It exists for data collection (random babbling, from
    which ``grouping`` infers muscle groups) and as the base for user tasks.

    ## Action Space
    ``Box(0, 1, (n_muscles,), float32)``: one activation command per muscle, in model order
    (``env.unwrapped.muscle_names``). Values outside ``[0, 1]`` are clipped; an action of the
    wrong shape or with NaN/inf raises ``ValueError`` naming the shape or the muscles.

    ## Observation Space
    ``Box(-inf, inf, (sum(observation_structure.values()),), float64)``, the concatenation of
    the blocks in ``env.unwrapped.observation_structure`` (in that order):

    | block | size | unit | when |
    |---|---|---|---|
    | `muscle_length` | n_muscles | m | always (raw `actuator_length`, like tendon encoders) |
    | `muscle_velocity` | n_muscles | m/s | `observe_velocity=True` |
    | `muscle_force` | n_muscles | N | `observe_force=True` (tension, positive = pulling) |
    | `muscle_activation` | n_muscles | - | `observe_activation=True` |

    ## Rewards
    None: the reward is always ``0.0``.

    ## Starting State
    The keyframe ``keyframe`` (``"home"`` for the bundled bodies; ``qpos0`` when the model has
    no such keyframe), zero activations, plus uniform noise of ``±reset_noise_scale`` on every
    hinge/slide joint (clipped to its range) and ``reset_noise_scale · N(0, 1)`` on its velocity.

    ## Episode End
    Never terminates. Truncated by the ``TimeLimit`` of the registered id (1000 steps).

    ## Arguments
    Only the base arguments of :class:`~musclegym.envs.base.MuscleEnv` (see its table), e.g.
    ``gymnasium.make("musclegym/Babble-v0", body="path/to/model.xml", observe_force=True)``.

    ## Version History
    * v0: initial version (musclegym 0.1.0).
    """

    def __init__(self, body: str | os.PathLike = "arm", **kwargs: Any):
        utils.EzPickle.__init__(self, body=body, **kwargs)
        MuscleEnv.__init__(self, body=body, **kwargs)
