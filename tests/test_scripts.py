"""Smoke tests: every script runs as a user runs it (a subprocess from the repository root or a
scratch folder), with a tiny budget — one harness (:func:`_run`) for all of them.

User-facing scripts sit in ``scripts/``, benchmarks in ``scripts/bench/``, development tools in
``scripts/dev/``; each runs as ``python scripts/<folder>/<name>.py``.
"""
from __future__ import annotations

import importlib.util
import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import SAC
from script_loader import load_script

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / "scripts"
HAVE_RAY = importlib.util.find_spec("ray") is not None and importlib.util.find_spec("ray.rllib") is not None


def _run(script: str, *args: str, cwd: Path = ROOT, fail: bool = False, timeout: float = 300) -> str:
    """Run ``scripts/<script>`` (e.g. ``"train.py"``, ``"bench/bench_train.py"``) headless on one
    thread; its stdout, or with ``fail=True`` (it must exit non-zero) its stderr."""
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg",
           "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run([sys.executable, str(SCRIPTS / script), *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)
    if fail:
        assert proc.returncode != 0, f"{script} should have failed:\n{proc.stdout[-2000:]}"
        return proc.stderr
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc.stdout


def test_scripts_sit_in_their_folders():
    """User-facing scripts in scripts/, benchmarks in scripts/bench/, development tools in scripts/dev/."""
    assert sorted(p.name for p in SCRIPTS.glob("*.py")) == sorted(
        ["train.py", "compare.py", "evaluate.py", "reproduce_paper.py", "train_rllib.py", "ae_loss.py"])
    bench = sorted(p.name for p in (SCRIPTS / "bench").glob("*.py"))
    assert bench and all(n.startswith("bench_") for n in bench)
    assert not list(SCRIPTS.glob("bench_*.py")) and not (SCRIPTS / "ppo_smoke.py").exists()
    assert {"dev_affinity.py", "body_stats_table.py"} <= {p.name for p in (SCRIPTS / "dev").glob("*.py")}


@pytest.mark.parametrize("algo,obs,advantage", [("ppo", "grouped", "per_group"), ("ppo", "grouped", "shared"),
                                            ("sac", "grouped", "per_group"), ("ppo", "full", "per_group")])
