"""Train one PPO policy per muscle group with Ray RLlib's multi-agent API (optional ``ray`` extra).

Every muscle group of the grouping is an agent of the PettingZoo view
(``grouping.learn.multiagent.GroupedMuscleParallelEnv``) with its own policy in RLlib's policy map,
rewarded with its own muscles' share of the Pose reward. Defaults mirror ``scripts/train.py``'s
PPO (1024-step rollouts — its 8 envs × 128 steps —, minibatch 256, 10 epochs, learning rate 1e-3,
γ 0.95, GAE λ 0.95, one 24-unit layer per group, 20 evaluation episodes from reset seed 100;
tests/test_scripts.py checks that they agree), so the two can be compared at equal env steps. See docs/ray.md for running it on a Ray cluster.

The run folder ``<out>/<run_name>/`` holds:

* ``progress.csv``  — one row per RLlib iteration (env steps, mean training return, seconds),
* ``summary.json``  — arguments, per-group parameter counts, wall time, deterministic evaluation
  on the reset seeds ``--eval-seed``, ``--eval-seed`` + 1, ... (default 100–119, as
  ``scripts/train.py``),
* ``checkpoint/``   — the RLlib checkpoint (``Algorithm.from_checkpoint``), unless ``--no-save``.

Examples::

    pip install "musclegym[ray]"
    python scripts/train_rllib.py --env musclegym/ArmPose-v0 --steps 50000
    python scripts/train_rllib.py --env musclegym/MusashiPose-v0 --grouping out/musashi.json \\
        --address auto --num-env-runners 8 --num-learners 2        # on a Ray cluster
"""
from __future__ import annotations

import dataclasses
import logging
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tyro
from tqdm.auto import tqdm

from grouping.learn.rllib import evaluate_grouped, grouped_ppo_config, module_parameter_counts
from musclegym.io import atomic_write_json, atomic_write_text

logger = logging.getLogger("train_rllib")


