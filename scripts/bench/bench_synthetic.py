"""Benchmark: grouping polyarticular bodies (issue 8) — synthetic bodies with known truth + real models.

For every polyarticular fraction p × size × body seed, one synthetic body
(:mod:`envs_assets.synthetic`) is generated, babbled once (posture), and grouped by each method
with the true number of groups N (and, for the new default, with N chosen automatically):

* ``new``: the default ``MuscleGrouper`` — spectral partition of the additive affinity + ICA-source
  overlap;
* ``new_auto``: the same with ``n_groups="auto"``;
* ``new_refine`` / ``new_auto_refine``: ``new`` / ``new_auto`` with ``refine=True`` (single
  muscles moved while that lowers the normalized cut);
* ``partition``: the default before issue 8 (spectral partition of the gated affinity,
  ``overlap="none"``);
* ``dynsyn``: a DynSyn-style reference — |corr| of the lengths only, K-medoids (``kmedoids``
  package, FasterPAM) on ``1 - |corr|``;
* ``paper_plus`` / ``paper``: AutoEncoder + Algorithm 1 (β × 0.3 and 10 restarts / the literal
  settings) — slow, only on bodies of at most ``--paper-max-muscles`` muscles.

With ``--dynamic-samples`` each body is also babbled dynamically (the physics mode of
``musclegym group --mode dynamic``: :class:`~grouping.discovery.babbling.DynamicConfig`'s
defaults, its encoder noise included) once per sample count, and grouped by
``--dynamic-methods`` with the dynamic mode's affinity and overlap
(:data:`grouping.discovery.pipeline.AUTO_BY_MODE`); those rows are named ``METHOD@dynamicN``
(e.g. ``new@dynamic3000``) and carry the babbling's seconds.

Scores: PC, mA1, A1, ARI and the membership recall/precision MR/MP against the generator's
truth made identifiable (:func:`grouping.discovery.truth.identifiable_truth`: joint groups with
identical muscle sets count once; the same truth where there are none), and the chosen N
against the identifiable N. The methods given N get the identifiable N. Constants are chosen on body seeds 0–99 (``--first-seed 0``); the report
uses seeds ≥ 1000 (``--first-seed 1000``). Writes a JSON of every row, a markdown table and a
PNG (PC and mA1 against p, one line per method).

    python scripts/bench/bench_synthetic.py --first-seed 1000 --seeds 4 --out out/bench_synthetic
"""
from __future__ import annotations

import dataclasses
import json
import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from grouping.discovery.affinity import SOURCE_WEIGHT
from grouping.discovery.babbling import DynamicConfig
from grouping.discovery.overlap import (ICA_SOLVER, ICA_SOLVERS, OVERLAP_DISTANCE, OVERLAP_THRESHOLD, REASSIGN_MARGIN,
                                       SOURCE_PURITY)

logger = logging.getLogger("bench_synthetic")

SCORES = ("PC", "mA1", "A1", "ARI", "MR", "MP")
METRICS = SCORES + ("N",)


