"""GroupedObservation / GroupedAction on the real registered envs."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import musclegym  # noqa: F401  (registers the ids)
from grouping.learn.wrappers import SHARED_KEY, GroupedAction, GroupedObservation, GroupLayout, resolve_groups
from musclegym.model import body_groups_path

ARM_TRUTH = body_groups_path("arm")


def _arm(**kwargs):
    return gym.make("musclegym/ArmReach-v0", **kwargs)


def _partition(names, n_groups=3):
    return {f"g{k}": list(names[k::n_groups]) for k in range(n_groups)}


@pytest.mark.parametrize("overlap", ["first", "duplicate"])
def test_observation_round_trip_with_every_block(overlap):
    env = _arm(observe_velocity=True, observe_force=True, observe_activation=True)
    wrapped = GroupedObservation(env, ARM_TRUTH, overlap=overlap)
    base = env.unwrapped
    grouped, _ = wrapped.reset(seed=0)
    for _ in range(3):
        grouped, *_ = wrapped.step(env.action_space.sample())
    assert wrapped.observation_space.contains(grouped)
    flat = wrapped.ungroup_observation(grouped)
    # the same flat observation, rebuilt from the env itself
    np.testing.assert_array_equal(wrapped.observation(flat)[SHARED_KEY], grouped[SHARED_KEY])
    np.testing.assert_array_equal(wrapped.ungroup_observation(wrapped.observation(flat)), flat)
    # each group's entry is its muscles' slices of every per-muscle block, in block order
    offsets, start = {}, 0
    for block, size in base.observation_structure.items():
        offsets[block] = start
        start += size
    for g, idx in wrapped.group_indices.items():
        expected = np.concatenate([flat[offsets[b] + idx] for b in base.observation_structure if b in base.per_muscle_observations])
        np.testing.assert_array_equal(grouped[g], expected)
    shared = [b for b in base.observation_structure if b not in base.per_muscle_observations]
    assert shared, "Reach has task observations"
    np.testing.assert_array_equal(
        grouped[SHARED_KEY], np.concatenate([flat[offsets[b]: offsets[b] + base.observation_structure[b]] for b in shared])
    )
    # muscle lengths recovered exactly from the groups
    lengths = np.empty(base.n_muscles)
    for g, idx in wrapped.group_indices.items():
        lengths[idx] = grouped[g][: len(idx)]
    np.testing.assert_array_equal(lengths, flat[: base.n_muscles])


def test_overlap_rules_on_ground_truth():
    names = _arm().unwrapped.muscle_names
    first, act = resolve_groups(ARM_TRUTH, names, overlap="first")
    dup, act_dup = resolve_groups(ARM_TRUTH, names, overlap="duplicate")
    biceps = names.index("biceps")
    assert biceps in first["shoulder"] and biceps not in first["elbow"]  # first listed group wins
    assert biceps in dup["shoulder"] and biceps in dup["elbow"]
    for a in (act, act_dup):  # actions: a partition either way
        assert sorted(np.concatenate(list(a.values())).tolist()) == list(range(len(names)))
    with pytest.raises(ValueError, match="biceps.*shoulder, elbow"):
        resolve_groups(ARM_TRUTH, names, overlap="error")


def test_action_round_trip_and_scatter():
    env = _arm()
    wrapped = GroupedAction(env, ARM_TRUTH)
    vec = np.random.default_rng(0).uniform(0, 1, env.action_space.shape).astype(np.float32)
    grouped = wrapped.group_action(vec)
    assert wrapped.action_space.contains(grouped)
    np.testing.assert_array_equal(wrapped.ungroup_action(grouped), vec)
    for g, idx in wrapped.group_indices.items():
        np.testing.assert_array_equal(grouped[g], vec[idx])
    # stepping the wrapper equals stepping the env with the scattered vector
    ref = _arm()
    wrapped.reset(seed=3)
    ref.reset(seed=3)
    o1, r1, *_ = wrapped.step(grouped)
    o2, r2, *_ = ref.step(vec)
    np.testing.assert_array_equal(o1, o2)
    assert r1 == r2


def test_validation_names_muscle_and_group():
    names = list(_arm().unwrapped.muscle_names)
    groups = _partition(names)
    bad = {**groups, "g0": groups["g0"] + ["not_a_muscle"]}
    with pytest.raises(ValueError, match="'g0'.*'not_a_muscle'"):
        GroupedObservation(_arm(), bad)
    missing = {**groups, "g1": groups["g1"][1:]}
    with pytest.raises(ValueError, match=groups["g1"][0]):
        GroupedAction(_arm(), missing)
    twice = {**groups, "g2": groups["g2"] + [groups["g0"][0]]}
    with pytest.raises(ValueError, match=f"{groups['g0'][0]}.*g0, g2"):
        GroupedAction(_arm(), twice, overlap="error")
    with pytest.raises(ValueError, match="shared"):
        GroupedObservation(_arm(), {"shared": names})
    with pytest.raises(TypeError, match="not a musclegym env"):
        GroupedObservation(gym.make("Pendulum-v1"), groups)


@pytest.mark.parametrize("env_id", ["musclegym/ArmPose-v0", "musclegym/ArmReach-v0"])
def test_check_env_on_wrapped(env_id):
    env = GroupedAction(GroupedObservation(gym.make(env_id), ARM_TRUTH, overlap="duplicate"), ARM_TRUTH)
    check_env(env.unwrapped, skip_render_check=True)
    check_env(env, skip_render_check=True)


def test_layout_policy_kwargs_cover_everything():
    env = gym.make("musclegym/ArmPose-v0")
    layout = GroupLayout.from_env(env, ARM_TRUTH)
    kw = layout.policy_kwargs()
    assert kw["group_names"] == ["shoulder", "elbow", "wrist"]
    seen = sorted(i for ix in kw["obs_indices"] for i in ix)
    assert seen == list(range(env.observation_space.shape[0]))  # Pose: no shared blocks, no overlap
    names = env.unwrapped.muscle_names
    elbow = [m for m in names if m in ("brachialis", "brachioradialis", "triceps_lateral", "flexor_digitorum")]
    assert layout.groups_by_name()["elbow"] == elbow  # biceps/triceps_long stay with the shoulder
