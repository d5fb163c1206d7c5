"""Grouped vs full policy on one env: K seeds each, the same step budget, one table and one figure.

Every run is ``scripts/train.py`` in its own process (``--jobs`` at a time, one torch thread
each). Learning curves are deterministic evaluations every ``--eval-every`` env steps on the
same ``--eval-episodes`` episodes (fixed reset seeds, hence the same Pose targets) for every
run and checkpoint: training-episode returns are dominated by how hard each random target is.
Outputs in ``<out>/``:

* ``curves.csv``   — ``variant, seed, step, return`` (evaluation curve of every run),
* ``curves.png``   — mean over seeds and min–max spread, per variant,
* ``results.md``   — final return (last evaluation; mean ± std over seeds), env steps each policy
  needs to reach the full policy's final return (first checkpoint of the seed-mean curve at or
  above it), parameters, wall time,
* ``results.json`` — the same numbers, plus the exact command.

Example::

    python scripts/compare.py --env musclegym/MusashiPose-v0 --seeds 3 --steps 60000 --out runs/compare
"""
from __future__ import annotations

import argparse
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from train import dataclass_parser  # noqa: E402  (same folder; argparse-from-dataclass helper)

from musclegym.io import atomic_write_json, atomic_write_text  # noqa: E402

VARIANTS = ("full", "grouped")


@dataclass
class Args:
    env: str = "musclegym/MusashiPose-v0"
    """Gymnasium id of the musclegym environment."""
    algo: str = "ppo"
    """Learning algorithm for both variants: ppo or sac."""
    seeds: int = 3
    """Number of seeds per variant (seeds 0 .. K-1)."""
    steps: int = 60_000
    """Environment steps per run (the same budget for both variants)."""
    grouping: str | None = None
    """Grouping file for the grouped policy (default: the body's groups.json)."""
    grouped_net_arch: list[int] | None = None
    """Per-group hidden widths of the grouped policy (default: train.py's)."""
    full_net_arch: list[int] | None = None
    """Hidden widths of the full policy (default: SB3's 64 64)."""
    n_steps: int = 2048
    """PPO rollout length per update."""
    eval_every: int = 0
    """Env steps between evaluations (0: budget / 8)."""
    eval_episodes: int = 4
    """Evaluation episodes per checkpoint."""
    jobs: int = 2
    """Runs at a time (one process each)."""
    out: str = "runs/compare"
    """Output folder (run folders go under <out>/runs)."""
    skip_existing: bool = True
    """Reuse a run whose summary.json already exists."""


def parse_args(argv: list[str] | None = None) -> tuple[Args, list[str]]:
    """The dataclass's flags; any other flags are passed to every train.py run (e.g. --gamma 0.9)."""
    parser = dataclass_parser(Args, __doc__.split("\n\n")[0], epilog="Other flags are passed on to scripts/train.py.")
    known, extra = parser.parse_known_args(argv)
    return Args(**vars(known)), extra


