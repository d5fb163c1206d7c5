"""The ``musclegym`` command — the top of the stack, so it may use every layer below.

    musclegym bodies                 list the bundled bodies           (musclegym.commands)
    musclegym envs                   list the registered env ids       (musclegym.commands)
    musclegym render BODY [--out F]  render a body to a PNG            (musclegym.commands)
    musclegym babble BODY [...]      record random-babbling muscle lengths to an .npz
    musclegym group BODY [...]       babble -> connections -> groups -> metrics (+ JSON, PNG)

``babble`` and ``group`` are generated with ``tyro`` from dataclasses: :class:`GroupCommand`
nests :class:`grouping.discovery.pipeline.GroupingConfig`, which nests ``GrouperParams``, which
is generated from :class:`grouping.discovery.estimator.MuscleGrouper`'s signature — so a
grouper default, type or help text is written once, in the estimator. The env layer's
subcommands are plain argparse (:func:`musclegym.commands.add_env_commands`).

Runners return an exit status and turn bad input into a one-line message (status 2) without
a traceback and without leaving a half-written file.
"""
import argparse
import dataclasses
import logging
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

# The command renders headless (``render``, the ``group`` PNG): pick EGL before anything
# imports MuJoCo, which reads MUJOCO_GL once. Library code never changes the backend.
os.environ.setdefault("MUJOCO_GL", "egl")

import tyro  # noqa: E402

from envs_assets.synthetic import SynthArgs  # noqa: E402
from grouping.discovery.babbling import DynamicConfig  # noqa: E402
from grouping.discovery.pipeline import GroupingConfig  # noqa: E402
from musclegym.io import check_output_path  # noqa: E402

logger = logging.getLogger(__name__)

__all__ = ["BabbleCommand", "GroupCommand", "ModelFixes", "run_group", "run_babble", "main"]

_USER_ERRORS = (ValueError, FileNotFoundError, KeyError, IsADirectoryError, NotADirectoryError, PermissionError)


@dataclass
class ModelFixes:
    """Model-loading fixes for third-party MJCF files."""

    fix_lengthrange: bool = False
    """compute muscle length ranges from joint ranges (fix for 'Lengthrange computation did not converge')"""
    strip_unknown_attributes: bool = False
    """drop MJCF attributes this MuJoCo does not know (fix for 'unrecognized attribute')"""

    def kwargs(self) -> dict:
        return {k: True for k, v in dataclasses.asdict(self).items() if v}


@dataclass
class BabbleCommand:
    """Record muscle lengths from random babbling of a body."""

    body: Annotated[str, tyro.conf.Positional, tyro.conf.arg(metavar="BODY")]
    """bundled body name or MJCF path"""
    mode: Literal["posture", "dynamic"] = "posture"
    """posture: random postures, kinematics only; dynamic: physics, random length targets at 2 Hz"""
    samples: int | None = None
    """samples (default 100000 posture / 3000 dynamic)"""
    seed: int = 0
    """random seed"""
    noise: float | None = None
    """length noise std in model units (default 0 posture / 0.001 dynamic; in dynamic mode it sets --dynamic.noise-std)"""
    dynamic: DynamicConfig = field(default_factory=DynamicConfig)
    """settings of dynamic babbling (--mode dynamic only)"""
    out: str | None = None
    """output .npz (default: <body>_<mode>.npz)"""
    no_progress: bool = False
    """hide progress bars"""
    fixes: Annotated[ModelFixes, tyro.conf.OmitArgPrefixes] = field(default_factory=ModelFixes)


@dataclass
class GroupCommand:
    """Group the muscles of a body from random babbling (Kawaharazuka et al.'s functional +
    spatial connections), score them against the geometric ground truth, write a result JSON
    and a PNG beside it."""

    body: Annotated[str, tyro.conf.Positional, tyro.conf.arg(metavar="BODY")]
    """bundled body name or MJCF path"""
    config: Annotated[GroupingConfig, tyro.conf.OmitArgPrefixes] = field(default_factory=GroupingConfig)
    out: str | None = None
    """result JSON (default: <body>_groups.json); the PNG goes beside it"""
    no_plot: bool = False
    """skip the PNG"""
    no_progress: bool = False
    """hide progress bars"""
    paper_schedule: bool = False
    """the paper's AutoEncoder schedule: 300 epochs, lr 1e-3, no early stopping (slow)"""
    dynamic: DynamicConfig = field(default_factory=DynamicConfig)
    """settings of dynamic babbling (--mode dynamic only): targets, tension limits, noise, readings"""
    paper: bool = False
    """the paper's method, literally (the preset 'paper'): --functional autoencoder --method paper --paper-schedule --restarts 1 --beta-scale 1 --overlap none"""
    fixes: Annotated[ModelFixes, tyro.conf.OmitArgPrefixes] = field(default_factory=ModelFixes)


