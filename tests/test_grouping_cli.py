"""``musclegym group`` / ``musclegym babble`` end to end, bad input, third-party models."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from grouping.cli import main

SHARED_MODELS = Path(__file__).resolve().parents[1].parent / "shared" / "models"
needs_shared = pytest.mark.skipif(not SHARED_MODELS.is_dir(), reason="../shared/models absent")

FAST = ["--samples", "1500", "--epochs", "3", "--iterations", "3000", "--no-progress"]


def _check_result(path: Path, n_trials: int) -> dict:
    result = json.loads(path.read_text())
    assert set(result) >= {"body", "muscles", "truth", "trials", "config"}
    assert isinstance(result["truth"]["groups"], dict) and result["truth"]["groups"]
    assert len(result["trials"]) == n_trials
    for trial in result["trials"]:
        assert set(trial) >= {"seed", "groups", "metrics", "seconds"}
        assert set(trial["metrics"]) >= {"A0", "A1", "A2", "ARI"}
        partition = trial.get("primary", trial["groups"])  # "groups" may overlap where "primary" exists
        assert sorted(sum(partition, [])) == sorted(result["muscles"])
    png = path.with_suffix(".png")
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    return result


def test_group_arm_two_trials(tmp_path, capsys):
    out = tmp_path / "arm.json"
    assert main(["group", "arm", "--trials", "2", "--seed", "5", "--out", str(out), *FAST]) == 0
    result = _check_result(out, 2)
    assert [t["seed"] for t in result["trials"]] == [5, 6]
    assert result["config"]["n_groups"] == 3 and result["config"]["truth_source"] == "groups.json"
    assert "wrote" in capsys.readouterr().out


def test_group_is_reproducible(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for out in (a, b):
        assert main(["group", "arm", "--out", str(out), "--no-plot", *FAST]) == 0
    ta, tb = (json.loads(p.read_text())["trials"][0] for p in (a, b))
    assert ta["groups"] == tb["groups"] and ta["metrics"] == tb["metrics"]


def test_babble_then_group_from_data(tmp_path):
    data = tmp_path / "arm.npz"
    assert main(["babble", "arm", "--samples", "800", "--out", str(data), "--no-progress"]) == 0
    out = tmp_path / "g.json"
    assert main(["group", "arm", "--data", str(data), "--connections", "spac", "--out", str(out),
                 "--no-progress", "--iterations", "2000"]) == 0
    _check_result(out, 1)


# Measured (seed 0, arm, FAST): A0 = A1 = A2 = 1.0 for the first two (the arm's 3 groups are
# easy); the 40-sample dynamic run: A0 0, A1 0.67, A2 1.0. Asserted: one group (1/3) below.
@pytest.mark.parametrize("extra, key, measured", [
    (["--method", "spectral", "--functional", "correlation"], "A0", 1.0),
    (["--connections", "func", "--functional", "mutual_info"], "A0", 1.0),
    (["--mode", "dynamic", "--samples", "40", "--restarts", "2", "--signed-weights"], "A2", 1.0),
])
def test_group_other_methods(tmp_path, extra, key, measured):
    out = tmp_path / "r.json"
    assert main(["group", "arm", "--out", str(out), "--no-plot", *FAST, *extra]) == 0
    assert json.loads(out.read_text())["trials"][0]["metrics"][key] >= measured - 0.34



@pytest.mark.parametrize("mode, combine, overlap, source_weight",
                         [("posture", "additive", "ica", 1.0), ("dynamic", "gated", "none", 1.0)])
def test_group_auto_settings_follow_the_babbling_mode(tmp_path, mode, combine, overlap, source_weight):
    # posture: joints move independently (ICA overlap; correlation needs no spatial gate); dynamic:
    # joints couple through the dynamics (no overlap; far functional links gated); the
    # between-source affinity in both
    out = tmp_path / "r.json"
    assert main(["group", "arm", "--mode", mode, "--samples", "300" if mode == "dynamic" else "1500",
                 "--out", str(out), "--no-plot", "--no-progress"]) == 0
    config = json.loads(out.read_text())["config"]
    assert (config["combine"], config["overlap"], config["source_weight"]) == (combine, overlap, source_weight)

def test_dynamic_settings_on_the_command_line(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["group", "arm", "--mode", "dynamic", "--samples", "60", "--dynamic.readings", "3",
                 "--dynamic.max-tension", "0.5", "--out", str(out), "--no-plot", "--no-progress"]) == 0
    dynamic = json.loads(out.read_text())["config"]["dynamic"]
    assert dynamic["readings"] == 3 and dynamic["max_tension"] == 0.5 and dynamic["kp"] == 4.0
    # posture mode records no dynamic settings, and refuses them instead of ignoring them
    assert main(["group", "arm", "--samples", "1500", "--out", str(out), "--no-plot", "--no-progress"]) == 0
    assert "dynamic" not in json.loads(out.read_text())["config"]
    out.unlink()
    _fails(capsys, ["group", "arm", "--dynamic.kp", "2", "--out", str(out), *FAST], "--dynamic.kp", out)
    _fails(capsys, ["group", "arm", "--mode", "dynamic", "--dynamic.readings", "0",
                    "--out", str(out), *FAST], "readings must be ≥ 1", out)
    npz = tmp_path / "b.npz"
    _fails(capsys, ["babble", "arm", "--dynamic.readings", "2", "--out", str(npz)], "--mode is posture", npz)
    assert main(["babble", "arm", "--mode", "dynamic", "--samples", "20", "--dynamic.readings", "2",
                 "--noise", "0.002", "--out", str(npz), "--no-progress"]) == 0
    from grouping.discovery.babbling_data import load_babbling

    recorded = load_babbling(npz).config["dynamic"]
    assert recorded["readings"] == 2 and recorded["noise_std"] == 0.002


@pytest.mark.slow
def test_group_musashi_default_reaches_the_measured_scores(tmp_path):
    # `musclegym group musashi` (the defaults: posture, 100,000 samples, |corr| + additive spatial
    # affinity, spectral, 10 restarts), 1 trial, seed 0: measured A0 = A1 = A2 = 1.0 (14 of 14
    # groups exact). Asserted: at most one of the 14 groups off (A0 ≥ 13/14).
    out = tmp_path / "m.json"
    assert main(["group", "musashi", "--out", str(out), "--no-plot", "--no-progress"]) == 0
    metrics = json.loads(out.read_text())["trials"][0]["metrics"]
    assert metrics["A0"] >= 13 / 14 - 1e-9 and metrics["A2"] >= 13 / 14 - 1e-9, metrics


def test_group_writes_files_readable_by_others(tmp_path):
    import os

    out = tmp_path / "x.json"
    old = os.umask(0o022)
    try:
        assert main(["group", "arm", "--out", str(out), "--samples", "800", "--restarts", "1",
                     "--no-progress"]) == 0
    finally:
        os.umask(old)
    assert out.stat().st_mode & 0o777 == 0o644  # not mkstemp's 0600
    assert out.with_suffix(".png").stat().st_mode & 0o777 == 0o644


def _fails(capsys, argv, match, out: Path):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert match in err, err
    assert not out.exists() and not out.with_suffix(".png").exists()
    assert not [p for p in out.parent.iterdir() if p.name.startswith(f".{out.name}")]


def test_bad_input(tmp_path, capsys):
    out = tmp_path / "r.json"
    base = ["--out", str(out), *FAST]
    motor = tmp_path / "motor.xml"
    motor.write_text('<mujoco><worldbody><body><joint name="j"/><geom size="0.1"/></body>'
                     '</worldbody><actuator><motor joint="j"/></actuator></mujoco>')
    _fails(capsys, ["group", str(motor), *base], "no muscle or tendon actuators", out)
    _fails(capsys, ["group", "arm", "--groups", "9", *base], "at least 18 muscles", out)
    _fails(capsys, ["group", "arm", "--latent", "2", "--functional", "autoencoder", "--method", "paper", *base],
           "latent units", out)
    _fails(capsys, ["group", "nosuchbody", *base], "unknown body", out)
    _fails(capsys, ["group", "arm", "--trials", "0", *base], "--trials", out)

    from grouping.discovery.babbling import babble
    from grouping.discovery.babbling_data import save_babbling

    data = babble("arm", 100, seed=0)
    data.lengths[3, 2] = np.nan
    save_babbling(tmp_path / "nan.npz", data)
    _fails(capsys, ["group", "arm", "--data", str(tmp_path / "nan.npz"), *base], "NaN", out)
    data = babble("arm", 100, seed=0)
    data.muscle_names[0] = "ghost"
    save_babbling(tmp_path / "names.npz", data)
    _fails(capsys, ["group", "arm", "--data", str(tmp_path / "names.npz"), *base], "do not match", out)
    data = babble("arm", 100, seed=0)
    data.lengths[:, 4] = 0.3
    save_babbling(tmp_path / "const.npz", data)
    _fails(capsys, ["group", "arm", "--data", str(tmp_path / "const.npz"), *base], "constant", out)

    (tmp_path / "broken.json").write_text('{"groups": {"a": ["x"],')
    _fails(capsys, ["group", "arm", "--truth", str(tmp_path / "broken.json"), *base], "not valid JSON", out)
    (tmp_path / "foreign.json").write_text('{"hello": [1, 2]}')
    _fails(capsys, ["group", "arm", "--truth", str(tmp_path / "foreign.json"), *base], "not a ground-truth", out)
    (tmp_path / "wrong.json").write_text('{"groups": {"a": ["biceps", "ghost"]}}')
    _fails(capsys, ["group", "arm", "--truth", str(tmp_path / "wrong.json"), *base], "ghost", out)
    _fails(capsys, ["group", "arm", "--truth", str(tmp_path / "wrong.json"), *base], f"{tmp_path / 'wrong.json'}:", out)
    (tmp_path / "typo.json").write_text('{"groups": {"a": ["bicepz"]}}')
    _fails(capsys, ["group", "arm", "--truth", str(tmp_path / "typo.json"), *base], "did you mean 'biceps'", out)
    np.save(tmp_path / "d.npy", np.ones((3, 3)))
    _fails(capsys, ["group", "arm", "--distances", str(tmp_path / "d.npy"), *base], "shape", out)


@needs_shared
@pytest.mark.thirdparty
@pytest.mark.parametrize("rel, flags", [
    ("mujoco_arm26/arm26.xml", ["--fix-lengthrange"]),
    ("myo_finger/myofinger_v0.xml", []),
    ("myoconverter_leg6dof9musc/leg6dof9musc_cvt3.xml", ["--strip-unknown-attributes"]),
])
def test_third_party_models_need_no_configuration(tmp_path, rel, flags):
    out = tmp_path / "r.json"
    assert main(["group", str(SHARED_MODELS / rel), "--out", str(out), *FAST, *flags]) == 0
    result = _check_result(out, 1)
    assert result["config"]["truth_source"] == "derived"


@needs_shared
@pytest.mark.thirdparty
def test_third_party_fix_flags_are_named_when_missing(tmp_path, capsys):
    out = tmp_path / "r.json"
    _fails(capsys, ["group", str(SHARED_MODELS / "mujoco_arm26/arm26.xml"), "--out", str(out), *FAST],
           "--fix-lengthrange", out)
    _fails(capsys, ["group", str(SHARED_MODELS / "myoconverter_leg6dof9musc/leg6dof9musc_cvt3.xml"),
                    "--out", str(out), *FAST], "--strip-unknown-attributes", out)


def test_plot_falls_back_without_opengl(tmp_path, monkeypatch):
    import grouping.discovery.plotting as plotting

    def no_gl(*args, **kwargs):
        raise RuntimeError("no OpenGL here")

    monkeypatch.setattr(plotting, "render_groups", no_gl)
    out = tmp_path / "r.json"
    assert main(["group", "arm", "--out", str(out), *FAST]) == 0
    _check_result(out, 1)


def test_readme_python_api_snippet_runs_as_written(tmp_path, monkeypatch):
    """The README's Python API block needs no file made beforehand (only fewer samples here)."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = readme.split("### Python API", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    assert "out/" not in block
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(block.replace("100_000", "1500"), "README.md", "exec"), namespace)
    grouper = namespace["grouper"]
    assert set(namespace["groups"]) <= set(grouper.groups_) and (tmp_path / "musashi_groups.json").is_file()
    assert namespace["paper"].method == "paper" and namespace["paper"].n_groups == 14


