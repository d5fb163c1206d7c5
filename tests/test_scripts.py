"""Smoke tests: every grouped-learning script runs as a user would, with a tiny budget."""
from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / "scripts"


def load_script(name: str):
    """A script as a module (its functions, without running main), loaded from its file."""
    spec = importlib.util.spec_from_file_location(Path(name).stem, SCRIPTS / name)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    try:
        spec.loader.exec_module(module)
    finally:
        del sys.modules[spec.name]
    return module


def _run(script: str, *args: str, cwd: Path) -> str:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, str(SCRIPTS / script), *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc.stdout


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
    for name in ("model.zip", "0.monitor.csv", "1.monitor.csv", "progress.csv", "eval.csv", "evaluations.npz",
                 "vecnormalize.pkl"):
        assert (run / name).is_file(), name
    rows = (run / "eval.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows] == ["step", "0", "128", "256"]
    assert rows[0] == "step,return_mean,return_std,success"
    assert any(p.name.startswith("events.out.tfevents") for p in run.iterdir())
    if algo == "ppo" and obs == "grouped":
        assert summary["advantage_used"] == advantage
    if obs == "grouped":
        grouping = json.loads((run / "grouping.json").read_text())
        assert sorted(m for g in grouping["groups"].values() for m in g) == sorted(grouping["muscles"])
    else:
        assert not (run / "grouping.json").exists()


def test_train_rejects_an_unknown_choice(tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, str(SCRIPTS / "train.py"), "--algo", "dqn"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0 and "dqn" in proc.stderr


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
    _run("evaluate.py", str(run), "--video", "none", "--no-progress", cwd=tmp_path)
    result = json.loads((run / "eval" / "eval.json").read_text())
    assert result["return_mean"] == pytest.approx(summary["eval_return_mean"], rel=1e-6)
    assert result["success_mean"] == pytest.approx(summary["eval_success"])


@pytest.mark.thirdparty
def test_bring_your_own_body(tmp_path):
    """The README's path for a body the user brings: group it, train on its discovered groups, evaluate."""
    leg = ROOT.parent / "shared" / "models" / "myoconverter_leg6dof9musc" / "leg6dof9musc_cvt3.xml"
    if not leg.is_file():
        pytest.skip("../shared/models is absent")
    subprocess.run([sys.executable, "-m", "grouping.cli", "group", str(leg), "--strip-unknown-attributes",
                    "--samples", "5000", "--no-plot", "--no-progress", "--out", "leg.json"], cwd=tmp_path,
                   check=True, capture_output=True, timeout=300)
    _run("train.py", "--env", "musclegym/Reach-v1", "--body", str(leg), "--hand-sites", "R.Toe.Tip_marker",
         "--env-kwarg", "strip_unknown_attributes=true", "--grouping", "leg.json", "--obs", "grouped",
         "--advantage", "shared", "--action-space", "commands", "--steps", "128", "--n-envs", "2", "--n-steps", "64",
         "--batch-size", "64", "--eval-episodes", "2", "--out", "runs", "--run-name", "leg", "--no-progress",
         cwd=tmp_path)
    summary = json.loads((tmp_path / "runs" / "leg" / "summary.json").read_text())
    assert summary["env_kwargs"]["body"] == str(leg) and summary["n_muscles"] == 9
    _run("evaluate.py", str(tmp_path / "runs" / "leg"), "--video", "none", "--no-progress", cwd=tmp_path)


def test_train_names_a_bad_body_without_a_traceback(tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, str(SCRIPTS / "train.py"), "--env", "musclegym/Reach-v1", "--body", "nobody",
                           "--out", "runs"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0 and "nobody" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "runs").exists()  # nothing half-written
    proc = subprocess.run([sys.executable, str(SCRIPTS / "train.py"), "--env", "musclegym/ArmPose-v0", "--grouping",
                           str(ROOT / "envs_assets" / "musashi" / "groups.json"), "--out", "runs"], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0 and "--grouping" in proc.stderr and "Traceback" not in proc.stderr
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
         "--references", "zero", "oracle", "--n-envs", "2", "--n-steps", "32", "--batch-size", "64", cwd=tmp_path)
    table = (tmp_path / "cmp" / "results.md").read_text()
    assert "| commands |" in table and "| full-lr |" in table and "share of zero → oracle" in table
    assert "*oracle controller* (no learning)" in table and "100 %" in table
    result = json.loads((tmp_path / "cmp" / "results.json").read_text())
    assert result["full-lr"]["flags"] == ["--obs", "full", "--learning-rate", "3e-4"]
    assert result["commands"]["actions_per_muscle"] < 1.0 and result["full-lr"]["actions_per_muscle"] == 1.0
    assert (tmp_path / "cmp" / "curves.csv").read_text().splitlines()[0] == "variant,seed,step,return,success"
    summary = json.loads((tmp_path / "cmp" / "runs" / "ArmReach-v1__full-lr__0" / "summary.json").read_text())
    assert summary["args"]["learning_rate"] == 3e-4


def test_ppo_smoke(tmp_path):
    out = _run("ppo_smoke.py", "--steps", "256", "--n-envs", "2", "--n-steps", "64", "--batch-size", "64",
               "--eval-episodes", "2", "--output-dir", "smoke", cwd=tmp_path)
    assert "trained policy" in out
    summary = json.loads(next((tmp_path / "smoke").glob("*.json")).read_text())
    assert summary["eval_return_end"] is not None
    assert next((tmp_path / "smoke").glob("*.png")).stat().st_size > 0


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
    out = _run("bench_train.py", "--env", "musclegym/ArmPose-v0", "--n-envs", "1", "2", "--vec", "dummy",
               "--policies", "full", "grouped-per_group", "--steps", "64", "--rollout", "64", "--batch-size", "64",
               "--n-epochs", "1", "--raw-steps", "50", "--out", "bench.json", cwd=tmp_path)
    assert "raw env.step/s" in out and "load avg" in out
    result = json.loads((tmp_path / "bench.json").read_text())
    assert [(r["vec"], r["n_envs"]) for r in result["rows"]] == [("dummy", 1), ("dummy", 2)]
    assert all(r["raw"] > 0 and r["full"] > 0 and r["grouped-per_group"] > 0 for r in result["rows"])


def test_dev_affinity_fits_the_estimator():
    """dev_affinity.py scores MuscleGrouper itself: its default candidate is the default estimator's
    fit, on the partition and with the overlap (no stage rebuilt by hand that could drift)."""
    from grouping.discovery.estimator import MuscleGrouper
    from grouping.discovery.metrics import all_rates

    dev = load_script("dev_affinity.py")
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
    assert dev.DEFAULT == "additive 0.2 σ=1" and (est.combine, est.spatial_floor, est.spatial_scale) == ("auto", 0.2, 1.0)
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
