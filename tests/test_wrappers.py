"""GroupedObservation / GroupedAction on the real registered envs."""
from __future__ import annotations

import json
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import musclegym  # noqa: F401  (registers the ids)
from grouping.learn.wrappers import (
    SHARED_KEY,
    UNMOVED_GROUP,
    GroupedAction,
    GroupedObservation,
    GroupLayout,
    read_grouping,
    resolve_groups,
)
from musclegym.model import body_groups_path

ARM_TRUTH = body_groups_path("arm")


def _arm(**kwargs):
    return gym.make("musclegym/ArmReach-v0", **kwargs)


def _partition(names, n_groups=3):
    return {f"g{k}": list(names[k::n_groups]) for k in range(n_groups)}


@pytest.mark.parametrize("overlap", ["first", "duplicate"])
def test_grouped_observation_matches_the_simulator(overlap):
    env = _arm(observe_velocity=True, observe_force=True, observe_activation=True)
    wrapped = GroupedObservation(env, ARM_TRUTH, overlap=overlap)
    base = env.unwrapped
    assert base.n_muscles == base.model.nu  # the arm is all muscles: actuator arrays are per muscle
    grouped, _ = wrapped.reset(seed=0)
    for _ in range(3):
        grouped, *_ = wrapped.step(env.action_space.sample())
    assert wrapped.observation_space.contains(grouped)
    # every per-muscle block of a group's entry is read against MuJoCo's own arrays, not the flat obs
    d = base.data
    truth = {
        "muscle_length": d.actuator_length,
        "muscle_velocity": d.actuator_velocity,
        "muscle_force": -d.actuator_force,
        "muscle_activation": base.muscle_activation,
    }
    blocks = [b for b in base.observation_structure if b in base.per_muscle_observations]
    assert set(truth) <= set(blocks)
    for g, idx in wrapped.group_indices.items():
        parts = np.split(grouped[g], len(blocks))
        for block, part in zip(blocks, parts):
            if block in truth:
                np.testing.assert_allclose(part, truth[block][idx], rtol=0, atol=1e-12, err_msg=f"{g}/{block}")
    # the task blocks: target and hand positions, from the env's own state
    hand = d.site_xpos[[base.model.site(s).id for s in base.hand_sites]].ravel()
    np.testing.assert_allclose(grouped[SHARED_KEY], np.concatenate([base.target_pos.ravel(), hand]), atol=1e-12)
    # lengths of all muscles recovered from the groups alone
    lengths = np.full(base.n_muscles, np.nan)
    for g, idx in wrapped.group_indices.items():
        lengths[idx] = grouped[g][: len(idx)]
    np.testing.assert_allclose(lengths, d.actuator_length, rtol=0, atol=1e-12)
    # the inverse puts every value back where the env had it
    flat = wrapped.ungroup_observation(grouped)
    np.testing.assert_allclose(flat[: base.n_muscles], d.actuator_length, rtol=0, atol=1e-12)
    for g in wrapped.layout.group_names:
        np.testing.assert_array_equal(wrapped.observation(flat)[g], grouped[g])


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


def test_layout_scatter_split_and_group_sums():
    """The one scatter / split / per-group sum, used by GroupedAction and the multi-agent view."""
    env = gym.make("musclegym/ArmPose-v0")
    layout = GroupLayout.from_env(env, ARM_TRUTH)
    m = len(layout.muscle_names)
    vec = np.random.default_rng(1).uniform(0, 1, m).astype(np.float32)
    parts = layout.split_action(vec)
    assert list(parts) == list(layout.group_names)
    np.testing.assert_array_equal(layout.scatter_action(parts), vec)
    assert layout.scatter_action(parts, np.float64).dtype == np.float64
    with pytest.raises(ValueError, match="action for group 'elbow' missing"):
        layout.scatter_action({g: a for g, a in parts.items() if g != "elbow"})
    with pytest.raises(ValueError, match="unknown group"):
        layout.scatter_action({**parts, "tail": np.zeros(1)})
    with pytest.raises(ValueError, match="action for agent 'elbow' has shape"):
        layout.scatter_action({**parts, "elbow": np.zeros(1)}, what="action for agent")
    with pytest.raises(ValueError, match="expected"):
        layout.split_action(vec[:-1])
    # group sums: each group's own muscles, any leading shape, the total kept
    per_muscle = np.arange(1.0, m + 1.0)
    sums = layout.group_sums(per_muscle)
    expect = [per_muscle[layout.action_indices[g]].sum() for g in layout.group_names]
    np.testing.assert_array_equal(sums, expect)
    assert sums.sum() == per_muscle.sum() and len(set(sums.tolist())) == len(sums)
    batch = np.stack([per_muscle, -per_muscle])
    np.testing.assert_array_equal(layout.group_sums(batch), [expect, [-e for e in expect]])
    with pytest.raises(ValueError, match="one per muscle"):
        layout.group_sums(per_muscle[:-1])