@dataclass
class Args:
    """Synthetic-body grouping benchmark."""

    out: str = "out/bench_synthetic"
    """Output stem: <out>.json (rows), <out>.md (table), <out>.png (figure)."""
    p: tuple[float, ...] = (0.0, 0.2, 0.4, 0.6, 0.8)
    """Polyarticular fractions (bodies of the generator's defaults)."""
    presets: tuple[str, ...] = ()
    """Bodies with real models' traits instead of the p grid: kinds of
    :func:`envs_assets.synthetic.realistic_spec` (hand, shoulder, generic); their rows carry the
    kind where the others carry p."""
    sizes: tuple[int, ...] = (50, 200, 700)
    """Muscle counts."""
    seeds: int = 3
    """Body seeds per (p, size) cell at sizes ≤ 200."""
    seeds_large: int = 2
    """Body seeds per cell at sizes > 200."""
    first_seed: int = 1000
    """First body seed (0–99: development; ≥ 1000: report)."""
    samples: int = 20_000
    """Posture babbling samples per body."""
    methods: tuple[str, ...] = ("new", "new_auto", "partition", "dynsyn", "paper_plus")
    """Methods on the posture babbling."""
    dynamic_samples: tuple[int, ...] = ()
    """Also babble dynamically with each of these sample counts (e.g. 3000 10000 30000)."""
    dynamic_methods: tuple[str, ...] = ("new",)
    """Methods on the dynamic babbling (new / new_auto: the dynamic mode's affinity and overlap)."""
    dynamic: DynamicConfig = field(default_factory=lambda: DynamicConfig())
    """Dynamic babbling's settings (the defaults of musclegym group --mode dynamic)."""
    dynamic_combine: Literal["additive", "gated", "mean"] | None = None
    """new / new_auto on dynamic babbling: this affinity instead of the dynamic mode's."""
    dynamic_overlap: Literal["ica", "none"] | None = None
    """new / new_auto on dynamic babbling: this overlap instead of the dynamic mode's."""
    dynamic_source_weight: float | None = None
    """new / new_auto on dynamic babbling: this between-source weight instead of the dynamic mode's."""
    ica_solver: Literal[ICA_SOLVERS] = ICA_SOLVER
    """new / new_auto: the ICA of the overlap and the automatic N (MuscleGrouper's ica_solver)."""
    source_weight: float | None = None
    """new / new_auto on posture babbling: this weight of the between-source affinity instead of
    the default's (0: the default before session 2026-12-24 d)."""
    overlap_threshold: float | None = None
    """new / new_auto on posture babbling: this overlap_threshold instead of the default's (0.3:
    the default before session 2026-12-24 f)."""
    reassign_margin: float | None = None
    """new / new_auto on posture babbling: this reassign_margin instead of the default's (inf: no
    reassignment, the default before session 2026-12-24 f)."""
    overlap_distance: float | None = None
    """new / new_auto on posture babbling: this overlap_distance instead of the default's (3: the
    default before session 2026-12-25)."""
    source_purity: float | None = None
    """new / new_auto on posture babbling: this source_purity instead of the default's (0.5)."""
    paper_max_muscles: int = 50
    """Run paper / paper_plus only on bodies with at most this many muscles."""
    paper_seeds: int = 1
    """Body seeds per cell for paper / paper_plus."""
    real_models: bool = True
    """Also group the models in ../shared/models (when present)."""
    n_jobs: int = 2
    """Bodies in parallel (joblib)."""
    resume: bool = True
    """Reuse the bodies already scored in <out>.partial.jsonl (written as each body ends, so an
    interrupted run loses at most the bodies in flight)."""


REAL_MODELS = {  # ../shared/models/README.md: load options
    "mujoco_arm26/arm26.xml": dict(fix_lengthrange=True),
    "myo_finger/myofinger_v0.xml": {},
    "myoconverter_leg6dof9musc/leg6dof9musc_cvt3.xml": dict(strip_unknown_attributes=True),
}


DYNAMIC = "@dynamic"
"""Suffix of a method on dynamic babbling: ``new@dynamic3000``."""


def _grouper(method: str, n_groups, names, mode: str = "posture", settings: dict | None = None):
    from grouping.discovery.estimator import PRESETS, MuscleGrouper
    from grouping.discovery.pipeline import AUTO_BY_MODE

    auto = {**AUTO_BY_MODE[mode], **(settings or {})}  # what musclegym group runs for this mode
    if method in ("new", "new_refine"):
        return MuscleGrouper(n_groups=n_groups, muscle_names=names, refine=method == "new_refine", **auto)
    if method in ("new_auto", "new_auto_refine"):
        return MuscleGrouper(n_groups="auto", muscle_names=names, refine=method == "new_auto_refine", **auto)
    if method == "partition":
        return MuscleGrouper(n_groups=n_groups, muscle_names=names, combine="gated", overlap="none", source_weight=0.0)
    if method == "dynsyn":
        return MuscleGrouper(n_groups=n_groups, muscle_names=names, connections="func", source_weight=0.0,
                             method="kmedoids", overlap="none")
    if method == "paper_plus":  # the presets of grouping.discovery.estimator.PRESETS (fast AE schedule)
        return MuscleGrouper(n_groups=n_groups, muscle_names=names, **PRESETS["paper+"])
    if method == "paper":
        return MuscleGrouper(n_groups=n_groups, muscle_names=names, **PRESETS["paper-fast"])
    raise ValueError(f"unknown method {method!r}")


