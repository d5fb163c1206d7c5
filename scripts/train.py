"""Train PPO or SAC on a musclegym env with a full (dense) or a per-group policy.

One run = one (env, algo, policy kind, seed). The run folder ``<out>/<run_name>/`` holds:

* ``monitor.csv``   — one row per training episode (return ``r``, length ``l``, time ``t``),
* ``eval.csv``      — with ``--eval-every``: deterministic return on fixed evaluation episodes,
* ``progress.csv`` and TensorBoard event files — SB3's training scalars,
* ``model.zip``     — the trained model (``PPO.load`` / ``SAC.load``),
* ``vecnormalize.pkl`` — observation-normalisation statistics (``VecNormalize.load``), unless
  ``--no-normalize``,
* ``grouping.json`` — the resolved grouping the policy was built from (grouped runs),
* ``summary.json``  — arguments, parameter counts, wall time, final deterministic evaluation.

Examples::

    python scripts/train.py --env musclegym/ArmPose-v0 --algo ppo --obs grouped --steps 50000
    python scripts/train.py --env musclegym/MusashiPose-v0 --obs full --seed 1
    python scripts/train.py --env musclegym/MusashiPose-v0 --grouping result.json --algo sac
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
from tqdm.auto import tqdm

import musclegym  # noqa: F401  (registers the env ids)
from musclegym.io import atomic_write_json
from grouping.learn.policies import GroupedActorCriticPolicy, GroupedSACPolicy, count_parameters
from grouping.learn.wrappers import GroupLayout
from musclegym.model import body_groups_path


@dataclass
class Args:
    env: str = "musclegym/MusashiPose-v0"
    """Gymnasium id of the musclegym environment."""
    algo: str = "ppo"
    """Learning algorithm: ppo or sac."""
    obs: str = "grouped"
    """Policy kind: full (SB3's dense MlpPolicy) or grouped (one sub-network per muscle group)."""
    grouping: str | None = None
    """Grouping file (a `musclegym group` result JSON or a groups.json); default: the body's groups.json."""
    trial: int | None = None
    """Trial of a result JSON to use (default: the best one)."""
    overlap: str = "first"
    """Rule for muscles listed in two groups: first or duplicate (observations only)."""
    net_arch: list[int] | None = None
    """Hidden widths: per group for grouped policies (default 24 for PPO, 64 64 for SAC), whole network for full ones (SB3's default)."""
    critic: str = "grouped"
    """Critic of a grouped policy: grouped (sum of per-group values) or full (dense)."""
    seed: int = 0
    """Seed of the env, the network initialisation and the algorithm."""
    steps: int = 100_000
    """Environment steps to train for."""
    learning_rate: float = 3e-4
    """Adam learning rate."""
    n_steps: int = 2048
    """PPO rollout length per update."""
    gamma: float = 0.99
    """Discount factor."""
    gae_lambda: float = 0.95
    """PPO: GAE lambda."""
    n_epochs: int = 10
    """PPO: optimisation epochs per rollout."""
    batch_size: int = 64
    """Mini-batch size (PPO and SAC)."""
    learning_starts: int = 1000
    """SAC: random steps before learning starts."""
    log_std_init: float = -1.0
    """Initial log standard deviation of the Gaussian policy (activations live in [0, 1], so SB3's 0.0 mostly clips)."""
    normalize: bool = True
    """Normalise observations with running statistics (VecNormalize; saved beside the model as vecnormalize.pkl)."""
    eval_episodes: int = 5
    """Deterministic evaluation episodes (fixed reset seeds, so every run and checkpoint sees the same targets; 0: skip)."""
    eval_every: int = 0
    """Evaluate every this many env steps into eval.csv (0: only at the end)."""
    out: str = "runs"
    """Folder that receives the run folder."""
    run_name: str | None = None
    """Run folder name (default: <env>__<algo>_<obs>__<seed>)."""
    threads: int = 1
    """torch CPU threads."""
    progress: bool = True
    """Show a progress bar."""


def dataclass_parser(cls, description: str, epilog: str | None = None) -> argparse.ArgumentParser:
    """argparse built from a dataclass: one flag per field, help = the field's docstring.

    Shared by the scripts in this folder (``from train import dataclass_parser``).
    """
    docs = _field_docs(cls)
    parser = argparse.ArgumentParser(description=description, epilog=epilog)
    for f in dataclasses.fields(cls):
        flag = "--" + f.name.replace("_", "-")
        if f.type in ("bool", bool):
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=f.default, help=docs[f.name])
        elif "list" in str(f.type):
            parser.add_argument(flag, type=int, nargs="+", default=None, help=docs[f.name])
        else:
            kind = {"int": int, "float": float}.get(str(f.type).split(" ")[0], str)
            parser.add_argument(flag, type=kind, default=f.default, help=docs[f.name])
    return parser


