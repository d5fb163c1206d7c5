"""Overlapping groups and the automatic number of groups (issue 8, items 2 and 3)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from grouping.discovery.estimator import MuscleGrouper
from grouping.discovery.overlap import (choose_n_groups, dependence_r2, near_groups, overlap_memberships,
                                        overlapping_groups, reassign_primary)
from test_unmoved import chain_spec


@pytest.fixture(scope="module")
def chain():
    """Three hinges in a chain, four monoarticular muscles each, and two biarticular muscles:
    bi0 over joints 0+1, bi1 over joints 1+2."""
    from grouping.discovery.babbling import babble
    from grouping.discovery.spatial import muscle_distances
    from grouping.discovery.truth import derive_truth
    from musclegym.model import muscle_names

    spec = chain_spec(3, mono=4, bi=(0, 1))
    model = spec.compile()
    return spec, model, muscle_names(model), babble(model, 10_000, seed=0), muscle_distances(model), derive_truth(model)


def _group_of(groups: dict, muscle: str) -> set[str]:
    return {g for g, ms in groups.items() if muscle in ms}


@pytest.mark.parametrize("solver", ["fastica", "picard"])
def test_polyarticular_muscles_are_listed_in_both_of_their_groups(chain, solver):
    from grouping.discovery.metrics import all_rates

    _, _, names, data, distances, truth = chain
    assert sorted(len(v) for v in truth.values()) == [5, 5, 6]  # the truth agrees: bi muscles in two groups
    est = MuscleGrouper(n_groups=3, muscle_names=names, ica_solver=solver, random_state=0).fit(
        data.lengths, distances=distances)
    mono = {k: {f"j{k}_m{i}" for i in range(4)} for k in range(3)}
    # the primary partition: each joint's monoarticular muscles together, each muscle once
    assert sorted(m for ms in est.primary_.values() for m in ms) == sorted(names)
    home = {k: _group_of(est.primary_, f"j{k}_m0") for k in range(3)}
    assert all(len(h) == 1 for h in home.values()) and len(set.union(*home.values())) == 3
    for k in range(3):
        assert all(_group_of(est.primary_, m) == home[k] for m in mono[k])
    # overlapping groups: bi0 in joint 0's and joint 1's group, bi1 in joint 1's and joint 2's, nowhere else
    assert _group_of(est.groups_, "bi0") == home[0] | home[1]
    assert _group_of(est.groups_, "bi1") == home[1] | home[2]
    for k in range(3):
        assert all(_group_of(est.groups_, m) == home[k] for m in mono[k])
    # memberships: rows sum to 1, the biarticular muscles split between their two groups
    np.testing.assert_allclose(est.memberships_.sum(axis=1), 1.0)
    g = {k: int(next(iter(home[k]))[len("group"):]) for k in range(3)}
    bi0 = est.memberships_[names.index("bi0")]
    assert bi0[g[0]] >= 0.2 and bi0[g[1]] >= 0.2 and bi0[g[2]] < 0.05
    rates = all_rates(truth, list(est.groups_.values()), names)
    assert rates["PC"] == 1.0 and rates["mA0"] == 1.0
    # without overlap the groups are the partition
    flat = MuscleGrouper(n_groups=3, muscle_names=names, overlap="none", random_state=0).fit(data.lengths, distances=distances)
    assert flat.groups_ == flat.primary_ and len(_group_of(flat.groups_, "bi0")) == 1


def test_auto_finds_the_true_number_of_groups(chain, tmp_path):
    from grouping.cli import main

    spec, _, names, data, distances, _ = chain
    for solver in ("fastica", "picard"):
        est = MuscleGrouper(muscle_names=names, ica_solver=solver, random_state=0).fit(
            data.lengths, distances=distances)  # n_groups=None
        assert est.n_groups_ == 3 and len(est.primary_) == 3
        assert est.n_groups_criterion_["criterion"] == "ica_source_gap" and est.n_groups_criterion_["gap"] > 0
    with pytest.raises(ValueError, match="ica_solver"):
        MuscleGrouper(n_groups=3, ica_solver="jade").fit(data.lengths, distances=distances)
    xml = tmp_path / "chain.xml"
    xml.write_text(spec.to_xml())
    out = tmp_path / "chain.json"
    assert main(["group", str(xml), "--groups", "auto", "--samples", "10000", "--no-progress", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    trial = result["trials"][0]
    assert trial["n_groups"] == 3 and trial["n_groups_criterion"]["criterion"] == "ica_source_gap"
    assert {m for g in trial["groups"] for m in g} == set(names)
    assert sum("bi0" in g for g in trial["groups"]) == 2  # an overlapping grouping, and a primary partition
    assert sorted(m for g in trial["primary"] for m in g) == sorted(names)
    assert set(trial["memberships"]["bi0"]) == {f"group{i}" for i, g in enumerate(trial["groups"]) if "bi0" in g}


def test_log_cosh_density_gives_picards_own_sources_to_the_bit(chain):
    """The density source_shares passes to Picard-O is python-picard's ``tanh``, minus a wasted exp."""
    from picard import picard
    from picard.densities import Tanh, check_density

    from grouping.discovery.overlap import _LogCosh

    check_density(_LogCosh())  # its score is the log-likelihood's derivative, and so on
    Y = np.random.default_rng(0).standard_normal((3, 2000))
    for name in ("log_lik", "score_and_der"):
        np.testing.assert_array_equal(getattr(_LogCosh, name)(Y), getattr(Tanh(), name)(Y))
    lengths = chain[3].lengths[:3000]
    Z = (lengths - lengths.mean(axis=0)) / lengths.std(axis=0)
    _, s, Vt = np.linalg.svd(Z, full_matrices=False)
    white = (Z @ Vt[:6].T / s[:6]).T
    kw = dict(ortho=True, extended=True, whiten=False, centering=False, tol=1e-4, random_state=0)
    np.testing.assert_array_equal(picard(white, fun=_LogCosh(), check_fun=False, **kw)[1],
                                  picard(white, fun="tanh", **kw)[1])


