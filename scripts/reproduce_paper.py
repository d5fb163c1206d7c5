"""Reproduce Section V of Kawaharazuka et al. on musashi and kengoro, then compare our default.

Experiments (each trial t babbles anew with seed t, and seeds the distance noise, the
AutoEncoder and the partitioner with it):

1. Func / Spac / Both x trials on every body with posture babbling (100,000 samples), for
   * ``paper``: AutoEncoder (N_z = 40 musashi, 50 kengoro) + Algorithm 1, literal settings
     (beta = mean|W| / mean d, one run);
   * ``paper+``: the same AutoEncoder, Algorithm 1 with beta x 0.3 and 10 restarts (best objective);
   * ``ours``: |corr| functional, additive spatial affinity (gated for dynamic babbling),
     spectral clustering (the default of ``musclegym group``).
   Func and Both share one trained AutoEncoder per trial.
2. The N_z sweep {20, 30, 40, 50} for Func and Both (``paper``) on musashi.
3. Dynamic babbling (3000 noisy samples at 2 Hz) on every body: ``paper`` (batch 50) and ``ours``.
4. Library baselines on the same affinity as ``ours`` (musashi, posture, Both).
5. Functional measures side by side (correlation, mutual information, the AutoEncoder's
   |W|ᵀ|W|) with the same partitioner as ``ours``.

Writes the "Grouping" section of docs/results.md (between markers, the rest of the file is
kept) and PNG figures into docs/figures/. Run:

    python scripts/reproduce_paper.py                 # full run (~30 min on 2 cores)
    python scripts/reproduce_paper.py --quick --out /tmp/r.md --figures /tmp/fig   # smoke
"""
from __future__ import annotations

import io
import json
import logging
import os
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tyro
from matplotlib.figure import Figure
from sklearn.base import clone
from tqdm.auto import tqdm

from grouping.discovery.babbling import DynamicConfig, babble
from grouping.discovery.estimator import PRESETS, MuscleGrouper
from grouping.discovery.metrics import consistency_rates
from grouping.discovery.pipeline import AUTO_BY_MODE
from grouping.discovery.spatial import muscle_distances
from grouping.discovery.truth import bundled_truth
from musclegym.io import atomic_write_bytes, atomic_write_text
from musclegym.model import load_model, muscle_names

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- grouping-results:begin -->", "<!-- grouping-results:end -->"
PAPER_LATENT = {"musashi": 40, "kengoro": 50}


@dataclass
class Args:
    bodies: list[str] = field(default_factory=lambda: ["musashi", "kengoro"])
    """Bodies for experiment 1."""
    trials: int = 10
    """Trials per configuration in experiments 1, 3 and 4 (the paper: 10)."""
    sweep_trials: int = 3
    """Trials per N_z in experiment 2."""
    posture_samples: int = 100_000
    """Posture-babbling samples (the paper: 100,000)."""
    dynamic_samples: int = 3000
    """Dynamic-babbling samples (the paper: about 3000 in 25 minutes at 2 Hz)."""
    out: str = str(ROOT / "docs" / "results.md")
    """Markdown file whose Grouping section is (re)written."""
    figures: str = str(ROOT / "docs" / "figures")
    """Folder for the PNG figures."""
    quick: bool = False
    """Tiny budget for a smoke test (not for results)."""


def parse_args(argv: list[str] | None = None) -> Args:
    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0],
                    config=(tyro.conf.FlagCreatePairsOff,))
    if args.quick:
        args.trials, args.sweep_trials, args.posture_samples, args.dynamic_samples = 1, 1, 2000, 60
    return args


def estimators(body: str, n_groups: int, quick: bool) -> dict[str, MuscleGrouper]:
    """The three methods of experiment 1 (connections set per run)."""
    schedule = {"epochs": 2, "n_iter": 2000} if quick else {}
    n_iter = schedule.pop("n_iter", 30000)
    # Section V scores partitions: overlapping groups (issue 8) are measured by bench_synthetic.py
    # the rows "paper" / "paper+" are the presets paper-fast / paper+: the fast AutoEncoder schedule
    size = dict(n_latent=PAPER_LATENT.get(body, 30), n_iter=n_iter, **schedule)
    return {
        "paper": MuscleGrouper(n_groups=n_groups, **PRESETS["paper-fast"], **size),
        "paper+": MuscleGrouper(n_groups=n_groups, **PRESETS["paper+"], **size),
        "ours": MuscleGrouper(n_groups=n_groups, overlap="none"),
    }


