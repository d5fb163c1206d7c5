"""The musclegym command (bodies, envs, render), model loading errors and grouping.discovery.schemas."""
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


def test_envs_lists_every_id(capsys):
    import musclegym

    assert main(["envs", "--json"]) == 0
    rows = {r["id"]: r for r in json.loads(capsys.readouterr().out)}
    assert set(rows) == set(musclegym.registered_ids())
    assert rows["musclegym/MusashiPose-v0"] == {"id": "musclegym/MusashiPose-v0", "max_episode_steps": 200, "body": "musashi"}
    assert rows["musclegym/Pose-v0"]["body"] == "body="  # generic: takes body=
    assert main(["envs"]) == 0
    table = capsys.readouterr().out.splitlines()
    assert table[0].split() == ["id", "steps", "body"] and len(table) == 1 + len(rows)


def _egl_missing() -> str | None:
    """Why headless (EGL) rendering cannot work here, or None when it can.

    The only documented reason to skip the render test: MUJOCO_GL=egl (set by conftest.py
    before MuJoCo loads, unless the environment names another backend) on a machine without
    an EGL driver. Any other failure, or any failure of another backend, fails the test.
    """
    if os.environ.get("MUJOCO_GL") != "egl":
        return None
    try:
        from mujoco.egl import GLContext

        context = GLContext(8, 8)
    except (ImportError, RuntimeError, OSError, AttributeError) as err:  # no libEGL / no EGL display
        return f"no EGL: {type(err).__name__}: {err}"
    context.free()
    return None


def test_render_writes_png(tmp_path):
    reason = _egl_missing()
    if reason:
        pytest.skip(reason)
    out = tmp_path / "arm.png"
    status = main(["render", "arm", "--out", str(out), "--width", "96", "--height", "96"])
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
    with pytest.raises(ModelLoadError, match="broken.xml:1: .*MISMATCHED_ELEMENT"):
        load_model(broken)
    bad = tmp_path / "bad.xml"
    bad.write_text('<mujoco>\n<worldbody>\n<body>\n<geom size="a b"/>\n</body>\n</worldbody>\n</mujoco>\n')
    with pytest.raises(ModelLoadError) as err:
        load_model(bad)
    message = str(err.value)
    assert message.startswith(f"{bad}:4: ")  # the file and the line
    assert "bad format in attribute 'size'" in message  # the parser's message
    assert '<geom size="a b"/>' in message and "\n" not in message  # the line itself, one line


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
    with pytest.raises(GroupingFileError, match="'c' is in more than one group: x, y"):
        load_groups({"x": ["a", "b", "c"], "y": ["c", "d"]})  # a partition, even without names
    muscles = ["biceps_long", "biceps_short", "triceps"]
    with pytest.raises(GroupingFileError, match="'bicep_long'.*did you mean 'biceps_long'"):
        load_groups({"x": ["bicep_long", "biceps_short"], "y": ["triceps"]}, muscle_names=muscles)
    foreign = tmp_path / "foreign.json"
    foreign.write_text('{"hello": 1}')
    with pytest.raises(GroupingFileError, match="neither a musclegym grouping result"):
        load_groups(foreign)
    bad = tmp_path / "bad.json"
    bad.write_text('{"groups": ')
    with pytest.raises(GroupingFileError, match="not valid JSON"):
        load_truth_json(bad)