def test_memberships_from_hand_made_shares():
    # 4 muscles, 3 sources; primary groups {0, 1}, {2, 3}; source 2 is mixed over both groups
    share = np.array([[0.9, 0.0, 0.1],
                      [0.6, 0.3, 0.1],   # 30 % from group 1's source: a member of both
                      [0.0, 0.9, 0.1],
                      [0.05, 0.85, 0.1]])
    labels = np.array([0, 0, 1, 1])
    memb = overlap_memberships(share, labels, purity=0.6)  # source 2: 0.2/0.2 split → given to none
    np.testing.assert_allclose(memb[1], [0.6 / 0.9, 0.3 / 0.9])
    assert overlapping_groups(memb, labels, threshold=0.2) == [[0, 1], [1, 2, 3]]
    assert overlapping_groups(memb, labels, threshold=0.5) == [[0, 1], [2, 3]]
    with pytest.raises(ValueError, match="threshold"):
        overlapping_groups(memb, labels, threshold=0.0)
    with pytest.raises(ValueError, match="4 muscles, labels 3"):
        overlap_memberships(share, labels[:3])


def test_reassign_primary_moves_a_muscle_the_sources_place_elsewhere():
    # sources 0 and 1 belong to groups 0 and 1; muscle 2 sits in group 0 but all its variance is
    # source 1's (the partition put it with joints it does not cross); muscle 6 is biarticular,
    # 40 % / 60 %, primary in group 0
    share = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0], [0.0, 1.0], [0.0, 1.0], [0.4, 0.6]])
    labels = np.array([0, 0, 0, 1, 1, 1, 0])
    same, moves = reassign_primary(share, labels, margin=float("inf"))  # inf: no reassignment
    assert moves == 0 and same.tolist() == labels.tolist()
    assert reassign_primary(share, labels)[0].tolist() == [0, 0, 1, 1, 1, 1, 0]  # the default margin, 0.7
    fixed, moves = reassign_primary(share, labels, margin=0.5)
    assert moves == 1 and fixed.tolist() == [0, 0, 1, 1, 1, 1, 0]  # 0.6 − 0.4 < 0.5: the biarticular stays
    assert labels.tolist() == [0, 0, 0, 1, 1, 1, 0]  # the input is not changed
    fixed, moves = reassign_primary(share, labels, margin=0.1)
    assert moves == 2 and fixed.tolist() == [0, 0, 1, 1, 1, 1, 1]
    # a group is never left with fewer than min_size members
    kept, moves = reassign_primary(share[[0, 2, 3, 4]], np.array([0, 0, 1, 1]), margin=0.5, min_size=2)
    assert moves == 0 and kept.tolist() == [0, 0, 1, 1]
    moved, moves = reassign_primary(share[[0, 2, 3, 4]], np.array([0, 0, 1, 1]), margin=0.5, min_size=1)
    assert moves == 1 and moved.tolist() == [0, 1, 1, 1]
    # a move needs the new group's members to explain the muscle (the dependence test): lengths of
    # independent muscles give no evidence, lengths where muscle 2 moves with group 1's do
    rng = np.random.default_rng(0)
    lengths = rng.normal(size=(3000, 7))
    assert reassign_primary(share, labels, margin=0.5, lengths=lengths, random_state=0)[1] == 0
    lengths[:, 2] = lengths[:, 3] + lengths[:, 4] + 0.1 * rng.normal(size=3000)
    fixed, moves = reassign_primary(share, labels, margin=0.5, lengths=lengths, random_state=0)
    assert moves == 1 and fixed[2] == 1
    # ... and the muscle near the new group (the distance test)
    far = np.ones((7, 7)) - np.eye(7)
    far[2, 3:6] = far[3:6, 2] = 50.0
    assert reassign_primary(share, labels, margin=0.5, distances=far)[1] == 0
    with pytest.raises(ValueError, match="margin must be ≥ 0"):
        reassign_primary(share, labels, margin=-0.1)


