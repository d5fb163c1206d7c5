"""Benchmark: cost of ``env.step`` against raw ``mujoco.mj_step`` on the same model.

For every bundled body (and each task), the unwrapped environment with its default
observation is stepped with a fixed activation vector, and the same compiled model is stepped
with ``mujoco.mj_step(model, data, nstep=frame_skip)`` in the same run: the ratio is the
overhead of the environment (action checks, observation, reward, info). The two are timed
step by step, alternating (``env.step``, then ``mj_step`` on a copy of the same state), so
machine load affects both alike; each figure is the median per-step time over ``--repeats``
blocks of ``--steps`` steps, both simulations restarting from the same state every block::

    python scripts/bench/bench_env_step.py
    python scripts/bench/bench_env_step.py --bodies arm --tasks Pose --steps 2000
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import mujoco
import gymnasium as gym
import numpy as np
import tyro

import musclegym
from musclegym.model import available_bodies


def time_interleaved(env, action, model, data, ctrl, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-step wall times of ``env.step`` and of the raw ``mj_step`` loop, alternating step by
    step so that both see the same machine load."""
    step, mj_step, clock = env.step, mujoco.mj_step, time.perf_counter
    frame_skip = env.frame_skip
    env_t, raw_t = np.empty(steps), np.empty(steps)
    for k in range(steps):
        t0 = clock()
        step(action)
        t1 = clock()
        data.ctrl[:] = ctrl
        mj_step(model, data, nstep=frame_skip)
        t2 = clock()
        env_t[k] = t1 - t0
        raw_t[k] = t2 - t1
    return env_t, raw_t


def bench(body: str, task: str, steps: int, repeats: int) -> dict:
    env = gym.make(f"musclegym/{musclegym.BODIES[body]}{task}-v0").unwrapped
    env.reset(seed=0)
    model = env.model
    data = mujoco.MjData(model)
    if env._key_id >= 0:
        mujoco.mj_resetDataKeyframe(model, data, env._key_id)
    mujoco.mj_forward(model, data)
    action = np.full(env.n_muscles, 0.3, dtype=np.float32)
    ctrl = np.zeros(model.nu)
    ctrl[env._muscle_ids] = action
    env_t, raw_t = [], []
    for _ in range(repeats):
        env.reset(seed=0)  # both simulations start every block from the same state
        mujoco.mj_setState(model, data, env.get_full_state(), mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(model, data)
        e_block, r_block = time_interleaved(env, action, model, data, ctrl, steps)
        env_t.append(e_block)
        raw_t.append(r_block)
    e, r = float(np.median(np.concatenate(env_t))), float(np.median(np.concatenate(raw_t)))
    return {"body": body, "task": task, "muscles": env.n_muscles, "frame_skip": env.frame_skip,
            "env_us": e * 1e6, "raw_us": r * 1e6, "ratio": e / r}


@dataclass
class Args:
    bodies: list[str] | None = None
    """bodies to time (default: every bundled body)"""
    tasks: list[str] = field(default_factory=lambda: ["Babble", "Pose", "Reach"])
    """tasks to time"""
    steps: int = 300
    """env steps per timed block"""
    repeats: int = 5
    """timed blocks"""


def main(argv: list[str] | None = None) -> None:
    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0],
                    config=(tyro.conf.FlagCreatePairsOff,))
    bodies = args.bodies or [b for b in musclegym.BODIES if b in available_bodies()]
    print(f"{'body':8s} {'task':7s} {'muscles':>7s} {'skip':>4s} {'env.step us':>12s} "
          f"{'mj_step x skip us':>18s} {'ratio':>6s}")
    for body in bodies:
        for task in args.tasks:
            row = bench(body, task, args.steps, args.repeats)
            print(f"{row['body']:8s} {row['task']:7s} {row['muscles']:7d} {row['frame_skip']:4d} "
                  f"{row['env_us']:12.1f} {row['raw_us']:18.1f} {row['ratio']:6.2f}")


if __name__ == "__main__":
    main()