def test_validation_names_muscle_and_group(tmp_path):
    names = list(_arm().unwrapped.muscle_names)
    groups = _partition(names)
    bad = {**groups, "g0": groups["g0"] + ["not_a_muscle"]}
    with pytest.raises(ValueError, match="'g0'.*'not_a_muscle'"):
        GroupedObservation(_arm(), bad)
    typo = {g: [("bicepz" if m == "biceps" else m) for m in ms] for g, ms in groups.items()}
    with pytest.raises(ValueError, match="names muscle 'bicepz', which the env does not have; did you mean 'biceps'"):
        GroupedAction(_arm(), typo)
    (tmp_path / "typo.json").write_text(json.dumps({"groups": typo}))
    with pytest.raises(ValueError, match=f"{tmp_path / 'typo.json'}: group .* did you mean 'biceps'"):
        GroupedObservation(_arm(), tmp_path / "typo.json")
    missing = {**groups, "g1": groups["g1"][1:]}
    with pytest.raises(ValueError, match=groups["g1"][0]):
        GroupedAction(_arm(), missing)
    twice = {**groups, "g2": groups["g2"] + [groups["g0"][0]]}
    with pytest.raises(ValueError, match=f"{groups['g0'][0]}.*g0, g2"):
        GroupedAction(_arm(), twice, overlap="error")
    # a partition (plain mapping) may not list a muscle in two groups unless a rule is asked for
    for wrapper in (GroupedObservation, GroupedAction):
        with pytest.raises(ValueError, match=f"{groups['g0'][0]}.*in more than one group: g0, g2.*partition"):
            wrapper(_arm(), twice)
    assert GroupedAction(_arm(), twice, overlap="first").layout.groups_by_name()["g0"][0] == groups["g0"][0]
    with pytest.raises(ValueError, match="shared"):
        GroupedObservation(_arm(), {"shared": names})
    with pytest.raises(TypeError, match="not a musclegym env"):
        GroupedObservation(gym.make("Pendulum-v1"), groups)


@pytest.mark.parametrize("env_id", ["musclegym/ArmPose-v0", "musclegym/ArmReach-v0"])
def test_check_env_on_wrapped(env_id):
    """check_env on the wrapped env itself (its Dict spaces; warnings are errors but the one that
    says a wrapper is applied), then a seeded rollout: every Dict observation lies in the
    wrapper's space and is the plain env's observation, regrouped."""
    grouped_obs = GroupedObservation(gym.make(env_id), ARM_TRUTH, overlap="duplicate")
    env = GroupedAction(grouped_obs, ARM_TRUTH)
    assert isinstance(env.observation_space, gym.spaces.Dict) and isinstance(env.action_space, gym.spaces.Dict)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=".*is different from the unwrapped version")
        check_env(env, skip_render_check=True)
    plain = gym.make(env_id)
    obs, _ = env.reset(seed=4)
    flat, _ = plain.reset(seed=4)
    env.action_space.seed(4)
    for _ in range(5):
        assert env.observation_space.contains(obs)
        np.testing.assert_array_equal(grouped_obs.ungroup_observation(obs), flat)
        action = env.action_space.sample()
        obs, reward, *_ = env.step(action)
        flat, reward_plain, *_ = plain.step(env.ungroup_action(action))
        assert reward == reward_plain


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