def test_estimator_reassignment_is_the_function_on_its_own_partition(chain):
    _, _, names, data, d, _ = chain
    X = data.lengths
    off = MuscleGrouper(3, muscle_names=names, random_state=0, reassign_margin=float("inf")).fit(X, distances=d)
    on = MuscleGrouper(3, muscle_names=names, random_state=0, reassign_margin=0.0).fit(X, distances=d)
    assert off.reassign_moves_ == 0
    expected, moves = reassign_primary(off.source_shares_, off.labels_, 0.0, off.source_purity, min_size=off.min_x,
                                       distances=d, lengths=X, random_state=np.random.default_rng(0).integers(
                                           0, 2**31 - 1, size=4 + off.n_restarts)[-1])
    assert on.reassign_moves_ == moves
    # same partition up to the group numbers (both renumbered in order of first appearance)
    assert {frozenset(np.flatnonzero(on.labels_ == g)) for g in range(3)} == \
        {frozenset(np.flatnonzero(expected == g)) for g in range(3)}
    np.testing.assert_allclose(on.memberships_, overlap_memberships(on.source_shares_, on.labels_, on.source_purity))
    none = MuscleGrouper(3, muscle_names=names, random_state=0, overlap="none", reassign_margin=0.0).fit(X, distances=d)
    assert none.reassign_moves_ == 0  # no memberships without the overlap: nothing to reassign by


def test_choose_n_groups_on_block_shares():
    # three groups of sources: 2, 2 and 1 sources, each loading on its own muscles
    share = np.zeros((9, 5))
    share[0:3, 0:2] = 0.5
    share[3:6, 2:4] = 0.5
    share[6:9, 4] = 1.0
    n, crit = choose_n_groups(share)
    assert n == 3 and crit["gap"] == pytest.approx(1.0)


def test_choose_n_groups_reweighting_separates_groups_glued_by_polyarticular_muscles():
    # groups A, B, C: two sources and two monoarticular muscles each; 12 muscles span A and B
    # (a quarter of their variance from each of A's and B's sources): A's and B's sources
    # look alike, one pass merges them, the weighted second pass does not
    share = np.zeros((18, 6))
    for g in range(3):
        share[2 * g:2 * g + 2, 2 * g:2 * g + 2] = 0.5
    share[6:, 0:4] = 0.25
    assert choose_n_groups(share, reweight=False)[0] == 2
    n, crit = choose_n_groups(share)
    assert n == 3 and crit["first_pass"] == 2 and crit["gap"] > 0.5