def parse_args(argv: list[str] | None = None) -> Args:
    return Args(**vars(dataclass_parser(Args, __doc__.split("\n\n")[0]).parse_args(argv)))


def _field_docs(cls) -> dict[str, str]:
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body
    docs = {}
    for node, nxt in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant):
            docs[node.target.id] = str(nxt.value.value)
    return docs


class TqdmCallback(BaseCallback):
    """A tqdm bar over environment steps (SB3's own bar needs `rich`)."""

    def __init__(self, total: int, enabled: bool = True):
        super().__init__()
        self.bar = tqdm(total=total, unit="step", disable=not enabled, dynamic_ncols=True)

    def _on_step(self) -> bool:
        self.bar.update(self.model.num_timesteps - self.bar.n)
        return True

    def _on_training_end(self) -> None:
        self.bar.close()


def evaluate(model, env_id: str, vec_env, n_episodes: int, seed: int) -> tuple[float, float]:
    """Mean and std of deterministic returns on episodes reset with seeds ``seed .. seed+n-1``."""
    env = gym.make(env_id)
    normalizer = vec_env if isinstance(vec_env, VecNormalize) else None
    returns = []
    for i in range(n_episodes):
        obs, _ = env.reset(seed=seed + i)
        done, total = False, 0.0
        while not done:
            x = normalizer.normalize_obs(obs) if normalizer is not None else obs
            action, _ = model.predict(x, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return float(np.mean(returns)), float(np.std(returns))


class EvalCallback(BaseCallback):
    """Deterministic evaluation every ``every`` env steps, appended to ``eval.csv``."""

    def __init__(self, every: int, env_id: str, vec_env, n_episodes: int, seed: int, path: Path):
        super().__init__()
        self.every, self.env_id, self.vec_env, self.n, self.seed, self.path = every, env_id, vec_env, n_episodes, seed, path
        self.next = every
        path.write_text("step,return_mean,return_std\n")

    def record(self, step: int) -> None:
        mean, std = evaluate(self.model, self.env_id, self.vec_env, self.n, self.seed)
        with open(self.path, "a") as f:
            f.write(f"{step},{mean:.6f},{std:.6f}\n")
        self.logger.record("eval/return_mean", mean)

    def _on_training_start(self) -> None:
        self.record(0)

    def _on_step(self) -> bool:
        if self.model.num_timesteps >= self.next:
            self.record(self.model.num_timesteps)
            self.next += self.every
        return True


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    if args.algo not in ("ppo", "sac"):
        raise SystemExit(f"--algo must be ppo or sac, not {args.algo!r}")
    if args.obs not in ("full", "grouped"):
        raise SystemExit(f"--obs must be full or grouped, not {args.obs!r}")
    run_name = args.run_name or f"{args.env.split('/')[-1]}__{args.algo}_{args.obs}__{args.seed}"
    run_dir = Path(args.out) / run_name
    run_dir.mkdir(parents=True, exist_ok=True)

    # seeding: one block
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    np.random.seed(args.seed)

    env = Monitor(gym.make(args.env), filename=str(run_dir / "monitor.csv"))  # raw returns, before normalising
    env.reset(seed=args.seed)
    env.action_space.seed(args.seed)
    body = env.unwrapped.body
    vec_env = DummyVecEnv([lambda: env])
    if args.normalize:
        vec_env = VecNormalize(vec_env, norm_obs=True, norm_reward=False)

    policy_kwargs: dict = {}
    grouping_source = args.grouping
    if args.obs == "grouped":
        if grouping_source is None:
            path = body_groups_path(body)
            if path is None:
                raise SystemExit(f"{body} is not a bundled body: pass --grouping result.json")
            grouping_source = str(path)
        groups = grouping_source
        if args.trial is not None:
            from grouping.discovery.schemas import load_groups

            groups = load_groups(grouping_source, trial=args.trial, muscle_names=env.unwrapped.muscle_names)
        layout = GroupLayout.from_env(env, groups, overlap=args.overlap)
        extra = dict(critic=args.critic)
        if args.net_arch:
            extra["net_arch"] = list(args.net_arch)
        policy_kwargs = {**layout.policy_kwargs(), **extra}
        policy_kwargs["log_std_init"] = args.log_std_init
        atomic_write_json(run_dir / "grouping.json", {
            "env": args.env, "body": body, "source": grouping_source, "trial": args.trial, "overlap": args.overlap,
            "muscles": list(layout.muscle_names), "groups": layout.groups_by_name(),
            "observed": {g: [layout.muscle_names[i] for i in layout.group_indices[g]] for g in layout.group_names},
        })
        policy = GroupedActorCriticPolicy if args.algo == "ppo" else GroupedSACPolicy
    else:
        policy = "MlpPolicy"
        if args.net_arch:
            policy_kwargs["net_arch"] = list(args.net_arch)
        policy_kwargs["log_std_init"] = args.log_std_init

    if args.algo == "ppo":
        model = PPO(policy, vec_env, learning_rate=args.learning_rate, n_steps=args.n_steps, batch_size=args.batch_size,
                    gamma=args.gamma, gae_lambda=args.gae_lambda, n_epochs=args.n_epochs,
                    policy_kwargs=policy_kwargs, seed=args.seed, device="cpu", verbose=0)
    else:
        model = SAC(policy, vec_env, learning_rate=args.learning_rate, batch_size=args.batch_size, gamma=args.gamma,
                    learning_starts=args.learning_starts, policy_kwargs=policy_kwargs, seed=args.seed, device="cpu",
                    verbose=0)
    model.set_logger(configure(str(run_dir), ["csv", "tensorboard"]))
    n_params = count_parameters(model.policy)
    if args.algo == "sac":
        n_actor = count_parameters(model.policy.actor)
    else:  # the part used at deployment: actor trunk, mean head, log-std
        p = model.policy
        n_actor = count_parameters(p.mlp_extractor.policy_net) + count_parameters(p.action_net) + p.log_std.numel()
    logging.info("%s: %s %s policy, %d parameters (%d in the actor)", run_name, args.algo, args.obs, n_params, n_actor)

    start = time.perf_counter()
    callbacks = [TqdmCallback(args.steps, args.progress)]
    eval_seed = 10_000  # the same evaluation episodes (targets) for every run and seed
    if args.eval_every > 0 and args.eval_episodes > 0:
        callbacks.append(EvalCallback(args.eval_every, args.env, vec_env, args.eval_episodes, eval_seed, run_dir / "eval.csv"))
    model.learn(total_timesteps=args.steps, callback=callbacks)
    seconds = time.perf_counter() - start
    model.save(run_dir / "model.zip")
    if args.normalize:
        vec_env.save(str(run_dir / "vecnormalize.pkl"))

    eval_mean = eval_std = None
    if args.eval_episodes > 0:
        eval_mean, eval_std = evaluate(model, args.env, vec_env, args.eval_episodes, eval_seed)
    summary = {
        "args": dataclasses.asdict(args), "run_name": run_name, "body": body, "grouping": grouping_source,
        "parameters": n_params, "actor_parameters": n_actor, "seconds": seconds,
        "steps_per_second": args.steps / seconds, "eval_return_mean": eval_mean, "eval_return_std": eval_std,
        "command": " ".join([os.path.basename(sys.executable), "scripts/train.py", *(argv if argv is not None else sys.argv[1:])]),
    }
    atomic_write_json(run_dir / "summary.json", summary)
    logging.info("%s: %.0f s (%.0f steps/s), eval return %s", run_name, seconds, summary["steps_per_second"], eval_mean)
    return summary


if __name__ == "__main__":
    main()
