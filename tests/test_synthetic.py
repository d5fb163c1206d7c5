"""Synthetic bodies (envs_assets.synthetic): truth = moment arms, unmoved = constant length,
they load and simulate, bad input is one clear error, the command writes the files; the
issue-16 traits (presets "hand" and "shoulder" in the battery) keep all of that, and the
defaults still give the bodies they gave."""
from __future__ import annotations

import json
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from envs_assets.synthetic import (SynthArgs, SyntheticBodySpec, main, make_synthetic_body, realistic_spec,
                                   write_synthetic_body)
from grouping.discovery.schemas import load_truth_json
from grouping.discovery.truth import derive_truth, same_grouping
from musclegym.kinematics import muscle_lengths_at, sample_postures

SPECS = {
    "mono": SyntheticBodySpec(n_muscles=24, seed=0),
    "poly": SyntheticBodySpec(n_muscles=40, poly_fraction=0.5, n_unmoved=4, seed=1),
    "wrap": SyntheticBodySpec(n_muscles=40, poly_fraction=0.3, n_unmoved=3, wrapping=True, dofs=(2, 3), seed=2),
    "hinges": SyntheticBodySpec(n_muscles=30, poly_fraction=0.8, n_groups=4, dofs=(1, 1), seed=3),
    # issue 16: every trait at once (chains, spans of 4, identical pairs, groups without own
    # muscles, DOF-aligned and small-arm muscles), and aligned muscles beside wrapping ones
    "hand": realistic_spec(40, seed=4, kind="hand", n_unmoved=2),
    "shoulder": realistic_spec(40, seed=5, kind="shoulder", n_unmoved=3, wrapping=True, aligned_fraction=0.5),
}


@pytest.fixture(scope="module", params=list(SPECS))
def body(request):
    spec = SPECS[request.param]
    xml, truth = make_synthetic_body(spec)
    return spec, mujoco.MjModel.from_xml_string(xml), truth


def _names(model):
    return [model.actuator(k).name for k in range(model.nu)]


def test_truth_equals_moment_arms(body):
    _, model, truth = body
    derived = derive_truth(model, seed=11)
    assert same_grouping(derived, truth["groups"]), (derived, truth["groups"])
    assert set(derived) == set(truth["groups"])  # named after the same links


def test_unmoved_muscles_are_those_of_constant_length(body):
    spec, model, truth = body
    qpos = sample_postures(model, 300, np.random.default_rng(5))
    lengths = muscle_lengths_at(model, qpos, np.arange(model.nu))
    span = lengths.max(axis=0) - lengths.min(axis=0)
    names = _names(model)
    constant = {n for n, s in zip(names, span) if s < 1e-9}
    assert constant == set(truth["unmoved"]) and len(constant) == spec.n_unmoved
    assert np.all(span[[n not in constant for n in names]] > 1e-3)  # moved ones really move
    kinds = set(truth["unmoved"].values())
    assert len(kinds) == min(2, spec.n_unmoved)  # same-link tendons and a locked joint
    if spec.n_unmoved:  # the project's own detector, on posture babbling, finds the same ones
        from grouping.discovery.babbling import babble
        from grouping.discovery.validate import split_unmoved

        moved, unmoved = split_unmoved(babble(model, 500, seed=2).lengths, names)
        assert set(unmoved) == set(truth["unmoved"]) and len(moved) == model.nu - spec.n_unmoved


def test_groups_json_document(body):
    spec, model, truth = body
    names = _names(model)
    assert list(truth["muscles"]) == names and truth["n_muscles"] == model.nu == spec.n_muscles
    moved = spec.n_muscles - spec.n_unmoved
    assert truth["n_polyarticular"] == len(truth["polyarticular"]) == round(spec.poly_fraction * moved)
    parent = {g: model.body(model.body(g).parentid[0]).name for g in truth["groups"]}
    for m, groups in truth["muscles"].items():
        assert (m in truth["unmoved"]) == (groups == [])
        assert len(groups) <= spec.max_span and (len(groups) > 1) == (m in truth["polyarticular"])
        for a, b in zip(groups, groups[1:]):  # adjacent along the tree
            assert parent[b] == a, (m, groups)
        for g in groups:
            assert m in truth["groups"][g]
    for g, joints in truth["joints"].items():
        if g == "link000" and spec.root_dofs is not None:
            assert len(joints) == spec.root_dofs
        else:
            assert spec.dofs[0] <= len(joints) <= spec.dofs[1]
        assert all(model.joint(j).bodyid[0] == model.body(g).id for j in joints)
    assert all(len(ms) >= spec.min_mono for ms in truth["groups"].values())
    own = {gs[0] for m, gs in truth["muscles"].items() if len(gs) == 1}
    assert set(truth["no_mono_groups"]) == set(truth["groups"]) - own  # exactly those have none
    assert len(truth["identical_pairs"]) == spec.identical_pairs
    for a, b in truth["identical_pairs"]:
        assert set(truth["groups"][a]) == set(truth["groups"][b]) and parent[b] == a
    moved = spec.n_muscles - spec.n_unmoved
    assert len(truth["small_arm"]) == round(spec.small_arm_fraction * moved)
    assert not set(truth["aligned"]) & set(truth["small_arm"]) and not set(truth["aligned"]) & set(truth["unmoved"])