def test_choose_n_groups_second_pass_settings():
    # the glued example above: weights to the power 0 are all 1, so the second pass is the first
    share = np.zeros((18, 6))
    for g in range(3):
        share[2 * g:2 * g + 2, 2 * g:2 * g + 2] = 0.5
    share[6:, 0:4] = 0.25
    assert choose_n_groups(share, reweight_power=0.0)[0] == choose_n_groups(share, reweight=False)[0] == 2
    assert choose_n_groups(share, reweight_power=4.0)[0] == 3
    assert choose_n_groups(share, reweight_clusters=3)[0] == 3


def test_largest_gap_as_difference_or_ratio_of_heights():
    from grouping.discovery.overlap import _largest_gap

    Z = np.zeros((4, 4))
    Z[:, 2] = [0.05, 0.1, 0.9, 1.0]  # merge heights; cutting between 0.9 and 0.1 leaves 3 clusters
    assert _largest_gap(Z, 1, 5)[0] == 3  # the largest difference, 0.8
    # as ratios: 0.9 / 0.1 = 9 for 3 clusters, but 0.05 / GAP_FLOOR = 50 for 5 (every source apart)
    assert _largest_gap(Z, 1, 5, log_heights=True)[0] == 5
    assert _largest_gap(Z, 1, 4, log_heights=True)[0] == 3


def test_near_groups_and_the_spatial_test_of_extra_memberships():
    # muscles on a line: group 0 at x = 0, 1, 2; group 1 at x = 3, 4; muscle 5 (group 1) far away at x = 20
    x = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 20.0])
    d = np.abs(x[:, None] - x[None, :])
    labels = np.array([0, 0, 0, 1, 1, 1])
    near = near_groups(d, labels)
    # unit: median nearest own-group neighbour = median(1, 1, 1, 1, 1, 16) = 1
    np.testing.assert_allclose(near[:, 0], [0, 0, 0, 1, 2, 18])
    np.testing.assert_allclose(near[:, 1], [3, 2, 1, 0, 0, 0])
    memb = np.array([[1, 0], [1, 0], [0.6, 0.4], [0.5, 0.5], [0.1, 0.9], [0.5, 0.5]])
    # muscle 5's 50 % from group 0's sources: 18 spacings from group 0, so not a member
    assert overlapping_groups(memb, labels, 0.3, distances=d, max_distance=3.0) == [[0, 1, 2, 3], [2, 3, 4, 5]]
    assert overlapping_groups(memb, labels, 0.3) == [[0, 1, 2, 3, 5], [2, 3, 4, 5]]  # no distances: no test
    assert overlapping_groups(memb, labels, 0.3, distances=d, max_distance=np.inf) == [[0, 1, 2, 3, 5], [2, 3, 4, 5]]
    with pytest.raises(ValueError, match="max_distance"):
        overlapping_groups(memb, labels, 0.3, distances=d, max_distance=0.0)
    with pytest.raises(ValueError, match="6 × 6"):
        near_groups(d[:5, :5], labels)


def _two_joint_lengths():
    """Joint angles a, b independent (posture babbling). Group 0: muscles 0-2 move with a; group 1:
    muscles 3-5 with b; muscle 6 (primary group 0) spans both; muscle 7 (primary group 0) moves
    with a only. Returns the lengths and the primary labels."""
    rng = np.random.default_rng(0)
    a, b = rng.uniform(-1, 1, (2, 8000))
    X = np.stack([np.sin(a + 0.3 * k) for k in range(3)] + [np.sin(b + 0.3 * k) for k in range(3)]
                 + [np.sin(a) + np.sin(b), np.sin(a + 0.5)], axis=1)
    X += 0.01 * rng.normal(size=X.shape)
    return X, np.array([0, 0, 0, 1, 1, 1, 0, 0])


