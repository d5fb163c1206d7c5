"""The ``musclegym`` command — the top of the stack, so it may use every layer below.

    musclegym bodies                 list the bundled bodies           (musclegym.commands)
    musclegym envs                   list the registered env ids       (musclegym.commands)
    musclegym render BODY [--out F]  render a body to a PNG            (musclegym.commands)
    musclegym babble BODY [...]      record random-babbling muscle lengths to an .npz
    musclegym group BODY [...]       babble -> connections -> groups -> metrics (+ JSON, PNG)

Runners return an exit status and turn bad input into a one-line message (status 2) without
a traceback and without leaving a half-written file.
"""
from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

logger = logging.getLogger(__name__)

__all__ = ["add_group_parser", "add_babble_parser", "run_group", "run_babble", "main"]

# kept here (not imported from grouping.discovery.estimator) so building the parser imports no MuJoCo:
# the MuJoCo GL backend is chosen when mujoco is first imported (MUJOCO_GL).
FUNCTIONALS = ("autoencoder", "correlation", "mutual_info")
METHODS = ("paper", "stoer_wagner", "kruskal", "spectral", "agglomerative", "kmedoids")
COMBINES = ("gated", "mean")

_USER_ERRORS = (ValueError, FileNotFoundError, KeyError, IsADirectoryError, PermissionError)


def _fix_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--fix-lengthrange", action="store_true",
                        help="compute muscle length ranges from joint ranges (fix for 'Lengthrange computation did not converge')")
    parser.add_argument("--strip-unknown-attributes", action="store_true",
                        help="drop MJCF attributes this MuJoCo no longer knows (fix for 'unrecognized attribute')")


def _model_kwargs(args) -> dict:
    return {k: True for k in ("fix_lengthrange", "strip_unknown_attributes") if getattr(args, k, False)}


def add_babble_parser(subparsers, add_fix_flags=None) -> argparse.ArgumentParser:
    p = subparsers.add_parser("babble", help="record random-babbling muscle lengths to an .npz",
                              description="Record muscle lengths from random babbling of a body.")
    p.add_argument("body", help="bundled body name or MJCF path")
    p.add_argument("--mode", choices=("posture", "dynamic"), default="posture",
                   help="posture: random postures, kinematics only; dynamic: physics, random length targets at 2 Hz")
    p.add_argument("--samples", type=int, default=None, help="samples (default 100000 posture / 3000 dynamic)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--noise", type=float, default=None,
                   help="length noise std in model units (default 0 posture / 0.001 dynamic)")
    p.add_argument("--out", default=None, help="output .npz (default: <body>_<mode>.npz)")
    p.add_argument("--no-progress", action="store_true", help="hide progress bars")
    (add_fix_flags or _fix_flags)(p)
    p.set_defaults(func=run_babble)
    return p


def add_group_parser(subparsers, add_fix_flags=None) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "group", help="babble -> connections -> groups -> metrics (+ JSON, PNG)",
        description="Group the muscles of a body from random babbling (Kawaharazuka et al.'s "
                    "functional + spatial connections and Algorithm 1), score them against the "
                    "geometric ground truth, write a result JSON and a PNG beside it.")
    p.add_argument("body", help="bundled body name or MJCF path")
    p.add_argument("--trials", type=int, default=1, help="trials with seeds S, S+1, ... (default 1)")
    p.add_argument("--seed", type=int, default=0, help="first seed S (default 0)")
    p.add_argument("--mode", choices=("posture", "dynamic"), default="posture", help="babbling mode")
    p.add_argument("--samples", type=int, default=None, help="babbling samples (default 100000 posture / 3000 dynamic)")
    p.add_argument("--data", default=None, help="use this babbling .npz (from 'musclegym babble') instead of babbling")
    p.add_argument("--distances", default=None, help="muscle distance matrix (.npy/.csv) instead of the model's path centres")
    p.add_argument("--truth", default=None, help="ground-truth groups.json to score against (default: bundled or derived from the model)")
    p.add_argument("--connections", choices=("func", "spac", "both"), default="both")
    p.add_argument("--functional", choices=FUNCTIONALS, default="correlation",
                   help="functional connection (default correlation; the paper: autoencoder)")
    p.add_argument("--method", choices=METHODS, default="spectral",
                   help="partitioner (default spectral; paper = Algorithm 1; others are library baselines)")
    p.add_argument("--combine", choices=COMBINES, default="gated",
                   help="how non-paper partitioners join the connections: gated (F + floor)·exp(-(d/σ)²) (default) or mean")
    p.add_argument("--spatial-floor", type=float, default=0.2, help="gated: weight of space alone (default 0.2)")
    p.add_argument("--spatial-scale", type=float, default=1.0, help="gated: σ in units of the median muscle distance (default 1)")
    p.add_argument("--groups", type=int, default=None, help="number of groups (default: number of ground-truth groups)")
    p.add_argument("--latent", type=int, default=None,
                   help="AutoEncoder latent size N_z (default 30, fewer for bodies with < 30 + N_g muscles)")
    p.add_argument("--epochs", type=int, default=None, help="AutoEncoder max epochs (default ~16,000 updates: 20 at 100,000 samples, ~670 at 3000)")
    p.add_argument("--patience", type=int, default=5, help="early-stopping patience; 0 disables (paper: no early stopping)")
    p.add_argument("--max-samples", type=int, default=0, help="AutoEncoder training subset size; 0 = all samples (default, as the paper)")
    p.add_argument("--lr", type=float, default=2e-3, help="Adam learning rate (default 2e-3; paper 1e-3)")
    p.add_argument("--paper-schedule", action="store_true",
                   help="the paper's AutoEncoder schedule: 300 epochs, lr 1e-3, no early stopping (slow)")
    p.add_argument("--paper", action="store_true",
                   help="the paper's method, literally: --functional autoencoder --method paper --paper-schedule --restarts 1 --beta-scale 1")
    p.add_argument("--iterations", type=int, default=30000, help="Algorithm 1 N_iter (default 30000)")
    p.add_argument("--alpha", type=float, default=10.0, help="Algorithm 1 alpha (default 10)")
    p.add_argument("--restarts", type=int, default=10, help="restarts of Algorithm 1 (best objective kept) or of a randomized partitioner such as spectral (lowest normalized cut kept); default 10, the paper: 1")
    p.add_argument("--consensus", action="store_true", help="combine restarts by co-association consensus")
    p.add_argument("--distance-noise", type=float, default=0.1, help="distance noise std, model units (default 0.1 = 100 mm)")
    p.add_argument("--signed-weights", action="store_true", help="use the AutoEncoder's signed W instead of |W|")
    p.add_argument("--beta-scale", type=float, default=0.3, help="multiply the spatial coefficient beta = mean|W|/mean d (default 0.3; literal reading: 1)")
    p.add_argument("--out", default=None, help="result JSON (default: <body>_groups.json); the PNG goes beside it")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG")
    p.add_argument("--no-progress", action="store_true", help="hide progress bars")
    (add_fix_flags or _fix_flags)(p)
    p.set_defaults(func=run_group)
    return p