def score(truth, est) -> dict[str, float]:
    return consistency_rates(truth, list(est.groups_.values()))


def run_trial(est: MuscleGrouper, connections: str, seed: int, X, D, names, truth, W=None):
    start = time.perf_counter()
    fitted = clone(est).set_params(connections=connections, random_state=seed, muscle_names=names)
    uses_w = connections != "spac" and W is not None
    fitted.fit(X, distances=D, functional_weights=W if uses_w else None)
    row = {**score(truth, fitted), "seconds": time.perf_counter() - start}
    if fitted.connection_ is not None:
        row["ae_test_loss"] = float(fitted.connection_.best_test_loss_)
    return fitted, row


def summarize(rows: list[dict]) -> dict[str, tuple[float, float]]:
    keys = [k for k in ("A0", "A1", "A2", "ARI", "seconds", "ae_test_loss") if k in rows[0]]
    return {k: (float(np.mean([r[k] for r in rows])), float(np.std([r[k] for r in rows]))) for k in keys}


def fmt(stat: tuple[float, float], percent: bool = True) -> str:
    mean, std = stat
    return f"{100 * mean:.0f} ± {100 * std:.0f}" if percent else f"{mean:.2f} ± {std:.2f}"


def bar_figure(path: Path, title: str, summaries: dict[str, dict]) -> None:
    labels = list(summaries)
    fig = Figure(figsize=(max(6, 0.9 * len(labels) + 2), 4))
    ax = fig.subplots()
    width = 0.27
    x = np.arange(len(labels))
    for i, k in enumerate(("A0", "A1", "A2")):
        means = [100 * summaries[lab][k][0] for lab in labels]
        stds = [100 * summaries[lab][k][1] for lab in labels]
        ax.bar(x + (i - 1) * width, means, width, yerr=stds, capsize=2, label=k)
    ax.set_xticks(x, labels, rotation=30, ha="right")
    ax.set_ylim(0, 105)
    ax.set_ylabel("consistency with the geometric grouping [%]")
    ax.set_title(title)
    ax.legend(loc="lower right")
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    atomic_write_bytes(path, buffer.getvalue())


