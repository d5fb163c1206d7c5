"""Synthetic bodies (envs_assets.synthetic): truth = moment arms, unmoved = constant length,
they load and simulate, bad input is one clear error, the command writes the files."""
from __future__ import annotations

import json
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from envs_assets.synthetic import SyntheticBodySpec, main, make_synthetic_body, write_synthetic_body
from grouping.discovery.schemas import load_truth_json
from grouping.discovery.truth import derive_truth, same_grouping
from musclegym.kinematics import muscle_lengths_at, sample_postures

SPECS = {
    "mono": SyntheticBodySpec(n_muscles=24, seed=0),
    "poly": SyntheticBodySpec(n_muscles=40, poly_fraction=0.5, n_unmoved=4, seed=1),
    "wrap": SyntheticBodySpec(n_muscles=40, poly_fraction=0.3, n_unmoved=3, wrapping=True, dofs=(2, 3), seed=2),
    "hinges": SyntheticBodySpec(n_muscles=30, poly_fraction=0.8, n_groups=4, dofs=(1, 1), seed=3),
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
        assert len(groups) <= 3 and (len(groups) > 1) == (m in truth["polyarticular"])
        for a, b in zip(groups, groups[1:]):  # adjacent along the tree
            assert parent[b] == a, (m, groups)
        for g in groups:
            assert m in truth["groups"][g]
    for g, joints in truth["joints"].items():
        assert spec.dofs[0] <= len(joints) <= spec.dofs[1]
        assert all(model.joint(j).bodyid[0] == model.body(g).id for j in joints)
    assert all(len(ms) >= spec.min_mono for ms in truth["groups"].values())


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
