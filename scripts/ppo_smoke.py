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

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import tyro
from matplotlib.figure import Figure

import musclegym  # noqa: F401  (registers the ids)
from musclegym.io import atomic_write_bytes, atomic_write_json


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
    eval_episodes: int = 4
    """evaluation episodes before and after training (reset seeds 100, 101, ...; one eval env each)"""
    progress: bool = False
    """show SB3's progress bar (rich)"""
    output_dir: str = "runs"
    """where the learning curve PNG, the JSON summary (and TensorBoard logs) go"""
    tensorboard: bool = False
    """write TensorBoard scalars (needs the tensorboard package)"""
    torch_threads: int = 1
    """torch CPU threads"""


def parse_args(argv: list[str] | None = None) -> Args:
    return tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])


def evaluate(model, eval_env, seed: int, episodes: int) -> tuple[float, float]:
    """SB3's ``evaluate_policy`` on the episodes reset with seeds ``seed .. seed + episodes − 1``
    (one per eval env), and the mean final ``length_error`` (Pose) / ``distance`` (Reach)."""
    from stable_baselines3.common.evaluation import evaluate_policy

    finals: list[float] = []

    def last_info(locals_, _globals):
        if locals_["done"]:
            info = locals_["info"]
            finals.append(float(info.get("length_error", info.get("distance", np.nan))))

    eval_env.seed(seed)
    returns, _ = evaluate_policy(model, eval_env, n_eval_episodes=episodes, deterministic=True,
                                 return_episode_rewards=True, callback=last_info)
    return float(np.mean(returns)), float(np.mean(finals))


def main(args: Args) -> dict:
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize, sync_envs_normalization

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
    eval_seed = 100  # the same episodes for every run (docs/results.md evaluates on seeds 100-103)
    eval_env = VecNormalize(make_vec_env(args.env_id, n_envs=args.eval_episodes, seed=eval_seed), training=False,
                            norm_reward=False)
    sync_envs_normalization(venv, eval_env)
    start_return, start_error = evaluate(model, eval_env, eval_seed, args.eval_episodes)
    print(f"[{run_name}] untrained policy: mean return {start_return:.3f}, final error {start_error:.4f}")

    t0 = time.perf_counter()
    model.learn(total_timesteps=args.steps, tb_log_name=run_name, progress_bar=args.progress)
    train_seconds = time.perf_counter() - t0

    sync_envs_normalization(venv, eval_env)
    end_return, end_error = evaluate(model, eval_env, eval_seed, args.eval_episodes)
    print(f"[{run_name}] trained policy:   mean return {end_return:.3f}, final error {end_error:.4f} "
          f"({args.steps} steps in {train_seconds:.0f} s, {args.steps / train_seconds:.0f} steps/s)")

    episodes = [ep for env in venv.venv.envs for ep in _monitor_episodes(env)]
    episodes.sort(key=lambda e: e[0])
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

    fig = Figure(figsize=(6, 3.5))
    ax = fig.add_subplot()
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
    import io

    buf = io.BytesIO()
    fig.savefig(buf, dpi=100, format="png")
    atomic_write_bytes(png, buf.getvalue())
    summary["curve_png"] = str(png)
    atomic_write_json(out / f"{run_name}.json", summary)
    print(f"[{run_name}] wrote {png}")
    return summary


def _monitor_episodes(env) -> list[tuple[float, float, int]]:
    """(wall time, return, length) of every finished episode of a Monitor-wrapped env."""
    while not hasattr(env, "get_episode_rewards"):
        env = env.env
    return list(zip(env.get_episode_times(), env.get_episode_rewards(), env.get_episode_lengths()))


if __name__ == "__main__":
    main(parse_args())
