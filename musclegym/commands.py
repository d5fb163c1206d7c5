"""The environment layer's subcommands of ``musclegym``: ``bodies``, ``envs``, ``render``.

The ``musclegym`` command itself lives at the top of the stack (:mod:`grouping.cli`), which
adds these to its own (``babble``, ``group``, ``synth``); this module imports nothing from
``grouping``.
"""
from __future__ import annotations

import argparse
import json
import logging
import os
from pathlib import Path

__all__ = ["add_env_commands", "add_model_fix_flags"]

logger = logging.getLogger("musclegym")


def _cmd_bodies(args: argparse.Namespace) -> int:
    from musclegym.model import available_bodies, body_groups_path, load_model, muscle_names

    rows = []
    for name in available_bodies():
        model = load_model(name)
        truth = json.loads(body_groups_path(name).read_text())["groups"]
        counts: dict[str, int] = {}
        for members in truth.values():
            for m in members:
                counts[m] = counts.get(m, 0) + 1
        poly = sum(1 for c in counts.values() if c > 1)
        rows.append((name, len(muscle_names(model)), poly, len(truth), model.njnt))
    if args.json:
        print(json.dumps([dict(zip(("body", "muscles", "polyarticular", "groups", "joints"), r)) for r in rows], indent=2))
        return 0
    print(f"{'body':<10} {'muscles':>7} {'polyart.':>8} {'groups':>6} {'joints':>6}")
    for r in rows:
        print(f"{r[0]:<10} {r[1]:>7} {r[2]:>8} {r[3]:>6} {r[4]:>6}")
    return 0


def _cmd_envs(args: argparse.Namespace) -> int:
    from gymnasium.envs.registration import registry

    import musclegym

    rows = [(i, registry[i].max_episode_steps, registry[i].kwargs.get("body", "body=")) for i in musclegym.registered_ids()]
    if args.json:
        print(json.dumps([{"id": i, "max_episode_steps": n, "body": b} for i, n, b in rows], indent=2))
        return 0
    width = max(len(i) for i, _, _ in rows)
    print(f"{'id':<{width}} {'steps':>5}  body")
    for i, n, b in rows:
        print(f"{i:<{width}} {n:>5}  {b}")
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    # Rendering is headless by default; this only helps if MuJoCo is not imported yet (the
    # musclegym command sets MUJOCO_GL before any import).
    os.environ.setdefault("MUJOCO_GL", "egl")
    import gymnasium as gym

    import musclegym  # noqa: F401  (registers the environments)
    from musclegym.io import atomic_write_bytes, check_output_path
    from musclegym.model import load_spec

    out = check_output_path(args.out or f"{Path(str(args.body)).stem}.png", folder_must_exist=True)

    keys = [k.name for k in load_spec(args.body, strip_unknown_attributes=args.strip_unknown_attributes).keys]
    if args.keyframe is None:
        args.keyframe = "spread" if "spread" in keys else "home"
    elif args.keyframe not in keys:
        raise ValueError(f"{args.body}: no keyframe {args.keyframe!r}; it has: {', '.join(keys) or 'none'}")
    env = gym.make(
        "musclegym/Babble-v0",
        body=args.body,
        render_mode="rgb_array",
        width=args.width,
        height=args.height,
        keyframe=args.keyframe,
        reset_noise_scale=0.0,
        fix_lengthrange=args.fix_lengthrange,
        strip_unknown_attributes=args.strip_unknown_attributes,
    )
    env.reset(seed=0)
    image = env.render()
    env.close()
    import io

    from matplotlib.image import imsave  # no pyplot, no backend switch

    buffer = io.BytesIO()
    imsave(buffer, image, format="png")
    atomic_write_bytes(out, buffer.getvalue())
    print(f"wrote {out}")
    return 0


def add_model_fix_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--fix-lengthrange", action="store_true",
                        help="compute muscle length ranges from joint ranges (fix for 'Lengthrange computation did not converge')")
    parser.add_argument("--strip-unknown-attributes", action="store_true",
                        help="drop MJCF attributes this MuJoCo does not know (fix for 'unrecognized attribute')")


def add_env_commands(sub) -> None:
    """Add ``bodies``, ``envs`` and ``render`` to an argparse subparsers object."""
    p = sub.add_parser("bodies", help="list the bundled bodies")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=_cmd_bodies)

    p = sub.add_parser("envs", help="list the registered environment ids")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=_cmd_envs)

    p = sub.add_parser("render", help="render a body to a PNG")
    p.add_argument("body", help="bundled body name or MJCF path")
    p.add_argument("--out", help="PNG path, in an existing folder (default: BODY.png)")
    p.add_argument("--keyframe", default=None, help="keyframe to show (default: spread if the model has it, else home/qpos0)")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=640)
    add_model_fix_flags(p)
    p.set_defaults(func=_cmd_render)