def test_loads_and_simulates_one_second_without_warnings(body, simulate_one_second):
    spec, model, _ = body
    assert model.nu == model.ntendon == spec.n_muscles
    if spec.wrapping:
        assert np.any(model.wrap_type == mujoco.mjtWrap.mjWRAP_CYLINDER)
    simulate_one_second(model)


def test_lengthranges_cover_the_reachable_lengths(body):
    _, model, _ = body
    qpos = sample_postures(model, 200, np.random.default_rng(9))
    lengths = muscle_lengths_at(model, qpos, np.arange(model.nu))
    lr = model.actuator_lengthrange
    assert np.all(lengths >= lr[:, 0] - 1e-9) and np.all(lengths <= lr[:, 1] + 1e-9)


def test_same_seed_same_body_other_seed_other_body():
    spec = SyntheticBodySpec(n_muscles=20, poly_fraction=0.3, seed=4)
    a, ta = make_synthetic_body(spec)
    b, tb = make_synthetic_body(spec)
    c, _ = make_synthetic_body(SyntheticBodySpec(n_muscles=20, poly_fraction=0.3, seed=5))
    assert a == b and ta == tb and a != c


@pytest.mark.parametrize("kwargs, match", [
    (dict(poly_fraction=1.5), r"poly_fraction must be in \[0, 1\], got 1.5"),
    (dict(poly_fraction=-0.1), r"poly_fraction must be in \[0, 1\], got -0.1"),
    (dict(n_muscles=0), r"n_muscles must be a positive integer, got 0"),
    (dict(n_muscles=20, poly_fraction=1.0), r"leaving 0 monoarticular for n_groups="),
    (dict(n_muscles=20, poly_fraction=0.2, n_groups=1), r"no two adjacent joint groups"),
    (dict(n_muscles=10, n_groups=11), r"leaving 10 monoarticular for n_groups=11"),
    (dict(n_muscles=10, n_unmoved=10), r"n_unmoved must be an integer in \[0, n_muscles=10\)"),
    (dict(dofs=(0, 2)), r"dofs must be \(min, max\) with 1 <= min <= max <= 3, got \(0, 2\)"),
    (dict(n_groups=0), r"n_groups must be a positive integer or None, got 0"),
    # issue 16
    (dict(max_span=1), r"max_span must be an integer in \[2, 8\], got 1"),
    (dict(no_mono_fraction=1.5), r"no_mono_fraction must be in \[0, 1\], got 1.5"),
    (dict(aligned_fraction=-0.1), r"aligned_fraction must be in \[0, 1\], got -0.1"),
    (dict(small_arm_fraction=2), r"small_arm_fraction must be in \[0, 1\], got 2"),
    (dict(chain_length=0), r"chain_length must be a positive integer or None, got 0"),
    (dict(root_dofs=4), r"root_dofs must be 1, 2, 3 or None, got 4"),
    (dict(identical_pairs=-1), r"identical_pairs must be a non-negative integer, got -1"),
    (dict(n_muscles=40, poly_fraction=0.5, n_groups=3, identical_pairs=2),
     r"identical_pairs=2 needs 4 joint groups without monoarticular muscles, but there are only n_groups=3"),
    (dict(n_muscles=20, poly_fraction=1.0, min_mono=0, n_groups=4, chain_length=1, identical_pairs=2),
     r"identical_pairs=2, but the tree of n_groups=4 has at most 1 parent-child pairs"),
    (dict(n_muscles=20, poly_fraction=0.05, n_groups=4, no_mono_fraction=0.5),
     r"need at least \d+ polyarticular muscles to span the 2 group\(s\) without monoarticular muscles, "
     r"but poly_fraction=0.05 gives 1"),
    (dict(n_muscles=10, n_groups=1, no_mono_fraction=1.0), r"has no two adjacent joint groups to span"),
    (dict(n_muscles=20, poly_fraction=0.5, n_groups=4, no_mono_fraction=1.0, min_mono=0),
     r"no_mono_fraction=1.0 leaves no joint group for the 10 monoarticular muscle\(s\)"),
])
def test_bad_input_is_one_clear_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        make_synthetic_body(SyntheticBodySpec(**kwargs))