def test_train(tmp_path, algo, obs, advantage):
    _run("train.py", "--env", "musclegym/ArmPose-v0", "--algo", algo, "--obs", obs, "--advantage", advantage,
         "--steps", "256", "--n-envs", "2", "--n-steps", "64", "--batch-size", "64", "--learning-starts", "64",
         "--eval-episodes", "2", "--eval-every", "128", "--out", "runs", "--no-progress", cwd=tmp_path)
    variant = obs if obs == "full" or algo == "sac" else f"{obs}-{advantage}"
    run = tmp_path / "runs" / f"ArmPose-v0__{algo}_{variant}__0"  # per_group and shared runs do not collide
    summary = json.loads((run / "summary.json").read_text())
    assert summary["parameters"] > 0 and summary["eval_return_mean"] is not None
    for name in ("model.zip", "0.monitor.csv", "1.monitor.csv", "progress.csv", "eval.csv",
                 "vecnormalize.pkl"):
        assert (run / name).is_file(), name
    rows = (run / "eval.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows] == ["step", "0", "128", "256"]
    assert rows[0] == "step,return_mean,return_std,success,reached"
    assert any(p.name.startswith("events.out.tfevents") for p in run.iterdir())
    if algo == "ppo" and obs == "grouped":
        assert summary["advantage_used"] == advantage
    if obs == "grouped":
        grouping = json.loads((run / "grouping.json").read_text())
        assert sorted(m for g in grouping["groups"].values() for m in g) == sorted(grouping["muscles"])
    else:
        assert not (run / "grouping.json").exists()


def test_train_sac_gradient_steps(tmp_path):
    """--gradient-steps -1 gives SAC one update per transition; the default, SB3's 1, one per step of the n_envs."""
    updates = {}
    for steps in ("1", "-1"):
        _run("train.py", "--env", "musclegym/ArmPose-v0", "--algo", "sac", "--obs", "full", "--steps", "256",
             "--n-envs", "2", "--batch-size", "32", "--learning-starts", "64", "--gradient-steps", steps,
             "--eval-episodes", "0", "--out", f"runs{steps}", "--no-progress", cwd=tmp_path)
        model = SAC.load(tmp_path / f"runs{steps}" / "ArmPose-v0__sac_full__0" / "model.zip", device="cpu")
        assert model.gradient_steps == int(steps)
        updates[steps] = model._n_updates
    # 256 steps of 2 envs, learning from step 64: ~96 vec steps after it, one or two updates each
    assert 80 <= updates["1"] <= 100 and 2 * updates["1"] - 4 <= updates["-1"] <= 2 * updates["1"] + 4, updates


def test_train_trial_of_a_result_with_unmoved_muscles(tmp_path):
    """train.py --trial K end to end: the trial's unmoved muscles form their own group (they once
    made GroupLayout fail with "muscle(s) in no group")."""
    import gymnasium as gym

    import musclegym  # noqa: F401

    names = list(gym.make("musclegym/ArmPose-v0").unwrapped.muscle_names)
    unmoved, rest = names[:2], names[2:]
    (tmp_path / "result.json").write_text(json.dumps({"body": "arm", "muscles": names, "trials": [
        {"seed": 0, "groups": [names[:8], names[8:]], "metrics": {"A0": 1.0}},
        {"seed": 1, "groups": [rest[0::2], rest[1::2]], "unmoved": unmoved, "metrics": {"A0": 0.5}}]}))
    _run("train.py", "--env", "musclegym/ArmPose-v0", "--grouping", "result.json", "--trial", "1", "--steps", "64",
         "--n-envs", "1", "--n-steps", "64", "--batch-size", "64", "--n-epochs", "1", "--eval-episodes", "1",
         "--out", "runs", "--run-name", "trial1", "--no-progress", cwd=tmp_path)
    groups = json.loads((tmp_path / "runs" / "trial1" / "grouping.json").read_text())["groups"]
    assert groups["unmoved"] == unmoved and sorted(m for g in groups.values() for m in g) == sorted(names)


def test_train_linear_learning_rate_reaches_zero(tmp_path):
    """--lr-schedule linear: the Adam learning rate falls from --learning-rate to 0 over --steps."""
    _run("train.py", "--env", "musclegym/ArmReach-v1", "--lr-schedule", "linear", "--learning-rate", "0.002",
         "--steps", "512", "--n-envs", "2", "--n-steps", "64", "--batch-size", "64", "--n-epochs", "1",
         "--eval-episodes", "1", "--out", "runs", "--no-progress", cwd=tmp_path)
    run = tmp_path / "runs" / "ArmReach-v1__ppo_grouped-per_group-lrlinear__0"
    rows = list(csv.DictReader((run / "progress.csv").open()))
    rates = [float(r["train/learning_rate"]) for r in rows if r.get("train/learning_rate")]
    # four updates of 128 steps; SB3 sets the rate from the progress left after each rollout
    # (3/4, 1/2, 1/4, 0) and logs an update's rate with the next rollout, so the last goes unlogged
    assert rates == pytest.approx([0.0015, 0.001, 0.0005])


def test_train_linear_learning_rate_of_a_continued_run_decays_over_its_own_steps(tmp_path):
    """--init-from with --lr-schedule linear: the rate starts at --learning-rate and falls to 0 over
    the continued run's own --steps, not over the source's steps plus them (SB3 counts progress
    from step 0, so without the rescaling it would start at 256 / 384 of the rate)."""
    train = load_script("train.py")
    common = ["--env", "musclegym/ArmReach-v1", "--obs", "grouped", "--advantage", "shared", "--action-space",
              "commands", "--n-envs", "2", "--n-steps", "64", "--batch-size", "64", "--n-epochs", "1",
              "--eval-episodes", "1", "--no-progress"]
    first = train.main([*common, "--steps", "256", "--out", str(tmp_path / "a")])
    second = train.main([*common, "--steps", "512", "--lr-schedule", "linear", "--learning-rate", "0.002",
                         "--init-from", str(tmp_path / "a" / first["run_name"]), "--out", str(tmp_path / "b")])
    rows = list(csv.DictReader((tmp_path / "b" / second["run_name"] / "progress.csv").open()))
    rates = [float(r["train/learning_rate"]) for r in rows if r.get("train/learning_rate")]
    assert rates == pytest.approx([0.0015, 0.001, 0.0005])  # as a fresh run of 512 steps (the test above)
    assert train.learning_rate(train.parse_args(["--steps", "512", "--lr-schedule", "linear"]), 256)(1.0) == 0.001


def test_train_activation_init_auto_records_its_choice(tmp_path):
    """--activation-init auto: the start is the best constant activation, recorded with the scores;
    the policy's deterministic action at initialisation is that activation."""
    import torch
    from stable_baselines3 import PPO

    _run("train.py", "--env", "musclegym/ArmPose-v0", "--obs", "full", "--activation-init", "auto",
         "--steps", "128", "--n-envs", "2", "--n-steps", "64", "--batch-size", "64", "--n-epochs", "1",
         "--eval-episodes", "1", "--out", "runs", "--no-progress", cwd=tmp_path)
    run = tmp_path / "runs" / "ArmPose-v0__ppo_full-startauto__0"
    summary = json.loads((run / "summary.json").read_text())
    scores = {float(a): r for a, r in summary["activation_start_scores"].items()}
    assert summary["activation_start"] == max(scores, key=scores.get) and len(scores) == 4
    dist = PPO.load(run / "model.zip", device="cpu").policy.action_dist  # rebuilt from the saved kwargs
    dist.proba_distribution(torch.zeros(1, dist.n_params))  # a network output of 0: the start
    assert np.allclose(dist.mode().numpy(), summary["activation_start"], atol=1e-5)
    err = _run("train.py", "--env", "musclegym/ArmReach-v1", "--action-space", "commands", "--advantage", "shared",
               "--activation-init", "0.01", "--out", "runs2", cwd=tmp_path, fail=True, timeout=120)
    assert "--activation-init needs PPO over muscle activations" in err and not (tmp_path / "runs2").exists()
    err = _run("train.py", "--env", "musclegym/ArmPose-v0", "--activation-init", "0.7", "--out", "runs2", cwd=tmp_path,
               fail=True, timeout=120)
    assert "--activation-init must be in (0, 0.5) or auto, got 0.7" in err and not (tmp_path / "runs2").exists()


def test_train_env_kwarg_shapes_training_and_never_the_evaluation(tmp_path):
    """--train-env-kwarg: the training envs get the keyword (their monitored returns include the
    shaping term), every evaluation runs the task without it; a keyword that changes what the
    policy sees is refused before any file is written."""
    import musclegym  # noqa: F401  (registers the env ids)
    from grouping.learn.evaluation import evaluate, model_policy
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    _run("train.py", "--env", "musclegym/ArmReach-v1", "--obs", "full", "--train-env-kwarg", "precision_weight=5",
         "--steps", "128", "--n-envs", "2", "--n-steps", "64", "--batch-size", "64", "--n-epochs", "1",
         "--eval-episodes", "2", "--out", "runs", "--no-progress", cwd=tmp_path)
    run = tmp_path / "runs" / "ArmReach-v1__ppo_full-shaped__0"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["train_env_kwargs"] == {"precision_weight": 5} and summary["env_kwargs"] == {}
    task = gym.make("musclegym/ArmReach-v1")
    norm = VecNormalize.load(str(run / "vecnormalize.pkl"), DummyVecEnv([lambda: gym.make("musclegym/ArmReach-v1")]))
    norm.training = False
    again = evaluate(task, model_policy(PPO.load(run / "model.zip", device="cpu"), norm), [100, 101])
    assert again["return_mean"] == pytest.approx(summary["eval_return_mean"], rel=1e-9)  # the unshaped task
    shaped = gym.make("musclegym/ArmReach-v1", precision_weight=5.0)
    assert evaluate(shaped, model_policy(PPO.load(run / "model.zip", device="cpu"), norm), [100, 101])[
        "return_mean"] > again["return_mean"] + 0.01  # so the check above could tell them apart
    with pytest.raises(SystemExit, match="changes the observation or action space"):  # in-process: no second start-up
        load_script("train.py").main(["--env", "musclegym/ArmReach-v1", "--train-env-kwarg", "observe_error=false",
                                      "--out", str(tmp_path / "runs2")])
    assert not (tmp_path / "runs2").exists()


def test_train_rejects_an_unknown_choice(tmp_path):
    assert "dqn" in _run("train.py", "--algo", "dqn", cwd=tmp_path, fail=True, timeout=120)
    assert "--command-variance must be in (0, 1], got 1.5" in _run(
        "train.py", "--action-space", "commands", "--command-variance", "1.5", cwd=tmp_path, fail=True, timeout=120)
    assert "--command-full-gain-variance must be in (0, 1], got 0.0" in _run(
        "train.py", "--action-space", "commands", "--command-full-gain-variance", "0", cwd=tmp_path, fail=True,
        timeout=120)


def test_train_commands_then_evaluate(tmp_path):
    """Group commands on Reach-v1, a random control grouping; evaluate.py rebuilds the same wrapper."""
    _run("train.py", "--env", "musclegym/ArmReach-v1", "--obs", "grouped", "--advantage", "shared",
         "--action-space", "commands", "--grouping-control", "random", "--residual", "0.5", "--residual-ramp", "64", "128",
         "--steps", "256", "--n-envs", "2", "--n-steps", "64", "--batch-size", "64", "--eval-episodes", "3",
         "--out", "runs", "--no-progress", cwd=tmp_path)
    run = tmp_path / "runs" / "ArmReach-v1__ppo_grouped-shared-commands-pca-res0.5-random0__0"
    summary = json.loads((run / "summary.json").read_text())
    grouping = json.loads((run / "grouping.json").read_text())
    assert summary["n_muscles"] == 16 and summary["n_actions"] == grouping["n_commands"] > 16  # residual on
    assert summary["commands"]["groups"] == grouping["groups"] and grouping["control"] == "random"
    assert summary["eval_success"] is not None
    _run("evaluate.py", str(run), "--video", "none", "--no-progress", "--ceiling", cwd=tmp_path)
    result = json.loads((run / "eval" / "eval.json").read_text())
    # --ceiling: the oracle, and the oracle through this run's commands, on the same episodes
    ceiling = result["ceiling"]
    assert ceiling["oracle"]["success_mean"] == 1.0  # ArmReach-v1's oracle reaches every target
    # with a per-muscle residual of 0.5 the run's commands can express any activation: the ceiling is the oracle
    assert ceiling["oracle_commands"]["return_mean"] == pytest.approx(ceiling["oracle"]["return_mean"], abs=1e-3)
    # one evaluator (grouping.learn.evaluation) for train.py's checkpoints and evaluate.py: the same numbers
    assert result["return_mean"] == summary["eval_return_mean"]
    assert result["success_mean"] == summary["eval_success"]
    # the return is the sum of the env's reward terms, episode by episode
    assert sum(result["reward_terms_mean"].values()) == pytest.approx(result["return_mean"], rel=1e-9, abs=1e-9)
    assert set(result["reward_terms_mean"]) >= {"reward_distance", "reward_ctrl", "reward_success"}
    # reach_breakdown.py: the gap to the oracle is the sum of its parts (cells rounded to 0.01)
    table = _run("dev/reach_breakdown.py", str(run), "--out", "breakdown.md", cwd=tmp_path)
    oracle_row, run_row = [r for r in table.splitlines() if r.startswith("| oracle") or r.startswith(f"| {run.name}")]
    assert (tmp_path / "breakdown.md").read_text().startswith(table.strip())
    cells = [c.strip() for c in run_row.strip("|").split("|")]
    gap, parts = float(cells[7]), [float(c) for c in cells[8:13]]
    assert gap == pytest.approx(sum(parts), abs=0.03)
    assert float(cells[1]) == pytest.approx(result["return_mean"], abs=0.006)
    # then the episodes it ended without success, each hand's final / closest distance in cm
    failed_line = next(line for line in table.splitlines() if line.startswith(f"- {run.name}: "))
    failed = [e for e in result["episodes"] if not e["success"]]
    expected = ", ".join(f"{e['seed']} ({100 * e['final_hand_distances'][0]:.1f} / "
                         f"{100 * e['closest_hand_distances'][0]:.1f})" for e in failed) or "none failed"
    assert failed_line == f"- {run.name}: {expected}"


def test_train_command_variance_and_the_command_space_cap(tmp_path):
    """--command-variance reaches GroupCommandAction (stored for evaluate.py, named in the run);
    command_space_cap.py prints what the oracle scores through such a command space."""
    _run("train.py", "--env", "musclegym/ArmReach-v1", "--obs", "grouped", "--advantage", "shared",
         "--action-space", "commands", "--command-variance", "1.0", "--command-full-gain-variance", "0.5",
         "--steps", "128", "--n-envs", "2", "--n-steps", "64", "--batch-size", "64", "--eval-episodes", "1", "--out", "runs",
         "--no-progress", cwd=tmp_path)
    run = tmp_path / "runs" / "ArmReach-v1__ppo_grouped-shared-commands-pca-var1-gain0.5__0"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["commands"]["variance"] == 1.0 and summary["commands"]["full_gain_variance"] == 0.5
    assert summary["n_actions"] > summary["n_muscles"] == 16  # every component of every group, and co-contraction
    table = _run("dev/command_space_cap.py", "--envs", "musclegym/ArmReach-v1", "--variances", "1.0", "0.5",
                 "--episodes", "2", "--whole-body", "--out", "cap.md", cwd=tmp_path)
    assert (tmp_path / "cap.md").read_text().startswith(table.strip())
    shares = {row.split("|")[2].strip(): float(row.split("|")[5].strip().rstrip("%")) for row in table.splitlines()
              if row.startswith("| musclegym/")}
    assert shares["zero"] == 0.0 and shares["oracle"] == 100.0
    assert shares["oracle-commands, variance 1"] == pytest.approx(100.0, abs=0.5)
    assert shares["oracle-commands, variance 0.5"] < shares["oracle-commands, variance 1"]
    # --whole-body: one group of every muscle with as many commands as the grouped setting beside it
    counts = {row.split("|")[2].strip(): int(row.split("|")[3]) for row in table.splitlines()
              if row.startswith("| musclegym/")}
    # (at most one direction per muscle: 16 + co-contraction where the groups have more)
    for v in ("1", "0.5"):
        assert counts[f"oracle-commands, variance {v}; whole-body synergies, as many commands"] == \
            min(counts[f"oracle-commands, variance {v}"], 16 + 1)
    assert counts["oracle-commands, variance 1"] > 17
    # train.py's whole-body control: the same synergies as a run's command space
    _run("train.py", "--env", "musclegym/ArmReach-v1", "--obs", "full", "--action-space", "commands",
         "--grouping-control", "whole", "--command-variance", "1.0", "--command-max-per-group", "3",
         "--steps", "128", "--n-envs", "2", "--n-steps", "64", "--batch-size", "64", "--eval-episodes", "1",
         "--out", "runs", "--no-progress", cwd=tmp_path)
    run = tmp_path / "runs" / "ArmReach-v1__ppo_full-commands-pca-var1-max3-whole__0"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["n_actions"] == 4 and summary["commands"]["max_per_group"] == 3  # 3 directions, co-contraction
    assert list(summary["commands"]["groups"]) == ["whole_body"]
    assert sorted(summary["commands"]["groups"]["whole_body"]) == sorted(json.loads(
        (run / "grouping.json").read_text())["muscles"])
    assert "--command-max-per-group needs --action-space commands" in _run(
        "train.py", "--command-max-per-group", "3", cwd=tmp_path, fail=True, timeout=120)
    # --site-variances: on ArmReach-v1 every group moves the hand, so 1.0 for them is variance 1 everywhere
    table = _run("dev/command_space_cap.py", "--envs", "musclegym/ArmReach-v1", "--variances", "0.5",
                 "--site-variances", "1.0", "--episodes", "2", cwd=tmp_path)
    site = {row.split("|")[2].strip(): row.split("|") for row in table.splitlines() if row.startswith("| musclegym/")}
    cells = site["oracle-commands, variance 0.5, groups moving the hands 1"]
    assert int(cells[3]) == int(site["oracle"][3]) + 3 > 16  # every component of every group (+3 co-contractions)
    assert float(cells[5].strip().rstrip("%")) == pytest.approx(100.0, abs=0.5)


def test_train_site_command_variance(tmp_path):
    """--site-command-variance: the groups that move the hand sites get the finer share, the others
    --command-variance; the per-group shares are stored for evaluate.py and named in the run."""
    train = load_script("train.py")
    train.main(["--env", "musclegym/ArmReach-v1", "--hand-sites", "brachialis_origin", "--obs", "grouped",
                "--advantage", "shared", "--action-space", "commands", "--command-variance", "0.01",
                "--site-command-variance", "1.0", "--steps", "64", "--n-envs", "1", "--n-steps", "64",
                "--batch-size", "64", "--eval-episodes", "1", "--out", str(tmp_path / "runs"), "--no-progress"])
    run = tmp_path / "runs" / "ArmReach-v1__ppo_grouped-shared-commands-pca-var0.01-site1__0"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["commands"]["variance"] == {"shoulder": 1.0, "elbow": 0.01, "wrist": 0.01}
    grouping = json.loads((run / "grouping.json").read_text())
    assert grouping["n_commands"] == 9 + 1 + 1 + 3  # every shoulder component, one each elsewhere, 3 co-contractions
    with pytest.raises(SystemExit, match="--site-command-variance needs --action-space commands"):
        train.main(["--env", "musclegym/ArmReach-v1", "--site-command-variance", "0.99", "--out", str(tmp_path / "r2")])
    with pytest.raises(SystemExit, match="has no hand sites"):
        train.main(["--env", "musclegym/ArmPose-v0", "--obs", "grouped", "--advantage", "shared", "--action-space",
                    "commands", "--site-command-variance", "0.99", "--out", str(tmp_path / "r3")])
    assert not (tmp_path / "r2").exists() and not (tmp_path / "r3").exists()


def test_train_init_from_continues_a_run_in_a_finer_command_space(tmp_path):
    """--init-from: a finished group-command run goes on in a finer command space from its step
    count; its first evaluation is the source policy's (the kept commands act the same, the new
    ones at their neutral value), and a run it cannot continue is refused before anything is written."""
    train = load_script("train.py")
    common = ["--env", "musclegym/ArmReach-v1", "--obs", "grouped", "--advantage", "shared", "--action-space",
              "commands", "--n-envs", "1", "--n-steps", "64", "--batch-size", "64", "--eval-episodes", "2",
              "--no-progress"]
    first = train.main([*common, "--command-variance", "0.5", "--steps", "128", "--out", str(tmp_path / "a")])
    source = tmp_path / "a" / first["run_name"]
    second = train.main([*common, "--command-variance", "1.0", "--steps", "64", "--init-from", str(source),
                         "--out", str(tmp_path / "b")])
    assert second["run_name"] == "ArmReach-v1__ppo_grouped-shared-commands-pca-var1-continued__0"
    assert second["steps"] == first["steps"] + 64
    info = second["init_from"]
    assert info["steps"] == first["steps"] and info["commands_kept"] == first["n_actions"]
    assert info["commands_kept"] + info["commands_new"] == second["n_actions"] > first["n_actions"]
    rows = (tmp_path / "b" / second["run_name"] / "eval.csv").read_text().splitlines()
    assert int(rows[1].split(",")[0]) == first["steps"]  # the continued run's curve starts where the source ended
    # the step-0 evaluation is the source's policy; only the normaliser's update at the first reset differs
    # (measured: -22.10 against -22.08)
    assert float(rows[1].split(",")[1]) == pytest.approx(first["eval_return_mean"], rel=0.01)
    # the dev tool draws source and continuation on one step axis, and scores the finals
    refs = tmp_path / "references.json"
    refs.write_text(json.dumps({"references": {"zero": {"mean": -30.0}, "oracle": {"mean": 10.0}}}))
    table = load_script("dev/continued_curves.py").main(
        ["--curves", f"source={tmp_path / 'a'}/*", f"continued={tmp_path / 'b'}/*", "--references", str(refs),
         "--out", str(tmp_path / "curves.png"), "--table", str(tmp_path / "curves.md")])
    source_row, continued_row = table.splitlines()[2:]
    assert f"| 0 | 0–{first['steps']} | {first['eval_return_mean']:+.2f} |" in source_row
    assert f"| {first['steps']}–{second['steps']} | {second['eval_return_mean']:+.2f} |" in continued_row
    assert continued_row.endswith(f"| {(second['eval_return_mean'] + 30) / 40:.0%} |")
    assert (tmp_path / "curves.png").stat().st_size > 0 and (tmp_path / "curves.md").is_file()
    for extra, message in ((["--seed", "1"], "it ran with seed 0, this run has 1"),
                           (["--net-arch", "8"], "it ran with net_arch None"),
                           (["--obs", "full"], "--init-from needs --algo ppo --obs grouped")):
        out = tmp_path / f"bad{len(extra[1])}{extra[0]}"
        with pytest.raises(SystemExit, match=message):
            train.main([*common, "--steps", "64", "--init-from", str(source), "--out", str(out), *extra])
        assert not out.exists()
    with pytest.raises(SystemExit, match="no such run folder"):
        train.main([*common, "--init-from", str(tmp_path / "nothing"), "--out", str(tmp_path / "c")])
    (tmp_path / "compared").mkdir()  # a compare.py output folder: its runs sit in runs/
    (tmp_path / "a").rename(tmp_path / "compared" / "runs")
    with pytest.raises(SystemExit, match=f"no summary.json.*compare.py keeps its runs in .*: {first['run_name']}"):
        train.main([*common, "--init-from", str(tmp_path / "compared"), "--out", str(tmp_path / "c")])
    assert not (tmp_path / "c").exists()


@pytest.mark.thirdparty
def test_bring_your_own_body(tmp_path):
    """The README's path for a body the user brings (MyoSuite's finger): group it, train on its
    discovered groups through group commands, evaluate — the README's commands, a tiny budget."""
    finger = ROOT.parent / "shared" / "models" / "myo_finger" / "myofinger_v0.xml"
    if not finger.is_file():
        pytest.skip("../shared/models is absent")
    subprocess.run([sys.executable, "-m", "grouping.cli", "group", str(finger), "--samples", "5000", "--no-plot",
                    "--no-progress", "--out", "out/finger.json"], cwd=tmp_path, check=True, capture_output=True,
                   timeout=300)
    _run("train.py", "--env", "musclegym/Reach-v1", "--body", str(finger), "--hand-sites", "IFtip",
         "--grouping", "out/finger.json", "--action-space", "commands", "--advantage", "shared",
         "--steps", "128", "--n-envs", "2", "--n-steps", "64", "--batch-size", "64", "--eval-episodes", "2",
         "--out", "runs", "--no-progress", cwd=tmp_path)
    run = tmp_path / "runs" / "Reach-v1__ppo_grouped-shared-commands-pca__0"  # the README's evaluate.py path
    summary = json.loads((run / "summary.json").read_text())
    assert summary["env_kwargs"]["body"] == str(finger) and summary["n_muscles"] == 5
    assert summary["n_actions"] < summary["n_muscles"] + 2 * len(json.loads((run / "grouping.json").read_text())["groups"])
    _run("evaluate.py", str(run), "--video", "none", "--no-progress", cwd=tmp_path)
    assert json.loads((run / "eval" / "eval.json").read_text())["return_mean"] == summary["eval_return_mean"]


def test_train_names_a_bad_body_without_a_traceback(tmp_path):
    err = _run("train.py", "--env", "musclegym/Reach-v1", "--body", "nobody", "--out", "runs", cwd=tmp_path,
               fail=True, timeout=120)
    assert "nobody" in err and "Traceback" not in err
    assert not (tmp_path / "runs").exists()  # nothing half-written
    err = _run("train.py", "--env", "musclegym/ArmPose-v0", "--grouping", str(ROOT / "envs_assets" / "musashi" / "groups.json"),
               "--out", "runs", cwd=tmp_path, fail=True, timeout=120)
    assert "--grouping" in err and "Traceback" not in err
    assert not (tmp_path / "runs").exists()


@pytest.mark.slow
def test_compare_one_seed(tmp_path):
    out = _run("compare.py", "--env", "musclegym/ArmPose-v0", "--seeds", "1", "--steps", "128", "--eval-every", "64",
               "--eval-episodes", "2", "--out", "cmp", "--n-envs", "2", "--n-steps", "32", "--batch-size", "64",
               cwd=tmp_path)
    table = (tmp_path / "cmp" / "results.md").read_text()
    for variant in ("full", "grouped-shared", "grouped-per_group"):
        assert f"| {variant} |" in table
    assert "±" not in table and "1 seed" in table
    for ref in ("zero controller", "random controller", "proportional controller"):
        assert ref in table
    assert out.strip().splitlines()[0] == table.splitlines()[0]
    for name in ("curves.csv", "curves.png", "results.md", "results.json"):
        assert (tmp_path / "cmp" / name).stat().st_size > 0
    result = json.loads((tmp_path / "cmp" / "results.json").read_text())
    assert result["grouped-per_group"]["actor_parameters"] < result["full"]["actor_parameters"]
    assert result["grid"] == [0.0, 64.0, 128.0]  # evaluation checkpoints
    assert set(result["references"]) == {"zero", "random", "proportional", "oracle"}
    assert result["references"]["proportional"]["mean"] > result["references"]["zero"]["mean"]


@pytest.mark.slow
def test_compare_reach_variants(tmp_path):
    """Built-in and NAME=FLAGS variants, success columns, the oracle as the top reference."""
    _run("compare.py", "--env", "musclegym/ArmReach-v1", "--seeds", "1", "--steps", "128", "--eval-every", "64",
         "--eval-episodes", "2", "--out", "cmp", "--variants", "commands", "full-lr=--obs full --learning-rate 3e-4",
         "--references", "zero", "oracle", "--first-seed", "2", "--n-envs", "2", "--n-steps", "32", "--batch-size", "64",
         cwd=tmp_path)
    table = (tmp_path / "cmp" / "results.md").read_text()
    assert "| commands |" in table and "| full-lr |" in table and "share of zero → oracle" in table
    assert sorted(p.name for p in (tmp_path / "cmp" / "runs").iterdir()) == \
        ["ArmReach-v1__commands__2", "ArmReach-v1__full-lr__2"]  # --first-seed 2: seed 2 only
    assert "*oracle controller* (no learning)" in table and "100 %" in table
    assert "(1 seed) %" not in table and " % (1 seed) (reached " in table  # the unit stays with the number
    result = json.loads((tmp_path / "cmp" / "results.json").read_text())
    assert all(0 <= r <= 1 for v in ("commands", "full-lr") for r in result[v]["reached_finals"])
    assert all(r >= s for r, s in zip(result["commands"]["reached_finals"], result["commands"]["success_finals"]))
    assert result["full-lr"]["flags"] == ["--obs", "full", "--learning-rate", "3e-4"]
    assert result["commands"]["actions_per_muscle"] < 1.0 and result["full-lr"]["actions_per_muscle"] == 1.0
    assert (tmp_path / "cmp" / "curves.csv").read_text().splitlines()[0] == "variant,seed,step,return,success"
    summary = json.loads((tmp_path / "cmp" / "runs" / "ArmReach-v1__full-lr__2" / "summary.json").read_text())
    assert summary["args"]["learning_rate"] == 3e-4 and summary["args"]["seed"] == 2


def test_compare_reuses_the_reference_controllers_it_wrote(tmp_path, monkeypatch):
    """references.json: the same env, keywords, episodes and controllers reuse it; any change reruns."""
    compare = load_script("compare.py")
    calls = []

    def fake(env, seeds, env_kwargs, controllers):
        calls.append((env, seeds, dict(env_kwargs), tuple(controllers)))
        return {c: {"mean": float(len(calls)), "success": 0.0} for c in controllers}

    monkeypatch.setattr(compare, "reference_returns", fake)
    args = compare.parse_args(["--env", "musclegym/ArmReach-v1", "--out", str(tmp_path)])[0]
    first = compare.cached_references(args, tmp_path, (100, 101))
    assert len(calls) == 1 and json.loads((tmp_path / "references.json").read_text())["references"] == first
    assert compare.cached_references(args, tmp_path, (100, 101)) == first and len(calls) == 1  # reused
    compare.cached_references(args, tmp_path, (100, 102))  # other episodes
    assert len(calls) == 2
    other = compare.parse_args(["--env", "musclegym/ArmReach-v1", "--env-kwarg", "target_range=0.5",
                                "--out", str(tmp_path)])[0]
    assert compare.cached_references(other, tmp_path, (100, 102))["zero"]["mean"] == 3.0  # other keywords
    (tmp_path / "references.json").write_text("{")  # a torn file is not trusted
    compare.cached_references(other, tmp_path, (100, 102))
    assert len(calls) == 4
    cached = json.loads((tmp_path / "references.json").read_text())
    del cached["references"]  # the key without the numbers
    (tmp_path / "references.json").write_text(json.dumps(cached))
    compare.cached_references(other, tmp_path, (100, 102))
    assert len(calls) == 5


def test_every_built_in_variant_is_a_valid_train_command():
    """compare.py's built-in variants parse as train.py flags, and each is listed in its docstring."""
    compare, train = load_script("compare.py"), load_script("train.py")
    for name, flags in compare.VARIANT_FLAGS.items():
        train.parse_args(list(flags))  # tyro exits on an unknown flag or value
        assert f"``{name}``" in compare.__doc__, name
    args = train.parse_args(["--env", "musclegym/ArmReach-v1", *compare.VARIANT_FLAGS["commands-precision"]])
    assert train.env_kwargs(args) == {} and train.env_kwargs(args, training=True) == {"precision_weight": 0.5}


def test_readme_ppo_check(tmp_path):
    """The README's PPO check (it replaced ppo_smoke.py) is a train.py command: run it as written,
    with a tiny budget, and it evaluates the same episodes before and after training."""
    readme = (ROOT / "README.md").read_text()
    (cmd,) = re.findall(r"PPO check: `python scripts/train\.py ([^`]+)`", readme)
    args = cmd.split()
    assert args[args.index("--env") + 1] == "musclegym/ArmPose-v0" and "--steps" in args
    args[args.index("--steps") + 1] = "256"
    _run("train.py", *args, "--n-envs", "2", "--n-steps", "64", "--batch-size", "64", "--eval-episodes", "2",
         "--out", "runs", "--run-name", "check", "--no-progress", cwd=tmp_path)
    run = tmp_path / "runs" / "check"
    rows = [r.split(",") for r in (run / "eval.csv").read_text().splitlines()[1:]]
    assert [r[0] for r in rows] == ["0", "256"] and all(np.isfinite(float(r[1])) for r in rows)
    summary = json.loads((run / "summary.json").read_text())
    assert summary["eval_return_mean"] == pytest.approx(float(rows[-1][1]))


def test_ae_loss(tmp_path):
    out = _run("ae_loss.py", "--body", "arm", "--samples", "200", "--epochs", "3", "--jobs", "2", "--bench",
               "--out", "ae", cwd=tmp_path)
    assert "after grouping" in out
    result = json.loads((tmp_path / "ae" / "ae_loss.json").read_text())
    assert abs(result["grouped_weights"] - result["full_weights"]) <= 0.01 * result["full_weights"]
    assert len(result["grouped_test_loss"]) == 3 and result["bench"]["same_losses"]
    assert (tmp_path / "ae" / "ae_loss.png").stat().st_size > 0


def test_split_sizes_match_the_full_weight_count():
    from grouping.learn.autoencoders import autoencoder_weight_count, split_sizes

    group_sizes = [7, 8, 6, 10, 12, 5, 9, 9, 4, 4]
    sizes = split_sizes(group_sizes, n_latent=30, hidden=300)
    total = sum(autoencoder_weight_count(m, h, z) for m, (h, z) in zip(group_sizes, sizes))
    full = autoencoder_weight_count(sum(group_sizes), 300, 30)
    assert abs(total - full) <= max(2 * (m + z) for m, (_, z) in zip(group_sizes, sizes))
    assert sum(z for _, z in sizes) == pytest.approx(30, abs=len(group_sizes) / 2)
    order = sorted(range(len(group_sizes)), key=lambda g: group_sizes[g])  # widths grow with group size
    assert [sizes[g][0] for g in order] == sorted(sizes[g][0] for g in order)


@pytest.mark.slow
def test_bench_train(tmp_path):
    out = _run("bench/bench_train.py", "--env", "musclegym/ArmPose-v0", "--n-envs", "1", "2", "--vec", "dummy",
               "--policies", "full", "grouped-per_group", "sac-full", "--steps", "64", "--rollout", "64",
               "--batch-size", "64", "--n-epochs", "1", "--raw-steps", "50", "--out", "bench.json", cwd=tmp_path)
    assert "raw env.step/s" in out and "load avg" in out and "ceiling" in out and "processes at once" in out
    result = json.loads((tmp_path / "bench.json").read_text())
    assert [(r["vec"], r["n_envs"]) for r in result["rows"]] == [("dummy", 1), ("dummy", 2)]  # SliceVecEnv: test_vecenv
    assert result["ceiling"] > 0 and result["concurrent_one_env_rate"] > 0
    # the ceiling: the median of one measurement before the rows and one after each
    assert len(result["ceiling_measurements"]) == 3
    assert result["ceiling"] == pytest.approx(float(np.median(result["ceiling_measurements"])))
    for r in result["rows"]:
        assert r["raw"] > 0 and r["full"] > 0 and r["grouped-per_group"] > 0 and r["sac-full"] > 0
        assert all(0 < r[f"{p}_update_share"] < 1 for p in ("full", "grouped-per_group", "sac-full"))


def test_bench_update(tmp_path):
    out = _run("bench/bench_update.py", "--env", "musclegym/ArmPose-v0", "--n-envs", "2", "--rollout", "64",
               "--batch-size", "32", "--n-epochs", "1", "--repeats", "1", cwd=tmp_path)
    assert "closed form" in out and "torch Beta" in out and "ratio torch Beta / closed form" in out
    out = _run("bench/bench_update.py", "--env", "musclegym/ArmPose-v0", "--policy", "grouped", "--n-envs", "2",
               "--rollout", "64", "--batch-size", "32", "--n-epochs", "1", "--repeats", "1", cwd=tmp_path)
    assert "grouped Beta policy" in out and "ratio torch Beta, x[:, index] / closed form" in out


def test_bench_ica(tmp_path):
    out = _run("bench/bench_ica.py", "--bodies", "arm", "--samples", "3000", "--repeats", "1", cwd=tmp_path)
    assert "FastICA / Picard-O =" in out and "arm: 16 muscles" in out and "the same shares: True" in out


def test_dev_affinity_fits_the_estimator():
    """dev_affinity.py scores MuscleGrouper itself: its default candidate is the default estimator's
    fit, on the partition and with the overlap (no stage rebuilt by hand that could drift)."""
    from grouping.discovery.estimator import MuscleGrouper
    from grouping.discovery.metrics import all_rates

    dev = load_script("dev/dev_affinity.py")
    rng = np.random.default_rng(0)
    q = rng.uniform(-1, 1, size=(3000, 3))  # three independent joints, four muscles each
    arms = rng.uniform(0.5, 1.5, size=12) * np.repeat([1.0, -1.0, 1.0, -1.0] * 3, 1)
    X = 0.3 + q[:, np.repeat(np.arange(3), 4)] * arms * 0.01 + rng.normal(0, 1e-4, size=(3000, 12))
    X[:, 3] += 0.004 * q[:, 1]  # one muscle spanning joints 0 and 1
    pos = np.repeat(rng.normal(size=(3, 3)) * 0.2, 4, axis=0) + rng.normal(0, 0.01, size=(12, 3))
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    names = [f"m{i}" for i in range(12)]
    truth = {f"j{g}": names[4 * g:4 * g + 4] for g in range(3)}
    rows = dev._candidates(X, d, 3, 7, truth, names, overlap=True)
    est = MuscleGrouper(3, muscle_names=names, random_state=7).fit(X, distances=d)
    assert dev.DEFAULT == "additive 0.2 σ=1 + sources 1/0.25"
    assert (est.combine, est.spatial_floor, est.spatial_scale, est.source_weight, est.source_floor) == \
        ("auto", 0.2, 1.0, "auto", 0.25) and est._source_weight() == 1.0
    for key, groups in (("", est.primary_), ("_overlap", est.groups_)):
        rates = all_rates(truth, list(groups.values()), names)
        for k in ("PC", "mA1", "A0"):
            assert rows[dev.DEFAULT][k + key] == float(rates[k]), (k + key, rows[dev.DEFAULT])
    assert rows[dev.DEFAULT]["min_r2"]["0.02"]["PC"] == rows[dev.DEFAULT]["PC_overlap"]
    # the eigengap is of the estimator's own affinity (its distance noise, floor and scale)
    from scipy.linalg import eigh
    from scipy.sparse.csgraph import laplacian

    W = est.affinity_ + 1e-9
    np.fill_diagonal(W, 0.0)
    ev = eigh(laplacian(W, normed=True), eigvals_only=True, subset_by_index=[0, 3])
    assert rows[dev.DEFAULT]["gap"] == float(ev[3] - ev[2])
    assert len({round(r["gap"], 6) for r in rows.values()}) == len(rows)  # every candidate a different affinity


# ----------------------------------------------------------------------------- benchmarks and development tools

def test_bench_env_step():
    out = _run("bench/bench_env_step.py", "--bodies", "arm", "--tasks", "Pose", "--steps", "20", "--repeats", "1")
    (row,) = [line for line in out.splitlines() if line.startswith("arm")]
    assert float(row.split()[-1]) > 0


def test_bench_partition_babbling_autoencoder():
    out = _run("bench/bench_partition.py", "--body", "arm", "--latent", "6", "--iterations", "500", "--repeats", "1")
    assert out.count("True") == 3  # identical labels for both/func/spac
    out = _run("bench/bench_babbling.py", "--body", "arm", "--samples", "2000", "--dynamic-samples", "4")
    assert "same lengths: True" in out and "dynamic" in out
    out = _run("bench/bench_autoencoder.py", "--body", "arm", "--samples", "2000", "--latent", "4", "--paper-epochs", "1")
    assert "held-out MSE ratio" in out


def test_bench_scale(tmp_path):
    out = tmp_path / "scale.json"
    stdout = _run("bench/bench_scale.py", "--sizes", "12", "24", "--samples", "400", "--out", str(out))
    rows = json.loads(out.read_text())["rows"]
    for size in (12, 24):
        stages = {r["stage"]: r for r in rows if r["muscles"] == size}
        assert set(stages) == {"build", "babbling", "connections", "partition", "metrics"}
        assert all(r["seconds"] >= 0 and r["peak_mb"] > 0 for r in stages.values())
        assert set(stages["metrics"]["scores"]) >= {"PC", "mA1", "A1", "ARI"}
    assert "seconds (× the smallest size)" in stdout
    after = {size: sum(r["seconds"] for r in rows if r["muscles"] == size and r["stage"] in
                       ("connections", "partition", "metrics")) for size in (12, 24)}
    babbling = {r["muscles"]: r["seconds"] for r in rows if r["stage"] == "babbling"}
    (line,) = [ln for ln in stdout.splitlines() if ln.startswith("after/babbling")]
    assert [float(x) for x in line.split()[1:]] == pytest.approx([after[s] / babbling[s] for s in (12, 24)], abs=0.006)


def test_bench_synthetic(tmp_path):
    out = tmp_path / "b"
    _run("bench/bench_synthetic.py", "--sizes", "16", "--p", "0.4", "--seeds", "1", "--samples", "3000",
         "--methods", "new", "new_auto", "dynsyn", "--no-real-models", "--n-jobs", "1", "--out", str(out))
    rows = json.loads(out.with_suffix(".json").read_text())["rows"]
    assert len(rows) == 1 and set(rows[0]["scores"]) == {"new", "new_auto", "dynsyn"}
    assert all(0.0 <= s["PC"] <= 1.0 for s in rows[0]["scores"].values())
    assert "| new | 0.4 | 1 |" in out.with_suffix(".md").read_text()
    assert out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bench_synthetic_dynamic_babbling(tmp_path):
    """--dynamic-samples: the body is also babbled dynamically (its settings from --dynamic.*)
    and grouped as the dynamic mode does, in rows named METHOD@dynamicN with the babbling time."""
    out = tmp_path / "b"
    scored = {"PC": 0.123, "mA1": 0.5, "A1": 0.5, "ARI": 0.1, "N": 3, "N_true": 3, "unmoved": 0, "seconds": 0.0}
    other_settings = {"kind": "synthetic", "p": 0.4, "size": 16, "seed": 1000, "methods": ["new", "new@dynamic60"],
                      "scores": {"new": scored, "new@dynamic60": scored}, "dynamic_setting": None}
    out.with_suffix(".partial.jsonl").write_text(json.dumps(other_settings) + "\n")  # not reused: other settings
    _run("bench/bench_synthetic.py", "--sizes", "16", "--p", "0.4", "--seeds", "1", "--samples", "2000",
         "--methods", "new", "--dynamic-samples", "60", "--dynamic.readings", "3", "--dynamic-combine", "additive",
         "--no-real-models", "--n-jobs", "1", "--out", str(out))
    data = json.loads(out.with_suffix(".json").read_text())
    (row,) = data["rows"]
    assert set(row["scores"]) == {"new", "new@dynamic60"}
    assert row["scores"]["new@dynamic60"]["babbling_seconds"] > 0 and "babbling_seconds" not in row["scores"]["new"]
    assert data["args"]["dynamic"]["readings"] == 3 and data["args"]["dynamic_combine"] == "additive"
    assert row["scores"]["new@dynamic60"]["PC"] != 0.123 and row["dynamic_setting"]["dynamic"]["readings"] == 3
    assert "| new@dynamic60 | 0.4 | 1 |" in out.with_suffix(".md").read_text()


def test_dev_auto_n(tmp_path):
    """dev_auto_n.py: one preset body and one default-generator body; its first candidate is the
    estimator's own choice (the script checks it), every candidate gives an N."""
    out = tmp_path / "auto_n.json"
    stdout = _run("dev/dev_auto_n.py", "--seeds", "1", "--presets", "hand", "--preset-sizes", "20", "--p", "0.4",
                  "--default-sizes", "16", "--samples", "3000", "--out", str(out), timeout=240)
    data = json.loads(out.read_text())
    dev = load_script("dev/dev_auto_n.py")
    assert [r["cell"] for r in data["rows"]] == ["hand", 0.4]
    names = {name for name, _ in dev.CANDIDATES} | set(dev.AFFINITY_CANDIDATES)
    assert all(set(r["N"]) == names and r["N_ident"] >= 1 for r in data["rows"])
    assert data["table"] in stdout and "| default (2 clusters, power 2) |" in stdout
    assert "keep development seeds below 100" in _run("dev/dev_auto_n.py", "--first-seed", "1000", fail=True)


def test_dev_dynamic_refuses_report_seeds():
    err = _run("dev/dev_dynamic.py", "--first-seed", "999", "--seeds", "2", fail=True)
    assert "development seeds only" in err


def test_bench_synthetic_resumes_from_its_partial_rows(tmp_path):
    """An interrupted benchmark keeps the bodies it finished: a row in <out>.partial.jsonl is
    reused (not recomputed), a row for other methods is not, and the partial file goes at the end."""
    out = tmp_path / "b"
    finished = {"kind": "synthetic", "p": 0.4, "size": 16, "seed": 1000, "methods": ["dynsyn"],
                "scores": {"dynsyn": {"PC": 0.123, "mA1": 0.5, "A1": 0.5, "ARI": 0.1, "N": 3, "N_true": 3,
                                      "unmoved": 0, "seconds": 0.0}}}
    other_methods = {**finished, "seed": 1001, "methods": ["new"]}
    out.with_suffix(".partial.jsonl").write_text(json.dumps(finished) + "\n" + json.dumps(other_methods) + "\n{cut sh")
    _run("bench/bench_synthetic.py", "--sizes", "16", "--p", "0.4", "--seeds", "2", "--samples", "3000",
         "--methods", "dynsyn", "--no-real-models", "--n-jobs", "1", "--out", str(out))
    rows = {r["seed"]: r for r in json.loads(out.with_suffix(".json").read_text())["rows"]}
    assert set(rows) == {1000, 1001}
    assert rows[1000]["scores"]["dynsyn"]["PC"] == 0.123  # reused
    assert rows[1001]["methods"] == ["dynsyn"] and rows[1001]["scores"]["dynsyn"]["PC"] != 0.123  # recomputed
    assert not out.with_suffix(".partial.jsonl").exists()
    # a row of the default estimator is reused only under the ICA solver it was scored with
    bench = load_script("bench/bench_synthetic.py")
    partial = tmp_path / "p.partial.jsonl"
    partial.write_text(json.dumps({**finished, "methods": ["new"], "ica_solver": "fastica"}) + "\n")
    jobs = [(0.4, 16, 1000, ("new",))]
    old_defaults = bench._posture_setting(0.0, 0.3, float("inf"), 3.0, 0.5)
    assert list(bench._load_partial(partial, jobs, True, None, "fastica", old_defaults)) == [(0.4, 16, 1000)]
    assert bench._load_partial(partial, jobs, True, None, "picard", old_defaults) == {}
    # ... and the posture setting (a row from before it was recorded ran with its time's defaults)
    assert bench._load_partial(partial, jobs, True, None, "fastica") == {}
    partial.write_text(json.dumps({**finished, "methods": ["new"], "ica_solver": "picard", "source_weight": 1.0}) + "\n")
    assert bench._load_partial(partial, jobs, True, None, "picard") == {}  # threshold 0.3, no reassignment
    partial.write_text(json.dumps({**finished, "methods": ["new"], "ica_solver": "picard",
                                   "posture_setting": bench._posture_setting()}) + "\n")
    assert list(bench._load_partial(partial, jobs, True, None, "picard")) == [(0.4, 16, 1000)]
    assert bench._load_partial(partial, jobs, True, None, "picard", bench._posture_setting(reassign_margin=0.5)) == {}
    # a setting recorded before the distance was part of it ran with distance 3
    # (and with purity 0.5 before that was part of it)
    older = bench._posture_setting(overlap_distance=3.0, source_purity=0.5)
    before_distance = {k: v for k, v in older.items() if k not in ("overlap_distance", "source_purity")}
    partial.write_text(json.dumps({**finished, "methods": ["new"], "ica_solver": "picard",
                                   "posture_setting": before_distance}) + "\n")
    assert list(bench._load_partial(partial, jobs, True, None, "picard", older)) == [(0.4, 16, 1000)]
    assert bench._load_partial(partial, jobs, True, None, "picard") == {}  # the default distance is 4 now
    assert bench._load_partial(partial, jobs, True, None, "picard", bench._posture_setting(source_purity=0.4)) == {}


def test_body_stats_table(tmp_path):
    """body_stats_table.py: one column per body (a missing third-party model is skipped), the
    table and the notes from knowledge printed and written."""
    out = tmp_path / "stats.md"
    stdout = _run("dev/body_stats_table.py", "--models-dir", str(tmp_path / "none"), "--bundled", "arm",
                  "--default-muscles", "20", "--hand-muscles", "20", "--shoulder-muscles", "20",
                  "--generic-muscles", "20", "--n-postures", "50", "--out", str(out), timeout=120)
    text = out.read_text()
    assert text.strip() == stdout.strip()
    assert ("| statistic | arm | synthetic default (m=20, p=0.4) | preset hand (m=20) | preset shoulder (m=20) "
            "| preset generic (m=20) |") in text
    assert "| polyarticular (≥ 2 groups) | 19 % | 40 % |" in text and "From knowledge, not measured" in text
    assert "myo_finger" not in text.split("From knowledge")[0]


def test_dev_affinity_and_refuses_report_seeds(tmp_path):
    out = tmp_path / "dev.json"
    stdout = _run("dev/dev_affinity.py", "--sizes", "16", "--p", "0.4", "--seeds", "1", "--samples", "3000",
                  "--humanoids", "--n-jobs", "1", "--out", str(out))
    (row,) = json.loads(out.read_text())["rows"]
    assert {"gated 0.2 σ=1", "additive 0.2 σ=1", "|corr|"} <= set(row["out"])
    assert all(0.0 <= c["PC"] <= 1.0 and 0.0 <= c["mA1_overlap"] <= 1.0 and c["gap"] >= -1e-9
               for c in row["out"].values())
    assert "eigengap picks" in stdout
    assert set(row["out"]["additive 0.2 σ=1 + sources 1/0.25"]["min_r2"]) == {"0.0", "0.005", "0.01", "0.02", "0.05", "0.1"}
    err = _run("dev/dev_affinity.py", "--first-seed", "1000", "--humanoids", "--out", str(out), fail=True, timeout=120)
    assert "0–99" in err
    # --candidates: those (and the default, whose dependence-test sweep the report prints)
    _run("dev/dev_affinity.py", "--sizes", "16", "--p", "0.4", "--seeds", "1", "--samples", "3000",
         "--humanoids", "--n-jobs", "1", "--candidates", "|corr|", "--out", str(out))
    (row,) = json.loads(out.read_text())["rows"]
    assert set(row["out"]) == {"|corr|", "additive 0.2 σ=1 + sources 1/0.25"}
    err = _run("dev/dev_affinity.py", "--candidates", "nope", "--humanoids", "--out", str(out), fail=True, timeout=120)
    assert "unknown 'nope'" in err


def test_dev_overlap_threshold_and_refuses_report_seeds(tmp_path):
    out = tmp_path / "dev.json"
    stdout = _run("dev/dev_overlap_threshold.py", "--sizes", "24", "--p", "0.6", "hand", "--seeds", "1", "--samples",
                  "3000", "--thresholds", "0.05", "0.3", "--margins", "inf", "0", "--n-jobs", "1", "--out", str(out))
    row, preset = json.loads(out.read_text())["rows"]
    assert (row["p"], preset["p"]) == (0.6, "hand") and "hand: " in stdout  # a preset by its name
    low, high = row["out"]["margin inf / threshold 0.05 / min_r2 0.02 / distance 3"], row["out"]["margin inf / threshold 0.3 / min_r2 0.02 / distance 3"]
    assert all(0.0 <= low[k] <= 1.0 and 0.0 <= high[k] <= 1.0 for k in ("MR", "MP", "PC", "mA1"))
    assert low["MR"] >= high["MR"]  # a lower share threshold adds memberships (and, on this body, recall)
    assert low["moves"] == high["moves"] == 0  # margin inf: the spectral partition as it is
    assert len(row["out"]) == 4 and "margin 0 / threshold 0.3 / min_r2 0.02 / distance 3" in stdout
    assert "0–99" in _run("dev/dev_overlap_threshold.py", "--first-seed", "1000", "--out", str(out), fail=True)


# ----------------------------------------------------------------------------- the paper's reproduction, Ray

@pytest.mark.slow
def test_reproduce_paper_quick(tmp_path):
    """reproduce_paper.py runs end to end with a tiny budget and keeps the rest of the file."""
    out = tmp_path / "results.md"
    out.write_text("# Results\n\n## Grouped learning\n\nkept text\n")
    _run("reproduce_paper.py", "--quick", "--out", str(out), "--figures", str(tmp_path / "fig"), timeout=600)
    text = out.read_text()
    assert "kept text" in text and text.count("<!-- grouping-results:begin -->") == 1
    for heading in ("musashi: posture babbling", "kengoro: posture babbling", "N_z sweep",
                    "musashi: dynamic babbling", "Functional measures", "library partitioners"):
        assert heading in text
    for row in ("paper Both", "paper+ Both", "ours Both", "Func N_z=20", "spectral (gated)"):
        assert f"| {row} |" in text
    payload = json.loads((tmp_path / "fig" / "grouping_results.json").read_text())
    assert set(payload["posture"]) == {"musashi", "kengoro"}
    assert (tmp_path / "fig" / "grouping_musashi_posture.png").stat().st_size > 1000
    # rerunning replaces the section instead of appending a second one
    _run("reproduce_paper.py", "--quick", "--bodies", "musashi", "--out", str(out), "--figures", str(tmp_path / "fig"),
         timeout=600)
    assert out.read_text().count("<!-- grouping-results:begin -->") == 1


def test_train_rllib_defaults_mirror_train_py():
    """train_rllib.py says its defaults mirror train.py's PPO: equal env steps per update, the same optimiser."""
    # grouping.learn.rllib imports Ray only when it trains: the script's Args load without the extra
    ppo, rllib = load_script("train.py").Args(), load_script("train_rllib.py").Args()
    assert rllib.train_batch_size == ppo.n_steps * ppo.n_envs and rllib.minibatch_size == ppo.batch_size
    assert (rllib.lr, rllib.gamma, rllib.gae_lambda, rllib.n_epochs) == (ppo.learning_rate, ppo.gamma, ppo.gae_lambda,
                                                                        ppo.n_epochs)
    assert (rllib.eval_episodes, rllib.eval_seed, rllib.normalize) == (ppo.eval_episodes, ppo.eval_seed, ppo.normalize)
    assert rllib.hidden == [24] and ppo.net_arch is None  # train.py's grouped default: 24 per group


@pytest.mark.skipif(not HAVE_RAY, reason="Ray RLlib is not installed (pip install 'musclegym[ray]')")
@pytest.mark.slow
@pytest.mark.xdist_group("ray")
def test_train_rllib(tmp_path):
    _run("train_rllib.py", "--env", "musclegym/ArmPose-v0", "--steps", "400", "--train-batch-size", "200",
         "--minibatch-size", "50", "--n-epochs", "1", "--hidden", "8", "--eval-episodes", "1", "--num-cpus", "2",
         "--num-env-runners", "1",  # a remote env runner, as on a cluster
         "--out", str(tmp_path), "--run-name", "r", "--no-progress")
    run = tmp_path / "r"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["env_steps"] >= 400 and summary["groups"] == ["elbow", "shoulder", "wrist"]  # 2 merges of statistics
    assert np.isfinite(summary["eval_return_mean"]) and summary["api_stack"] == "new"
    assert (run / "checkpoint" / "rllib_checkpoint.json").is_file()
    rows = (run / "progress.csv").read_text().splitlines()
    assert rows[0] == "iteration,env_steps,episode_return_mean,seconds" and len(rows) >= 2


def test_train_critic_arch_sets_the_critic_alone():
    """--critic-arch gives the critic its own widths; the actor keeps --net-arch or its default."""
    train = load_script("train.py")
    grouped = train.parse_args(["--obs", "grouped", "--critic", "full", "--critic-arch", "64", "64"])
    assert train.net_arch_kwarg(grouped) == {"pi": [24], "vf": [64, 64]}
    assert train.variant_name(grouped).endswith("criticfull-vf64x64")
    full = train.parse_args(["--obs", "full", "--critic-arch", "128"])
    assert train.net_arch_kwarg(full) == {"pi": [64, 64], "vf": [128]}
    full_sac = train.parse_args(["--algo", "sac", "--obs", "full", "--critic-arch", "128"])
    assert train.net_arch_kwarg(full_sac) == {"pi": [256, 256], "qf": [128]}
    sac = train.parse_args(["--algo", "sac", "--net-arch", "32", "--critic-arch", "256", "256"])
    assert train.net_arch_kwarg(sac) == {"pi": [32], "qf": [256, 256]}
    assert train.net_arch_kwarg(train.parse_args(["--net-arch", "48"])) == [48]


def test_dev_membership_misses_accounts_for_every_membership(tmp_path):
    """Every true membership is found or put down to one cause, so found / all is the body's MR,
    and the wrong proposed memberships are what MP leaves."""
    out = tmp_path / "misses.json"
    stdout = _run("dev/dev_membership_misses.py", "--sizes", "40", "--p", "hand", "--seeds", "1", "--samples",
                  "3000", "--n-jobs", "1", "--out", str(out))
    (row,) = json.loads(out.read_text())["rows"]
    total = row["found"] + sum(row["missed"].values())
    assert row["found"] / total == pytest.approx(row["MR"])
    assert row["MR"] < 1.0 and all(n > 0 for n in row["missed"].values())
    proposed_right = row["found"]  # each found true membership is one right proposed membership
    assert proposed_right / (proposed_right + sum(row["wrong"].values())) == pytest.approx(row["MP"])
    assert "hand: " in stdout and "true memberships" in stdout
    small = [k for k in row["missed"] if k.startswith("share<0.05")]
    assert all(k.endswith(("/ joints<0.05", "/ joints>=0.05")) for k in small)
    assert "0–99" in _run("dev/dev_membership_misses.py", "--first-seed", "99", "--seeds", "2", "--out", str(out),
                          fail=True)


def test_dev_membership_misses_joint_shares_split_a_muscles_variance_over_its_joints():
    """A muscle's own joints explain its length; joints it does not cross explain none of it, and
    over the groups it spans the parts add up to about 1 (independent joints)."""
    from envs_assets.synthetic import benchmark_body
    from musclegym.model import muscle_names

    misses = load_script("dev/dev_membership_misses.py")
    model, truth = benchmark_body("hand", 40, 10)
    names, joints, spans = muscle_names(model), dict(truth["joints"]), dict(truth["muscles"])
    poly = next(m for m in truth["polyarticular"] if m in spans and len(spans[m]) >= 2)
    far = next(g for g in joints if g not in spans[poly])
    links = spans[poly] + [far]
    shares = misses._joint_shares(model, [names.index(poly)] * len(links), [joints[g] for g in links], seed=0)
    assert sum(shares[:-1]) == pytest.approx(1.0, abs=0.05) and min(shares[:-1]) > 0.05
    assert abs(shares[-1]) < 0.01