def run_one(args: Args, variant: str, seed: int, runs_dir: Path, extra: list[str]) -> Path:
    name = f"{args.env.split('/')[-1]}__{args.algo}_{variant}__{seed}"
    run_dir = runs_dir / name
    if args.skip_existing and (run_dir / "summary.json").is_file():
        return run_dir
    cmd = [sys.executable, str(Path(__file__).resolve().parent / "train.py"), "--env", args.env, "--algo", args.algo,
           "--obs", variant, "--seed", str(seed), "--steps", str(args.steps), "--out", str(runs_dir),
           "--run-name", name, "--n-steps", str(args.n_steps), "--no-progress", "--threads", "1",
           "--eval-every", str(args.eval_every or max(1, args.steps // 8)), "--eval-episodes", str(args.eval_episodes)]
    if variant == "grouped" and args.grouping:
        cmd += ["--grouping", args.grouping]
    arch = args.grouped_net_arch if variant == "grouped" else args.full_net_arch
    if arch:
        cmd += ["--net-arch", *map(str, arch)]
    cmd += extra
    run_dir.mkdir(parents=True, exist_ok=True)
    with open(run_dir / "stdout.log", "w") as log:
        subprocess.run(cmd, check=True, stdout=log, stderr=subprocess.STDOUT, env={**os.environ, "OMP_NUM_THREADS": "1"})
    return run_dir


def eval_curve(eval_csv: Path) -> tuple[np.ndarray, np.ndarray]:
    """Checkpoint steps and deterministic evaluation returns of one run."""
    data = np.genfromtxt(eval_csv, delimiter=",", names=True, ndmin=1)
    return np.asarray(data["step"], dtype=float), np.asarray(data["return_mean"], dtype=float)


def first_reach(steps: np.ndarray, values: np.ndarray, level: float) -> float | None:
    hit = np.nonzero(values >= level)[0]
    return float(steps[hit[0]]) if hit.size else None


def main(argv: list[str] | None = None) -> dict:
    args, extra = parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    out = Path(args.out)
    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)

    jobs = [(v, s) for s in range(args.seeds) for v in VARIANTS]
    start = time.perf_counter()
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        dirs = dict(zip(jobs, pool.map(lambda j: run_one(args, j[0], j[1], runs_dir, extra), jobs)))
    logging.info("%d runs in %.0f s", len(jobs), time.perf_counter() - start)

    # every run evaluates at the same checkpoints; interpolate onto the first run's in case a
    # run's last checkpoint differs (PPO's final rollout may overshoot the budget)
    grid = eval_curve(next(iter(dirs.values())) / "eval.csv")[0]
    curves: dict[str, list[np.ndarray]] = {v: [] for v in VARIANTS}
    rows = ["variant,seed,step,return"]
    summaries: dict[str, list[dict]] = {v: [] for v in VARIANTS}
    for (variant, seed), run_dir in dirs.items():
        x, y = eval_curve(run_dir / "eval.csv")
        curve = np.interp(grid, x, y)
        curves[variant].append(curve)
        rows += [f"{variant},{seed},{int(s)},{r:.6f}" for s, r in zip(x, y)]
        summaries[variant].append(json.loads((run_dir / "summary.json").read_text()))
    atomic_write_text(out / "curves.csv", "\n".join(rows) + "\n")

    stats: dict[str, dict] = {}
    for v in VARIANTS:
        c = np.vstack(curves[v])
        finals = c[:, -1]
        evals = [s["eval_return_mean"] for s in summaries[v] if s["eval_return_mean"] is not None]
        stats[v] = dict(
            final_mean=float(finals.mean()), final_std=float(finals.std()),
            eval_mean=float(np.mean(evals)) if evals else None, eval_std=float(np.std(evals)) if evals else None,
            parameters=int(summaries[v][0]["parameters"]), actor_parameters=int(summaries[v][0]["actor_parameters"]),
            seconds_mean=float(np.mean([s["seconds"] for s in summaries[v]])),
            mean_curve=c.mean(axis=0),
        )
    level = stats["full"]["final_mean"]
    for v in VARIANTS:
        stats[v]["steps_to_full_final"] = first_reach(grid, stats[v]["mean_curve"], level)
        stats[v]["seeds_steps_to_full_final"] = [first_reach(grid, c, level) for c in curves[v]]

    # figure
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for v, colour in zip(VARIANTS, ("tab:gray", "tab:blue")):
        c = np.vstack(curves[v])
        ax.plot(grid, c.mean(axis=0), color=colour, label=f"{v} ({stats[v]['actor_parameters']:,} actor params)")
        ax.fill_between(grid, c.min(axis=0), c.max(axis=0), color=colour, alpha=0.2)
    ax.axhline(level, color="tab:gray", ls=":", lw=1)
    ax.set_xlabel("environment steps")
    ax.set_ylabel(f"evaluation return ({args.eval_episodes} fixed episodes)")
    ax.set_title(f"{args.env} ({args.algo.upper()}, {args.seeds} seeds, mean and min-max)")
    ax.legend()
    fig.tight_layout()
    tmp = out / ".curves.png.tmp.png"
    fig.savefig(tmp, dpi=120)
    os.replace(tmp, out / "curves.png")
    plt.close(fig)

    improved = {v: bool(stats[v]["mean_curve"][-1] > stats[v]["mean_curve"][0]) for v in VARIANTS}
    command = "python scripts/compare.py " + " ".join(argv if argv is not None else sys.argv[1:])

    def fmt(x, spec=".2f"):
        return "—" if x is None else format(x, spec)

    lines = [
        "| policy | final eval return | final eval return (separate run of the final model) | steps to reach full's final | parameters (total) | parameters (actor) | wall s / run |",
        "|---|---|---|---|---|---|---|",
    ]
    for v in VARIANTS:
        s = stats[v]
        lines.append(
            f"| {v} | {s['final_mean']:.2f} ± {s['final_std']:.2f} | {fmt(s['eval_mean'])} ± {fmt(s['eval_std'])} | "
            f"{fmt(s['steps_to_full_final'], ',.0f')} / {args.steps:,} | {s['parameters']:,} | {s['actor_parameters']:,} | "
            f"{s['seconds_mean']:.0f} |"
        )
    g, f = stats["grouped"], stats["full"]
    ratio_steps = (g["steps_to_full_final"] / f["steps_to_full_final"]
                   if g["steps_to_full_final"] is not None and f["steps_to_full_final"] else None)
    notes = [
        "",
        f"Grouped/full: actor parameters {g['actor_parameters'] / f['actor_parameters']:.3f}, "
        f"total parameters {g['parameters'] / f['parameters']:.3f}, "
        f"steps to reach the full policy's final return {fmt(ratio_steps, '.3f')} of the full policy's "
        f"({fmt(None if g['steps_to_full_final'] is None else g['steps_to_full_final'] / args.steps, '.3f')} of the budget) "
        f"(per seed: {g['seeds_steps_to_full_final']}).",
        f"Curves: deterministic return on {args.eval_episodes} fixed episodes at {len(grid)} checkpoints; "
        f"± is the std over {args.seeds} seeds. Wall time includes the evaluations.",
        f"Command: `{command}`",
    ]
    for v in VARIANTS:
        if not improved[v]:
            notes.insert(2, f"Warning: the {v} policy's final return is not above its initial one "
                            f"({stats[v]['mean_curve'][0]:.2f}): it did not learn within the budget"
                            + (", so 'steps to reach' is not a measure of learning speed." if v == "full" else "."))
    atomic_write_text(out / "results.md", "\n".join(lines + notes) + "\n")
    result = {v: {k: (val.tolist() if isinstance(val, np.ndarray) else val) for k, val in stats[v].items()} for v in VARIANTS}
    result.update(improved=improved, args=dataclasses.asdict(args), train_args=extra, grid=grid.tolist(), command=command,
                  ratio_actor_parameters=g["actor_parameters"] / f["actor_parameters"], ratio_steps=ratio_steps)
    atomic_write_json(out / "results.json", result)
    print("\n".join(lines + notes))  # a script: the table is its output
    return result


if __name__ == "__main__":
    main()
