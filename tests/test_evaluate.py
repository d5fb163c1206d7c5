"""scripts/evaluate.py on a tiny saved model in the layout scripts/train.py writes."""
from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import musclegym  # noqa: F401
from musclegym.model import body_groups_path
from script_loader import load_script

ROOT = Path(__file__).resolve().parents[1]
ENV = "musclegym/ArmPose-v0"
STEPS = 6  # short episodes: offscreen rendering is software rendering on CI machines
KWARGS = {"observe_error": True, "max_episode_steps": STEPS}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A grouped PPO trained 128 steps, saved as scripts/train.py saves it (model.zip, vecnormalize.pkl, summary.json)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from grouping.learn.policies import GroupedActorCriticPolicy
    from grouping.learn.wrappers import GroupLayout

    torch.set_num_threads(1)
    d = tmp_path_factory.mktemp("run") / "ArmPose-v0__ppo_grouped__0"
    d.mkdir()
    make = lambda: gym.make(ENV, **KWARGS)  # noqa: E731
    vec = VecNormalize(DummyVecEnv([make]), norm_obs=True, norm_reward=False)
    kwargs = GroupLayout.from_env(make(), body_groups_path("arm")).policy_kwargs()
    model = PPO(GroupedActorCriticPolicy, vec, n_steps=64, batch_size=32, n_epochs=1, policy_kwargs=kwargs, seed=0,
                device="cpu")
    model.learn(128)
    model.save(d / "model.zip")
    vec.save(str(d / "vecnormalize.pkl"))
    # the fields of scripts/train.py's summary.json that evaluate.py reads
    (d / "summary.json").write_text(json.dumps({"variant": "grouped-joint", "args": {  # SB3's PPO, grouped policy
        "env": ENV, "algo": "ppo", "obs": "grouped", "advantage": "joint", "observe_error": True, "episode_steps": STEPS, "frame_skip": None,
        "eval_seed": 100, "eval_episodes": 2}}))
    return d, model, vec


def _script():
    return load_script("evaluate.py")


