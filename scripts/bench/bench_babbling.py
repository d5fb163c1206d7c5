"""Benchmark: posture babbling (plain mj_fwdPosition loop vs the kinematics-only stages, 1 and
2 threads) and dynamic babbling (simulated minutes per wall second).

    python scripts/bench/bench_babbling.py [--body kengoro] [--samples 100000] [--dynamic-samples 300]

The baseline is measured in the same run; ratios are printed against it.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np
import tyro


@dataclass
class Args:
    body: str = "kengoro"
    """bundled body or MJCF path (falls back to musashi, then arm, if not built yet)."""
    samples: int = 100_000
    """posture samples."""
    dynamic_samples: int = 300
    """dynamic-mode targets to time (0.5 s each)."""
    seed: int = 0


def plain_loop(model, qpos, ids):
    data = mujoco.MjData(model)
    out = np.empty((len(qpos), len(ids)))
    for k, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_fwdPosition(model, data)
        out[k] = data.actuator_length[ids]
    return out


def main(argv: list[str] | None = None) -> None:
    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0],
                    config=(tyro.conf.FlagCreatePairsOff,))
    from grouping.discovery.babbling import DynamicConfig, babble_dynamic
    from musclegym.kinematics import muscle_lengths_at, sample_postures
    from musclegym.model import available_bodies, load_model, muscle_actuator_ids

    body = args.body
    if "/" not in body and body not in available_bodies():
        body = next(b for b in ("kengoro", "musashi", "arm") if b in available_bodies())
    model = load_model(body)
    ids = muscle_actuator_ids(model)
    print(f"{body}: {len(ids)} muscles, nq={model.nq}, {args.samples} postures")
    t = time.perf_counter()
    qpos = sample_postures(model, args.samples, np.random.default_rng(args.seed))
    t_sample = time.perf_counter() - t
    t = time.perf_counter()
    base = plain_loop(model, qpos, ids)
    t_base = time.perf_counter() - t
    print(f"  sample_postures              {t_sample:7.2f} s")
    print(f"  plain mj_fwdPosition loop    {t_base:7.2f} s   1.00x (baseline)")
    for threads in (1, 2):
        t = time.perf_counter()
        fast = muscle_lengths_at(model, qpos, ids, n_threads=threads)
        dt = time.perf_counter() - t
        same = np.allclose(fast, base, atol=1e-12)
        print(f"  stages only, {threads} thread(s)      {dt:7.2f} s  {t_base / dt:5.2f}x  (same lengths: {same})")
    t = time.perf_counter()
    babble_dynamic(model, args.dynamic_samples, seed=args.seed, config=DynamicConfig())
    dt = time.perf_counter() - t
    sim = args.dynamic_samples * 0.5
    print(f"  dynamic: {args.dynamic_samples} targets = {sim / 60:.1f} simulated min in {dt:.2f} s "
          f"({sim / dt:.0f}x real time; 3000 targets ≈ {dt * 3000 / args.dynamic_samples:.0f} s)")
    t = time.perf_counter()
    babble_dynamic(model, args.dynamic_samples, seed=args.seed, config=DynamicConfig(n_envs=2))
    dt2 = time.perf_counter() - t
    print(f"  dynamic, 2 envs in threads: {dt2:.2f} s  ({dt / dt2:.2f}x vs 1 env)")


if __name__ == "__main__":
    main()