def _method_mode(method: str) -> tuple[str, str, int | None]:
    """``"new@dynamic3000"`` → ``("new", "dynamic", 3000)``; ``"new"`` → ``("new", "posture", None)``."""
    if DYNAMIC in method:
        base, n = method.split(DYNAMIC)
        return base, "dynamic", int(n)
    return method, "posture", None


def _score(model, truth: dict, samples: int, seed: int, methods, n_groups=None,
           dynamic: DynamicConfig | None = None, dynamic_settings: dict | None = None,
           posture_settings: dict | None = None) -> dict:
    from grouping.discovery.babbling import babble
    from grouping.discovery.metrics import all_rates
    from grouping.discovery.spatial import muscle_distances
    from grouping.discovery.truth import identifiable_truth
    from musclegym.model import muscle_names

    names = muscle_names(model)
    datasets: dict = {}  # (mode, samples) → (babbling data, seconds), babbled once for all methods
    distances = muscle_distances(model)
    geometric = truth
    truth = identifiable_truth(truth)[0]  # scored against: identical muscle sets count once
    n_true = len(truth) if n_groups is None else n_groups
    out = {}
    for method in methods:
        base, mode, n_dynamic = _method_mode(method)
        key = (mode, n_dynamic or samples)
        if key not in datasets:
            start = time.perf_counter()
            data = babble(model, key[1], mode=mode, seed=seed, dynamic=dynamic if mode == "dynamic" else None)
            datasets[key] = (data, time.perf_counter() - start)
        data, babble_s = datasets[key]
        start = time.perf_counter()
        try:
            est = _grouper(base, n_true, names, mode, dynamic_settings if mode == "dynamic" else posture_settings)
            est.set_params(random_state=seed)
            est.fit(data.lengths, distances=distances)
        except ValueError as err:  # e.g. the paper's feasibility on a tiny body
            logger.warning("%s failed: %s", method, err)
            continue
        r = all_rates(truth, list(est.groups_.values()), names)
        out[method] = {k: float(r[k]) for k in SCORES}
        out[method].update(N=int(est.n_groups_), N_true=len(geometric), N_ident=len(truth),
                           unmoved=len(est.unmoved_),
                           seconds=round(time.perf_counter() - start, 2))
        if mode == "dynamic":
            out[method]["babbling_seconds"] = round(babble_s, 2)
    return out


def _synthetic_row(p: float | str, size: int, seed: int, samples: int, methods, **dynamic) -> dict:
    """One body: the generator's defaults at polyarticular fraction ``p``, or (``p`` a string)
    the :func:`~envs_assets.synthetic.realistic_spec` preset of that kind."""
    from envs_assets.synthetic import benchmark_body

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    model, truth = benchmark_body(p, size, seed)
    scores = _score(model, truth["groups"], samples, seed, methods, **dynamic)
    return {"kind": "synthetic", "p": p, "size": size, "seed": seed, "methods": list(methods), "scores": scores}


def _real_row(rel: str, kwargs: dict, samples: int, methods, **dynamic) -> dict | None:
    from grouping.discovery.truth import derive_truth
    from musclegym.model import load_model

    path = Path(__file__).resolve().parents[2].parent / "shared" / "models" / rel  # scripts/bench/ → the repo → ../shared
    if not path.is_file():
        return None
    model = load_model(path, **kwargs)
    truth = derive_truth(model)
    return {"kind": "real", "model": rel, "scores": _score(model, truth, samples, 0, methods, **dynamic)}