def test_write_and_command_line(tmp_path, capsys):
    paths = write_synthetic_body(SyntheticBodySpec(n_muscles=15, seed=1, name="tiny"), tmp_path / "api")
    assert [p.name for p in paths] == ["tiny.xml", "groups.json"]
    assert load_truth_json(paths[1]) == json.loads(paths[1].read_text())["groups"]
    assert main(["--muscles", "30", "--poly", "0.4", "--seed", "3", "--out", str(tmp_path / "cli")]) == 0
    xml = tmp_path / "cli" / "synthetic_m30_p40_s3.xml"
    model = mujoco.MjModel.from_xml_path(str(xml))
    truth = load_truth_json(tmp_path / "cli" / "groups.json")
    assert same_grouping(truth, derive_truth(model))
    assert main(["--muscles", "30", "--poly", "2", "--out", str(tmp_path / "bad")]) == 2
    assert "poly_fraction must be in [0, 1], got 2.0" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_module_runs_as_a_script(tmp_path):
    out = subprocess.run([sys.executable, "-m", "envs_assets.synthetic", "--muscles", "12", "--seed", "2",
                          "--out", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "synthetic_m12_p00_s2.xml").is_file() and (tmp_path / "groups.json").is_file()


def test_musclegym_synth_subcommand(tmp_path, capsys):
    from grouping.cli import main as musclegym

    assert musclegym(["synth", "--muscles", "20", "--poly", "0.3", "--seed", "1", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "synthetic_m20_p30_s1.xml").is_file()
    assert "groups.json" in capsys.readouterr().out
    assert musclegym(["synth", "--muscles", "0", "--out", str(tmp_path / "bad")]) == 2
    assert "musclegym synth: error: n_muscles must be a positive integer, got 0" in capsys.readouterr().err
    assert musclegym(["synth", "--preset", "shoulder", "--muscles", "24", "--out", str(tmp_path / "sh")]) == 0
    assert (tmp_path / "sh" / "synthetic_shoulder_m24_s0.xml").is_file()


# ----------------------------------------------------------------------------------------------
# issue 16: the real models' traits
# ----------------------------------------------------------------------------------------------

def test_defaults_give_the_bodies_they_gave():
    """The new options are off by default and draw nothing then: this body is, muscle for muscle
    and site for site, the one the generator made before them (commit 31c7292), so the committed
    benchmark bodies and numbers still hold."""
    xml, truth = make_synthetic_body(SyntheticBodySpec(n_muscles=16, poly_fraction=0.5, n_groups=4, dofs=(1, 2),
                                                       n_unmoved=2, seed=8))
    model = mujoco.MjModel.from_xml_string(xml)
    assert {m: [int(g[4:]) for g in gs] for m, gs in truth["muscles"].items()} == {
        "m0000": [2], "m0001": [], "m0002": [0, 2], "m0003": [0, 1, 3], "m0004": [0, 1, 3], "m0005": [2],
        "m0006": [1, 3], "m0007": [3], "m0008": [1, 3], "m0009": [1], "m0010": [1, 3], "m0011": [0],
        "m0012": [], "m0013": [0, 1], "m0014": [0], "m0015": [2]}
    assert (model.nsite, model.njnt) == (41, 8)
    assert np.abs(model.site_pos).sum() == pytest.approx(4.5098, abs=2e-4)
    assert model.actuator_lengthrange.sum() == pytest.approx(6.2866, abs=2e-4)
    assert truth["no_mono_groups"] == truth["identical_pairs"] == truth["aligned"] == truth["small_arm"] == []


def test_hand_preset_has_chains_spans_of_four_and_identical_pairs():
    spec = realistic_spec(30, seed=2, kind="hand")
    assert spec.chain_length == 3 and spec.max_span == 4 and spec.identical_pairs >= 1
    xml, truth = make_synthetic_body(spec)
    model = mujoco.MjModel.from_xml_string(xml)
    parent = {g: model.body(model.body(g).parentid[0]).name for g in truth["groups"]}
    fingers = [g for g in truth["groups"] if parent[g] == "link000"]
    assert len(fingers) == (spec.n_groups - 1) // 3 and all(len(truth["joints"][g]) == 1 for g in fingers)
    assert len(truth["joints"]["link000"]) == 2  # a 2-hinge wrist
    assert max(len(gs) for gs in truth["muscles"].values()) == 4  # wrist + the three joints of a finger
    assert len(truth["aligned"]) + len(truth["small_arm"]) == spec.n_muscles  # every muscle DOF-aligned
    assert same_grouping(derive_truth(model, seed=3), truth["groups"])


def test_realistic_spec_presets_and_overrides():
    for kind in ("hand", "shoulder", "generic"):
        spec = realistic_spec(60, seed=1, kind=kind)
        assert 0.3 <= spec.poly_fraction <= 0.8 and spec.aligned_fraction > 0 and spec.small_arm_fraction > 0
        assert spec.name == f"synthetic_{kind}_m60_s1"
    assert realistic_spec(60, kind="shoulder").dofs == (2, 3) and realistic_spec(60, kind="shoulder").root_dofs == 3
    assert realistic_spec(60, kind="hand", poly_fraction=0.3).poly_fraction == 0.3
    assert realistic_spec(60, kind="generic", min_mono=1).min_mono == 1
    assert realistic_spec(12, kind="hand").min_mono == 1  # too few muscles for two own ones a group
    with pytest.raises(ValueError, match=r"kind must be one of hand, shoulder, generic, got 'foot'"):
        realistic_spec(60, kind="foot")
    a, ta = make_synthetic_body(realistic_spec(30, seed=3, kind="generic"))
    b, tb = make_synthetic_body(realistic_spec(30, seed=3, kind="generic"))
    assert a == b and ta == tb  # everything random comes from the seed


def test_synth_args_preset_takes_the_flags_that_were_changed():
    from pathlib import Path

    plain = SynthArgs(out=Path("x"), muscles=30, poly=0.4, seed=3).to_spec()
    assert plain == SyntheticBodySpec(n_muscles=30, poly_fraction=0.4, seed=3)
    flags = SynthArgs(out=Path("x"), muscles=30, max_span=4, poly_only=0.2, identical_pairs=1, aligned=0.5,
                      small_arms=0.1, chain_length=2, root_dofs=2, long_fraction=0.5).to_spec()
    assert (flags.max_span, flags.no_mono_fraction, flags.identical_pairs, flags.aligned_fraction,
            flags.small_arm_fraction, flags.chain_length, flags.root_dofs, flags.triple_fraction) == (
        4, 0.2, 1, 0.5, 0.1, 2, 2, 0.5)
    preset = SynthArgs(out=Path("x"), preset="shoulder", muscles=80, aligned=0.2, seed=4).to_spec()
    assert preset == realistic_spec(80, 4, "shoulder", aligned_fraction=0.2)
    assert SynthArgs(out=Path("x"), preset="hand", dofs_max=2).to_spec().dofs == (1, 2)


def test_command_line_preset(tmp_path):
    assert main(["--preset", "hand", "--muscles", "30", "--seed", "2", "--out", str(tmp_path)]) == 0
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "synthetic_hand_m30_s2.xml"))
    truth = load_truth_json(tmp_path / "groups.json")
    assert same_grouping(truth, derive_truth(model))
    assert json.loads((tmp_path / "groups.json").read_text())["spec"]["chain_length"] == 3
    assert main(["--max-span", "9", "--out", str(tmp_path / "bad")]) == 2


