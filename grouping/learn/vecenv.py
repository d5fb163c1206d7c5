"""``SliceVecEnv``: an SB3 ``VecEnv`` that steps its envs in a few slices, one per CPU.

SB3's ``SubprocVecEnv`` gives every env its own process, so a step of 8 envs on 2 cores costs 8
pipe round trips and as many context switches; on the musclegym bodies (≈ 1.2 ms an env step)
that keeps ``VecEnv.step`` at about 0.65 of two cores' raw rate (docs/results.md, Throughput).
Here the envs are cut into ``n_slices`` contiguous slices, each stepped in turn by an SB3
``DummyVecEnv``: slice 0 in this process (while the others run, so this process's core steps
envs too instead of waiting) and every other slice in a worker process of its own. A step is one
message per worker each way.

Everything SB3 sees is what ``DummyVecEnv`` over the same env functions gives: the same
observations, rewards, dones, infos (``terminal_observation``, ``TimeLimit.truncated``), reset
seeds and options, in the same env order (``tests/test_vecenv.py`` checks it step for step).
"""
from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper, VecEnv, VecEnvIndices

__all__ = ["SliceVecEnv", "slice_bounds"]


def slice_bounds(n_envs: int, n_slices: int) -> list[tuple[int, int]]:
    """Contiguous ``[start, stop)`` env ranges, as equal as they can be, the larger ones first."""
    if n_envs < 1 or n_slices < 1:
        raise ValueError(f"need n_envs >= 1 and n_slices >= 1, got {n_envs} and {n_slices}")
    n_slices = min(n_slices, n_envs)
    sizes = [n_envs // n_slices + (i < n_envs % n_slices) for i in range(n_slices)]
    starts = np.cumsum([0, *sizes])
    return [(int(a), int(b)) for a, b in zip(starts[:-1], starts[1:])]


#: Commands that act on some envs of a slice: (the command's own arguments, local env indices).
_PER_ENV = {
    "get_attr": lambda venv, head, local: venv.get_attr(*head, indices=local),
    "set_attr": lambda venv, head, local: venv.set_attr(*head, indices=local),
    "env_method": lambda venv, head, local: venv.env_method(head[0], *head[1], indices=local, **head[2]),
    "is_wrapped": lambda venv, head, local: venv.env_is_wrapped(*head, indices=local),
}


def _run(venv: DummyVecEnv, cmd: str, data: Any) -> Any:
    """One command on a slice's ``DummyVecEnv`` (the same code in the worker and in this process)."""
    if cmd == "step":  # the step, and the reset infos of the envs it reset
        return (*venv.step(data), list(venv.reset_infos))
    if cmd == "reset":
        venv._seeds, venv._options = data  # what VecEnv.seed / set_options stored for these envs
        obs = venv.reset()
        return obs, list(venv.reset_infos)
    if cmd in _PER_ENV:
        return _PER_ENV[cmd](venv, *data)
    if cmd == "render":
        return venv.get_images()
    raise ValueError(f"SliceVecEnv: unknown command {cmd!r}")  # a programming error, never a user's


def _worker(remote, parent_remote, env_fns: CloudpickleWrapper) -> None:
    import musclegym  # noqa: F401  (a spawned or forkserver worker starts with gymnasium's registry only)

    parent_remote.close()
    try:
        venv = DummyVecEnv(env_fns.var)
    except Exception as err:  # a bad env is named in the main process, not a silent dead worker
        remote.send((False, err))
        remote.close()
        return
    remote.send((True, (venv.observation_space, venv.action_space)))
    while True:
        try:
            cmd, data = remote.recv()
        except (EOFError, KeyboardInterrupt):
            break
        if cmd == "close":
            venv.close()
            remote.close()
            break
        try:
            remote.send((True, _run(venv, cmd, data)))
        except Exception as err:  # sent back and raised in the main process, naming the slice's error
            remote.send((False, err))


class SliceVecEnv(VecEnv):
    """Steps ``env_fns`` in ``n_slices`` slices: slice 0 here, the others in worker processes.

    Args:
        env_fns: functions that build the envs (as for ``DummyVecEnv`` / ``SubprocVecEnv``;
            ``make_vec_env(..., vec_env_cls=SliceVecEnv)`` passes them).
        n_slices: number of slices (default: the CPUs this process may use, at most one per env).
            ``n_slices=1`` steps every env here, as ``DummyVecEnv`` does.
        start_method: multiprocessing start method of the workers (default: ``forkserver``
            where available, else ``spawn``, as ``SubprocVecEnv``).
    """

    def __init__(self, env_fns: list[Callable[[], gym.Env]], n_slices: int | None = None,
                 start_method: str | None = None):
        if n_slices is None:
            n_slices = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        if n_slices < 1:
            raise ValueError(f"n_slices must be >= 1, got {n_slices}")
        self.bounds = slice_bounds(len(env_fns), n_slices)
        if start_method is None:
            start_method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
        ctx = mp.get_context(start_method)
        self.remotes, self.processes = [], []
        for start, stop in self.bounds[1:]:
            remote, work_remote = ctx.Pipe()
            process = ctx.Process(target=_worker, args=(work_remote, remote, CloudpickleWrapper(env_fns[start:stop])),
                                  daemon=True)  # daemon: a crashed main process leaves no worker behind
            process.start()
            work_remote.close()
            self.remotes.append(remote)
            self.processes.append(process)
        self.waiting, self.closed = False, True  # closed until every slice has built its envs
        try:
            start, stop = self.bounds[0]
            self.local = DummyVecEnv(env_fns[start:stop])
            for i in range(1, len(self.bounds)):
                self._receive(i, "making the envs")  # the worker's spaces: it has built its envs
        except BaseException:
            for remote, process in zip(self.remotes, self.processes):
                try:
                    remote.send(("close", None))
                except OSError:  # that worker has already ended (the one that failed)
                    pass
                process.join(timeout=10)
            raise
        self.closed = False
        super().__init__(len(env_fns), self.local.observation_space, self.local.action_space)

    # -- slices ------------------------------------------------------------------------------
    def _call(self, cmd: str, per_slice: Sequence[Any], slices: Sequence[int] | None = None) -> list[Any]:
        """Run ``cmd`` on the given slices (default: all) with one datum each; the workers first,
        so they run while this process does its own slice."""
        slices = range(len(self.bounds)) if slices is None else slices
        sent = [(i, data) for i, data in zip(slices, per_slice) if i > 0]
        for i, data in sent:
            self.remotes[i - 1].send((cmd, data))
        results = {}
        for i, data in zip(slices, per_slice):
            if i == 0:
                results[0] = _run(self.local, cmd, data)
        for i, _ in sent:
            results[i] = self._receive(i, cmd)
        return [results[i] for i in slices]

    def _receive(self, i: int, cmd: str) -> Any:
        ok, value = self.remotes[i - 1].recv()
        if ok:
            return value
        if isinstance(value, AttributeError):  # VecEnv relies on its type (get_attr("render_mode"))
            raise value
        start, stop = self.bounds[i]
        raise RuntimeError(f"SliceVecEnv: {cmd} failed in the worker of envs {start}..{stop - 1}: "
                           f"{type(value).__name__}: {value}") from value

    def _by_slice(self, indices: VecEnvIndices) -> dict[int, list[int]]:
        """Global env indices → {slice: local indices}, in order."""
        out: dict[int, list[int]] = {}
        for index in self._get_indices(indices):
            index = int(index)
            for i, (start, stop) in enumerate(self.bounds):
                if start <= index < stop:
                    out.setdefault(i, []).append(index - start)
        return out

    def _merge_obs(self, parts: list[Any]) -> Any:
        if isinstance(parts[0], dict):
            return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
        if isinstance(parts[0], tuple):
            return tuple(np.concatenate([p[k] for p in parts]) for k in range(len(parts[0])))
        return np.concatenate(parts)

    # -- VecEnv ------------------------------------------------------------------------------
    def reset(self):
        per_slice = [(self._seeds[a:b], self._options[a:b]) for a, b in self.bounds]
        results = self._call("reset", per_slice)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [info for _, infos in results for info in infos]
        return self._merge_obs([obs for obs, _ in results])

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions
        for i, (a, b) in enumerate(self.bounds[1:], start=1):
            self.remotes[i - 1].send(("step", actions[a:b]))
        self.waiting = True

    def step_wait(self):
        a, b = self.bounds[0]
        results = [_run(self.local, "step", self._actions[a:b])]  # this slice while the workers do theirs
        results += [self._receive(i, "step") for i in range(1, len(self.bounds))]
        self.waiting = False
        obs = self._merge_obs([r[0] for r in results])  # DummyVecEnv's step returns copies
        rewards = np.concatenate([r[1] for r in results])
        dones = np.concatenate([r[2] for r in results])
        infos = [info for r in results for info in r[3]]
        self.reset_infos = [info for r in results for info in r[4]]
        return obs, rewards, dones, infos

    def close(self) -> None:
        if self.closed:
            return
        if self.waiting:
            for remote in self.remotes:
                remote.recv()
        for remote in self.remotes:
            remote.send(("close", None))
        for process in self.processes:
            process.join()
        self.local.close()
        self.closed = True

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [image for part in self._call("render", [None] * len(self.bounds)) for image in part]

    def _per_env(self, cmd: str, head: tuple, indices: VecEnvIndices) -> list[Any]:
        """``cmd`` on the envs ``indices`` (global), slice by slice; their results in env order."""
        groups = self._by_slice(indices)
        parts = self._call(cmd, [(head, local) for local in groups.values()], list(groups))
        return [value for part in parts for value in (part or [])]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._per_env("get_attr", (attr_name,), indices)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._per_env("set_attr", (attr_name, value), indices)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        return self._per_env("env_method", (method_name, method_args, method_kwargs), indices)

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return self._per_env("is_wrapped", (wrapper_class,), indices)
