"""Automatic muscle grouping from random babbling (Kawaharazuka et al.), and grouped learning.

Two layers (see docs/architecture.md):

* :mod:`grouping.discovery` — finding the groups: babbling (data) → functional and spatial
  connections → partition → truth / metrics; :class:`MuscleGrouper` wraps the middle,
  :func:`run_grouping` all of it (``musclegym group``).
* :mod:`grouping.learn` — using them: per-group observation/action wrappers, per-group SB3
  policies, the PettingZoo multi-agent view, parallel per-group learners.

``grouping.learn`` may import ``grouping.discovery``, never the reverse; both sit on
``musclegym`` (envs, model loading, kinematics). :mod:`grouping.cli` is the ``musclegym``
command, on top of everything.

Names are imported lazily (``grouping.X`` loads its module on first use), so importing
``grouping`` loads neither torch nor MuJoCo.
"""
from __future__ import annotations

import importlib

# name -> module. Each owner keeps one block; add yours below.
_LAZY = {
    # --- grouping core (babbling, connections, partition, truth, metrics, estimator, pipeline)
    "BabblingData": "grouping.discovery.babbling_data",
    "DynamicConfig": "grouping.discovery.babbling",
    "babble": "grouping.discovery.babbling",
    "save_babbling": "grouping.discovery.babbling_data",
    "load_babbling": "grouping.discovery.babbling_data",
    "check_lengths": "grouping.discovery.validate",
    "load_groups": "grouping.discovery.schemas",
    "AutoEncoderConnection": "grouping.discovery.functional",
    "correlation_affinity": "grouping.discovery.functional",
    "mutual_info_affinity": "grouping.discovery.functional",
    "muscle_distances": "grouping.discovery.spatial",
    "add_distance_noise": "grouping.discovery.spatial",
    "spatial_weights": "grouping.discovery.spatial",
    "build_graph": "grouping.discovery.partition",
    "paper_partition": "grouping.discovery.partition",
    "baseline_partition": "grouping.discovery.partition",
    "muscle_affinity": "grouping.discovery.affinity",
    "derive_truth": "grouping.discovery.truth",
    "bundled_truth": "grouping.discovery.truth",
    "consistency_rates": "grouping.discovery.metrics",
    "accuracy": "grouping.discovery.metrics",
    "adjusted_rand": "grouping.discovery.metrics",
    "pair_consistency": "grouping.discovery.metrics",
    "matched_accuracy": "grouping.discovery.metrics",
    "split_unmoved": "grouping.discovery.validate",
    "MuscleGrouper": "grouping.discovery.estimator",
    "GroupingConfig": "grouping.discovery.pipeline",
    "GrouperParams": "grouping.discovery.pipeline",
    "run_grouping": "grouping.discovery.pipeline",
    "plot_result": "grouping.discovery.plotting",
    # --- grouped learning (wrappers, multi-agent view, per-group policies, parallel learners, AE split)
    "GroupLayout": "grouping.learn.wrappers",
    "Grouping": "grouping.learn.wrappers",
    "read_grouping": "grouping.learn.wrappers",
    "UNMOVED_GROUP": "grouping.learn.wrappers",
    "GroupedPPO": "grouping.learn.ppo",
    "reference_returns": "grouping.learn.baselines",
    "resolve_groups": "grouping.learn.wrappers",
    "GroupedObservation": "grouping.learn.wrappers",
    "GroupedAction": "grouping.learn.wrappers",
    "GroupedMuscleParallelEnv": "grouping.learn.multiagent",
    "GroupedActorCriticPolicy": "grouping.learn.policies",
    "GroupedSACPolicy": "grouping.learn.policies",
    "grouped_policy_kwargs": "grouping.learn.policies",
    "count_parameters": "grouping.learn.policies",
    "run_parallel": "grouping.learn.parallel",
    "split_sizes": "grouping.learn.autoencoders",
    "compare_split_autoencoders": "grouping.learn.autoencoders",
    "GroupCommandAction": "grouping.learn.commands",
    "ResidualRamp": "grouping.learn.commands",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'grouping' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
