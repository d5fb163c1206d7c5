"""Learners on one env: K seeds each, the same step budget, one table and one figure.

A variant is a named set of ``scripts/train.py`` flags. Built in (``--variants``):

| variant | what learns |
|---|---|
| ``full`` | SB3's PPO, one dense policy over the muscle activations |
| ``grouped-shared`` / ``grouped-per_group`` | GroupedPPO, per-group networks, the shared or per-group advantage |
| ``grouped-joint`` | SB3's PPO over the per-group policy (one joint ratio) |
| ``commands`` | per-group networks over group commands (GroupCommandAction), shared advantage |
| ``commands-full`` | one dense policy over the same group commands |
| ``commands-random`` / ``commands-singletons`` | ``commands`` on random groups of the same sizes / one muscle per group |
| ``commands-precision`` | ``commands`` trained with Reach's per-hand precision term (``--train-env-kwarg precision_weight=0.5``; evaluated without it) |
| ``commands-site99`` | ``commands`` with finer commands where a Reach task is: PCA variance 0.99 for the groups that move the hand sites, 0.5 (one direction command) for the others |
| ``sac-full`` / ``sac-commands`` | SAC, dense policy over activations / per-group actor over group commands |

``NAME=FLAGS`` defines a variant on the spot (``"full-lr3e-4=--obs full --learning-rate 3e-4"``).
Every run is ``scripts/train.py`` in its own process (``--jobs`` at a time, one torch thread
each); flags this script does not know are passed on to every run (e.g. ``--gamma 0.95``), the
variant's own flags after them. Learning curves are deterministic evaluations on the same
episodes (reset seeds ``--eval-seed`` .. ``+ --eval-episodes − 1``, default 100–119) for every
run and checkpoint. The reference controllers of :mod:`grouping.learn.baselines` (zero, uniform
random, per-muscle proportional, the model-based target-posture oracle) run on the same
episodes and are drawn as horizontal lines. Outputs in ``<out>/``:

* ``curves.csv``   — ``variant, seed, step, return, success`` of every run's evaluations,
* ``curves.png``   — return and success rate: mean over seeds and min–max spread per variant,
  reference lines,
* ``results.md``   — per variant: final return and success (last evaluation; mean ± std over
  seeds), the best run's share of the way from zero activation to the top reference (the
  oracle, else the proportional controller), env steps to reach the baseline's final return
  (first checkpoint of the seed-mean curve at or above it; the baseline is ``--baseline``, by
  default the first variant), actions per muscle, parameters, wall time, training env steps/s,
* ``results.json`` — the same numbers, plus the exact command,
* ``references.json`` — the reference controllers' returns, with the env, its keywords and the
  episodes they ran on; a later invocation into the same folder with the same env, keywords,
  episodes and controllers reuses them (as it reuses finished runs) instead of running them again.

Example::

    python scripts/compare.py --env musclegym/MusashiReach-v1 --variants full commands --seeds 3 \\
        --steps 300000 --out runs/compare_reach
"""
from __future__ import annotations

import dataclasses
import io
import json
import logging
import os
import shlex
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tyro
from matplotlib.figure import Figure

from grouping.learn.baselines import REFERENCE_CONTROLLERS, reference_returns
from grouping.learn.runs import eval_curve
from musclegym.io import atomic_write_bytes, atomic_write_json, atomic_write_text, parse_key_values

_COMMANDS = ["--obs", "grouped", "--advantage", "shared", "--action-space", "commands"]
#: Built-in variants: name → scripts/train.py flags.
VARIANT_FLAGS: dict[str, list[str]] = {
    "full": ["--obs", "full"],
    "grouped-shared": ["--obs", "grouped", "--advantage", "shared"],
    "grouped-per_group": ["--obs", "grouped", "--advantage", "per_group"],
    "grouped-joint": ["--obs", "grouped", "--advantage", "joint"],
    "commands": _COMMANDS,
    "commands-full": ["--obs", "full", "--action-space", "commands"],
    "commands-random": [*_COMMANDS, "--grouping-control", "random"],
    "commands-singletons": [*_COMMANDS, "--grouping-control", "singletons"],
    "commands-precision": [*_COMMANDS, "--train-env-kwarg", "precision_weight=0.5"],
    "commands-site99": [*_COMMANDS, "--command-variance", "0.5", "--site-command-variance", "0.99"],
    "sac-full": ["--algo", "sac", "--obs", "full"],
    "sac-commands": ["--algo", "sac", "--obs", "grouped", "--action-space", "commands"],
}
DEFAULT_VARIANTS = ("full", "grouped-shared", "grouped-per_group")
REFERENCE_STYLE = {"zero": ("black", "--"), "random": ("tab:red", ":"), "proportional": ("tab:green", "-."),
                   "oracle": ("tab:purple", "-")}