def table(summaries: dict[str, dict], extra: tuple[str, ...] = ("seconds",)) -> list[str]:
    head = "| configuration | A0 [%] | A1 [%] | A2 [%] | ARI | " + " | ".join(extra) + " |"
    lines = [head, "|" + "---|" * (5 + len(extra))]
    for name, s in summaries.items():
        cells = [fmt(s["A0"]), fmt(s["A1"]), fmt(s["A2"]), fmt(s["ARI"], percent=False)]
        cells += [fmt(s[e], percent=False) if e in s else "–" for e in extra]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def main() -> int:
    args = parse_args()
    logging.basicConfig(level=logging.WARNING)
    figures = Path(args.figures)
    started = time.perf_counter()
    md: list[str] = [BEGIN, "## Grouping (Section V of the paper, then ours)", ""]
    command = "python scripts/reproduce_paper.py" + (" --quick" if args.quick else "")
    md += [f"Produced by `{command}` (trials = {args.trials}, {args.posture_samples} posture samples, "
           f"{args.dynamic_samples} dynamic samples) on {os.cpu_count()} CPU cores. Mean ± std over trials; "
           "trial t babbles anew with seed t and seeds the distance noise (std 100 mm), the "
           "AutoEncoder and the partitioner with it. `paper` = the paper's AutoEncoder + Algorithm 1 "
           "with literal settings; `paper+` = the same with β × 0.3 and 10 restarts; `ours` = "
           "`musclegym group`'s default (|corr| + additive spatial affinity (gated for dynamic babbling) + spectral clustering with "
           "normalized-cut restarts). The AutoEncoder uses the fast schedule of `grouping.discovery.functional` "
           "(about 16,000 Adam updates, early stopping), not the paper's 300 epochs.", ""]

    cache: dict[tuple, np.ndarray] = {}

    def data(body, model, mode, seed):
        key = (body, mode, seed)
        if key not in cache:
            n = args.posture_samples if mode == "posture" else args.dynamic_samples
            cache[key] = babble(model, n, mode=mode, seed=seed, model_name=body,
                                dynamic=DynamicConfig() if mode == "dynamic" else None).lengths
        return cache[key]

    # 1. Func / Spac / Both x methods, posture babbling
    all_summaries = {}
    ae_weights: dict[tuple, np.ndarray] = {}
    for body in args.bodies:
        model = load_model(body)
        names, truth, D = muscle_names(model), bundled_truth(body), muscle_distances(model)
        ests = estimators(body, len(truth), args.quick)
        rows: dict[str, list] = {}
        for seed in tqdm(range(args.trials), desc=f"{body} posture", unit="trial"):
            X = data(body, model, "posture", seed)
            W = None
            for method, est in ests.items():
                for conn in ("func", "spac", "both"):
                    w_in = W if method != "ours" else None
                    fitted, row = run_trial(est, conn, seed, X, D, names, truth, W=w_in)
                    if method == "paper" and conn == "func":
                        W = fitted.functional_weights_  # one AutoEncoder per trial for paper/paper+
                        ae_weights[(body, seed)] = W
                    rows.setdefault(f"{method} {conn.capitalize()}", []).append(row)
        summaries = {k: summarize(v) for k, v in rows.items()}
        all_summaries[body] = summaries
        bar_figure(figures / f"grouping_{body}_posture.png", f"{body}: posture babbling, {args.trials} trials", summaries)
        md += [f"### {body}: posture babbling ({len(names)} muscles, {len(truth)} groups)", ""]
        md += table(summaries, ("seconds", "ae_test_loss"))
        md += ["", f"![{body} posture](figures/grouping_{body}_posture.png)", ""]

    # 2. N_z sweep on musashi (paper, Func and Both)
    body = "musashi"
    model = load_model(body)
    names, truth, D = muscle_names(model), bundled_truth(body), muscle_distances(model)
    sweep = {}
    for n_z in (20, 30, 40, 50):
        est = estimators(body, len(truth), args.quick)["paper"].set_params(n_latent=n_z)
        for seed in tqdm(range(args.sweep_trials), desc=f"N_z={n_z}", unit="trial"):
            X = data(body, model, "posture", seed)
            fitted, row = run_trial(est, "func", seed, X, D, names, truth)
            sweep.setdefault(f"Func N_z={n_z}", []).append(row)
            _, row = run_trial(est, "both", seed, X, D, names, truth, W=fitted.functional_weights_)
            sweep.setdefault(f"Both N_z={n_z}", []).append(row)
    sweep_s = {k: summarize(v) for k, v in sweep.items()}
    bar_figure(figures / "grouping_musashi_nz_sweep.png", f"musashi: N_z sweep (paper), {args.sweep_trials} trials", sweep_s)
    md += [f"### musashi: N_z sweep (`paper`, {args.sweep_trials} trials)", ""]
    md += table(sweep_s, ("ae_test_loss",))
    md += ["", "![N_z sweep](figures/grouping_musashi_nz_sweep.png)", ""]

    # 3. dynamic babbling on every body
    dyn_all = {}
    for body in args.bodies:
        model = load_model(body)
        names, truth, D = muscle_names(model), bundled_truth(body), muscle_distances(model)
        dyn_rows: dict[str, list] = {}
        ests = estimators(body, len(truth), args.quick)
        ests["paper"].set_params(batch_size=50)
        ests["ours"].set_params(combine=AUTO_BY_MODE["dynamic"]["combine"],  # as musclegym group does
                                source_weight=AUTO_BY_MODE["dynamic"]["source_weight"])
        ests = {"paper": ests["paper"], "ours": ests["ours"]}
        babble_seconds = []
        for seed in tqdm(range(args.trials), desc=f"{body} dynamic", unit="trial"):
            t0 = time.perf_counter()
            X = data(body, model, "dynamic", seed)
            babble_seconds.append(time.perf_counter() - t0)
            for method, est in ests.items():
                W = None
                for conn in ("func", "spac", "both"):
                    fitted, row = run_trial(est, conn, seed, X, D, names, truth, W=W if conn == "both" else None)
                    if conn == "func":
                        W = fitted.functional_weights_
                    dyn_rows.setdefault(f"{method} {conn.capitalize()}", []).append(row)
        dyn_s = {k: summarize(v) for k, v in dyn_rows.items()}
        dyn_all[body] = dyn_s
        bar_figure(figures / f"grouping_{body}_dynamic.png", f"{body}: dynamic babbling, {args.trials} trials", dyn_s)
        md += [f"### {body}: dynamic babbling ({args.dynamic_samples} samples with 1 mm encoder noise; "
               f"babbling took {np.mean(babble_seconds):.1f} s per trial; paper AutoEncoder batch 50)", ""]
        md += table(dyn_s, ("seconds", "ae_test_loss"))
        md += ["", f"![{body} dynamic](figures/grouping_{body}_dynamic.png)", ""]

    # 5. functional measures side by side, same partitioner (ours), posture babbling
    func_rows: dict[str, list] = {}
    for body in args.bodies:
        model = load_model(body)
        names, truth, D = muscle_names(model), bundled_truth(body), muscle_distances(model)
        for seed in range(args.trials):
            X = data(body, model, "posture", seed)
            for functional in ("correlation", "mutual_info", "autoencoder"):
                est = MuscleGrouper(n_groups=len(truth), functional=functional, n_latent=PAPER_LATENT.get(body, 30),
                                    overlap="none")
                W = ae_weights.get((body, seed)) if functional == "autoencoder" else None
                _, row = run_trial(est, "both", seed, X, D, names, truth, W=W)
                func_rows.setdefault(f"{body} {functional}", []).append(row)
    func_s = {k: summarize(v) for k, v in func_rows.items()}
    bar_figure(figures / "grouping_functional_measures.png", "functional measures, additive spectral, Both", func_s)
    md += ["### Functional measures side by side (posture, Both, additive spectral partitioner)", "",
           "The AutoEncoder rows reuse the AutoEncoder trained for `paper` in the same trial "
           "(affinity |W|ᵀ|W|).", ""]
    md += table(func_s)
    md += ["", "![functional measures](figures/grouping_functional_measures.png)", ""]

    body = "musashi"
    model = load_model(body)
    names, truth, D = muscle_names(model), bundled_truth(body), muscle_distances(model)
    # 4. library baselines on our affinity (musashi, posture, Both)
    base_rows: dict[str, list] = {}
    for method in ("spectral", "agglomerative", "kmedoids", "kruskal", "stoer_wagner"):
        for combine in ("additive", "gated", "mean"):
            est = MuscleGrouper(n_groups=len(truth), method=method, combine=combine, overlap="none")
            for seed in range(args.trials):
                X = data(body, model, "posture", seed)
                _, row = run_trial(est, "both", seed, X, D, names, truth)
                base_rows.setdefault(f"{method} ({combine})", []).append(row)
    base_s = {k: summarize(v) for k, v in base_rows.items()}
    bar_figure(figures / "grouping_musashi_baselines.png", "musashi: partitioners on |corr| + space", base_s)
    md += ["### musashi: library partitioners on the |corr| + spatial affinity (posture, Both)", ""]
    md += table(base_s)
    md += ["", "![baselines](figures/grouping_musashi_baselines.png)", ""]
    md += [f"Total wall time: {time.perf_counter() - started:.0f} s.", "", END]

    out = Path(args.out)
    section = "\n".join(md)
    text = out.read_text() if out.exists() else "# Results\n"
    if BEGIN in text and END in text:
        text = re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda _: section, text, flags=re.S)
    else:
        text = text.rstrip("\n") + "\n\n" + section + "\n"
    atomic_write_text(out, text)
    json_path = figures / "grouping_results.json"
    payload = {"posture": all_summaries, "nz_sweep": sweep_s, "dynamic": dyn_all, "functional": func_s,
               "baselines": base_s,
               "args": vars(args)}
    atomic_write_text(json_path, json.dumps(payload, indent=1))
    print(f"wrote {out} and figures in {figures}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
