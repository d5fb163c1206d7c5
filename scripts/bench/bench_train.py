"""Training throughput: end-to-end PPO env steps/s (rollouts and updates) next to the raw ``env.step`` rate.

For each VecEnv kind (``DummyVecEnv``: all envs in this process; ``SubprocVecEnv``: one process
per env; ``SliceVecEnv``: one slice of envs per CPU, the first in this process) and each number of
envs it measures, in one run:

* ``raw``  — ``VecEnv.step`` with random activations (no policy, no learning): the ceiling;
* ``full`` — SB3's PPO with the dense policy (``ActivationActorCriticPolicy``), end to end;
* ``grouped-per_group`` / ``grouped-shared`` — :class:`~grouping.learn.ppo.GroupedPPO`;
* ``sac-full`` — SB3's SAC (``MlpPolicy``, one gradient step per env step call), end to end.

Each learner's cell gives its env steps/s, its ratio to the **ceiling** (the raw rate of one env
in one process × the CPUs: what every core stepping the env would give; measured before the
first row and again after every row, and the median of those taken, because on a virtual
machine one such measurement moved by 1.5× from one minute to the next) and the share of its
wall time spent in updates (``model.train``), so the cost of learning and of rollouts read apart.
It also runs one env in each of CPUs processes at once: their summed rate over the ceiling is
what this machine's cores give together (shared caches, a virtual machine's stolen time), the
most any VecEnv could reach here.

Every PPO run uses a rollout of ``--rollout`` env steps per update (``n_steps = rollout / n_envs``),
``--batch-size`` minibatches, ``--n-epochs`` epochs, one torch thread, and trains ``--steps``
env steps after a one-update warm-up. The load average (``os.getloadavg()``) is printed next to
every number: on a shared machine a busy neighbour halves them. Writes ``<out>`` (JSON) too::

    python scripts/bench/bench_train.py --env musclegym/MusashiPose-v0 --n-envs 1 2 4 8 --out bench_train.json
"""
from __future__ import annotations

import dataclasses
import logging
import multiprocessing as mp
import os
import time
from dataclasses import dataclass

import numpy as np
import torch
import tyro
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize
from tqdm.auto import tqdm

import musclegym  # noqa: F401  (registers the ids)
from grouping.learn.policies import ActivationActorCriticPolicy, GroupedActorCriticPolicy, grouped_policy_kwargs
from grouping.learn.ppo import GroupedPPO
from grouping.learn.vecenv import SliceVecEnv
from musclegym.io import atomic_write_json
from musclegym.model import body_groups_path


@dataclass
class Args:
    env: str = "musclegym/MusashiPose-v0"
    """Gymnasium id of the musclegym environment."""
    n_envs: list[int] = dataclasses.field(default_factory=lambda: [1, 2, 4, 8])
    """Numbers of envs per learner."""
    vec: list[str] = dataclasses.field(default_factory=lambda: ["dummy", "subproc", "slice"])
    """VecEnv kinds: dummy, subproc and/or slice (subproc and slice are skipped for 1 env)."""
    policies: list[str] = dataclasses.field(default_factory=lambda: ["full", "grouped-per_group"])
    """Learners: full, grouped-per_group, grouped-shared (PPO), sac-full (SAC)."""
    steps: int = 4096
    """Env steps timed per PPO run (after one warm-up update)."""
    raw_steps: int = 2000
    """Env steps timed for the raw rate."""
    rollout: int = 2048
    """Env steps per PPO update (all envs together)."""
    batch_size: int = 256
    """PPO minibatch size."""
    n_epochs: int = 10
    """PPO epochs per update."""
    action_dist: str = "beta"
    """Action distribution of both policies."""
    observe_error: bool = True
    """Pose: observe the normalised length error (as train.py does by default)."""
    seed: int = 0
    """Seed of envs and networks."""
    out: str | None = None
    """JSON file for the numbers (optional)."""


def _venv(args: Args, n: int, vec: str):
    kwargs = {"observe_error": True} if args.observe_error and "Pose" in args.env else {}
    cls = {"dummy": DummyVecEnv, "subproc": SubprocVecEnv, "slice": SliceVecEnv}[vec]
    return make_vec_env(args.env, n_envs=n, seed=args.seed, vec_env_cls=cls, env_kwargs=kwargs)