@dataclass
class Args:
    env: str = "musclegym/MusashiPose-v0"
    """Gymnasium id of the musclegym environment."""
    body: str | None = None
    """Body of a generic id (musclegym/Pose-v0, Reach-v1): a bundled name or an MJCF path (runs and references)."""
    hand_sites: list[str] | None = None
    """Reach tasks: the sites to bring to targets (runs and references)."""
    env_kwarg: list[str] = field(default_factory=list)
    """More env keywords KEY=VALUE (runs and references; see train.py)."""
    variants: tuple[str, ...] = DEFAULT_VARIANTS
    """Variants to run: built-in names (see the module docstring) or NAME=FLAGS."""
    baseline: str | None = None
    """Variant the others are measured against (default: the first one)."""
    seeds: int = 3
    """Number of seeds per variant (seeds first_seed .. first_seed + K - 1)."""
    first_seed: int = 0
    """First seed (e.g. 3 for development seeds kept apart from the report seeds 0-2)."""
    steps: int = 300_000
    """Environment steps per run (the same budget for every variant)."""
    grouping: str | None = None
    """Grouping file for the grouped policies and commands (default: the body's groups.json)."""
    eval_every: int = 0
    """Env steps between evaluations (0: budget / 10)."""
    eval_episodes: int = 20
    """Evaluation episodes per checkpoint."""
    eval_seed: int = 100
    """First evaluation reset seed (reference controllers use the same episodes)."""
    frame_skip: int | None = None
    """Physics steps per env step, for every run and the reference controllers (default: the env's)."""
    episode_steps: int | None = None
    """Env steps per episode, for every run and the reference controllers (default: the registered one)."""
    references: tuple[str, ...] = REFERENCE_CONTROLLERS
    """Reference controllers to evaluate (zero, random, proportional, oracle)."""
    jobs: int = 2
    """Runs at a time (one process each)."""
    out: str = "runs/compare"
    """Output folder (run folders go under <out>/runs)."""
    skip_existing: bool = True
    """Reuse a run whose summary.json already exists."""


def parse_variants(specs: tuple[str, ...]) -> dict[str, list[str]]:
    """``{name: train.py flags}`` of built-in names and ``NAME=FLAGS`` definitions, in order."""
    out: dict[str, list[str]] = {}
    for spec in specs:
        name, sep, flags = spec.partition("=")
        name = name.strip()
        if sep:
            if not name or "/" in name:
                raise SystemExit(f"variant {spec!r}: NAME=FLAGS needs a name without '/'")
            out[name] = shlex.split(flags)
        elif name in VARIANT_FLAGS:
            out[name] = list(VARIANT_FLAGS[name])
        else:
            raise SystemExit(f"unknown variant {name!r}: choose from {', '.join(VARIANT_FLAGS)} or define NAME=FLAGS")
    return out


def parse_args(argv: list[str] | None = None) -> tuple[Args, dict[str, list[str]], list[str]]:
    """This script's flags, the variants' flags; any other flags go to every train.py run."""
    args, extra = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0], return_unknown_args=True)
    variants = parse_variants(args.variants)
    if args.seeds < 1 or args.steps < 1:
        raise SystemExit(f"--seeds and --steps must be >= 1, got {args.seeds}, {args.steps}")
    if args.first_seed < 0:
        raise SystemExit(f"--first-seed must be >= 0, got {args.first_seed}")
    if args.baseline is not None and args.baseline not in variants:
        raise SystemExit(f"--baseline {args.baseline!r} is not one of the variants {list(variants)}")
    bad = [r for r in args.references if r not in REFERENCE_CONTROLLERS]
    if bad:
        raise SystemExit(f"unknown reference controller(s) {bad}: choose from {', '.join(REFERENCE_CONTROLLERS)}")
    return args, variants, list(extra)


def env_flags(args: Args) -> list[str]:
    """The env flags every run shares (body, sites, keywords, control period, episode length)."""
    flags: list[str] = []
    if args.body is not None:
        flags += ["--body", args.body]
    if args.hand_sites:
        flags += ["--hand-sites", *args.hand_sites]
    if args.env_kwarg:
        flags += ["--env-kwarg", *args.env_kwarg]
    if args.frame_skip is not None:
        flags += ["--frame-skip", str(args.frame_skip)]
    if args.episode_steps is not None:
        flags += ["--episode-steps", str(args.episode_steps)]
    return flags


