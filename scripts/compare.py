"""Full vs grouped policies on one env: K seeds each, the same step budget, one table and one figure.

Variants (``--variants``): ``full`` (SB3's PPO, one dense policy), ``grouped-shared`` and
``grouped-per_group`` (:class:`~grouping.learn.ppo.GroupedPPO` with the shared or the per-group
advantage), ``grouped-joint`` (SB3's PPO over the grouped policy). Every run is
``scripts/train.py`` in its own process (``--jobs`` at a time, one torch thread each); flags this
script does not know are passed on to every run (e.g. ``--gamma 0.95 --n-envs 4``). Learning
curves are deterministic evaluations on the same episodes (reset seeds ``--eval-seed`` ..
``+ --eval-episodes − 1``, default 100–103, hence the same Pose targets) for every run and
checkpoint. The reference controllers of :mod:`grouping.learn.baselines` (zero, uniform random,
per-muscle proportional) are evaluated on the same episodes and drawn as horizontal lines.
Outputs in ``<out>/``:

* ``curves.csv``   — ``variant, seed, step, return`` (evaluation curve of every run),
* ``curves.png``   — mean over seeds and min–max spread per variant, reference lines,
* ``results.md``   — final return (last evaluation; mean ± std over seeds, or the value and
  "1 seed"), the best run's share of the way from zero activation to the proportional
  controller, env steps each variant needs to reach the full policy's final return (first
  checkpoint of the seed-mean curve at or above it), parameters, wall time, training env steps/s,
* ``results.json`` — the same numbers, plus the exact command.

Example::

    python scripts/compare.py --env musclegym/MusashiPose-v0 --seeds 3 --steps 300000 --out runs/compare
"""
from __future__ import annotations

import dataclasses
import json
import logging
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tyro
from matplotlib.figure import Figure

from grouping.learn.baselines import reference_returns
from musclegym.io import atomic_write_bytes, atomic_write_json, atomic_write_text

VARIANTS = ("full", "grouped-shared", "grouped-per_group")
KNOWN_VARIANTS = (*VARIANTS, "grouped-joint")
COLOURS = {"full": "tab:gray", "grouped-shared": "tab:blue", "grouped-per_group": "tab:orange",
           "grouped-joint": "tab:green"}
REFERENCE_STYLE = {"zero": ("black", "--"), "random": ("tab:red", ":"), "proportional": ("tab:green", "-.")}


@dataclass
class Args:
    env: str = "musclegym/MusashiPose-v0"
    """Gymnasium id of the musclegym environment."""
    variants: tuple[str, ...] = VARIANTS
    """Variants to run: full, grouped-shared, grouped-per_group, grouped-joint (the first one listed with full is the baseline)."""
    seeds: int = 3
    """Number of seeds per variant (seeds 0 .. K-1)."""
    steps: int = 300_000
    """Environment steps per run (the same budget for every variant)."""
    grouping: str | None = None
    """Grouping file for the grouped policies (default: the body's groups.json)."""
    grouped_net_arch: list[int] | None = None
    """Per-group hidden widths of the grouped policies (default: train.py's)."""
    full_net_arch: list[int] | None = None
    """Hidden widths of the full policy (default: SB3's 64 64)."""
    eval_every: int = 0
    """Env steps between evaluations (0: budget / 10)."""
    eval_episodes: int = 4
    """Evaluation episodes per checkpoint."""
    eval_seed: int = 100
    """First evaluation reset seed (reference controllers use the same episodes)."""
    frame_skip: int | None = None
    """Physics steps per env step, for every run and the reference controllers (default: the env's)."""
    episode_steps: int | None = None
    """Env steps per episode, for every run and the reference controllers (default: the registered one)."""
    jobs: int = 2
    """Runs at a time (one process each)."""
    out: str = "runs/compare"
    """Output folder (run folders go under <out>/runs)."""
    skip_existing: bool = True
    """Reuse a run whose summary.json already exists."""


def parse_args(argv: list[str] | None = None) -> tuple[Args, list[str]]:
    """This script's flags; any other flags are passed to every train.py run (e.g. --gamma 0.9)."""
    args, extra = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0], return_unknown_args=True)
    bad = [v for v in args.variants if v not in KNOWN_VARIANTS]
    if bad:
        raise SystemExit(f"unknown variant(s) {bad}: choose from {', '.join(KNOWN_VARIANTS)}")
    if args.seeds < 1 or args.steps < 1:
        raise SystemExit(f"--seeds and --steps must be >= 1, got {args.seeds}, {args.steps}")
    return args, list(extra)