def _error(command: str, err: BaseException) -> int:
    message = err.args[0] if isinstance(err, KeyError) and err.args else err
    text = " ".join(str(message).split()) or type(err).__name__  # one line
    print(f"musclegym {command}: error: {text}", file=sys.stderr)
    return 2


def _check_dynamic_flags(dynamic: DynamicConfig, mode: str, data: str | None = None) -> None:
    """--dynamic.* settings that would be silently ignored are an error, named."""
    changed = [f"--dynamic.{f.name.replace('_', '-')}" for f in dataclasses.fields(dynamic)
               if getattr(dynamic, f.name) != f.default]
    if changed and (mode != "dynamic" or data is not None):
        why = "--data gives recorded lengths (the file says how they were babbled)" if data is not None \
            else f"--mode is {mode}"
        raise ValueError(f"{', '.join(changed)} set dynamic babbling, but {why}; use them with --mode dynamic")


def run_babble(args: BabbleCommand) -> int:
    try:
        from grouping.discovery.babbling import babble
        from grouping.discovery.babbling_data import save_babbling

        _check_dynamic_flags(args.dynamic, args.mode)
        dyn = None
        noise = 0.0
        if args.mode == "dynamic":
            dyn = args.dynamic if args.noise is None else dataclasses.replace(args.dynamic, noise_std=args.noise)
        elif args.noise is not None:
            noise = args.noise
        if args.samples is not None and args.samples < 1:
            raise ValueError(f"--samples must be ≥ 1, got {args.samples}")
        out = check_output_path(args.out or f"{Path(str(args.body)).stem}_{args.mode}.npz")
        data = babble(args.body, args.samples, mode=args.mode, seed=args.seed, model_kwargs=args.fixes.kwargs(),
                      dynamic=dyn, noise_std=noise, progress=not args.no_progress)
        save_babbling(out, data)
    except _USER_ERRORS as err:
        return _error("babble", err)
    print(f"wrote {out} ({data.n_samples} samples × {data.n_muscles} muscles)")
    return 0


def apply_presets(args) -> None:
    """``--paper`` / ``--paper-schedule``: set the grouper parameters they stand for
    (:data:`grouping.discovery.estimator.PRESETS`); an explicit ``--epochs`` is kept."""
    from grouping.discovery.estimator import PRESETS
    from grouping.discovery.functional import PAPER_SCHEDULE

    g = args.config.grouper
    epochs = g.epochs
    settings = dict(PRESETS["paper"]) if args.paper else dict(PAPER_SCHEDULE) if args.paper_schedule else {}
    for name, value in settings.items():
        setattr(g, name, value)
    if epochs is not None and settings:
        g.epochs = epochs


def run_group(args: GroupCommand) -> int:
    """Run ``musclegym group`` from a parsed :class:`GroupCommand`; returns the exit status."""
    try:
        from grouping.discovery.pipeline import run_grouping, write_result
        from musclegym.model import load_model

        cfg = args.config
        for name in ("trials", "samples"):
            value = getattr(cfg, name)
            if value is not None and value < 1:
                raise ValueError(f"--{name} must be ≥ 1, got {value}")
        out = check_output_path(args.out or f"{Path(str(args.body)).stem}_groups.json")
        if not args.no_plot:
            check_output_path(out.with_suffix(".png"), flag="--out (its PNG)")
        apply_presets(args)
        cfg.model_kwargs = args.fixes.kwargs()
        cfg.progress = not args.no_progress
        _check_dynamic_flags(args.dynamic, cfg.mode, cfg.data)
        cfg.dynamic = args.dynamic
        result = run_grouping(args.body, cfg)
        model = load_model(args.body, **cfg.model_kwargs) if not args.no_plot else None
        path, png = write_result(result, out, model=model, plot=not args.no_plot)
    except _USER_ERRORS as err:
        return _error("group", err)
    trials = result["trials"]
    metrics = [t.get("metrics") or {} for t in trials]
    keys = [k for k in ("A0", "A1", "A2", "PC", "mA1") if all(k in m for m in metrics)]
    summary = ", ".join(f"{k}={100 * sum(m[k] for m in metrics) / len(metrics):.0f}%" for k in keys)
    extra = ""
    if "n_groups" in trials[0]:
        extra += f"; {'/'.join(str(t['n_groups']) for t in trials)} groups"
    if trials[0].get("unmoved"):
        extra += f"; {len(trials[0]['unmoved'])} unmoved muscle(s) left out"
    print(f"wrote {path}" + (f" and {png}" if png else "")
          + f" ({len(trials)} trial(s): mean {summary or 'no ground truth'}{extra})")
    for line in group_summary_lines(result):
        print(line)
    return 0


#: ``musclegym group`` prints at most this many per-group lines (the JSON has them all).
SUMMARY_MAX_LINES = 40


def _names(muscles: list[str], most: int = 4) -> str:
    return ", ".join(muscles[:most]) + (f" (+{len(muscles) - most})" if len(muscles) > most else "")