def _error(command: str, err: BaseException) -> int:
    message = err.args[0] if isinstance(err, KeyError) and err.args else err
    text = " ".join(str(message).split()) or type(err).__name__  # one line
    print(f"musclegym {command}: error: {text}", file=sys.stderr)
    return 2


def run_babble(args: argparse.Namespace) -> int:
    try:
        from grouping.discovery.babbling import DynamicConfig, babble
        from grouping.discovery.babbling_data import save_babbling

        dyn = None
        noise = 0.0
        if args.mode == "dynamic":
            dyn = DynamicConfig() if args.noise is None else DynamicConfig(noise_std=args.noise)
        elif args.noise is not None:
            noise = args.noise
        data = babble(args.body, args.samples, mode=args.mode, seed=args.seed, model_kwargs=_model_kwargs(args),
                      dynamic=dyn, noise_std=noise, progress=not args.no_progress)
        out = Path(args.out or f"{Path(str(args.body)).stem}_{args.mode}.npz")
        save_babbling(out, data)
    except _USER_ERRORS as err:
        return _error("babble", err)
    print(f"wrote {out} ({data.n_samples} samples × {data.n_muscles} muscles)")
    return 0


def run_group(args: argparse.Namespace) -> int:
    """Run ``musclegym group`` from parsed arguments; returns the exit status."""
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering of the PNG
    try:
        from grouping.discovery.pipeline import GroupingConfig, run_grouping, write_result
        from musclegym.model import load_model

        for name in ("trials", "samples", "groups", "latent", "epochs", "iterations", "restarts"):
            value = getattr(args, name, None)
            if value is not None and value < 1:
                raise ValueError(f"--{name} must be ≥ 1, got {value}")
        if args.paper:
            args.paper_schedule, args.restarts, args.beta_scale = True, 1, 1.0
            args.functional, args.method = "autoencoder", "paper"
        paper = args.paper_schedule
        cfg = GroupingConfig(
            trials=args.trials, seed=args.seed, mode=args.mode, samples=args.samples, data=args.data,
            distances=args.distances, connections=args.connections, method=args.method,
            combine=args.combine, spatial_floor=args.spatial_floor, spatial_scale=args.spatial_scale,
            functional=args.functional, n_groups=args.groups, n_latent=args.latent,
            n_iter=args.iterations, alpha=args.alpha, n_restarts=args.restarts,
            restart_select="consensus" if args.consensus else "objective",
            distance_noise_std=args.distance_noise, beta_scale=args.beta_scale, truth=args.truth,
            use_abs=not args.signed_weights,
            epochs=300 if paper and args.epochs is None else args.epochs,
            patience=None if paper or not args.patience else args.patience,
            max_samples=None if paper or not args.max_samples else args.max_samples,
            lr=1e-3 if paper else args.lr,
            model_kwargs=_model_kwargs(args), progress=not args.no_progress)
        result = run_grouping(args.body, cfg)
        out = Path(args.out or f"{Path(str(args.body)).stem}_groups.json")
        model = load_model(args.body, **cfg.model_kwargs) if not args.no_plot else None
        path, png = write_result(result, out, model=model, plot=not args.no_plot)
    except _USER_ERRORS as err:
        return _error("group", err)
    metrics = [t["metrics"] for t in result["trials"]]
    summary = ", ".join(f"{k}={100 * sum(m[k] for m in metrics) / len(metrics):.0f}%" for k in ("A0", "A1", "A2"))
    print(f"wrote {path}" + (f" and {png}" if png else "") + f" ({len(metrics)} trial(s): mean {summary})")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from musclegym.commands import add_env_commands, add_model_fix_flags

    parser = argparse.ArgumentParser(prog="musclegym", description="MuJoCo muscle bodies, environments and muscle grouping.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", required=True)
    add_env_commands(sub)
    add_babble_parser(sub, add_model_fix_flags)
    add_group_parser(sub, add_model_fix_flags)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``musclegym`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("OpenGL").setLevel(logging.WARNING)
    try:
        return int(args.func(args) or 0)
    except _USER_ERRORS as err:
        if args.verbose:
            raise
        return _error(args.command, err)


if __name__ == "__main__":
    sys.exit(main())
