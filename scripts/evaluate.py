"""Evaluate a policy trained by scripts/train.py over seeded episodes and record a video of one.

Reads ``MODEL_DIR/model.zip`` (PPO or SAC, full or grouped policy), ``MODEL_DIR/vecnormalize.pkl``
(observation statistics, when the run normalised) and ``MODEL_DIR/summary.json`` (env id, env
keywords, algorithm, evaluation seeds, unless given). Runs ``--episodes`` episodes reset with seeds
``--seed``, ``--seed`` + 1, ... (default: the run's own ``eval_seed`` / ``eval_episodes``, so the
mean return matches its ``eval_return_mean``; 10000 × 5 for runs that do not record them), with
deterministic actions unless ``--no-deterministic``, and writes into ``--out`` (default
``MODEL_DIR/eval``):

* ``eval.json``       — per episode: return, length, final and mean success, the first step with
  success, final and mean error (Pose: RMS normalised muscle-length error
  ``info["length_error"]``; Reach: hand–target distance ``info["distance"]``), the episode sum of
  each reward term (``info["reward_*"]``), and their means over the episodes; with ``--ceiling``
  (a run over group commands, on a task with a target posture) also ``ceiling``: the model-based
  oracle and the oracle passed through this run's own command space (the ``oracle-commands``
  reference, :mod:`grouping.learn.baselines`) on the same episodes, an estimate of how much of the
  oracle's return the command space lets any policy reach;
* ``episode<k>.gif``  — (or ``.mp4`` with ``--video mp4``, which needs imageio + imageio-ffmpeg)
  episode ``--video-episode`` rendered offscreen (``render_mode="rgb_array"``; headless with
  ``MUJOCO_GL=egl``) with the target drawn: Reach's target spheres are in the scene, Pose's target
  is a strip of per-muscle length-error bars along the bottom (up/red: longer than the target
  length, down/blue: shorter, flat: on target). GIFs are written with Pillow, no ffmpeg needed.

Example::

    MUJOCO_GL=egl python scripts/evaluate.py runs/ArmPose-v0__ppo_grouped-per_group__0 --episodes 10
"""
from __future__ import annotations

import dataclasses
import io
import logging
import math
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import gymnasium as gym
import numpy as np
import tyro

from grouping.learn.evaluation import evaluate, run_episode
from grouping.learn.runs import RunFolderError, load_run_policy, make_run_env, run_info

logger = logging.getLogger("evaluate")


@dataclass
class Args:
    model_dir: Annotated[Path, tyro.conf.Positional]
    """Run folder of scripts/train.py (model.zip, vecnormalize.pkl, summary.json)."""
    episodes: int | None = None
    """Evaluation episodes (default: the run's eval_episodes from summary.json, else 5)."""
    seed: int | None = None
    """Reset seed of the first episode, the others seed + 1, ... (default: the run's eval_seed, else 10000)."""
    env: str | None = None
    """Gymnasium id (default: from summary.json / grouping.json)."""
    algo: Literal["ppo", "sac"] | None = None
    """Algorithm of model.zip (default: from summary.json)."""
    max_episode_steps: int | None = None
    """Cut episodes at this many steps (default: the run's episode length, else the env's own limit)."""
    deterministic: bool = True
    """Take the policy's mean action (else sample)."""
    video: Literal["gif", "mp4", "none"] = "gif"
    """Video of one episode: gif (Pillow), mp4 (imageio + imageio-ffmpeg) or none."""
    video_episode: int = 0
    """Which evaluation episode to record (0-based)."""
    frame_every: int = 1
    """Render every this many steps (software rendering is slow; the video still plays in real time)."""
    width: int = 320
    """Video width in pixels."""
    height: int = 240
    """Video height in pixels."""
    fps: float | None = None
    """Video frame rate (default: real time, 1 / env dt)."""
    out: Path | None = None
    """Output folder (default: MODEL_DIR/eval)."""
    progress: bool = True
    """Show a progress bar over episodes."""
    ceiling: bool = False
    """Also run the oracle and the oracle through the run's group commands on the same episodes (runs over commands)."""