def group_summary_lines(result: dict) -> list[str]:
    """One line per group of the best trial (its ``group_table``), then the merges and the
    note on N: what a user reads to see why a group failed."""
    from grouping.discovery.schemas import best_trial_index

    trials = result.get("trials") or []
    if not trials or "group_table" not in trials[0]:
        return []
    t = best_trial_index(result)
    trial = trials[t]
    lines = [f"trial {t} (seed {trial['seed']}), against the "
             f"{result['truth'].get('identifiable_n_groups', len(result['truth']['groups']))} identifiable true groups:"]
    for row in trial["group_table"]:
        if row["group"] is None:
            lines.append(f"  (none): true group {row['match']} has no partner; missed: "
                         f"{_names(row['missing'] + row['missing_shared'])}")
            continue
        head = f"  {row['group']}: {row['size']} muscle(s)"
        if row["match"] is None:
            lines.append(head + f" matched to no true group: {_names(row['extra'])}")
            continue
        text = head + f" ≈ {row['match']}"
        if row["difference"]:
            text += f" ({row['difference']} difference(s))"
        else:
            text += " (exact)"
        if len(row["covers"]) > 1:
            text += f"; covers {', '.join(row['covers'])}"
        if row["missing"]:
            text += f"; missing {_names(row['missing'])}"
        if row["missing_shared"]:
            text += f"; shared muscle(s) not listed: {_names(row['missing_shared'])}"
        if row["extra"]:
            text += f"; extra {_names(row['extra'])}"
        lines.append(text)
    if len(lines) > SUMMARY_MAX_LINES + 1:
        hidden = len(lines) - 1 - SUMMARY_MAX_LINES
        lines = lines[:SUMMARY_MAX_LINES + 1] + [f"  … {hidden} more group(s) in the result JSON (group_table)"]
    for m in trial.get("merged_groups", []):
        lines.append(f"merged: {m['group']} holds {', '.join(m['true_groups'])}: {m['reason']}")
    if trial.get("n_groups_note"):
        lines.append(f"note: {trial['n_groups_note']}")
    return lines


def run_synth(args: SynthArgs) -> int:
    """``musclegym synth``: write a synthetic body and its groups.json (:mod:`envs_assets.synthetic`)."""
    from envs_assets.synthetic import run

    try:
        paths = run(args)
    except _USER_ERRORS as err:
        return _error("synth", err)
    print("wrote " + " and ".join(str(p) for p in paths))
    return 0


#: The tyro-generated subcommands: name -> (dataclass, runner, one-line help).
_TYRO_COMMANDS = {
    "babble": (BabbleCommand, run_babble, "record random-babbling muscle lengths to an .npz"),
    "group": (GroupCommand, run_group, "babble -> connections -> groups -> metrics (+ JSON, PNG)"),
    "synth": (SynthArgs, run_synth, "generate a synthetic body with known groups (MJCF + groups.json)"),
}


def parse_tyro_command(command: str, argv: list[str]):
    """Parse ``musclegym COMMAND ARGV`` for a tyro-generated subcommand into its dataclass."""
    return tyro.cli(_TYRO_COMMANDS[command][0], args=argv, prog=f"musclegym {command}",
                    config=(tyro.conf.FlagCreatePairsOff,))


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser: the env layer's subcommands; ``babble``/``group`` listed for help."""
    from musclegym.commands import add_env_commands

    parser = argparse.ArgumentParser(prog="musclegym", description="MuJoCo muscle bodies, environments and muscle grouping.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", required=True, metavar="{bodies,envs,render,babble,group,synth}")
    add_env_commands(sub)
    for name, (_, _, text) in _TYRO_COMMANDS.items():
        sub.add_parser(name, help=f"{text} (see musclegym {name} --help)", add_help=False)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``musclegym`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    verbose = False
    while argv and argv[0] in ("-v", "--verbose"):
        verbose = True
        argv.pop(0)
    try:
        return _main(argv, verbose)
    except KeyboardInterrupt:  # Ctrl-C: one line, the shell's status for SIGINT, no traceback
        command = argv[0] if argv and not argv[0].startswith("-") else ""
        print(f"musclegym{' ' + command if command else ''}: interrupted", file=sys.stderr)
        return 130


def _main(argv: list[str], verbose: bool) -> int:
    logging.basicConfig(level=logging.DEBUG if verbose else logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("OpenGL").setLevel(logging.WARNING)
    if argv and argv[0] in _TYRO_COMMANDS:
        command = argv[0]
        args = parse_tyro_command(command, argv[1:])
        runner = _TYRO_COMMANDS[command][1]
    else:
        args = build_parser().parse_args((["-v"] if verbose else []) + argv)
        command, runner = args.command, args.func
    try:
        return int(runner(args) or 0)
    except _USER_ERRORS as err:
        if verbose:
            raise
        return _error(command, err)


if __name__ == "__main__":
    sys.exit(main())
