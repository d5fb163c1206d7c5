"""PPO smoke test: does stable-baselines3's PPO (MlpPolicy, near-default settings) learn
``musclegym/ArmPose-v0`` within a few minutes on a laptop CPU?

It evaluates the untrained policy on fixed evaluation seeds, trains, evaluates again on the
same seeds, prints both mean returns (and the mean normalised length error), and writes a
learning curve (training-episode returns) as a PNG next to a JSON summary::

    python scripts/ppo_smoke.py                      # default budget: 300k steps, ~2 min on one core
    python scripts/ppo_smoke.py --steps 20000        # quicker look
    python scripts/ppo_smoke.py --env-id musclegym/ArmReach-v0

Observations are raw muscle lengths (metres): they are normalised by ``VecNormalize``, as
stable-baselines3 recommends for MuJoCo tasks; rewards are reported unnormalised.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import musclegym  # noqa: F401  (registers the ids)


@dataclass
class Args:
    env_id: str = "musclegym/ArmPose-v0"
    """the environment id"""
    steps: int = 300_000
    """total environment steps of training"""
    seed: int = 1
    """seed of the run (torch, numpy, environments)"""
    n_envs: int = 8
    """parallel environments (in one process: DummyVecEnv)"""
    n_steps: int = 256
    """rollout length per environment and update (PPO n_steps)"""
    batch_size: int = 256
    """PPO minibatch size"""
    n_epochs: int = 10
    """PPO epochs per update"""
    learning_rate: float = 3e-4
    """Adam learning rate"""
    gamma: float = 0.98
    """discount factor"""
    eval_episodes: int = 20
    """evaluation episodes before and after training (same seeds)"""
    output_dir: str = "runs"
    """where the learning curve PNG, the JSON summary (and TensorBoard logs) go"""
    tensorboard: bool = False
    """write TensorBoard scalars (needs the tensorboard package)"""
    torch_threads: int = 1
    """torch CPU threads"""


def parse_args() -> Args:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    for field in dataclasses.fields(Args):
        flag = "--" + field.name.replace("_", "-")
        if field.type in ("bool", bool):
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=field.default)
        else:
            kind = {"int": int, "float": float, "str": str}[str(field.type)]
            parser.add_argument(flag, type=kind, default=field.default)
    return Args(**vars(parser.parse_args()))


def evaluate(model, vec_normalize, env_id: str, episodes: int, seed: int) -> tuple[float, float]:
    """Mean return and mean final ``length_error`` (Pose) / ``distance`` (Reach) of the
    deterministic policy over ``episodes`` episodes with seeds ``seed, seed+1, ...``."""
    env = gym.make(env_id)
    returns, finals = [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        total, done, info = 0.0, False, {}
        while not done:
            norm = vec_normalize.normalize_obs(obs[None].astype(np.float32))
            action, _ = model.predict(norm, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action[0])
            total += reward
            done = terminated or truncated
        returns.append(total)
        finals.append(info.get("length_error", info.get("distance", np.nan)))
    env.close()
    return float(np.mean(returns)), float(np.mean(finals))


def atomic_write(path: Path, write) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def main(args: Args) -> dict:
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(args.torch_threads)
    run_name = f"{args.env_id.replace('/', '_')}__ppo_smoke__{args.seed}__{int(time.time())}"
    out = Path(args.output_dir)
    out.mkdir(parents=True, exist_ok=True)

    # seeding: torch + numpy via SB3's seed, environments via reset seeds derived from args.seed
    venv = make_vec_env(args.env_id, n_envs=args.n_envs, seed=args.seed)  # Monitor-wrapped
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=args.gamma)
    model = PPO(
        "MlpPolicy", venv, n_steps=args.n_steps, batch_size=args.batch_size, n_epochs=args.n_epochs,
        learning_rate=args.learning_rate, gamma=args.gamma, seed=args.seed, device="cpu", verbose=0,
        tensorboard_log=str(out / "tb") if args.tensorboard else None,
    )
    eval_seed = 10_000 + args.seed
    venv.training = False
    start_return, start_error = evaluate(model, venv, args.env_id, args.eval_episodes, eval_seed)
    venv.training = True
    print(f"[{run_name}] untrained policy: mean return {start_return:.3f}, final error {start_error:.4f}")

    t0 = time.perf_counter()
    model.learn(total_timesteps=args.steps, tb_log_name=run_name, progress_bar=False)
    train_seconds = time.perf_counter() - t0

    venv.training = False
    end_return, end_error = evaluate(model, venv, args.env_id, args.eval_episodes, eval_seed)
    print(f"[{run_name}] trained policy:   mean return {end_return:.3f}, final error {end_error:.4f} "
          f"({args.steps} steps in {train_seconds:.0f} s, {args.steps / train_seconds:.0f} steps/s)")

    episodes = [ep for env in venv.venv.envs for ep in _monitor_episodes(env)]
    episodes.sort(key=lambda e: e[0])
    times = np.array([e[0] for e in episodes])
    returns = np.array([e[1] for e in episodes])
    k = max(1, len(returns) // 10)
    summary = {
        "run_name": run_name,
        "args": dataclasses.asdict(args),
        "eval_return_start": start_return,
        "eval_return_end": end_return,
        "eval_final_error_start": start_error,
        "eval_final_error_end": end_error,
        "train_return_first_10pct": float(returns[:k].mean()) if len(returns) else None,
        "train_return_last_10pct": float(returns[-k:].mean()) if len(returns) else None,
        "train_episodes": int(len(returns)),
        "train_seconds": train_seconds,
        "steps_per_second": args.steps / train_seconds,
    }
    print(f"[{run_name}] training episodes: first 10 % mean return {summary['train_return_first_10pct']:.3f}, "
          f"last 10 % {summary['train_return_last_10pct']:.3f} ({len(returns)} episodes)")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    steps_axis = np.cumsum([e[2] for e in episodes])
    ax.plot(steps_axis, returns, ".", alpha=0.25, label="episode return")
    if len(returns) >= k:
        smooth = np.convolve(returns, np.ones(k) / k, mode="valid")
        ax.plot(steps_axis[k - 1:], smooth, "-", label=f"moving mean ({k} episodes)")
    ax.axhline(start_return, color="gray", ls="--", label="eval before")
    ax.axhline(end_return, color="black", ls="--", label="eval after")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("return")
    ax.set_title(f"PPO on {args.env_id}")
    ax.legend(fontsize=7)
    fig.tight_layout()
    png = out / f"{run_name}.png"
    atomic_write(png, lambda tmp: fig.savefig(tmp, dpi=100, format="png"))
    plt.close(fig)
    summary["curve_png"] = str(png)
    atomic_write(out / f"{run_name}.json", lambda tmp: Path(tmp).write_text(json.dumps(summary, indent=2)))
    print(f"[{run_name}] wrote {png}")
    return summary


def _monitor_episodes(env) -> list[tuple[float, float, int]]:
    """(wall time, return, length) of every finished episode of a Monitor-wrapped env."""
    while not hasattr(env, "get_episode_rewards"):
        env = env.env
    return list(zip(env.get_episode_times(), env.get_episode_rewards(), env.get_episode_lengths()))


if __name__ == "__main__":
    main(parse_args())