def test_benchmark_spec_is_the_default_generator_or_a_preset():
    from envs_assets.synthetic import SyntheticBodySpec, benchmark_spec, realistic_spec

    assert benchmark_spec(0.4, 50, 7, n_unmoved=1) == SyntheticBodySpec(n_muscles=50, poly_fraction=0.4,
                                                                        n_unmoved=1, seed=7)
    assert benchmark_spec("hand", 40, 3) == realistic_spec(40, 3, kind="hand")


def test_benchmark_body_has_one_unmoved_muscle_per_50():
    from envs_assets.synthetic import benchmark_body, benchmark_spec

    for size, unmoved in ((30, 1), (120, 2)):
        model, truth = benchmark_body(0.4, size, 7)
        assert model.nu == size and truth["n_unmoved"] == unmoved
        assert truth == make_synthetic_body(benchmark_spec(0.4, size, 7, n_unmoved=unmoved))[1]


def test_groups_json_with_unmoved_muscles_is_a_grouping_for_training(tmp_path):
    """`musclegym synth`'s groups.json (unmoved muscles as {muscle: why}) is read as any grouping:
    scripts/train.py --grouping takes it."""
    from grouping.discovery.schemas import read_grouping

    xml, groups = write_synthetic_body(SyntheticBodySpec(n_muscles=30, poly_fraction=0.4, n_unmoved=2, seed=1,
                                                         name="t"), tmp_path)
    data = json.loads(groups.read_text())
    grouping = read_grouping(groups)
    assert sorted(grouping.unmoved) == sorted(data["unmoved"]) and len(grouping.unmoved) == 2
    assert grouping.groups == data["groups"]
