"""Benchmark: cost of ``env.step`` against raw ``mujoco.mj_step`` on the same model.

For every bundled body (and each task), the unwrapped environment with its default
observation is stepped with a fixed activation vector, and the same compiled model is stepped
with ``mujoco.mj_step(model, data, nstep=frame_skip)`` in the same run: the ratio is the
overhead of the environment (action checks, observation, reward, info). Timings are the
median of ``--repeats`` blocks of ``--steps`` steps, the two interleaved so machine load
affects both alike::

    python scripts/bench_env_step.py
    python scripts/bench_env_step.py --bodies arm --tasks Pose --steps 2000
"""
from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
import gymnasium as gym

import musclegym
from musclegym.model import available_bodies


def time_env(env, action, steps: int) -> float:
    step = env.step
    t = time.perf_counter()
    for _ in range(steps):
        step(action)
    return (time.perf_counter() - t) / steps


def time_raw(model, data, ctrl, frame_skip: int, steps: int) -> float:
    mj_step = mujoco.mj_step
    t = time.perf_counter()
    for _ in range(steps):
        data.ctrl[:] = ctrl
        mj_step(model, data, nstep=frame_skip)
    return (time.perf_counter() - t) / steps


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
    time_env(env, action, 50)  # warm up
    time_raw(model, data, ctrl, env.frame_skip, 50)
    env_t, raw_t = [], []
    for _ in range(repeats):
        env_t.append(time_env(env, action, steps))
        raw_t.append(time_raw(model, data, ctrl, env.frame_skip, steps))
        env.reset(seed=0)  # keep both simulations in the same regime
        mujoco.mj_resetData(model, data)
        if env._key_id >= 0:
            mujoco.mj_resetDataKeyframe(model, data, env._key_id)
    e, r = float(np.median(env_t)), float(np.median(raw_t))
    return {"body": body, "task": task, "muscles": env.n_muscles, "frame_skip": env.frame_skip,
            "env_us": e * 1e6, "raw_us": r * 1e6, "ratio": e / r}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bodies", nargs="*", default=None, help="default: every bundled body")
    parser.add_argument("--tasks", nargs="*", default=["Babble", "Pose", "Reach"])
    parser.add_argument("--steps", type=int, default=1000, help="env steps per timed block")
    parser.add_argument("--repeats", type=int, default=5, help="timed blocks (median)")
    args = parser.parse_args()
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
