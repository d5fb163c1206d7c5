"""grouping.learn.parallel: joblib (loky) workers, job order, per-job thread limits."""
from __future__ import annotations

import os

import pytest

from grouping.learn.parallel import run_parallel


def _probe(k: int, scale: int = 1) -> tuple[int, int, int, list[int]]:
    import torch
    from threadpoolctl import threadpool_info

    return k * scale, os.getpid(), torch.get_num_threads(), [p["num_threads"] for p in threadpool_info()]


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_results_in_job_order_with_thread_limits(n_jobs):
    jobs = [((k,), {"scale": 10}) for k in range(5)]
    out = run_parallel(_probe, jobs, n_jobs=n_jobs, threads_per_worker=1, costs=[1, 5, 2, 4, 3])
    assert [r[0] for r, _ in out] == [0, 10, 20, 30, 40]
    assert all(s >= 0 for _, s in out)
    for (_, _, torch_threads, pools), _ in out:
        assert torch_threads == 1
        assert all(n == 1 for n in pools)
    pids = {r[1] for r, _ in out}
    if n_jobs == 1:
        assert pids == {os.getpid()}
    else:
        assert os.getpid() not in pids  # loky workers, not this process


def test_bad_arguments():
    with pytest.raises(ValueError, match="n_jobs"):
        run_parallel(_probe, [((1,), {})], n_jobs=0)
    with pytest.raises(ValueError, match="costs has 1 entries for 2 jobs"):
        run_parallel(_probe, [((1,), {}), ((2,), {})], costs=[1.0])
