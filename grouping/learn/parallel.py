"""Train independent per-group learners concurrently, one process per learner.

Grouping makes learners independent: a group's network never reads another group's data, so
G networks can be trained at the same time on G cores without communicating (the paper's use:
one network per muscle group, trained online in parallel). :func:`run_parallel` runs a list of
picklable jobs in worker processes (``spawn`` start method, so torch's thread pools are never
forked; each worker sets torch to ``threads_per_worker`` threads) and returns their results in
job order; ``n_jobs=1`` runs them one after another in this process, with the same per-job
thread setting, which is the baseline ``scripts/ae_loss.py --bench`` compares against.

Design note (independent RL learners): per-group *policies* are trained as one batched learner
(:mod:`grouping.learn.policies`): that is both simpler and faster than G processes exchanging
rollouts over pipes every step, because the groups share one simulator. Process-level
parallelism is used where learners are truly independent — per-group AutoEncoders and other
per-group supervised networks trained on each group's slice of the data
(:func:`grouping.learn.autoencoders.fit_group_autoencoders`).
"""
from __future__ import annotations

import logging
import multiprocessing as mp
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

logger = logging.getLogger(__name__)

__all__ = ["run_parallel", "timed_call"]


def _init_worker(threads: int) -> None:
    try:
        import torch

        torch.set_num_threads(int(threads))
    except ImportError:  # pragma: no cover - torch is a dependency
        pass


def timed_call(fn: Callable[..., Any], args: tuple, kwargs: dict) -> tuple[Any, float]:
    """``fn(*args, **kwargs)`` and the seconds it took (runs in the worker)."""
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - start


def run_parallel(
    fn: Callable[..., Any],
    jobs: Sequence[tuple[tuple, dict]],
    *,
    n_jobs: int = 2,
    threads_per_worker: int = 1,
    start_method: str = "spawn",
    progress: bool = False,
    desc: str = "learners",
    costs: Sequence[float] | None = None,
) -> list[tuple[Any, float]]:
    """Run ``fn(*args, **kwargs)`` for every ``(args, kwargs)`` in ``jobs``.

    Args:
        fn: a module-level (picklable) function.
        jobs: one ``(args, kwargs)`` pair per learner.
        n_jobs: worker processes; 1 runs the jobs sequentially in this process.
        threads_per_worker: torch threads in each worker (and in this process when sequential).
        start_method: multiprocessing start method for the workers.
        progress: tqdm bar over finished jobs.
        costs: optional relative cost per job; workers get the most expensive jobs first
            (longest-processing-time-first balances uneven groups).

    Returns:
        ``(result, seconds)`` per job, in job order (seconds measured inside the worker).
    """
    from tqdm.auto import tqdm

    if n_jobs < 1:
        raise ValueError(f"n_jobs must be ≥ 1, got {n_jobs}")
    results: list[tuple[Any, float] | None] = [None] * len(jobs)
    bar = tqdm(total=len(jobs), desc=desc, unit="job", disable=not progress)
    try:
        if n_jobs == 1 or len(jobs) <= 1:
            import torch

            old = torch.get_num_threads()
            torch.set_num_threads(int(threads_per_worker))
            try:
                for i, (args, kwargs) in enumerate(jobs):
                    results[i] = timed_call(fn, args, kwargs)
                    bar.update(1)
            finally:
                torch.set_num_threads(old)
        else:
            ctx = mp.get_context(start_method)
            with ProcessPoolExecutor(
                max_workers=min(n_jobs, len(jobs)), mp_context=ctx, initializer=_init_worker, initargs=(threads_per_worker,)
            ) as pool:
                order = range(len(jobs)) if costs is None else sorted(range(len(jobs)), key=lambda i: -costs[i])
                futures = {pool.submit(timed_call, fn, *jobs[i]): i for i in order}
                for fut in as_completed(futures):
                    results[futures[fut]] = fut.result()
                    bar.update(1)
    finally:
        bar.close()
    return results  # type: ignore[return-value]
