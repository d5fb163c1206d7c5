"""Benchmark: time and peak memory of each grouping stage against muscle count, on synthetic bodies.

    python scripts/bench/bench_scale.py                              # 10 → 100 → 1000 → 10,000 muscles
    python scripts/bench/bench_scale.py --sizes 10 100 700 --e2e     # + `musclegym group` end to end
    python scripts/bench/bench_scale.py --samples 100000 --no-float32   # 100,000 float64 samples at every size
    python scripts/bench/bench_scale.py --png docs/figures/scale_stages.png   # + stage time vs muscles (log-log)

Stages, each on the previous one's output (the default pipeline's public pieces):

* ``build``: :func:`envs_assets.synthetic.make_synthetic_body` + compiling the XML;
* ``babbling``: posture babbling (:func:`grouping.discovery.babbling.babble`);
* ``connections``: ``|corr|`` (:func:`grouping.discovery.functional.correlation_affinity`) and
  the muscle distances (:func:`grouping.discovery.spatial.muscle_distances`);
* ``partition``: ``MuscleGrouper(n_groups=N_true).fit(X, distances=D, functional_weights=W)``
  with the estimator's defaults (gated affinity, spectral clustering, its restarts);
* ``metrics``: A0/A1/A2, ARI, PC, mA_k (:func:`grouping.discovery.metrics.all_rates`).

Memory is the process's resident set (sampled every 10 ms from ``/proc/self/statm`` in a
thread, so MuJoCo's and BLAS's allocations count too): ``peak MB`` is the highest RSS during
the stage, ``+MB`` its rise over the RSS when the stage began. A stage whose estimated memory
exceeds ``--mem-limit-gb`` is skipped and says how much it would need (so the benchmark
cannot take a shared machine down). ``x`` columns are ratios to the smallest size; the
``after/babbling`` row is the time of every stage after babbling over the babbling's own, at each
size (issue 16's goal: ≤ 1 on any machine); with ``--e2e`` the ``group after/bab.`` row gives the
same ratio for the default ``musclegym group`` (overlap stage included), from its own clock
(the trial's ``seconds`` and ``babbling_seconds`` in the result JSON).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import tyro


@dataclass
class Args:
    """Time and memory of each grouping stage against muscle count."""

    sizes: tuple[int, ...] = (10, 100, 1000, 10000)
    """Muscle counts of the synthetic bodies."""
    poly: float = 0.4
    """Polyarticular fraction of the bodies."""
    samples: int | None = None
    """Babbling samples; None = the pipeline's default
    (:func:`grouping.discovery.pipeline.default_samples`: min(100,000, max(10,000, 2e8 // M)),
    20,000 at 10,000 muscles)."""
    float32: bool | None = None
    """Babble into float32 (half the memory; the estimator keeps it); None = as the pipeline
    (float32 above 2000 muscles)."""
    threads: int = 1
    """Threads for posture babbling."""
    mem_limit_gb: float = 8.0
    """Skip a stage whose estimated memory exceeds this."""
    e2e: bool = False
    """Also time ``musclegym group BODY.xml --truth groups.json`` (subprocess; its default
    samples, or ``--samples`` when given)."""
    seed: int = 0
    out: Path | None = None
    """Write the measurements as JSON here."""
    png: Path | None = None
    """Write a log-log plot of each stage's time against muscle count here."""


class _PeakRSS:
    """Highest resident set size (bytes) while active, sampled in a thread."""

    def __init__(self, interval: float = 0.01):
        self.interval = interval
        self.page = os.sysconf("SC_PAGE_SIZE")

    def rss(self) -> int:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * self.page

    def __enter__(self):
        self.start = self.peak = self.rss()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        return self

    def _run(self):
        while not self._stop.wait(self.interval):
            self.peak = max(self.peak, self.rss())

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.peak = max(self.peak, self.rss())


def _stage(rows: list, size: int, name: str, fn, need_bytes: float, limit: float):
    """Run ``fn`` as one measured stage; None (and a 'skipped' row) if it would not fit."""
    if need_bytes > limit:
        rows.append({"muscles": size, "stage": name, "skipped": f"needs ~{need_bytes / 1e9:.1f} GB"})
        print(f"{size:>7} {name:<12} skipped: needs ~{need_bytes / 1e9:.1f} GB > --mem-limit-gb", flush=True)
        return None
    with _PeakRSS() as mem:
        t0 = time.perf_counter()
        out = fn()
        seconds = time.perf_counter() - t0
    row = {"muscles": size, "stage": name, "seconds": seconds, "peak_mb": mem.peak / 1e6,
           "rise_mb": (mem.peak - mem.start) / 1e6}
    rows.append(row)
    print(f"{size:>7} {name:<12} {seconds:9.2f} s  peak {row['peak_mb']:8.0f} MB  +{row['rise_mb']:7.0f} MB", flush=True)
    return out


def _samples(args: Args, m: int) -> int:
    from grouping.discovery.pipeline import default_samples

    return int(args.samples) if args.samples is not None else default_samples("posture", m)


def _e2e(rows: list, size: int, xml: Path, truth: Path, samples: int | None, seed: int) -> None:
    out = xml.with_name("result.json")
    cmd = [sys.executable, "-m", "grouping.cli", "group", str(xml), "--truth", str(truth),
           "--seed", str(seed), "--no-plot", "--no-progress", "--out", str(out)]
    if samples is not None:
        cmd += ["--samples", str(samples)]
    # the child's own high-water mark (VmHWM of its /proc status, polled until it exits):
    # getrusage(RUSAGE_CHILDREN) would report at least this process's RSS at fork time
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    hwm_kb = 0
    reader = threading.Thread(target=lambda: setattr(proc, "_err", proc.stderr.read()), daemon=True)
    reader.start()
    while proc.poll() is None:
        try:
            with open(f"/proc/{proc.pid}/status") as f:
                hwm_kb = max(hwm_kb, next(int(x.split()[1]) for x in f if x.startswith("VmHWM:")))
        except (OSError, StopIteration):
            pass
        time.sleep(0.05)
    seconds = time.perf_counter() - t0
    reader.join()
    stderr = getattr(proc, "_err", "")
    row = {"muscles": size, "stage": "musclegym group", "seconds": seconds,
           "peak_mb": hwm_kb * 1024 / 1e6 if hwm_kb else None, "rc": proc.returncode}
    if proc.returncode != 0:
        row["error"] = (stderr.strip().splitlines() or ["?"])[-1]
    else:  # the pipeline's own stage clock: its trial's babbling and everything after it
        trial = json.loads(out.read_text())["trials"][0]
        row["babbling_seconds"] = trial["babbling_seconds"]
        row["after_babbling_seconds"] = trial["seconds"] - trial["babbling_seconds"]
    rows.append(row)
    peak = f"{row['peak_mb']:8.0f} MB" if row["peak_mb"] else "       ? MB"
    print(f"{size:>7} {'group (e2e)':<12} {seconds:9.2f} s  peak {peak}  rc={proc.returncode}"
          + (f"  {row['error']}" if proc.returncode else ""), flush=True)


def run(args: Args) -> list[dict]:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import mujoco

    from envs_assets.synthetic import SyntheticBodySpec, make_synthetic_body
    from grouping.discovery.babbling import babble
    from grouping.discovery.estimator import MuscleGrouper
    from grouping.discovery.functional import correlation_affinity
    from grouping.discovery.metrics import all_rates
    from grouping.discovery.spatial import muscle_distances
    from musclegym.io import atomic_write_json, atomic_write_text
    from musclegym.model import muscle_names

    limit = args.mem_limit_gb * 1e9
    rows: list[dict] = []
    tmp = Path(tempfile.mkdtemp(prefix="bench_scale_"))
    print(f"{'muscles':>7} {'stage':<12} {'time':>11}  {'memory':>14}")
    for m in args.sizes:
        n = _samples(args, m)
        spec = SyntheticBodySpec(n_muscles=m, poly_fraction=args.poly, seed=args.seed)
        built = _stage(rows, m, "build", lambda: make_synthetic_body(spec), 0.0, limit)
        xml, truth = built
        model = mujoco.MjModel.from_xml_string(xml)
        names = muscle_names(model)
        groups = truth["groups"]
        if args.e2e:
            body_dir = tmp / f"m{m}"
            atomic_write_text(body_dir / "body.xml", xml)
            atomic_write_text(body_dir / "groups.json", json.dumps(truth))
        from grouping.discovery.pipeline import FLOAT32_MIN_MUSCLES

        f32 = args.float32 if args.float32 is not None else m > FLOAT32_MIN_MUSCLES
        item = 4 if f32 else 8
        print(f"{m:>7} {'':<12} {len(groups)} groups, {truth['n_polyarticular']} polyarticular, {n} samples", flush=True)
        data = _stage(rows, m, "babbling", lambda: babble(model, n, seed=args.seed, n_threads=args.threads,
                                                         dtype=np.float32 if f32 else np.float64),
                      n * m * item, limit)
        if data is None:
            continue
        X = data.lengths
        # z-scores (float32 above 2000 muscles), |corr| and the distances are M × M
        conn = _stage(rows, m, "connections",
                      lambda: (correlation_affinity(X, names), muscle_distances(model)),
                      n * m * item * 2 + 3 * m * m * 8, limit)
        if conn is None:
            continue
        W, D = conn
        est = _stage(rows, m, "partition",
                     lambda: MuscleGrouper(n_groups=len(groups), muscle_names=names, random_state=args.seed)
                     .fit(X, distances=D, functional_weights=W),
                     n * m * 8 + 6 * m * m * 8, limit)
        if est is None:
            continue
        scores = _stage(rows, m, "metrics", lambda: all_rates(groups, est.groups_, names), 0.0, limit)
        rows[-1]["scores"] = scores
        print(f"{m:>7} {'':<12} " + " ".join(f"{k}={v:.3f}" for k, v in scores.items()), flush=True)
        if args.e2e:
            _e2e(rows, m, tmp / f"m{m}" / "body.xml", tmp / f"m{m}" / "groups.json", args.samples, args.seed)
        del X, W, D, est, data
    _summary(rows)
    if args.out is not None:
        atomic_write_json(args.out, {"args": {k: (str(v) if isinstance(v, Path) else v)
                                              for k, v in asdict(args).items()}, "rows": rows})
    if args.png is not None:
        plot_stages(rows, args.png)
    return rows


def plot_stages(rows: list[dict], path: Path) -> Path:
    """Log-log plot of each stage's seconds (and the end-to-end run) against muscle count."""
    from matplotlib.figure import Figure

    from musclegym.io import atomic_write_bytes
    import io

    fig = Figure(figsize=(6.4, 4.4), layout="constrained")
    ax = fig.add_subplot()
    for stage in dict.fromkeys(r["stage"] for r in rows):
        pts = sorted((r["muscles"], r["seconds"]) for r in rows if r["stage"] == stage and "seconds" in r)
        if pts:
            x, y = zip(*pts)
            ax.plot(x, y, "o-" if stage != "musclegym group" else "s--", label=stage)
    sizes = sorted({r["muscles"] for r in rows})
    if len(sizes) > 1:  # guides: linear and quadratic growth from the smallest size
        base = min((r["seconds"] for r in rows if r["muscles"] == sizes[0] and "seconds" in r), default=None)
        if base:
            xs = np.array([sizes[0], sizes[-1]], dtype=float)
            for power, style in ((1, ":"), (2, "-.")):
                ax.plot(xs, base * (xs / xs[0]) ** power, style, color="0.6", lw=1,
                        label=f"∝ M{'²' if power == 2 else ''}")
    ax.axhline(600, color="crimson", lw=0.8, ls="--")
    ax.text(sizes[-1], 600, "10 min ", color="crimson", va="bottom", ha="right", fontsize=8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("muscles M")
    ax.set_ylabel("seconds")
    ax.set_title("musclegym group stages vs body size (synthetic bodies, 2 shared cores)", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    atomic_write_bytes(path, buf.getvalue())
    return path


AFTER_BABBLING = ("connections", "partition", "metrics")
"""The stages ``after_babbling_ratio`` sums."""


def _summary(rows: list[dict]) -> None:
    """Seconds per stage and size, with the ratio to the smallest size."""
    stages = list(dict.fromkeys(r["stage"] for r in rows))
    sizes = sorted({r["muscles"] for r in rows})
    print("\nseconds (× the smallest size)")
    print(f"{'stage':<16}" + "".join(f"{s:>18}" for s in sizes))
    for st in stages:
        cells, first = [], None
        for s in sizes:
            r = next((r for r in rows if r["stage"] == st and r["muscles"] == s), None)
            if r is None or "seconds" not in r:
                cells.append(f"{'skipped' if r else '-':>18}")
                continue
            first = first or r["seconds"]
            cells.append(f"{r['seconds']:10.2f} ({r['seconds'] / first:5.0f}×)")
        print(f"{st:<16}" + "".join(cells))
    # issue 16's machine-independent goal: everything after babbling costs no more than babbling
    cells = []
    for s in sizes:
        ratio = after_babbling_ratio(rows, s)
        cells.append(f"{ratio:18.2f}" if ratio is not None else f"{'-':>18}")
    print(f"{'after/babbling':<16}" + "".join(cells))
    e2e = {r["muscles"]: r for r in rows if r["stage"] == "musclegym group" and "babbling_seconds" in r}
    if e2e:  # the default pipeline (overlap stage included), from its result JSON
        print(f"{'group after/bab.':<16}" + "".join(
            f"{e2e[s]['after_babbling_seconds'] / e2e[s]['babbling_seconds']:18.2f}" if s in e2e else f"{'-':>18}"
            for s in sizes))


def after_babbling_ratio(rows: list[dict], size: int) -> float | None:
    """Seconds of the stages after babbling (connections, partition, metrics) over babbling's, at
    one size; None where a stage is missing or skipped."""
    sec = {r["stage"]: r.get("seconds") for r in rows if r["muscles"] == size}
    if sec.get("babbling") is None or any(sec.get(st) is None for st in AFTER_BABBLING):
        return None
    return sum(sec[st] for st in AFTER_BABBLING) / sec["babbling"]


def main(argv: list[str] | None = None) -> int:
    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover - torch is a dependency
        pass
    run(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