def test_dependence_test_keeps_a_real_extra_membership_and_drops_a_mixed_source_one():
    # muscle 7 moves with a only, but ICA handed it 40 % from group 1's sources (a mixed source)
    X, labels = _two_joint_lengths()
    memb = np.array([[1, 0]] * 3 + [[0, 1]] * 3 + [[0.5, 0.5], [0.6, 0.4]], dtype=float)
    r2 = dependence_r2(X, labels, memb, [(6, 1), (7, 1)], random_state=0)
    assert r2[(6, 1)] > 0.3 and abs(r2[(7, 1)]) < 0.01
    assert r2 == dependence_r2(X, labels, memb, [(6, 1), (7, 1)], random_state=0)  # seeded
    assert overlapping_groups(memb, labels, 0.3) == [[0, 1, 2, 6, 7], [3, 4, 5, 6, 7]]  # without the test
    assert overlapping_groups(memb, labels, 0.3, lengths=X, min_r2=0.02, random_state=0) == \
        [[0, 1, 2, 6, 7], [3, 4, 5, 6]]
    # every member of group 1 also spans group 0 (kengoro's scapula and neck): the test asks what
    # they add to group 0's own members — nothing for muscle 7, sin(b) for muscle 6
    memb_shared = memb.copy()
    memb_shared[3:6] = [0.2, 0.8]
    r2_shared = dependence_r2(X, labels, memb_shared, [(6, 1), (7, 1)], random_state=0)
    assert r2_shared[(6, 1)] > 0.3 and abs(r2_shared[(7, 1)]) < 0.01
    assert overlapping_groups(memb_shared, labels, 0.3, lengths=X, min_r2=0.02, random_state=0) == \
        [[0, 1, 2, 6, 7], [3, 4, 5, 6]]
    # ... and where no member of either group stands apart, there is no evidence: kept
    memb_none = memb_shared.copy()
    memb_none[:3] = [0.8, 0.2]
    assert dependence_r2(X, labels, memb_none, [(7, 1)])[(7, 1)] == np.inf
    with pytest.raises(ValueError, match="min_r2"):
        overlapping_groups(memb, labels, 0.3, lengths=X, min_r2=1.5)


def test_r2_join_lists_a_muscle_the_members_explain_whatever_its_share():
    # as above, but ICA gave muscle 6 (spans a and b) only 12 % from group 1's sources (under the
    # threshold, over the 0.1 that marks a member spanning both), and muscle 7 (a only) nothing:
    # the share alone misses 6; r2_join finds it from group 1's members and still leaves 7 out,
    # and group 1's muscles out of group 0 (muscle 6, which carries b, is not a regressor there)
    X, labels = _two_joint_lengths()
    memb = np.array([[1, 0]] * 3 + [[0, 1]] * 3 + [[0.88, 0.12], [1, 0]], dtype=float)
    share_only = [[0, 1, 2, 6, 7], [3, 4, 5]]
    assert overlapping_groups(memb, labels, 0.15, lengths=X, random_state=0) == share_only
    assert overlapping_groups(memb, labels, 0.15, lengths=X, random_state=0, r2_join=0.2) == \
        [[0, 1, 2, 6, 7], [3, 4, 5, 6]]
    assert overlapping_groups(memb, labels, 0.15, lengths=X, random_state=0, r2_join=0.9) == share_only  # R² ≈ 0.5
    # the distance test still applies: muscle 6 far from group 1 is not listed there
    far = np.zeros((8, 8))
    far[6, 3:6] = far[3:6, 6] = 100.0
    far[np.ix_(range(3), range(3, 6))] = far[np.ix_(range(3, 6), range(3))] = 100.0
    far[[6, 7], :3] = far[:3, [6, 7]] = 1.0
    far[np.ix_(range(6), range(6))] += np.where(np.add.outer(labels[:6], labels[:6]) % 2 == 0, 1.0, 0) * (1 - np.eye(6))
    far[6, 7] = far[7, 6] = 1.0
    assert overlapping_groups(memb, labels, 0.15, distances=far, max_distance=4, lengths=X, random_state=0,
                              r2_join=0.2) == share_only
    with pytest.raises(ValueError, match="r2_join"):
        overlapping_groups(memb, labels, 0.15, lengths=X, r2_join=0.0)
