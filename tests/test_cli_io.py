"""The musclegym command (bodies, render), model loading errors and grouping.discovery.schemas."""
from __future__ import annotations

import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from grouping.cli import main
from grouping.discovery.schemas import GroupingFileError, best_trial_index, load_groups, load_truth_json
from musclegym.io import atomic_write_json
from musclegym.model import ModelLoadError, NoMusclesError, load_model, resolve_model_path


def test_bodies_json(capsys):
    assert main(["bodies", "--json"]) == 0
    rows = {r["body"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["musashi"]["muscles"] == 74 and rows["musashi"]["polyarticular"] == 4
    assert rows["kengoro"]["muscles"] == 116 and rows["kengoro"]["polyarticular"] == 26
    assert rows["musashi"]["groups"] == rows["kengoro"]["groups"] == 14


def test_render_writes_png(tmp_path):
    pytest.importorskip("OpenGL")
    out = tmp_path / "arm.png"
    try:
        status = main(["render", "arm", "--out", str(out), "--width", "96", "--height", "96"])
    except Exception as err:  # no EGL on this machine
        pytest.skip(f"headless rendering unavailable: {err}")
    assert status == 0
    import matplotlib.image as mpimg

    image = mpimg.imread(out)
    assert image.shape[:2] == (96, 96) and image[..., :3].std() > 0.01


def test_render_bad_input(tmp_path, capsys):
    assert main(["render", "arm", "--keyframe", "nope", "--out", str(tmp_path / "x.png")]) == 2
    assert "no keyframe 'nope'" in capsys.readouterr().err
    assert main(["render", "nosuchbody", "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert "arm, kengoro, musashi" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.png").exists()


def test_model_errors(tmp_path):
    with pytest.raises(ModelLoadError, match="bundled bodies are arm"):
        resolve_model_path("nope")
    with pytest.raises(ModelLoadError, match="is a folder"):
        resolve_model_path(tmp_path)
    motor = tmp_path / "motor.xml"
    motor.write_text('<mujoco><worldbody><body><joint name="j"/><geom size="0.1"/></body>'
                     '</worldbody><actuator><motor joint="j"/></actuator></mujoco>')
    with pytest.raises(NoMusclesError, match="motor.xml.*no muscle or tendon actuators"):
        load_model(motor)
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody>")
    with pytest.raises(ModelLoadError, match="broken.xml"):
        load_model(broken)


def test_free_base_adds_a_free_joint():
    fixed, free = load_model("musashi"), load_model("musashi", free_base=True)
    assert free.nq == fixed.nq + 7 and free.nv == fixed.nv + 6


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    out = tmp_path / "r.json"
    with pytest.raises(TypeError):
        atomic_write_json(out, {"bad": object()})
    assert list(tmp_path.iterdir()) == []
    atomic_write_json(out, {"x": np.float32(1.5), "a": np.arange(2)})
    assert json.loads(out.read_text()) == {"x": 1.5, "a": [0, 1]}


def test_load_groups_sources_and_errors(tmp_path):
    names = ["a", "b", "c", "d"]
    result = tmp_path / "result.json"
    atomic_write_json(result, {"muscles": names, "trials": [
        {"seed": 0, "groups": [["a", "b"], ["c", "d"]], "metrics": {"A0": 0.5}},
        {"seed": 1, "groups": [["a"], ["b", "c", "d"]], "metrics": {"A0": 1.0}}]})
    assert best_trial_index(json.loads(result.read_text())) == 1
    assert load_groups(result, muscle_names=names) == {"group0": ["a"], "group1": ["b", "c", "d"]}
    assert load_groups(result, trial=0) == {"group0": ["a", "b"], "group1": ["c", "d"]}
    with pytest.raises(GroupingFileError, match="trial 5 requested"):
        load_groups(result, trial=5)
    truth = tmp_path / "groups.json"
    truth.write_text(json.dumps({"groups": {"x": ["a", "b", "c"], "y": ["c", "d"]}}))
    assert load_groups(truth, muscle_names=names)["y"] == ["c", "d"]  # overlap allowed in a truth
    with pytest.raises(GroupingFileError, match="'c' is in more than one group"):
        load_groups({"x": ["a", "b", "c"], "y": ["c", "d"]}, muscle_names=names)
    with pytest.raises(GroupingFileError, match="in no group: d"):
        load_groups({"x": ["a", "b", "c"]}, muscle_names=names)
    with pytest.raises(GroupingFileError, match="names muscle 'z'"):
        load_groups({"x": ["a", "b", "c", "d", "z"]}, muscle_names=names)
    foreign = tmp_path / "foreign.json"
    foreign.write_text('{"hello": 1}')
    with pytest.raises(GroupingFileError, match="neither a musclegym grouping result"):
        load_groups(foreign)
    bad = tmp_path / "bad.json"
    bad.write_text('{"groups": ')
    with pytest.raises(GroupingFileError, match="not valid JSON"):
        load_truth_json(bad)