def raw_rate(args: Args, n: int, vec: str) -> float:
    venv = _venv(args, n, vec)
    rng = np.random.default_rng(args.seed)
    venv.reset()
    shape = (n, venv.action_space.shape[0])
    for _ in range(max(1, 50 // n)):  # warm-up
        venv.step(rng.uniform(0, 1, shape).astype(np.float32))
    calls = max(1, args.raw_steps // n)
    start = time.perf_counter()
    for _ in range(calls):
        venv.step(rng.uniform(0, 1, shape).astype(np.float32))
    rate = calls * n / (time.perf_counter() - start)
    venv.close()
    return rate


def concurrent_rate(args: Args, processes: int) -> float:
    """Summed raw rate of ``processes`` one-env processes stepping at the same time."""
    # fork where there is one: the children only step envs (no torch), and start in a fraction of the time
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    with ctx.Pool(processes) as pool:
        return float(sum(pool.starmap(raw_rate, [(args, 1, "dummy")] * processes)))


def _timed_updates(model) -> list[float]:
    """Wrap ``model.train`` (the update SB3's ``learn`` calls) to add up its wall time."""
    spent = [0.0]
    update = model.train

    def timed(*a, **kw):
        start = time.perf_counter()
        update(*a, **kw)
        spent[0] += time.perf_counter() - start

    model.train = timed
    return spent


def train_rate(args: Args, n: int, vec: str, policy: str) -> tuple[float, float]:
    """End-to-end env steps/s of one learner and the share of the timed wall time spent updating."""
    venv = VecNormalize(_venv(args, n, vec), norm_reward=False)
    if policy == "sac-full":
        model = SAC("MlpPolicy", venv, batch_size=args.batch_size, learning_starts=args.batch_size, train_freq=1,
                    gradient_steps=1, seed=args.seed, device="cpu", verbose=0)
        model.learn(2 * args.batch_size)  # warm-up: past learning_starts
        spent = _timed_updates(model)
        start, done_before = time.perf_counter(), model.num_timesteps
        model.learn(args.steps, reset_num_timesteps=False)
        seconds = time.perf_counter() - start
        venv.close()
        return (model.num_timesteps - done_before) / seconds, spent[0] / seconds
    common = dict(n_steps=max(1, args.rollout // n), batch_size=args.batch_size, n_epochs=args.n_epochs,
                  gamma=0.9, gae_lambda=0.9, seed=args.seed, device="cpu", verbose=0)
    if policy == "full":
        model = PPO(ActivationActorCriticPolicy, venv, policy_kwargs=dict(action_dist=args.action_dist), **common)
    else:
        body = venv.get_attr("body", indices=[0])[0]
        kw = grouped_policy_kwargs(venv, body_groups_path(body), action_dist=args.action_dist)
        model = GroupedPPO(GroupedActorCriticPolicy, venv, policy_kwargs=kw, advantage=policy.split("-", 1)[1],
                           **common)
    per_update = model.n_steps * n
    model.learn(per_update)  # warm-up: one rollout and one update
    spent = _timed_updates(model)
    start = time.perf_counter()
    done_before = model.num_timesteps
    model.learn(max(per_update, args.steps), reset_num_timesteps=False)
    seconds = time.perf_counter() - start
    venv.close()
    return (model.num_timesteps - done_before) / seconds, spent[0] / seconds


def main(argv: list[str] | None = None) -> dict:
    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])
    logging.basicConfig(level=logging.WARNING)
    torch.set_num_threads(1)
    bad = [p for p in args.policies if p not in ("full", "grouped-per_group", "grouped-shared", "sac-full")]
    if bad or any(v not in ("dummy", "subproc", "slice") for v in args.vec):
        raise SystemExit(f"unknown policy/vec in {args.policies} / {args.vec}")
    configs = [(vec, n) for vec in args.vec for n in args.n_envs if not (vec != "dummy" and n == 1)]
    rows = []
    cpus = os.cpu_count() or 1
    bar = tqdm(total=1 + len(configs) * (1 + len(args.policies)), desc="bench_train", unit="run")
    ceilings = [raw_rate(args, 1, "dummy") * cpus]  # every core stepping one env
    together = concurrent_rate(args, cpus)
    bar.update()
    for vec, n in configs:
        row = {"vec": vec, "n_envs": n}
        row["raw"] = raw_rate(args, n, vec)
        bar.update()
        for policy in args.policies:
            row[policy], row[f"{policy}_update_share"] = train_rate(args, n, vec, policy)
            bar.update()
        row["load_average"] = os.getloadavg()[0]
        rows.append(row)
        ceilings.append(raw_rate(args, 1, "dummy") * cpus)  # again, beside the row it follows
    bar.close()
    ceiling = float(np.median(ceilings))
    header = ["vec", "n_envs", "raw env.step/s (× ceiling)",
              *[f"{p} steps/s (× ceiling, update share)" for p in args.policies], "load avg (1 min)"]
    lines = [f"ceiling: one env's raw env.step rate × {cpus} CPUs = {ceiling:,.0f} steps/s (median of "
             f"{len(ceilings)} measurements, {min(ceilings):,.0f}–{max(ceilings):,.0f}); one env in each of "
             f"{cpus} processes at once: {together:,.0f} steps/s ({together / ceiling:.2f} × ceiling)",
             "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        cells = [r["vec"], str(r["n_envs"]), f"{r['raw']:,.0f} ({r['raw'] / ceiling:.2f})",
                 *[f"{r[p]:,.0f} ({r[p] / ceiling:.2f}, {r[p + '_update_share']:.0%})" for p in args.policies],
                 f"{r['load_average']:.1f}"]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append(f"\n{args.env}; PPO rollout {args.rollout} steps/update, batch {args.batch_size}, "
                 f"{args.n_epochs} epochs, {args.action_dist} actions, one torch thread; "
                 f"{os.cpu_count()} CPUs; load average at the end {os.getloadavg()}")
    print("\n".join(lines))  # a benchmark script: the table is its output
    result = {"args": dataclasses.asdict(args), "rows": rows, "cpus": cpus, "ceiling": ceiling,
              "ceiling_measurements": ceilings,
              "concurrent_one_env_rate": together}
    if args.out:
        atomic_write_json(args.out, result)
    return result


if __name__ == "__main__":
    main()