def reference_env_kwargs(args: Args) -> dict:
    """``gym.make`` keywords of the reference controllers' env: what every run gets."""
    kwargs: dict = {}
    if args.body is not None:
        kwargs["body"] = args.body
    if args.hand_sites:
        kwargs["hand_sites"] = list(args.hand_sites)
    try:
        kwargs.update(parse_key_values(args.env_kwarg))
    except ValueError as err:
        raise SystemExit(str(err)) from None
    if args.frame_skip is not None:
        kwargs["frame_skip"] = args.frame_skip
    if args.episode_steps is not None:
        kwargs["max_episode_steps"] = args.episode_steps
    if "Pose" in args.env:
        kwargs["observe_error"] = True  # as train.py (the references do not read it; same env)
    return kwargs


def train_command(args: Args, name: str, flags: list[str], seed: int, runs_dir: Path,
                  extra: list[str]) -> tuple[str, list[str]]:
    run_name = f"{args.env.split('/')[-1]}__{name}__{seed}"
    cmd = [sys.executable, str(Path(__file__).resolve().parent / "train.py"), "--env", args.env,
           "--seed", str(seed), "--steps", str(args.steps), "--out", str(runs_dir), "--run-name", run_name,
           "--no-progress", "--threads", "1", "--eval-every", str(args.eval_every or max(1, args.steps // 10)),
           "--eval-episodes", str(args.eval_episodes), "--eval-seed", str(args.eval_seed), *env_flags(args)]
    uses_groups = any(f in flags for f in ("grouped", "commands"))
    if args.grouping and uses_groups:
        cmd += ["--grouping", args.grouping]
    return run_name, cmd + extra + flags


def run_one(args: Args, name: str, flags: list[str], seed: int, runs_dir: Path, extra: list[str]) -> Path:
    run_name, cmd = train_command(args, name, flags, seed, runs_dir, extra)
    run_dir = runs_dir / run_name
    if args.skip_existing and (run_dir / "summary.json").is_file():
        logging.info("%s: reusing the finished run", run_name)
        return run_dir
    run_dir.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    with open(run_dir / "stdout.log", "w") as log:
        proc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, env={**os.environ, "OMP_NUM_THREADS": "1"})
    if proc.returncode != 0:
        raise RuntimeError(f"{run_name} failed (exit {proc.returncode}); see {run_dir / 'stdout.log'}")
    logging.info("%s: done in %.0f s", run_name, time.perf_counter() - start)
    return run_dir


def reached_text(reached: list[float | None]) -> str:
    """`` (reached 85 %)``: the final evaluation's episodes with success at some step, when every run recorded it."""
    if not reached or any(r is None for r in reached):
        return ""
    return f" (reached {100 * float(np.mean(reached)):.0f} %)"


def first_reach(steps: np.ndarray, values: np.ndarray, level: float) -> float | None:
    """First checkpoint step with ``values >= level`` (None: never)."""
    hit = np.nonzero(values >= level)[0]
    return float(steps[hit[0]]) if hit.size else None


def _fmt(x: float | None, spec: str = ".2f") -> str:
    return "—" if x is None else format(x, spec)


def _share(x: float | None) -> str:
    """A fraction as a percentage, without a "-0%"."""
    return "—" if x is None else f"{round(100 * x) + 0:d}%"


def _mean_sd(values: list[float], spec: str = ".2f", unit: str = "") -> str:
    """``m ± s`` (then ``unit``) over several seeds; the value, ``unit`` and ``(1 seed)`` for one."""
    if len(values) == 1:
        return f"{values[0]:{spec}}{unit} (1 seed)"
    return f"{np.mean(values):{spec}} ± {np.std(values):{spec}}{unit}"


def reach_text(steps: float | None, start: float, level: float, budget: int) -> str:
    if steps is None:
        return f"not reached in {budget:,}"
    if steps == 0:
        return f"0 (starts at {start:.2f}, above {level:.2f})"
    return f"{steps:,.0f} / {budget:,}"


def plot(args: Args, grid: np.ndarray, curves: dict, successes: dict, stats: dict, refs: dict) -> bytes:
    fig = Figure(figsize=(12, 4.5))
    ax_r, ax_s = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    colours = {v: f"C{k % 10}" for k, v in enumerate(curves)}
    for v in curves:
        label = f"{v} ({stats[v]['actor_parameters']:,} actor params, {stats[v]['actions_per_muscle']:.2f} actions/muscle)"
        for ax, data in ((ax_r, curves[v]), (ax_s, successes[v])):
            c = np.vstack(data)
            ax.plot(grid, c.mean(axis=0), color=colours[v], lw=2, label=label)
            if len(data) > 1:
                ax.fill_between(grid, c.min(axis=0), c.max(axis=0), color=colours[v], alpha=0.2)
    for name, r in refs.items():
        colour, ls = REFERENCE_STYLE[name]
        ax_r.axhline(r["mean"], color=colour, ls=ls, lw=1.2, label=f"{name} controller ({r['mean']:.1f})")
        ax_s.axhline(r["success"], color=colour, ls=ls, lw=1.2, label=f"{name} controller ({r['success']:.0%})")
    seeds = f"reset seeds {args.eval_seed}–{args.eval_seed + args.eval_episodes - 1}"
    ax_r.set_ylabel(f"evaluation return ({seeds})")
    ax_s.set_ylabel("success rate (at the episode's end)")
    ax_s.set_ylim(-0.03, 1.03)
    spread = "1 seed" if args.seeds == 1 else f"{args.seeds} seeds, mean and min–max"
    for ax in (ax_r, ax_s):
        ax.set_xlabel("environment steps")
        ax.grid(alpha=0.3)
    body = f" body={Path(args.body).name}" if args.body else ""  # the file name: a long path would not fit
    ax_r.set_title(f"{args.env}{body} ({spread})", fontsize=10)
    ax_r.legend(fontsize=6.5, loc="best")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    return buf.getvalue()


def cached_references(args: Args, out: Path, seeds: tuple[int, ...]) -> dict:
    """The reference controllers' returns on ``seeds``: from ``<out>/references.json`` when it was
    written for the same env, keywords, episodes and controllers, else run and written there."""
    key = {"env": args.env, "env_kwargs": reference_env_kwargs(args), "seeds": list(seeds),
           "controllers": list(args.references)}
    path = out / "references.json"
    if path.exists():
        try:
            cached = json.loads(path.read_text())
        except json.JSONDecodeError:
            cached = {}
        if "references" in cached and {k: cached.get(k) for k in key} == json.loads(json.dumps(key)):
            logging.info("reference controllers: reusing %s", path)
            return cached["references"]
    refs = reference_returns(args.env, seeds=seeds, env_kwargs=key["env_kwargs"], controllers=args.references)
    atomic_write_json(path, {**key, "references": refs})
    return refs


def main(argv: list[str] | None = None) -> dict:
    args, variants, extra = parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    out = Path(args.out)
    runs_dir = out / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    seeds_eval = tuple(range(args.eval_seed, args.eval_seed + args.eval_episodes))
    refs = cached_references(args, out, seeds_eval)
    logging.info("reference controllers on seeds %s: %s", seeds_eval,
                 ", ".join(f"{k} {v['mean']:.2f} ({v['success']:.0%})" for k, v in refs.items()))

    jobs = [(v, s) for s in range(args.first_seed, args.first_seed + args.seeds) for v in variants]
    start = time.perf_counter()
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        dirs = dict(zip(jobs, pool.map(lambda j: run_one(args, j[0], variants[j[0]], j[1], runs_dir, extra), jobs)))
    logging.info("%d runs in %.0f s", len(jobs), time.perf_counter() - start)

    # every run evaluates at the same checkpoints; interpolate onto the first run's in case a
    # run's last checkpoint differs (PPO's final rollout may overshoot the budget)
    grid = eval_curve(next(iter(dirs.values())) / "eval.csv")[0]
    curves: dict[str, list[np.ndarray]] = {v: [] for v in variants}
    successes: dict[str, list[np.ndarray]] = {v: [] for v in variants}
    summaries: dict[str, list[dict]] = {v: [] for v in variants}
    rows = ["variant,seed,step,return,success"]
    for (variant, seed), run_dir in dirs.items():
        x, y, s = eval_curve(run_dir / "eval.csv")
        curves[variant].append(np.interp(grid, x, y))
        successes[variant].append(np.interp(grid, x, s))
        rows += [f"{variant},{seed},{int(a)},{r:.6f},{b:.4f}" for a, r, b in zip(x, y, s)]
        summaries[variant].append(json.loads((run_dir / "summary.json").read_text()))
    atomic_write_text(out / "curves.csv", "\n".join(rows) + "\n")

    r_zero = refs["zero"]["mean"] if "zero" in refs else None
    top = "oracle" if "oracle" in refs else "proportional" if "proportional" in refs else None
    r_top = refs[top]["mean"] if top else None

    def share(x: float) -> float | None:
        return None if r_top is None or r_zero is None else float((x - r_zero) / (r_top - r_zero))

    stats: dict[str, dict] = {}
    for v in variants:
        c, sc = np.vstack(curves[v]), np.vstack(successes[v])
        finals = c[:, -1]
        first = summaries[v][0]
        stats[v] = dict(
            flags=variants[v], finals=finals.tolist(), final_mean=float(finals.mean()),
            final_std=float(finals.std()) if len(finals) > 1 else None, best_final=float(finals.max()),
            success_finals=sc[:, -1].tolist(), success_mean=float(sc[:, -1].mean()),
            # success at some step of the final evaluation's episodes (runs from before it was recorded: None)
            reached_finals=[s.get("eval_reached") for s in summaries[v]],
            start_mean=float(c[:, 0].mean()), mean_curve=c.mean(axis=0),
            parameters=int(first["parameters"]), actor_parameters=int(first["actor_parameters"]),
            actions=int(first.get("n_actions", 0)), muscles=int(first.get("n_muscles", 0)),
            actions_per_muscle=(first.get("n_actions", 0) / first["n_muscles"]) if first.get("n_muscles") else 1.0,
            seconds_mean=float(np.mean([s["seconds"] for s in summaries[v]])),
            steps_per_second=float(np.mean([s["steps_per_second"] for s in summaries[v]])),
            advantage_used=first.get("advantage_used"),
            share_of_top=share(float(finals.max())), share_of_top_mean=share(float(finals.mean())),
        )
    baseline = args.baseline or next(iter(variants))
    level = stats[baseline]["final_mean"]
    for v in variants:
        stats[v]["steps_to_baseline_final"] = first_reach(grid, stats[v]["mean_curve"], level)
        stats[v]["seeds_steps_to_baseline_final"] = [first_reach(grid, c, level) for c in curves[v]]
    atomic_write_bytes(out / "curves.png", plot(args, grid, curves, successes, stats, refs))

    command = "python scripts/compare.py " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    seeds_word = "1 seed" if args.seeds == 1 else f"{args.seeds} seeds"
    reached_header = " (reached at some step)" if any(reached_text(stats[v]["reached_finals"]) for v in variants) else ""
    lines = [
        f"| policy | final eval return ({seeds_word}) | final success{reached_header} | share of zero → {top or '—'} (mean; best run) | "
        f"steps to reach {baseline}'s final | actions / muscle | parameters (total) | parameters (actor) | "
        "wall s / run | train steps/s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for v in variants:
        s = stats[v]
        lines.append(
            f"| {v} | {_mean_sd(s['finals'])} | {_mean_sd([100 * x for x in s['success_finals']], '.0f', ' %')}"
            f"{reached_text(s['reached_finals'])} | "
            f"{_share(s['share_of_top_mean'])}; {_share(s['share_of_top'])} | "
            f"{reach_text(s['steps_to_baseline_final'], s['start_mean'], level, args.steps)} | "
            f"{s['actions_per_muscle']:.2f} | {s['parameters']:,} | {s['actor_parameters']:,} | "
            f"{s['seconds_mean']:.0f} | {s['steps_per_second']:.0f} |"
        )
    for name, r in refs.items():
        lines.append(f"| *{name} controller* (no learning) | {r['mean']:.2f} | {100 * r['success']:.0f} % | "
                     f"{_share(share(r['mean']))} | | | | | | |")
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
        wanted = "per_group" if "per_group" in " ".join(g["flags"]) else None
        if wanted and g["advantage_used"] and g["advantage_used"] != wanted:
            notes.append(f"  (the env's reward does not split per muscle: {v} ran with the {g['advantage_used']} advantage)")
    for v in variants:
        if stats[v]["mean_curve"][-1] <= stats[v]["mean_curve"][0]:
            notes.append(f"- Warning: {v}'s final return is not above its initial one ({stats[v]['mean_curve'][0]:.2f}): "
                         "it did not learn within the budget" + (", so 'steps to reach' is not a measure of learning "
                                                                  "speed." if v == baseline else "."))
    refs_text = ", ".join(f"{k} {v['mean']:.2f} ({100 * v['success']:.0f} %)" for k, v in refs.items())
    notes += [
        f"- Curves: deterministic return and success on reset seeds {seeds_eval[0]}–{seeds_eval[-1]} at {len(grid)} "
        "checkpoints; " + ("one seed per variant (no spread)." if args.seeds == 1 else f"± is the std over {args.seeds} seeds.")
        + f" Reference controllers on the same episodes: {refs_text}. Train steps/s exclude the evaluations.",
        "- Variants: " + "; ".join(f"{v} = `{' '.join(flags)}`" for v, flags in variants.items()),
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