def test_dict_keys_follow_group_order_not_sorted():
    """12 singleton groups g0..g11: sorted keys would be g0, g1, g10, g11, g2, ...; they are not."""
    env = _arm()
    names = list(env.unwrapped.muscle_names)
    groups = {f"g{k}": [m] for k, m in enumerate(reversed(names))}
    assert len(groups) >= 11
    obs_w = GroupedObservation(env, groups)
    act_w = GroupedAction(obs_w, groups)
    order = list(groups) + [SHARED_KEY]
    assert list(obs_w.observation_space.spaces) == order
    assert list(act_w.action_space.spaces) == list(groups)
    assert list(obs_w.layout.group_names) == list(groups)
    obs, _ = act_w.reset(seed=1)
    assert list(obs) == order
    # gymnasium's flatten (what a flat learner or SB3's CombinedExtractor sees) = groups in order
    flat = gym.spaces.flatten(obs_w.observation_space, obs)
    np.testing.assert_array_equal(flat, np.concatenate([obs[k] for k in order]))
    lengths = env.unwrapped.data.actuator_length
    n_blocks = len(env.unwrapped.per_muscle_observations)
    np.testing.assert_allclose(flat[: len(groups) * n_blocks : n_blocks], lengths[::-1], atol=1e-12)
    sample = act_w.action_space.sample()
    assert list(sample) == list(groups)


def test_pose_has_no_shared_key():
    wrapped = GroupedObservation(gym.make("musclegym/ArmPose-v0"), ARM_TRUTH)
    assert SHARED_KEY not in wrapped.observation_space.spaces
    obs, _ = wrapped.reset(seed=0)
    assert list(obs) == ["shoulder", "elbow", "wrist"]


def _with_unmoved(names):
    """A hand-made result: 2 muscles unmoved, overlapping groups (first muscle in both), a primary partition."""
    unmoved, rest = names[:2], names[2:]
    primary = [rest[0::2], rest[1::2]]
    overlapping = [primary[0] + [primary[1][0]], primary[1]]
    return unmoved, primary, overlapping


@pytest.mark.parametrize("as_file", [False, True])
def test_unmoved_muscles_get_their_own_group_and_primary_is_used(tmp_path, as_file):
    env = gym.make("musclegym/ArmPose-v0")
    names = list(env.unwrapped.muscle_names)
    unmoved, primary, overlapping = _with_unmoved(names)
    result = {"body": "arm", "muscles": names, "unmoved": unmoved,
              "trials": [{"seed": 0, "groups": overlapping, "primary": primary, "metrics": {"A0": 1.0}}]}
    source = result
    if as_file:
        source = tmp_path / "result.json"
        source.write_text(json.dumps(result))
    for wrapper in (GroupedObservation(env, source), GroupedAction(env, source)):
        layout = wrapper.layout
        assert layout.group_names == ("group0", "group1", UNMOVED_GROUP)
        assert layout.groups_by_name() == {"group0": sorted(primary[0], key=names.index),
                                           "group1": sorted(primary[1], key=names.index), UNMOVED_GROUP: unmoved}
    # the overlapping groups on request: a documented overlap, resolved by the first-group rule by default
    over = read_grouping(source, partition="groups")
    assert over.overlapping and over.unmoved == tuple(unmoved)
    first = GroupLayout.from_env(env, over)
    assert primary[1][0] in first.groups_by_name()["group0"]
    dup = GroupLayout.from_env(env, over, overlap="duplicate")
    i = names.index(primary[1][0])
    assert i in dup.group_indices["group0"] and i in dup.group_indices["group1"]
    with pytest.raises(ValueError, match=f"{primary[1][0]}.*group0, group1"):
        GroupLayout.from_env(env, over, overlap="error")