def draw_length_errors(frame: np.ndarray, errors: np.ndarray, full_scale: float = 0.5) -> np.ndarray:
    """The frame with a strip of per-muscle error bars along its bottom (Pose's target, drawn).

    One bar per muscle, in muscle order, from the strip's middle line: up and red where the
    muscle is longer than its target length, down and blue where it is shorter; a bar reaches
    the strip's edge at ``|e| >= full_scale`` (normalised by the length span). All bars flat:
    on target.
    """
    out = np.array(frame, dtype=np.uint8, copy=True)
    h, w = out.shape[:2]
    strip = max(8, h // 6)
    top, mid = h - strip, h - strip // 2
    out[top:] = (out[top:].astype(np.uint16) + 3 * 255) // 4  # a light band, the scene faint behind
    out[mid, :] = (90, 90, 90)
    n = len(errors)
    edges = np.linspace(0, w, n + 1).astype(int)
    half = strip // 2 - 1
    for i, e in enumerate(np.clip(np.asarray(errors, dtype=float) / full_scale, -1.0, 1.0)):
        left, right = edges[i], max(edges[i] + 1, edges[i + 1] - (1 if edges[i + 1] - edges[i] > 2 else 0))
        size = int(round(abs(e) * half))
        if size == 0:
            continue
        rows = slice(mid - size, mid) if e > 0 else slice(mid + 1, mid + 1 + size)
        out[rows, left:right] = (214, 39, 40) if e > 0 else (31, 119, 180)
    if strip >= 40:  # room for a caption above the strip
        from PIL import Image, ImageDraw

        image = Image.fromarray(out)
        draw = ImageDraw.Draw(image)
        caption = "muscle length - target (red: longer, blue: shorter)"
        box = draw.textbbox((4, top - 13), caption)
        draw.rectangle((box[0] - 2, box[1] - 1, box[2] + 2, top - 1), fill=(235, 235, 235))
        draw.text((4, top - 13), caption, fill=(30, 30, 30))
        out = np.asarray(image).copy()
    return out


def frame_renderer(env: gym.Env):
    """``render()`` for the video: the env's frame, with Pose's per-muscle length errors drawn in
    (Reach draws its own target spheres)."""
    task = env.unwrapped
    if hasattr(task, "muscle_length_error"):
        return lambda: draw_length_errors(env.render(), task.muscle_length_error())
    return env.render


def write_video(frames: list[np.ndarray], path: Path, fps: float) -> Path:
    """GIF (Pillow) or MP4 (imageio-ffmpeg), chosen by the suffix; written atomically."""
    from musclegym.io import atomic_write_bytes

    if not frames:
        raise ValueError("no frames to write")
    if path.suffix == ".gif":
        from PIL import Image

        images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
        buf = io.BytesIO()
        images[0].save(buf, format="GIF", save_all=True, append_images=images[1:],
                       duration=max(1, round(1000.0 / fps)), loop=0)
        return atomic_write_bytes(path, buf.getvalue())
    if path.suffix == ".mp4":
        try:
            import imageio.v2 as imageio
        except ImportError:
            raise SystemExit("--video mp4 needs imageio and imageio-ffmpeg (pip install imageio imageio-ffmpeg); "
                             "--video gif needs neither") from None
        with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
            tmp_path = Path(tmp) / path.name
            with imageio.get_writer(tmp_path, fps=fps, codec="libx264", macro_block_size=1) as writer:
                for f in frames:
                    writer.append_data(np.asarray(f, dtype=np.uint8))
            return atomic_write_bytes(path, tmp_path.read_bytes())
    raise ValueError(f"{path}: video must end in .gif or .mp4")


def command_space_ceiling(env: gym.Env, seeds) -> dict:
    """The oracle and the oracle through ``env``'s group commands on ``seeds`` (``--ceiling``;
    ``env`` is a run's env under its :class:`~grouping.learn.commands.GroupCommandAction`)."""
    from grouping.learn.baselines import run_controller

    out = {}
    for name, controller, on in (("oracle", "oracle", env.env), ("oracle_commands", "oracle-commands", env)):
        r = run_controller(on, controller, seeds)
        out[name] = {"return_mean": r["mean"], "success_mean": r["success"], "final_error_mean": r["final_error"]}
    logger.info("ceiling: the oracle %.3f (success %.0f %%), through this run's %d commands %.3f (success %.0f %%)",
                out["oracle"]["return_mean"], 100 * out["oracle"]["success_mean"], env.n_commands,
                out["oracle_commands"]["return_mean"], 100 * out["oracle_commands"]["success_mean"])
    return out


def main(argv: list[str] | None = None) -> dict:
    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    import torch

    import musclegym  # noqa: F401  (registers the env ids)
    from musclegym.io import atomic_write_json

    torch.set_num_threads(1)
    try:
        run = run_info(args.model_dir, env=args.env, algo=args.algo, seed=args.seed, episodes=args.episodes,
                       max_episode_steps=args.max_episode_steps)
        n_episodes = run["episodes"]
        if n_episodes < 1:
            raise SystemExit(f"--episodes must be ≥ 1, got {n_episodes}")
        if args.frame_every < 1:
            raise SystemExit(f"--frame-every must be ≥ 1, got {args.frame_every}")
        if args.video != "none" and not 0 <= args.video_episode < n_episodes:
            raise SystemExit(f"--video-episode {args.video_episode} is not one of the {n_episodes} episode(s)")
        # the run's env (under the same group-command wrapper when it had one) and its policy
        run, env, act = load_run_policy(run, args.deterministic)
    except RunFolderError as err:
        raise SystemExit(str(err)) from None
    env_id, algo, make_kwargs, seed = run["env"], run["algo"], run["env_kwargs"], run["seed"]
    command_kwargs = run["command_kwargs"]
    if args.ceiling and command_kwargs is None:
        raise SystemExit(f"--ceiling needs a run over group commands (train.py --action-space commands); "
                         f"{args.model_dir} acts on the muscles")
    if args.ceiling and not hasattr(env.unwrapped, "target_qpos"):
        raise SystemExit(f"--ceiling needs a task with a target posture (Reach, Pose); {env_id} has none")
    out = args.out or args.model_dir / "eval"
    out.mkdir(parents=True, exist_ok=True)

    evaluation = evaluate(env, act, range(seed, seed + n_episodes), progress=args.progress)
    episodes = evaluation["episodes"]
    ceiling = command_space_ceiling(env, evaluation["seeds"]) if args.ceiling else None
    env.close()

    video_path = None
    if args.video != "none":
        os.environ.setdefault("MUJOCO_GL", "egl")
        renv = make_run_env(env_id, make_kwargs, command_kwargs, render_mode="rgb_array", width=args.width,
                            height=args.height)
        frames: list[np.ndarray] = []
        recorded = run_episode(renv, act, seed + args.video_episode, frames=frames, frame_every=args.frame_every,
                               render=frame_renderer(renv))
        fps = args.fps or 1.0 / (float(renv.unwrapped.dt) * args.frame_every)
        renv.close()
        if args.deterministic and not math.isclose(recorded["return"], episodes[args.video_episode]["return"],
                                                   rel_tol=1e-9, abs_tol=1e-9):
            logger.warning("the recorded episode's return %.6f differs from the evaluated one %.6f",
                           recorded["return"], episodes[args.video_episode]["return"])
        video_path = write_video(frames, out / f"episode{args.video_episode}.{args.video}", fps)
        logger.info("video: %s (%d frames, %.0f fps)", video_path, len(frames), fps)

    result = {
        "model_dir": str(args.model_dir), "env": env_id, "env_kwargs": make_kwargs, "algo": algo,
        "model_class": run["model_class"], "normalized": run["normalized"],
        "deterministic": args.deterministic, "seeds": evaluation["seeds"],
        **{k: evaluation[k] for k in ("return_mean", "return_std", "length_mean")},
        "success_mean": evaluation["success"], "reached_mean": evaluation["reached"],
        "success_rate_mean": evaluation["success_rate_mean"],
        "first_success_step_mean": evaluation["first_success_step_mean"],
        "reward_terms_mean": evaluation["reward_terms_mean"],
        **{k: evaluation[k] for k in ("error_name", "final_error_mean", "mean_error_mean")},
        "ceiling": ceiling, "episodes": episodes, "video": str(video_path) if video_path else None,
        "video_frames": len(frames) if video_path else 0,
        "args": {k: str(v) if isinstance(v, Path) else v for k, v in dataclasses.asdict(args).items()},
        "command": " ".join([os.path.basename(sys.executable), "scripts/evaluate.py", *(argv if argv is not None else sys.argv[1:])]),
    }
    atomic_write_json(out / "eval.json", result)
    err = result["final_error_mean"]
    logger.info("%s on %s: return %.3f ± %.3f over %d episode(s), final success %.0f %%, final %s %s",
                algo, env_id, result["return_mean"], result["return_std"], len(episodes), 100 * result["success_mean"],
                result["error_name"], "n/a" if err is None else f"{err:.4f}")
    if result["reward_terms_mean"]:  # what the return is made of (Gymnasium's info["reward_*"])
        logger.info("reward terms, episode sums averaged: %s", ", ".join(
            f"{k.removeprefix('reward_')} {v:+.3f}" for k, v in result["reward_terms_mean"].items()))
    return result


if __name__ == "__main__":
    main()
