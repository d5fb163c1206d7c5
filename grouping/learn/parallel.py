"""Train independent per-group learners concurrently, one worker process per learner.

Grouping makes learners independent: a group's network never reads another group's data, so
G networks can be trained at the same time on G cores without communicating (the paper's use:
one network per muscle group, trained online in parallel). :func:`run_parallel` runs a list of
picklable jobs with joblib's ``loky`` backend (fresh, reusable worker processes, never a fork of
this one's thread pools) and returns their results in job order. Inside every job the BLAS /
OpenMP pools are limited with threadpoolctl and torch's intra-op pool with
``torch.set_num_threads`` to ``threads_per_worker``, so ``n_jobs`` workers use ``n_jobs ×
threads_per_worker`` cores and never oversubscribe. ``n_jobs=1`` runs the jobs one after another
in this process with the same per-job thread limit, the baseline ``scripts/ae_loss.py --bench``
compares against.

Design note (independent RL learners): per-group *policies* are trained as one batched learner
(:mod:`grouping.learn.policies`) when the groups share one simulator on one machine: that is
simpler and faster than G processes exchanging rollouts every step. Where the per-group
policies should be separate learners that a scheduler places on other cores or machines, use
Ray RLlib's multi-agent API (:mod:`grouping.learn.rllib`, the optional ``ray`` extra). Process
parallelism here is for learners that are truly independent — per-group AutoEncoders and other
per-group supervised networks trained on each group's slice of the data
(:func:`grouping.learn.autoencoders.fit_group_autoencoders`).
"""
from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from typing import Any

logger = logging.getLogger(__name__)

__all__ = ["run_parallel", "timed_call"]


def timed_call(fn: Callable[..., Any], args: tuple, kwargs: dict, threads: int | None = None) -> tuple[Any, float]:
    """``fn(*args, **kwargs)`` and the seconds it took (runs in the worker).

    ``threads``: if given, BLAS/OpenMP pools (threadpoolctl) and torch's intra-op pool are
    limited to that many threads for the call and restored afterwards.
    """
    if threads is None:
        start = time.perf_counter()
        out = fn(*args, **kwargs)
        return out, time.perf_counter() - start
    import torch
    from threadpoolctl import threadpool_limits

    old = torch.get_num_threads()
    torch.set_num_threads(int(threads))
    try:
        with threadpool_limits(limits=int(threads)):
            start = time.perf_counter()
            out = fn(*args, **kwargs)
            return out, time.perf_counter() - start
    finally:
        torch.set_num_threads(old)


def run_parallel(
    fn: Callable[..., Any],
    jobs: Sequence[tuple[tuple, dict]],
    *,
    n_jobs: int = 2,
    threads_per_worker: int = 1,
    backend: str = "loky",
    progress: bool = False,
    desc: str = "learners",
    costs: Sequence[float] | None = None,
) -> list[tuple[Any, float]]:
    """Run ``fn(*args, **kwargs)`` for every ``(args, kwargs)`` in ``jobs``.

    Args:
        fn: a picklable function (module level, so the workers can import it).
        jobs: one ``(args, kwargs)`` pair per learner.
        n_jobs: worker processes; 1 runs the jobs sequentially in this process.
        threads_per_worker: BLAS/OpenMP and torch threads in each job (also when sequential).
        backend: joblib backend for ``n_jobs > 1`` (``"loky"``; ``"threading"`` for functions
            that release the GIL).
        progress: tqdm bar over finished jobs.
        costs: optional relative cost per job; workers get the most expensive jobs first
            (longest-processing-time-first balances uneven groups).

    Returns:
        ``(result, seconds)`` per job, in job order (seconds measured inside the worker).

    Raises:
        ValueError: ``n_jobs < 1``, ``threads_per_worker < 1`` or ``costs`` of the wrong length.
    """
    from joblib import Parallel, delayed
    from tqdm.auto import tqdm

    if n_jobs < 1:
        raise ValueError(f"n_jobs must be ≥ 1, got {n_jobs}")
    if threads_per_worker < 1:
        raise ValueError(f"threads_per_worker must be ≥ 1, got {threads_per_worker}")
    if costs is not None and len(costs) != len(jobs):
        raise ValueError(f"costs has {len(costs)} entries for {len(jobs)} jobs")
    order = list(range(len(jobs))) if costs is None else sorted(range(len(jobs)), key=lambda i: -float(costs[i]))
    results: list[tuple[Any, float] | None] = [None] * len(jobs)
    bar = tqdm(total=len(jobs), desc=desc, unit="job", disable=not progress)
    try:
        if n_jobs == 1 or len(jobs) <= 1:
            for i in order:
                args, kwargs = jobs[i]
                results[i] = timed_call(fn, args, kwargs, threads_per_worker)
                bar.update(1)
        else:
            workers = min(n_jobs, len(jobs))
            logger.debug("%d job(s) on %d %s worker(s), %d thread(s) each", len(jobs), workers, backend, threads_per_worker)
            # pre_dispatch="all" with batch_size=1 hands jobs out in `order` (costliest first).
            parallel = Parallel(n_jobs=workers, backend=backend, return_as="generator", batch_size=1, pre_dispatch="all")
            outputs = parallel(delayed(timed_call)(fn, *jobs[i], threads_per_worker) for i in order)
            for i, out in zip(order, outputs):
                results[i] = out
                bar.update(1)
    finally:
        bar.close()
    return results  # type: ignore[return-value]