@dataclass
class Args:
    env: str = "musclegym/ArmPose-v0"
    """Gymnasium id of the musclegym environment."""
    grouping: str | None = None
    """Grouping file (a `musclegym group` result JSON or a groups.json); default: the body's groups.json."""
    trial: int | None = None
    """Trial of a result JSON to use (default: the best one)."""
    overlap: str = "auto"
    """Rule for muscles listed in two groups: auto, first, duplicate or error (grouping.learn.wrappers)."""
    seed: int = 0
    """Seed of RLlib (network initialisation, sampling) and the env."""
    steps: int = 50_000
    """Environment steps to train for (rounded up to whole rollouts of --train-batch-size)."""
    hidden: list[int] = field(default_factory=lambda: [24])
    """Hidden widths of each group's actor and of its critic."""
    lr: float = 1e-3
    """Adam learning rate."""
    gamma: float = 0.95
    """Discount factor."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    train_batch_size: int = 1024
    """Env steps per PPO update (per learner; scripts/train.py: 8 envs x 128 steps)."""
    minibatch_size: int = 256
    """SGD minibatch size."""
    n_epochs: int = 10
    """Optimisation epochs per rollout."""
    normalize: bool = True
    """Normalise observations with running statistics (RLlib's MeanStdFilter connector)."""
    num_env_runners: int = 0
    """Rollout workers (0: sample in this process)."""
    num_learners: int = 0
    """Learner workers (0: update in this process)."""
    num_gpus_per_learner: float = 0.0
    """GPUs per learner worker."""
    address: str | None = None
    """Ray cluster address (`auto` on a cluster node); default: start a local Ray instance."""
    num_cpus: int | None = None
    """CPUs of the local Ray instance (default: Ray's detection); ignored with --address."""
    eval_episodes: int = 20
    """Deterministic evaluation episodes after training (0: skip)."""
    eval_seed: int = 100
    """Reset seed of the first evaluation episode (the others: + 1, ...); scripts/train.py's default."""
    save: bool = True
    """Write an RLlib checkpoint into the run folder."""
    out: str = "runs"
    """Folder that receives the run folder."""
    run_name: str | None = None
    """Run folder name (default: <env>__rllib_grouped__<seed>)."""
    threads: int = 1
    """torch CPU threads in this process."""
    progress: bool = True
    """Show a progress bar."""


def main(argv: list[str] | None = None) -> dict:
    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    import ray
    import torch

    import musclegym  # noqa: F401  (registers the ids in this process)
    from musclegym.model import body_groups_path

    torch.set_num_threads(args.threads)
    run_name = args.run_name or f"{args.env.split('/')[-1]}__rllib_grouped__{args.seed}"
    run_dir = Path(args.out).resolve() / run_name
    run_dir.mkdir(parents=True, exist_ok=True)

    grouping = args.grouping
    if grouping is None:
        import gymnasium as gym

        body = gym.make(args.env).unwrapped.body
        path = body_groups_path(body)
        if path is None:
            raise SystemExit(f"{body} is not a bundled body: pass --grouping result.json")
        grouping = str(path)
    grouping = str(Path(grouping).resolve())
    if not Path(grouping).is_file():
        raise SystemExit(f"--grouping {grouping}: no such file")

    if args.address:
        ray.init(address=args.address, include_dashboard=False, log_to_driver=False)
    else:
        ray.init(num_cpus=args.num_cpus, include_dashboard=False, log_to_driver=False)
    try:
        config = grouped_ppo_config(
            args.env, grouping, overlap=args.overlap, trial=args.trial, seed=args.seed, hidden=args.hidden, lr=args.lr,
            gamma=args.gamma, lambda_=args.gae_lambda, train_batch_size=args.train_batch_size,
            minibatch_size=args.minibatch_size, num_epochs=args.n_epochs, normalize_observations=args.normalize,
            num_env_runners=args.num_env_runners, num_learners=args.num_learners,
            num_gpus_per_learner=args.num_gpus_per_learner,
        )
        algo = config.build_algo()
        counts = module_parameter_counts(algo)
        logger.info("%s: %d per-group policies, %d parameters (%d in the actors)", run_name, len(counts),
                    sum(c["parameters"] for c in counts.values()), sum(c["actor_parameters"] for c in counts.values()))
        rows = ["iteration,env_steps,episode_return_mean,seconds"]
        bar = tqdm(total=args.steps, unit="step", disable=not args.progress, dynamic_ncols=True)
        start = time.perf_counter()
        steps, it = 0, 0
        while steps < args.steps:
            result = algo.train()
            it += 1
            steps = int(result["num_env_steps_sampled_lifetime"])
            ret = result["env_runners"].get("episode_return_mean", float("nan"))
            rows.append(f"{it},{steps},{float(ret):.6f},{time.perf_counter() - start:.3f}")
            bar.update(min(steps, args.steps) - bar.n)
            bar.set_postfix(ret=f"{float(ret):.2f}")
            if not args.progress and steps * 10 // args.steps > (steps - int(result["env_runners"].get("num_env_steps_sampled", 0))) * 10 // args.steps:
                logger.info("%d / %d steps, training return %.3f, %.0f s", steps, args.steps, float(ret),
                            time.perf_counter() - start)
        bar.close()
        seconds = time.perf_counter() - start
        atomic_write_text(run_dir / "progress.csv", "\n".join(rows) + "\n")
        if args.save:
            algo.save_to_path(str(run_dir / "checkpoint"))
        eval_mean = eval_std = None
        if args.eval_episodes > 0:
            returns = evaluate_grouped(algo, args.env, grouping, args.eval_episodes, args.eval_seed, overlap=args.overlap,
                                       trial=args.trial)
            eval_mean, eval_std = float(np.mean(returns)), float(np.std(returns))
        algo.stop()
    finally:
        ray.shutdown()
    summary = {
        "args": dataclasses.asdict(args), "run_name": run_name, "grouping": grouping, "api_stack": "new",
        "groups": sorted(counts), "parameters": sum(c["parameters"] for c in counts.values()),
        "actor_parameters": sum(c["actor_parameters"] for c in counts.values()), "per_group": counts,
        "env_steps": steps, "iterations": it, "seconds": seconds, "steps_per_second": steps / seconds,
        "eval_return_mean": eval_mean, "eval_return_std": eval_std, "eval_seeds": list(range(args.eval_seed, args.eval_seed + args.eval_episodes)),
        "command": " ".join([os.path.basename(sys.executable), "scripts/train_rllib.py", *(argv if argv is not None else sys.argv[1:])]),
    }
    atomic_write_json(run_dir / "summary.json", summary)
    logger.info("%s: %d steps in %.0f s (%.0f steps/s), eval return %s", run_name, steps, seconds, steps / seconds, eval_mean)
    return summary


if __name__ == "__main__":
    main()
