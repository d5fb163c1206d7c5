"""Development tool: learning curves of sets of runs on one step axis, such as runs continued with ``train.py --init-from`` after their sources (issue 14).

Each ``--curves LABEL=RUN_DIR ...`` names a set of scripts/train.py run folders (one per seed,
matched to each other by the seed in their ``summary.json``); each folder's ``eval.csv`` holds
its evaluation curve. A continued run's curve starts at its source's step count, so the sources
(0 → N steps) and their continuations (N → N + M) draw on one step axis. For every set it prints
the final evaluation per seed, their mean ± std, the mean success and, with ``--references``
(compare.py's ``references.json``: the reference controllers on the same evaluation episodes),
the share of the way from zero activation to ``--towards`` (the oracle; Pose's goal is stated
toward the proportional controller). Writes a PNG (mean and min–max over
seeds) and, with ``--table``, the table (markdown, with the command that made it)::

    python scripts/dev/continued_curves.py --curves "default=runs/a_s*/runs/*" "widened=runs/w/runs_0.99/*" \\
        --references runs/a_s0/references.json --out out/continued.png
"""
from __future__ import annotations

import glob
import io
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tyro
from matplotlib.figure import Figure

from grouping.learn.runs import eval_curve
from musclegym.io import atomic_write_bytes, atomic_write_text, read_json


@dataclass
class Args:
    curves: list[str]
    """LABEL=PATTERN: the run folders of one curve (a glob pattern, or several separated by commas)."""
    references: Path | None = None
    """compare.py's references.json of the same env and evaluation episodes: zero and --towards lines, and the share of the way between them."""
    towards: str = "oracle"
    """With --references: the controller the share of the way is measured toward, from zero (Pose's goal: proportional)."""
    goal: float = 0.9
    """With --references: also draw this share of the way from zero to --towards."""
    out: Path = Path("continued_curves.png")
    """The PNG."""
    table: Path | None = None
    """Also write the table here (markdown, with the command that made it)."""


def _runs(label: str, pattern: str) -> dict[int, Path]:
    """The run folders of one curve, by seed."""
    folders = sorted({Path(p) for part in pattern.split(",") for p in glob.glob(part)})
    if not folders:
        raise SystemExit(f"--curves {label}={pattern}: no folder matches")
    runs: dict[int, Path] = {}
    for folder in folders:
        if not (folder / "eval.csv").is_file():
            raise SystemExit(f"--curves {label}: {folder} has no eval.csv (not a finished run of scripts/train.py)")
        seed = int(read_json(folder / "summary.json", SystemExit)["args"]["seed"])
        if seed in runs:
            raise SystemExit(f"--curves {label}: {runs[seed]} and {folder} both ran seed {seed}")
        runs[seed] = folder
    return runs


def main(argv: list[str] | None = None) -> str:
    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])
    sets = {}
    for spec in args.curves:
        label, sep, pattern = spec.partition("=")
        if not sep or not label or not pattern:
            raise SystemExit(f"--curves {spec!r}: expected LABEL=PATTERN")
        sets[label] = {seed: np.column_stack(eval_curve(folder / "eval.csv"))
                       for seed, folder in _runs(label, pattern).items()}
    zero = towards = None
    if args.references is not None:
        refs = read_json(args.references, SystemExit)["references"]
        if args.towards not in refs or "zero" not in refs:
            raise SystemExit(f"--references {args.references}: needs the zero and {args.towards!r} controllers, has "
                             f"{sorted(refs)}")
        zero, towards = refs["zero"]["mean"], refs[args.towards]["mean"]

    def way(r: float) -> str:
        return "" if zero is None else f"{(r - zero) / (towards - zero):.0%}"

    fig = Figure(figsize=(12, 4.5))
    ax_r, ax_s = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    rows = [f"| curve | seeds | steps | final return per seed | mean ± std | success | zero → {args.towards} |",
            "|---|---|---|---|---|---|---|"]
    for k, (label, curves) in enumerate(sets.items()):
        n = min(len(c) for c in curves.values())  # runs cut short: the common part
        stacked = np.stack([c[:n] for c in curves.values()])
        steps = stacked[0, :, 0]
        for ax, column in ((ax_r, 1), (ax_s, 2)):
            ax.plot(steps, stacked[:, :, column].mean(axis=0), color=f"C{k}", lw=2, label=label)
            if len(curves) > 1:
                ax.fill_between(steps, stacked[:, :, column].min(axis=0), stacked[:, :, column].max(axis=0),
                                color=f"C{k}", alpha=0.2)
        finals = stacked[:, -1, 1]
        rows.append(f"| {label} | {', '.join(map(str, curves))} | {int(steps[0]):,}–{int(steps[-1]):,} | "
                    f"{' / '.join(f'{r:+.2f}' for r in finals)} | {finals.mean():+.2f} ± {finals.std():.2f} | "
                    f"{stacked[:, -1, 2].mean():.0%} | {way(finals.mean())} |")
    if zero is not None:
        goal = zero + args.goal * (towards - zero)
        for value, style, name in ((zero, ("black", "--"), "zero"), (towards, ("tab:purple", "-"), args.towards),
                                   (goal, ("tab:gray", ":"), f"{args.goal:.0%} of the way")):
            ax_r.axhline(value, color=style[0], ls=style[1], lw=1.2, label=f"{name} ({value:+.2f})")
    ax_r.set_ylabel("evaluation return")
    ax_s.set_ylabel("success rate (at the episode's end)")
    ax_s.set_ylim(-0.03, 1.03)
    for ax in (ax_r, ax_s):
        ax.set_xlabel("environment steps")
        ax.grid(alpha=0.3)
    ax_r.legend(fontsize=7, loc="best")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    atomic_write_bytes(args.out, buf.getvalue())
    table = "\n".join(rows)
    command = "python scripts/dev/continued_curves.py " + shlex.join(sys.argv[1:] if argv is None else argv)
    if args.table is not None:
        atomic_write_text(args.table, table + f"\n\nCommand: `{command}`\n")
    print(table)
    return table


if __name__ == "__main__":
    main()