def _all_methods(args: Args) -> list[str]:
    """The posture methods, then each dynamic method at each dynamic sample count."""
    return list(args.methods) + [f"{m}{DYNAMIC}{n}" for n in args.dynamic_samples for m in args.dynamic_methods]


def _cells(args: Args) -> list[tuple]:
    jobs = []
    for size in args.sizes:
        n_seeds = args.seeds if size <= 200 else args.seeds_large
        for p in (args.presets or args.p):
            for k in range(n_seeds):
                seed = args.first_seed + k
                methods = [m for m in _all_methods(args) if not m.startswith("paper")]
                if size <= args.paper_max_muscles and k < args.paper_seeds:
                    methods += [m for m in args.methods if m.startswith("paper")]
                jobs.append((p, size, seed, methods))
    return jobs


def _aggregate(rows: list[dict], methods) -> dict:
    table: dict = {}
    for row in rows:
        if row["kind"] != "synthetic":
            continue
        for method, s in row["scores"].items():
            cell = table.setdefault((method, row["p"]), {k: [] for k in METRICS + ("hitN",)})
            for k in SCORES:
                cell[k].append(s.get(k, np.nan))  # rows of an older partial file lack MR/MP
            n_ident = s.get("N_ident", s["N_true"])
            cell["N"].append(s["N"] - n_ident)
            cell["hitN"].append(abs(s["N"] - n_ident) <= 1)
    return table