def test_unmoved_in_plain_and_result_shaped_mappings():
    env = gym.make("musclegym/ArmPose-v0")
    names = list(env.unwrapped.muscle_names)
    unmoved, primary, _ = _with_unmoved(names)
    plain = {"a": primary[0], "b": primary[1], "unmoved": unmoved}  # a plain mapping may name the group itself
    shaped = {"groups": {"a": primary[0], "b": primary[1]}, "unmoved": unmoved}
    for source in (plain, shaped):
        layout = GroupLayout.from_env(env, source)
        assert layout.group_names == ("a", "b", UNMOVED_GROUP)
        assert layout.groups_by_name()[UNMOVED_GROUP] == unmoved
    with pytest.raises(ValueError, match=f"{unmoved[0]}.*unmoved and in group 'a'"):
        GroupLayout.from_env(env, {"groups": {"a": primary[0] + [unmoved[0]], "b": primary[1]}, "unmoved": unmoved})
    with pytest.raises(ValueError, match="named 'unmoved'"):
        GroupLayout.from_env(env, {"groups": {"unmoved": primary[0], "b": primary[1]}, "unmoved": unmoved})
    with pytest.raises(ValueError, match="in no group"):  # unmoved muscles still have to be listed somewhere
        GroupLayout.from_env(env, {"a": primary[0], "b": primary[1]})
    with pytest.raises(ValueError, match="partition='primary'.*no 'primary'"):
        read_grouping(shaped, partition="primary")


def test_grouper_save_format(tmp_path):
    """MuscleGrouper.save's file: 'groups' is the partition, 'overlapping_groups' beside it, 'unmoved'."""
    env = gym.make("musclegym/ArmPose-v0")
    names = list(env.unwrapped.muscle_names)
    unmoved, primary, overlapping = _with_unmoved(names)
    path = tmp_path / "groups.json"
    path.write_text(json.dumps({"format": "musclegym-groups", "version": 1, "muscles": names,
                                "groups": {"group0": primary[0], "group1": primary[1]},
                                "overlapping_groups": {"group0": overlapping[0], "group1": overlapping[1]},
                                "unmoved": unmoved}))
    layout = GroupLayout.from_env(env, path)
    assert layout.group_names == ("group0", "group1", UNMOVED_GROUP)
    assert primary[1][0] in layout.groups_by_name()["group1"]  # the partition, not the overlapping groups
    over = GroupLayout.from_env(env, read_grouping(path, partition="groups"), overlap="duplicate")
    assert names.index(primary[1][0]) in over.group_indices["group0"]


def test_one_grouping_reader_and_unmoved_muscles_the_same_way(tmp_path):
    """load_groups (grouping.discovery) is a thin call to read_grouping, the one reader the
    wrappers use: a result trial with unmoved muscles gives the same mapping (their own group)
    either way, and that mapping goes straight into the wrappers (train.py --trial K)."""
    import grouping.discovery.schemas as schemas
    from grouping.discovery.estimator import MuscleGrouper

    assert read_grouping is schemas.read_grouping and UNMOVED_GROUP == schemas.UNMOVED_GROUP
    env = gym.make("musclegym/ArmPose-v0")
    names = list(env.unwrapped.muscle_names)
    unmoved, primary, overlapping = _with_unmoved(names)
    path = tmp_path / "result.json"
    path.write_text(json.dumps({"body": "arm", "muscles": names, "trials": [
        {"seed": 0, "groups": [names[:8], names[8:]], "metrics": {"A0": 0.5}},
        {"seed": 1, "groups": overlapping, "primary": primary, "unmoved": unmoved, "metrics": {"A0": 1.0}}]}))
    for trial in (0, 1, None):
        mapping = schemas.load_groups(path, trial=trial, muscle_names=names)
        assert mapping == read_grouping(path, trial=trial).with_unmoved()
        assert GroupLayout.from_env(env, mapping).groups_by_name() == \
            GroupLayout.from_env(env, path, trial=trial).groups_by_name()
    assert schemas.load_groups(path, trial=1)[UNMOVED_GROUP] == unmoved
    assert UNMOVED_GROUP not in schemas.load_groups(path, trial=0)
    # a saved grouper whose babbling left a muscle unmoved: the same group, both readers
    rng = np.random.default_rng(0)
    X = rng.normal(size=(400, len(names)))
    X[:, 3] = 0.25
    est = MuscleGrouper(n_groups=2, connections="func", muscle_names=names, random_state=0).fit(X)
    est.save(tmp_path / "saved.json")
    mapping = schemas.load_groups(tmp_path / "saved.json", muscle_names=names)
    assert mapping[UNMOVED_GROUP] == [names[3]] and mapping == read_grouping(tmp_path / "saved.json").with_unmoved()
    GroupedAction(GroupedObservation(gym.make("musclegym/ArmPose-v0"), mapping), mapping)  # covers every muscle