def _evaluate(*argv):
    """The script's main, in this process (as `python scripts/evaluate.py ARGV` would run it)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    return _script().main([*map(str, argv), "--no-progress"])


def _fails(*argv) -> str:
    with pytest.raises(SystemExit) as err:
        _evaluate(*argv)
    return str(err.value)


def test_metrics_and_gif(run_dir, tmp_path):
    from PIL import Image

    d, model, vec = run_dir
    _evaluate(d, "--video-episode", "1", "--width", "64", "--height", "48", "--out", tmp_path)
    result = json.loads((tmp_path / "eval.json").read_text())
    assert result["seeds"] == [100, 101]  # the run's own evaluation episodes
    assert result["env_kwargs"] == KWARGS and result["normalized"] and result["error_name"] == "length_error"
    # the returns are those of the saved policy on the saved statistics, recomputed here independently
    vec.training = False
    for ep in result["episodes"]:
        env = gym.make(ENV, **KWARGS)
        obs, _ = env.reset(seed=ep["seed"])
        total, done, errors = 0.0, False, []
        while not done:
            action, _ = model.predict(vec.normalize_obs(obs), deterministic=True)
            obs, r, term, trunc, info = env.step(action)
            total += r
            errors.append(info["length_error"])
            done = term or trunc
        assert ep["return"] == pytest.approx(total, rel=1e-9)
        assert ep["final_error"] == pytest.approx(errors[-1]) and ep["mean_error"] == pytest.approx(np.mean(errors))
        assert ep["length"] == len(errors) == STEPS
    assert result["return_mean"] == pytest.approx(np.mean([e["return"] for e in result["episodes"]]))
    gif = tmp_path / "episode1.gif"
    assert result["video"] == str(gif)
    with Image.open(gif) as im:
        assert im.size == (64, 48)
        assert im.n_frames == result["episodes"][1]["length"] + 1  # the reset frame, then one per step
        im.seek(im.n_frames - 1)
        assert np.asarray(im.convert("RGB")).std() > 0  # a rendered scene, not a blank frame


@pytest.mark.skipif(importlib.util.find_spec("imageio_ffmpeg") is None, reason="imageio-ffmpeg not installed")
def test_mp4(run_dir, tmp_path):
    d, *_ = run_dir
    result = _evaluate(d, "--episodes", "1", "--video", "mp4", "--width", "64", "--height", "48", "--out", tmp_path,
                       "--frame-every", 2)
    assert result["video_frames"] == 1 + STEPS // 2
    data = (tmp_path / "episode0.mp4").read_bytes()
    assert data[4:8] == b"ftyp"  # an MP4 container


def test_errors_name_the_problem(run_dir, tmp_path):
    assert "pass --env" in _fails(tmp_path, "--episodes", "1")
    assert "model.zip: no such file" in _fails(tmp_path, "--env", ENV, "--algo", "ppo", "--video", "none")
    d, *_ = run_dir
    assert "observes shape (48,)" in _fails(d, "--env", "musclegym/ArmReach-v0", "--video", "none")
    assert "--video-episode 3" in _fails(d, "--episodes", "2", "--video-episode", "3")
    assert "acts on the muscles" in _fails(d, "--episodes", "1", "--video", "none", "--ceiling")  # not a command run


def test_command_line(run_dir, tmp_path):
    """As a user runs it: a subprocess, headless."""
    d, *_ = run_dir
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "evaluate.py"), str(d), "--episodes", "1",
                           "--width", "32", "--height", "32", "--max-episode-steps", "3", "--out", str(tmp_path),
                           "--no-progress"],
                          capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "return" in proc.stderr and (tmp_path / "episode0.gif").is_file()
    assert json.loads((tmp_path / "eval.json").read_text())["episodes"][0]["length"] == 3


def test_matches_train_py_evaluation(tmp_path):
    """A run written by scripts/train.py itself: evaluate.py reproduces its eval_return_mean."""
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "OMP_NUM_THREADS": "1"}
    train = [sys.executable, str(ROOT / "scripts" / "train.py"), "--env", ENV, "--steps", "64", "--n-envs", "1",
             "--n-steps", "32", "--batch-size", "32", "--n-epochs", "1", "--episode-steps", str(STEPS),
             "--eval-episodes", "2", "--out", str(tmp_path), "--run-name", "run", "--no-progress"]
    proc = subprocess.run(train, capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run = tmp_path / "run"
    summary = json.loads((run / "summary.json").read_text())
    result = _evaluate(run, "--video", "none")
    assert len(result["episodes"]) == 2
    assert result["return_mean"] == summary["eval_return_mean"]  # one evaluator: exactly the same episodes


def test_length_error_bars_draw_the_pose_target():
    """Pose's video draws each muscle's error: up/red when long, down/blue when short, flat on target."""
    draw = _script().draw_length_errors
    frame = np.zeros((60, 40, 3), dtype=np.uint8)
    out = draw(frame, np.array([0.5, 0.0, -0.25, 2.0]))  # 4 muscles, 10 columns each
    assert out.shape == frame.shape and frame.max() == 0  # a copy
    strip, mid = 60 // 6, 60 - 60 // 12
    red, blue = np.all(out == (214, 39, 40), axis=2), np.all(out == (31, 119, 180), axis=2)
    half = strip // 2 - 1
    assert red[:, 0:9].sum(axis=0).tolist() == [half] * 9 and not blue[:, 0:10].any()  # full scale, above the line
    assert not red[:, 10:20].any() and not blue[:, 10:20].any()  # on target
    assert blue[:, 20:29].sum(axis=0).tolist() == [round(0.5 * half)] * 9 and blue[mid + 1:, 20:29].any()
    assert red[:, 30:39].sum(axis=0).tolist() == [half] * 9  # clipped at full scale
    assert not red[: 60 - strip].any() and not blue[: 60 - strip].any()  # the scene above the strip is untouched


def test_pose_video_frames_carry_the_error_bars():
    env = gym.make(ENV, render_mode="rgb_array", width=48, height=36, **KWARGS)
    env.reset(seed=0)
    errors = env.unwrapped.muscle_length_error()
    length = env.unwrapped.data.actuator_length[env.unwrapped._sel]
    np.testing.assert_allclose(errors * env.unwrapped._length_range, length - env.unwrapped.target_length)
    frame = _script().frame_renderer(env)()
    assert frame.shape == (36, 48, 3) and not np.array_equal(frame, env.render())
    env.close()