def _markdown(table: dict, rows: list[dict], methods, args: Args) -> str:
    ps = sorted({p for _, p in table}, key=lambda p: (isinstance(p, str), p))  # p values, then preset kinds
    lines = ["| method | p | bodies | PC | mA1 | A1 | ARI | MR | MP | N − N_ident | N ± 1 |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for method in methods:
        for p in ps:
            c = table.get((method, p))
            if not c:
                continue
            f = lambda k: f"{np.nanmean(c[k]):.3f} ± {np.nanstd(c[k]):.3f}"
            lines.append(f"| {method} | {p if isinstance(p, str) else format(p, 'g')} | {len(c['PC'])} | {f('PC')} | {f('mA1')} | {f('A1')} | {f('ARI')} | "
                         f"{f('MR')} | {f('MP')} | "
                         f"{np.mean(c['N']):+.1f} ± {np.std(c['N']):.1f} | {100 * np.mean(c['hitN']):.0f} % |")
    real = [r for r in rows if r["kind"] == "real"]
    if real:
        lines += ["", "| real model | method | PC | mA1 | A1 | ARI | MR | MP | N (identifiable / geometric) | unmoved |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for r in real:
            for method, s in r["scores"].items():
                lines.append(f"| {r['model']} | {method} | {s['PC']:.3f} | {s['mA1']:.2f} | {s['A1']:.2f} | "
                             f"{s['ARI']:.3f} | {s['MR']:.2f} | {s['MP']:.2f} | "
                             f"{s['N']} ({s['N_ident']} / {s['N_true']}) | {s['unmoved']} |")
    return "\n".join(lines) + "\n"


def _figure(table: dict, methods, path: Path) -> None:
    from matplotlib.figure import Figure

    from musclegym.io import atomic_write_bytes
    import io

    fig = Figure(figsize=(10, 7.5))
    axes = fig.subplots(2, 2).ravel()
    kinds = sorted({p for _, p in table if isinstance(p, str)})
    for ax, key in zip(axes, ("PC", "mA1", "MR", "MP")):  # the partition's scores, then the memberships
        for k, method in enumerate(methods):
            ps = sorted(p for m, p in table if m == method and not isinstance(p, str))
            if ps:  # the p grid: one line per method
                mean = [np.mean(table[(method, p)][key]) for p in ps]
                std = [np.std(table[(method, p)][key]) for p in ps]
                ax.errorbar(ps, mean, yerr=std, marker="o", capsize=3, label=method)
            elif kinds:  # preset kinds: one dot per method and kind, side by side
                have = [c for c in kinds if (method, c) in table]
                xs = [kinds.index(c) + 0.1 * (k - len(methods) / 2) for c in have]
                ax.errorbar(xs, [np.mean(table[(method, c)][key]) for c in have],
                            yerr=[np.std(table[(method, c)][key]) for c in have], fmt="o", capsize=3, label=method)
        if kinds and not any(not isinstance(p, str) for _, p in table):
            ax.set_xticks(range(len(kinds)), kinds)
            ax.set_xlabel("realistic preset (envs_assets.synthetic.realistic_spec)")
        else:
            ax.set_xlabel("polyarticular fraction p")
        ax.set_ylabel(key)
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.set_title(f"{key} (synthetic bodies, mean ± std)")
    axes[0].legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    atomic_write_bytes(path, buf.getvalue())


def _uses_ica(methods) -> bool:
    """Whether any of ``methods`` is the default estimator (new*, whose overlap and automatic N use the ICA)."""
    return any(_method_mode(m)[0].startswith("new") for m in methods)


#: The grouper's posture constants that ``--<name>`` can override (Args), with today's defaults ...
POSTURE_DEFAULTS = {"source_weight": SOURCE_WEIGHT, "overlap_threshold": OVERLAP_THRESHOLD,
                    "reassign_margin": REASSIGN_MARGIN, "overlap_distance": OVERLAP_DISTANCE,
                    "source_purity": SOURCE_PURITY}
#: ... and the values rows ran with before each was recorded (the between-source weight: 0 before it existed)
POSTURE_UNRECORDED = {"source_weight": 0.0, "overlap_threshold": 0.3, "reassign_margin": float("inf"),
                      "overlap_distance": 3.0, "source_purity": 0.5}


def _posture_setting(source_weight: float = SOURCE_WEIGHT, overlap_threshold: float = OVERLAP_THRESHOLD,
                     reassign_margin: float = REASSIGN_MARGIN, overlap_distance: float = OVERLAP_DISTANCE,
                     source_purity: float = SOURCE_PURITY) -> dict:
    """What a posture row of new / new_auto depends on beyond its name (JSON: inf is None)."""
    values = dict(source_weight=source_weight, overlap_threshold=overlap_threshold, reassign_margin=reassign_margin,
                  overlap_distance=overlap_distance, source_purity=source_purity)
    return {k: None if v == float("inf") else float(v) for k, v in values.items()}


def _row_posture_setting(row: dict) -> dict:
    """A row's posture setting; what a row did not record it ran with as :data:`POSTURE_UNRECORDED`
    says (the between-source weight as the row names it, where it does)."""
    unrecorded = _posture_setting(**{**POSTURE_UNRECORDED, "source_weight": row.get("source_weight", 0.0)})
    return {**unrecorded, **row.get("posture_setting", {})}


def _load_partial(path: Path, jobs: list[tuple], resume: bool, dynamic_setting: dict | None = None,
                  ica_solver: str = ICA_SOLVER, posture_setting: dict | None = None) -> dict[tuple, dict]:
    """Rows of an interrupted run, by (p, size, seed), when they scored the methods this run asks
    for (with the same dynamic babbling settings, where it babbles dynamically, ICA solver and
    posture setting, :func:`_posture_setting`, default: the defaults')."""
    posture_setting = posture_setting or _posture_setting()
    done: dict[tuple, dict] = {}
    if not (resume and path.is_file()):
        return done
    wanted = {(p, size, seed): set(methods) for p, size, seed, methods in jobs}
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:  # a line cut short by the interruption
            continue
        key = (row["p"], row["size"], row["seed"])
        # older rows: FastICA, and no between-source affinity
        uses_ica = _uses_ica(wanted.get(key, ()))
        same_ica = not uses_ica or row.get("ica_solver", "fastica") == ica_solver
        same_posture = not uses_ica or _row_posture_setting(row) == posture_setting
        if (key in wanted and wanted[key] <= set(row["methods"]) and row.get("dynamic_setting") == dynamic_setting
                and same_ica and same_posture):
            done[key] = row
    return done


def main(argv: list[str] | None = None) -> int:
    import tyro
    from joblib import Parallel, delayed
    from tqdm.auto import tqdm

    from musclegym.io import atomic_write_json, atomic_write_text

    args = tyro.cli(Args, args=argv)
    for method in args.dynamic_methods:
        if method.startswith("paper") or DYNAMIC in method:
            raise SystemExit(f"--dynamic-methods: {method!r} is not one of new, new_auto, partition, dynsyn")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    for name in ("grouping", "musclegym", "envs_assets"):
        logging.getLogger(name).setLevel(logging.ERROR)
    jobs = _cells(args)
    settings = {k: v for k, v in (("combine", args.dynamic_combine), ("overlap", args.dynamic_overlap),
                                  ("source_weight", args.dynamic_source_weight)) if v is not None}
    solver = {"ica_solver": args.ica_solver}
    overrides = {k: getattr(args, k) for k in POSTURE_DEFAULTS if getattr(args, k) is not None}
    posture = {**solver, **overrides}
    dynamic_kwargs = dict(dynamic=args.dynamic, dynamic_settings={**settings, **solver}, posture_settings=posture)
    start = time.perf_counter()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_suffix(".partial.jsonl")
    # what the dynamic rows depend on beyond their names (None without dynamic babbling)
    dynamic_setting = ({"dynamic": dataclasses.asdict(args.dynamic), **settings} if args.dynamic_samples else None)
    posture_setting = _posture_setting(**overrides)
    done = _load_partial(partial, jobs, args.resume, dynamic_setting, args.ica_solver, posture_setting)
    if done:
        logger.info("resuming: %d of %d bodies already scored in %s", len(done), len(jobs), partial)
    rows = list(done.values())
    todo = [job for job in jobs if tuple(job[:3]) not in done]
    with tqdm(total=len(jobs), initial=len(done), desc="bodies", unit="body") as bar, \
            open(partial, "a" if args.resume else "w") as log:
        for row in Parallel(n_jobs=args.n_jobs, return_as="generator_unordered")(
                delayed(_synthetic_row)(p, size, seed, args.samples, methods, **dynamic_kwargs)
                for p, size, seed, methods in todo):
            row["dynamic_setting"] = dynamic_setting
            row["ica_solver"] = args.ica_solver
            row["posture_setting"] = posture_setting
            rows.append(row)
            log.write(json.dumps(row) + "\n")
            log.flush()
            bar.update()
            logger.info("p=%s size=%d seed=%d: %s", row["p"], row["size"], row["seed"],
                        ", ".join(f"{m} PC={s['PC']:.3f} mA1={s['mA1']:.2f} N={s['N']}/{s['N_true']}"
                                  for m, s in row["scores"].items()))
    methods = _all_methods(args)
    if args.real_models:
        for rel, kw in REAL_MODELS.items():
            row = _real_row(rel, kw, max(args.samples, 20_000), methods, **dynamic_kwargs)
            if row is not None:
                rows.append(row)
    table = _aggregate(rows, methods)
    md = _markdown(table, rows, methods, args)
    atomic_write_json(out.with_suffix(".json"), {"args": dataclasses.asdict(args), "rows": rows,
                                                 "seconds": round(time.perf_counter() - start, 1)})
    atomic_write_text(out.with_suffix(".md"), md)
    _figure(table, methods, out.with_suffix(".png"))
    partial.unlink()
    logger.info("wrote %s.{json,md,png} in %.0f s", out, time.perf_counter() - start)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