def test_readme_grouped_learning_snippet_runs_as_written(tmp_path, monkeypatch):
    """The README's grouped-learning block needs no file made beforehand (smaller budgets here)."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = readme.split("## Grouped learning", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    assert "out/" not in block
    for big, small in (("100_000", "3000"), ("model.learn(71_680", "model.learn(256"),
                       ("n_steps=128", "n_steps=32"), ("batch_size=256", "batch_size=64")):
        assert big in block, f"the README block changed: {big!r} is gone; update this test"
        block = block.replace(big, small)
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)
    groups, grouped = namespace["groups"], namespace["grouped"]
    assert list(grouped.observation_space.spaces) == list(groups)  # Dict keys in grouping order
    assert namespace["model"].num_timesteps >= 256
    assert set(namespace["agents"].possible_agents) == set(groups)


def test_out_naming_a_folder_fails_before_any_work(tmp_path, capsys, monkeypatch):
    import grouping.discovery.pipeline as pipeline

    def never(*args, **kwargs):
        raise AssertionError("grouped although --out cannot be written")

    monkeypatch.setattr(pipeline, "run_grouping", never)
    folder = tmp_path / "adir"
    folder.mkdir()
    assert main(["group", "arm", "--out", str(folder), *FAST]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"musclegym group: error: --out {folder}: is a folder; give the path of the file to write"
    assert list(folder.iterdir()) == [] and sorted(p.name for p in tmp_path.iterdir()) == ["adir"]
    (tmp_path / "x.png").mkdir()  # the PNG beside the JSON
    assert main(["group", "arm", "--out", str(tmp_path / "x.json"), *FAST]) == 2
    assert f"--out (its PNG) {tmp_path / 'x.png'}: is a folder" in capsys.readouterr().err
    assert main(["babble", "arm", "--out", str(folder), "--samples", "10", "--no-progress"]) == 2
    assert f"--out {folder}: is a folder" in capsys.readouterr().err


def test_data_of_another_body_says_which(tmp_path, capsys):
    from grouping.discovery.babbling import babble
    from grouping.discovery.babbling_data import save_babbling

    save_babbling(tmp_path / "arm.npz", babble("arm", 100, seed=0))
    out = tmp_path / "r.json"
    _fails(capsys, ["group", "musashi", "--data", str(tmp_path / "arm.npz"), "--out", str(out), *FAST],
           f"{tmp_path / 'arm.npz'}: this data was recorded on arm (16 muscles), not musashi (74 muscles)", out)
    assert main(["group", "musashi", "--data", str(tmp_path / "arm.npz"), "--out", str(out), *FAST]) == 2
    assert "did you mean" not in capsys.readouterr().err


def test_group_reports_each_group_and_a_far_off_n(tmp_path, capsys):
    out = tmp_path / "arm.json"
    assert main(["group", "arm", "--groups", "1", "--out", str(out), "--no-plot", *FAST]) == 0
    result = json.loads(out.read_text())
    truth = result["truth"]
    assert truth["n_groups"] == truth["identifiable_n_groups"] == 3 and truth["identifiable_merges"] == []
    trial = result["trials"][0]
    table = trial["group_table"]
    assert [r["group"] for r in table] == ["group0", None, None]  # one group, two true ones missed
    assert len(table[0]["covers"]) >= 2
    assert trial["merged_groups"][0]["group"] == "group0"
    assert "correlate |r|" in trial["merged_groups"][0]["reason"]
    assert trial["n_groups_note"].startswith("--groups chose 1 groups, fewer than the 3")
    assert set(trial["metrics"]) >= {"MP", "MR", "polyMR"}
    assert isinstance(trial["reassign_moves"], int) and trial["reassign_moves"] >= 0
    printed = capsys.readouterr().out
    assert "group0: " in printed and "(none): true group" in printed
    assert "merged: group0 holds" in printed and "note: --groups chose 1" in printed
    # N equal to the truth's: no note
    assert main(["group", "arm", "--out", str(out), "--no-plot", *FAST]) == 0
    assert json.loads(out.read_text())["trials"][0]["n_groups_note"] is None


def test_default_n_is_the_identifiable_one(tmp_path, capsys):
    """A hand-like synthetic body has finger joints under exactly the same tendons: without
    --groups the run asks for the identifiable N, and scores against both truths."""
    from envs_assets.synthetic import realistic_spec, write_synthetic_body

    xml, truth_file = write_synthetic_body(realistic_spec(40, seed=3, kind="hand"), tmp_path)
    truth = json.loads(truth_file.read_text())
    assert truth["identical_pairs"]
    out = tmp_path / "hand.json"
    assert main(["group", str(xml), "--truth", str(truth_file), "--out", str(out), "--no-plot", *FAST]) == 0
    result = json.loads(out.read_text())
    merges = result["truth"]["identifiable_merges"]
    assert merges and all(len(m["joint_groups"]) >= 2 for m in merges)
    n_ident = result["truth"]["identifiable_n_groups"]
    assert n_ident == len(truth["groups"]) - sum(len(m["joint_groups"]) - 1 for m in merges)
    assert result["config"]["n_groups"] == n_ident == result["trials"][0]["n_groups"]
    trial = result["trials"][0]
    assert set(trial["identifiable_metrics"]) >= {"PC", "mA1", "MR", "MP"}
    assert {r["match"] for r in trial["group_table"]} <= set(result["truth"]["identifiable_groups"])


def test_group_records_the_reassignment_moves(tmp_path):
    """The trial says how many muscles the primary reassignment moved: none when it is off."""
    out = tmp_path / "arm.json"
    assert main(["group", "arm", "--reassign-margin", "inf", "--out", str(out), "--no-plot", *FAST]) == 0
    result = json.loads(out.read_text())
    assert result["trials"][0]["reassign_moves"] == 0 and result["config"]["reassign_margin"] == float("inf")
