"""Automatic muscle grouping from random babbling (Kawaharazuka et al.), and grouped learning.

Pipeline: :mod:`grouping.babbling` (data) → :mod:`grouping.functional` and
:mod:`grouping.spatial` (connections) → :mod:`grouping.partition` (Algorithm 1, baselines)
→ :mod:`grouping.truth` / :mod:`grouping.metrics` (scoring); :class:`MuscleGrouper` wraps the
middle, :func:`run_grouping` all of it (``musclegym group``).

Names are imported lazily (``grouping.X`` loads its module on first use), so importing
``grouping`` loads neither torch nor MuJoCo.
"""
from __future__ import annotations

import importlib

# name -> module. Each owner keeps one block; add yours below.
_LAZY = {
    # --- grouping core (babbling, connections, partition, truth, metrics, estimator, pipeline)
    "BabblingData": "grouping.babbling",
    "DynamicConfig": "grouping.babbling",
    "babble": "grouping.babbling",
    "save_babbling": "grouping.babbling",
    "load_babbling": "grouping.babbling",
    "AutoEncoderConnection": "grouping.functional",
    "correlation_affinity": "grouping.functional",
    "mutual_info_affinity": "grouping.functional",
    "muscle_distances": "grouping.spatial",
    "add_distance_noise": "grouping.spatial",
    "spatial_weights": "grouping.spatial",
    "build_graph": "grouping.partition",
    "paper_partition": "grouping.partition",
    "baseline_partition": "grouping.partition",
    "muscle_affinity": "grouping.partition",
    "derive_truth": "grouping.truth",
    "bundled_truth": "grouping.truth",
    "consistency_rates": "grouping.metrics",
    "accuracy": "grouping.metrics",
    "adjusted_rand": "grouping.metrics",
    "MuscleGrouper": "grouping.estimator",
    "GroupingConfig": "grouping.pipeline",
    "run_grouping": "grouping.pipeline",
    "plot_result": "grouping.plotting",
    # --- grouped learning (wrappers, multi-agent view, per-group policies, parallel learners, AE split)
    "GroupLayout": "grouping.wrappers",
    "resolve_groups": "grouping.wrappers",
    "GroupedObservation": "grouping.wrappers",
    "GroupedAction": "grouping.wrappers",
    "GroupedMuscleParallelEnv": "grouping.multiagent",
    "GroupedActorCriticPolicy": "grouping.policies",
    "GroupedSACPolicy": "grouping.policies",
    "grouped_policy_kwargs": "grouping.policies",
    "count_parameters": "grouping.policies",
    "run_parallel": "grouping.parallel",
    "split_sizes": "grouping.ae_split",
    "compare_split_autoencoders": "grouping.ae_split",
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
