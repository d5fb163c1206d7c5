"""AutoEncoder loss before and after muscle grouping (the paper's Fig. "musashi-loss").

Posture-babble ``--samples`` muscle-length vectors of ``--body``, train one AutoEncoder over all
muscles (``M-300-Nz-300-M``) and one per group (``M_g-h_g-z_g-h_g-M_g``, the same total number of
weights; see :mod:`grouping.learn.autoencoders`) on the same 80/20 split, and plot train/test loss per
epoch (grouped loss = average of the groups' losses weighted by muscle count). With ``--bench``
the per-group networks are also trained one after another in this process, and the wall-clock
speed-up of training them concurrently (``--jobs`` processes) is reported.

Outputs in ``--out``: ``ae_loss.png``, ``ae_loss.md`` (table + command), ``ae_loss.json``.

Example::

    python scripts/ae_loss.py --body musashi --samples 1000 --epochs 300 --jobs 2 --bench
"""
from __future__ import annotations

import dataclasses
import logging
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tyro

from grouping.discovery.babbling import babble
from grouping.learn.autoencoders import compare_split_autoencoders, fit_group_autoencoders
from grouping.learn.wrappers import resolve_groups
from musclegym.io import atomic_write_bytes, atomic_write_json, atomic_write_text
from musclegym.model import body_groups_path


@dataclass
class Args:
    body: str = "musashi"
    """Bundled body name or MJCF path."""
    grouping: str | None = None
    """Grouping file (result JSON or groups.json); default: the body's groups.json."""
    overlap: str = "first"
    """Muscles listed in two groups go to the first one (each muscle in exactly one network)."""
    samples: int = 1000
    """Posture-babbling samples (paper: 1000 for this experiment)."""
    latent: int = 30
    """Bottleneck size Nz of the full AutoEncoder (split over the groups by size)."""
    hidden: int = 300
    """Hidden width of the full AutoEncoder."""
    epochs: int = 300
    """Training epochs (paper: 300)."""
    batch_size: int = 100
    """Mini-batch size (paper: 100)."""
    lr: float = 1e-3
    """Adam learning rate."""
    seed: int = 0
    """Seed of the babbling, the split and the initialisation."""
    jobs: int = 2
    """Processes training the per-group AutoEncoders concurrently (1: one after another)."""
    bench: bool = False
    """Also train the per-group networks sequentially and report the concurrent speed-up."""
    out: str = "runs/ae_loss"
    """Output folder."""


def parse_args(argv: list[str] | None = None) -> Args:
    return tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0],
                    config=(tyro.conf.FlagCreatePairsOff,))


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    import torch

    torch.set_num_threads(1)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    data = babble(args.body, args.samples, mode="posture", seed=args.seed)
    source = args.grouping or body_groups_path(args.body)
    if source is None:
        raise SystemExit(f"{args.body} is not a bundled body: pass --grouping")
    _, act_idx = resolve_groups(str(source), data.muscle_names, overlap=args.overlap)
    groups = {g: [data.muscle_names[i] for i in ix] for g, ix in act_idx.items()}

    res = compare_split_autoencoders(
        data.lengths, data.muscle_names, groups, n_latent=args.latent, hidden=args.hidden, epochs=args.epochs,
        batch_size=args.batch_size, lr=args.lr, seed=args.seed, n_jobs=args.jobs,
    )
    result = res.to_dict()
    result.update(body=args.body, grouping=str(source), args=dataclasses.asdict(args))

    if args.bench:
        idx = [act_idx[g] for g in groups]
        sizes = [res.sizes[g] for g in groups]
        kw = dict(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr, seed=args.seed)
        t0 = time.perf_counter()
        seq, _ = fit_group_autoencoders(data.lengths, idx, sizes, n_jobs=1, **kw)
        t_seq = time.perf_counter() - t0
        same = all(np.allclose(a["test_loss"], b["test_loss"]) for a, b in zip(seq, res.per_group.values()))
        result["bench"] = dict(sequential_seconds=t_seq, concurrent_seconds=res.seconds_groups, jobs=args.jobs,
                               speedup=t_seq / res.seconds_groups, same_losses=bool(same), cpu_count=os.cpu_count())

    # figure
    import io

    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    ep = np.arange(1, len(res.full["train_loss"]) + 1)
    ax.plot(ep, res.full["train_loss"], color="tab:red", ls="--", label="before grouping: train")
    ax.plot(ep, res.full["test_loss"], color="tab:red", label="before grouping: test")
    ax.plot(ep, res.grouped_train_loss, color="tab:blue", ls="--", label="after grouping: train")
    ax.plot(ep, res.grouped_test_loss, color="tab:blue", label="after grouping: test")
    ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE (z-scored muscle lengths)")
    ax.set_title(f"{args.body}: {args.samples} samples, {len(groups)} groups, "
                 f"{res.full_weights:,} vs {res.grouped_weights:,} weights")
    ax.legend()
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    atomic_write_bytes(out / "ae_loss.png", buffer.getvalue())

    command = "python scripts/ae_loss.py " + " ".join(argv if argv is not None else sys.argv[1:])
    full_best, grp_best = res.full["best_test_loss"], res.grouped_best_test_loss
    lines = [
        "| AutoEncoder | weights | parameters | final train loss | final test loss | best test loss (kept model) |",
        "|---|---|---|---|---|---|",
        f"| before grouping (M={len(data.muscle_names)}, h={args.hidden}, Nz={args.latent}) | {res.full_weights:,} | "
        f"{res.full_params:,} | {res.full['train_loss'][-1]:.4f} | {res.full['test_loss'][-1]:.4f} | {full_best:.4f} |",
        f"| after grouping ({len(groups)} groups) | {res.grouped_weights:,} | {res.grouped_params:,} | "
        f"{res.grouped_train_loss[-1]:.4f} | {res.grouped_test_loss[-1]:.4f} | {grp_best:.4f} |",
        "",
        f"Grouped/full best test loss: {grp_best / full_best:.3f}. "
        f"Overfitting gap (final test − train): before {res.full['test_loss'][-1] - res.full['train_loss'][-1]:.4f}, "
        f"after {res.grouped_test_loss[-1] - res.grouped_train_loss[-1]:.4f}.",
        "Group sizes (M_g, h_g, z_g): " + ", ".join(f"{g} ({len(groups[g])}, {h}, {z})" for g, (h, z) in res.sizes.items()) + ".",
    ]
    if "bench" in result:
        b = result["bench"]
        lines.append(
            f"Per-group training: {b['sequential_seconds']:.1f} s one after another, {b['concurrent_seconds']:.1f} s with "
            f"{b['jobs']} processes (speed-up {b['speedup']:.2f}× on {b['cpu_count']} cores; identical losses: {b['same_losses']})."
        )
    lines.append(f"Command: `{command}`")
    atomic_write_text(out / "ae_loss.md", "\n".join(lines) + "\n")
    atomic_write_json(out / "ae_loss.json", result)
    print("\n".join(lines))  # a script: the table is its output
    return result


if __name__ == "__main__":
    main()