def train_command(args: Args, variant: str, seed: int, runs_dir: Path, extra: list[str]) -> tuple[str, list[str]]:
    name = f"{args.env.split('/')[-1]}__{variant}__{seed}"
    cmd = [sys.executable, str(Path(__file__).resolve().parent / "train.py"), "--env", args.env, "--algo", "ppo",
           "--seed", str(seed), "--steps", str(args.steps), "--out", str(runs_dir), "--run-name", name,
           "--no-progress", "--threads", "1", "--eval-every", str(args.eval_every or max(1, args.steps // 10)),
           "--eval-episodes", str(args.eval_episodes), "--eval-seed", str(args.eval_seed)]
    if variant == "full":
        cmd += ["--obs", "full"]
    else:
        cmd += ["--obs", "grouped", "--advantage", variant.split("-", 1)[1]]
        if args.grouping:
            cmd += ["--grouping", args.grouping]
    if args.frame_skip is not None:
        cmd += ["--frame-skip", str(args.frame_skip)]
    if args.episode_steps is not None:
        cmd += ["--episode-steps", str(args.episode_steps)]
    arch = args.full_net_arch if variant == "full" else args.grouped_net_arch
    if arch:
        cmd += ["--net-arch", *map(str, arch)]
    return name, cmd + extra


def run_one(args: Args, variant: str, seed: int, runs_dir: Path, extra: list[str]) -> Path:
    name, cmd = train_command(args, variant, seed, runs_dir, extra)
    run_dir = runs_dir / name
    if args.skip_existing and (run_dir / "summary.json").is_file():
        logging.info("%s: reusing the finished run", name)
        return run_dir
    run_dir.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    with open(run_dir / "stdout.log", "w") as log:
        proc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, env={**os.environ, "OMP_NUM_THREADS": "1"})
    if proc.returncode != 0:
        raise RuntimeError(f"{name} failed (exit {proc.returncode}); see {run_dir / 'stdout.log'}")
    logging.info("%s: done in %.0f s", name, time.perf_counter() - start)
    return run_dir


def eval_curve(eval_csv: Path) -> tuple[np.ndarray, np.ndarray]:
    """Checkpoint steps and deterministic evaluation returns of one run."""
    data = np.genfromtxt(eval_csv, delimiter=",", names=True, ndmin=1)
    return np.asarray(data["step"], dtype=float), np.asarray(data["return_mean"], dtype=float)


def first_reach(steps: np.ndarray, values: np.ndarray, level: float) -> float | None:
    """First checkpoint step with ``values >= level`` (None: never)."""
    hit = np.nonzero(values >= level)[0]
    return float(steps[hit[0]]) if hit.size else None


def _fmt(x: float | None, spec: str = ".2f") -> str:
    return "—" if x is None else format(x, spec)


def _share(x: float | None) -> str:
    """A fraction as a percentage, without a "-0%"."""
    return "—" if x is None else f"{round(100 * x) + 0:d}%"


def _mean_sd(values: list[float], spec: str = ".2f") -> str:
    """``m ± s`` over several seeds; the value and ``(1 seed)`` for one."""
    if len(values) == 1:
        return f"{values[0]:{spec}} (1 seed)"
    return f"{np.mean(values):{spec}} ± {np.std(values):{spec}}"


def reach_text(variant: str, steps: float | None, start: float, level: float, budget: int) -> str:
    if steps is None:
        return f"not reached in {budget:,}"
    if steps == 0:
        return f"0 (starts at {start:.2f}, above {level:.2f})"
    return f"{steps:,.0f} / {budget:,}"


def plot(args: Args, grid: np.ndarray, curves: dict[str, list[np.ndarray]], stats: dict, refs: dict, level: float) -> bytes:
    import io

    fig = Figure(figsize=(7, 4.5))
    ax = fig.add_subplot()
    for v, runs in curves.items():
        c = np.vstack(runs)
        label = f"{v} ({stats[v]['actor_parameters']:,} actor params)"
        ax.plot(grid, c.mean(axis=0), color=COLOURS[v], lw=2, label=label)
        if len(runs) > 1:
            ax.fill_between(grid, c.min(axis=0), c.max(axis=0), color=COLOURS[v], alpha=0.2)
    for name, r in refs.items():
        colour, ls = REFERENCE_STYLE[name]
        ax.axhline(r["mean"], color=colour, ls=ls, lw=1.2, label=f"{name} controller ({r['mean']:.1f})")
    if "full" in curves:
        ax.axhline(level, color=COLOURS["full"], ls=":", lw=0.8)
    ax.set_xlabel("environment steps")
    ax.set_ylabel(f"evaluation return (reset seeds {args.eval_seed}–{args.eval_seed + args.eval_episodes - 1})")
    spread = "1 seed" if args.seeds == 1 else f"{args.seeds} seeds, mean and min–max"
    ax.set_title(f"{args.env} (PPO, {spread})", fontsize=10)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    return buf.getvalue()


def main(argv: list[str] | None = None) -> dict:
    args, extra = parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    out = Path(args.out)
    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    variants = list(dict.fromkeys(args.variants))
    seeds_eval = tuple(range(args.eval_seed, args.eval_seed + args.eval_episodes))
    ref_kwargs = {k: v for k, v in (("frame_skip", args.frame_skip), ("max_episode_steps", args.episode_steps))
                  if v is not None}
    refs = reference_returns(args.env, seeds=seeds_eval, env_kwargs=ref_kwargs)
    logging.info("reference controllers on seeds %s: %s", seeds_eval,
                 ", ".join(f"{k} {v['mean']:.2f}" for k, v in refs.items()))

    jobs = [(v, s) for s in range(args.seeds) for v in variants]
    start = time.perf_counter()
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        dirs = dict(zip(jobs, pool.map(lambda j: run_one(args, j[0], j[1], runs_dir, extra), jobs)))
    logging.info("%d runs in %.0f s", len(jobs), time.perf_counter() - start)

    # every run evaluates at the same checkpoints; interpolate onto the first run's in case a
    # run's last checkpoint differs (PPO's final rollout may overshoot the budget)
    grid = eval_curve(next(iter(dirs.values())) / "eval.csv")[0]
    curves: dict[str, list[np.ndarray]] = {v: [] for v in variants}
    summaries: dict[str, list[dict]] = {v: [] for v in variants}
    rows = ["variant,seed,step,return"]
    for (variant, seed), run_dir in dirs.items():
        x, y = eval_curve(run_dir / "eval.csv")
        curves[variant].append(np.interp(grid, x, y))
        rows += [f"{variant},{seed},{int(s)},{r:.6f}" for s, r in zip(x, y)]
        summaries[variant].append(json.loads((run_dir / "summary.json").read_text()))
    atomic_write_text(out / "curves.csv", "\n".join(rows) + "\n")

    r_zero = refs["zero"]["mean"]
    r_prop = refs["proportional"]["mean"] if "proportional" in refs else None
    stats: dict[str, dict] = {}
    for v in variants:
        c = np.vstack(curves[v])
        finals = c[:, -1]
        stats[v] = dict(
            finals=finals.tolist(), final_mean=float(finals.mean()),
            final_std=float(finals.std()) if len(finals) > 1 else None, best_final=float(finals.max()),
            start_mean=float(c[:, 0].mean()), mean_curve=c.mean(axis=0),
            parameters=int(summaries[v][0]["parameters"]), actor_parameters=int(summaries[v][0]["actor_parameters"]),
            seconds_mean=float(np.mean([s["seconds"] for s in summaries[v]])),
            steps_per_second=float(np.mean([s["steps_per_second"] for s in summaries[v]])),
            advantage_used=summaries[v][0].get("advantage_used"),
            share_of_proportional=(None if r_prop is None else float((finals.max() - r_zero) / (r_prop - r_zero))),
        )
    baseline = "full" if "full" in variants else variants[0]
    level = stats[baseline]["final_mean"]
    for v in variants:
        stats[v]["steps_to_baseline_final"] = first_reach(grid, stats[v]["mean_curve"], level)
        stats[v]["seeds_steps_to_baseline_final"] = [first_reach(grid, c, level) for c in curves[v]]
    atomic_write_bytes(out / "curves.png", plot(args, grid, curves, stats, refs, level))

    command = "python scripts/compare.py " + " ".join(argv if argv is not None else sys.argv[1:])
    seeds_word = "1 seed" if args.seeds == 1 else f"{args.seeds} seeds"
    lines = [
        f"| policy | final eval return ({seeds_word}) | best run: share of zero → proportional | "
        f"steps to reach {baseline}'s final | parameters (total) | parameters (actor) | wall s / run | train steps/s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for v in variants:
        s = stats[v]
        lines.append(
            f"| {v} | {_mean_sd(s['finals'])} | {_share(s['share_of_proportional'])} | "
            f"{reach_text(v, s['steps_to_baseline_final'], s['start_mean'], level, args.steps)} | "
            f"{s['parameters']:,} | {s['actor_parameters']:,} | {s['seconds_mean']:.0f} | {s['steps_per_second']:.0f} |"
        )
    for name, r in refs.items():
        share = None if r_prop is None else (r["mean"] - r_zero) / (r_prop - r_zero)
        lines.append(f"| *{name} controller* (no learning) | {r['mean']:.2f} | {_share(share)} | | | | | |")
    notes = [""]
    for v in variants:
        if v == baseline:
            continue
        g, f = stats[v], stats[baseline]
        ratio = (g["steps_to_baseline_final"] / f["steps_to_baseline_final"]
                 if g["steps_to_baseline_final"] and f["steps_to_baseline_final"] else None)
        stats[v]["ratio_steps"] = ratio
        stats[v]["ratio_actor_parameters"] = g["actor_parameters"] / f["actor_parameters"]
        if g["steps_to_baseline_final"] == 0:
            reach = (f"starts above {baseline}'s final return ({g['start_mean']:.2f} ≥ {level:.2f}), "
                     "so steps-to-reach measures nothing here")
        elif g["steps_to_baseline_final"] is None:
            reach = f"never reaches {baseline}'s final return ({level:.2f}) within {args.steps:,} steps"
        else:
            reach = (f"reaches {baseline}'s final return ({level:.2f}) after {g['steps_to_baseline_final']:,.0f} steps"
                     + (f", {ratio:.2f} of the {f['steps_to_baseline_final']:,.0f} {baseline} needs" if ratio else ""))
        notes.append(f"- {v}: {g['actor_parameters'] / f['actor_parameters']:.2f} of {baseline}'s actor parameters; "
                     f"{reach} (per seed: {g['seeds_steps_to_baseline_final']}).")
        if g["advantage_used"] and g["advantage_used"] != v.split("-", 1)[-1] and v != "grouped-joint":
            notes.append(f"  (the env's reward does not split per muscle: {v} ran with the {g['advantage_used']} advantage)")
    for v in variants:
        if stats[v]["mean_curve"][-1] <= stats[v]["mean_curve"][0]:
            notes.append(f"- Warning: {v}'s final return is not above its initial one ({stats[v]['mean_curve'][0]:.2f}): "
                         "it did not learn within the budget" + (", so 'steps to reach' is not a measure of learning "
                                                                  "speed." if v == baseline else "."))
    refs_text = ", ".join(f"{k} {v['mean']:.2f}" for k, v in refs.items())
    notes += [
        f"- Curves: deterministic return on reset seeds {seeds_eval[0]}–{seeds_eval[-1]} at {len(grid)} checkpoints; "
        + ("one seed per variant (no spread)." if args.seeds == 1 else f"± is the std over {args.seeds} seeds.")
        + f" Reference controllers on the same episodes: {refs_text}. Train steps/s exclude the evaluations.",
        f"- Command: `{command}`",
    ]
    atomic_write_text(out / "results.md", "\n".join(lines + notes) + "\n")
    result = {v: {k: (val.tolist() if isinstance(val, np.ndarray) else val) for k, val in stats[v].items()} for v in variants}
    result.update(references=refs, baseline=baseline, args=dataclasses.asdict(args), train_args=extra,
                  grid=grid.tolist(), command=command, load_average=list(os.getloadavg()))
    atomic_write_json(out / "results.json", result)
    print("\n".join(lines + notes))  # a script: the table is its output
    return result


if __name__ == "__main__":
    main()
