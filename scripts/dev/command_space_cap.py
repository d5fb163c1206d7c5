"""Development tool: how much of the oracle's return a group-command action space can express (issue 14).

For each env and each ``--variances`` value (:class:`~grouping.learn.commands.GroupCommandAction`'s
``variance``: the share of each group's standardised length variance its PCA commands keep),
the model-based oracle runs with its activations passed through the command space at every step
(the ``oracle-commands`` reference controller: the nearest command, by bounded least squares).
No policy is learned: this estimates the ceiling of the action space (an estimate, not a bound:
a policy may find commands better than the nearest ones to the oracle's activations). It is printed beside zero activation and the oracle itself, as
the share of the way from zero to the oracle, so a variance can be chosen for a learner before
training it.

The default episodes (reset seeds 10,000–10,039) are development episodes, apart from the
evaluation episodes every report uses (100–119) and from training's (seed + env index), so a
choice made here is not made on the episodes it is reported on.

    python scripts/dev/command_space_cap.py --envs musclegym/KengoroReach-v1 musclegym/MusashiReach-v1 \\
        --variances 0.9 0.95 0.97 0.98 0.99 0.995 --out out/command_space_cap.md

``--whole-body`` adds, beside each setting, the same number of whole-body PCA synergies (one group
of every muscle): what the synergy action space expresses without the groups.
"""
from __future__ import annotations

import dataclasses
import logging
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import tyro
from tqdm.auto import tqdm

import musclegym  # noqa: F401  (registers the ids)
from grouping.learn.baselines import run_controller
from grouping.learn.commands import GroupCommandAction, command_wrapper_kwargs, site_command_variances
from grouping.learn.controls import whole_body_group
from grouping.learn.wrappers import GroupLayout
from musclegym.io import atomic_write_text
from musclegym.model import body_groups_path


@dataclass
class Args:
    envs: list[str] = dataclasses.field(default_factory=lambda: ["musclegym/KengoroReach-v1"])
    """Gymnasium ids (tasks with a target posture: Reach, Pose)."""
    variances: list[float] = dataclasses.field(default_factory=lambda: [0.95, 0.99])
    """GroupCommandAction variance values to measure."""
    site_variances: list[float] = dataclasses.field(default_factory=list)
    """Reach tasks: also measure each of these for the groups that move the hand sites, the
    others at each --variances value (site_command_variances; train.py --site-command-variance)."""
    whole_body: bool = False
    """Also measure, for each setting, whole-body PCA synergies with as many commands: one group of
    every muscle (train.py --grouping-control whole), its direction commands capped one below the
    grouped setting's command count (at most one per muscle), plus its co-contraction command: the
    synergy space without groups."""
    first_seed: int = 10_000
    """First reset seed of the episodes."""
    episodes: int = 40
    """Number of episodes (reset seeds first_seed, first_seed + 1, ...)."""
    random_state: int = 0
    """Seed of the posture babbling the PCA commands are fitted on (train.py uses its --seed)."""
    out: Path | None = None
    """Also write the table here (markdown, with the command that made it)."""


def main(argv: list[str] | None = None) -> str:
    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])
    logging.basicConfig(level=logging.WARNING)
    seeds = range(args.first_seed, args.first_seed + args.episodes)
    lines = ["| env | controller | commands | return | share of zero → oracle | success | final distance / error |",
             "|---|---|---|---|---|---|---|"]
    settings = [(v, None) for v in args.variances] if not args.site_variances else [
        (v, s) for s in args.site_variances for v in args.variances]
    per_setting = 2 if args.whole_body else 1
    bar = tqdm(total=len(args.envs) * (2 + per_setting * len(settings)), desc="command_space_cap", unit="controller")
    for env_id in args.envs:
        env = gym.make(env_id)
        refs = {c: run_controller(env, c, seeds) for c in ("zero", "oracle")}
        bar.update(2)
        zero, oracle = refs["zero"]["mean"], refs["oracle"]["mean"]
        n_muscles = env.action_space.shape[0]
        rows = [("zero", n_muscles, refs["zero"]), ("oracle", n_muscles, refs["oracle"])]
        # one babbling per env (the same lengths for every variance, as one seed gives)
        config = dict(groups=str(body_groups_path(env.unwrapped.body)), overlap="first", babbling_samples=20_000,
                      random_state=args.random_state)
        wrapper_kwargs = command_wrapper_kwargs(env.unwrapped.model, config)
        layout = GroupLayout.from_env(env, config["groups"], overlap="first", check_observation=False)
        for variance, site_variance in settings:
            name = f"oracle-commands, variance {variance:g}"
            if site_variance is not None:
                variance = site_command_variances(env.unwrapped.model, layout, env.unwrapped.hand_sites,
                                                  site_variance, variance)
                name += f", groups moving the hands {site_variance:g}"
            wrapped = GroupCommandAction(env, **wrapper_kwargs, variance=variance)
            rows.append((name, wrapped.n_commands,
                         run_controller(wrapped, "oracle-commands", seeds)))
            bar.update()
            if args.whole_body:
                whole = GroupCommandAction(env, **{**wrapper_kwargs, "groups": whole_body_group(layout.muscle_names)},
                                           variance=1.0, max_per_group=max(1, wrapped.n_commands - 1))
                rows.append((f"{name}; whole-body synergies, as many commands", whole.n_commands,
                             run_controller(whole, "oracle-commands", seeds)))
                bar.update()
        for name, n_actions, r in rows:
            share = (r["mean"] - zero) / (oracle - zero) if oracle != zero else float("nan")
            lines.append(f"| {env_id} | {name} | {n_actions} | {r['mean']:+.2f} | {share:.1%} | {r['success']:.0%} | "
                         f"{r['final_error']:.4f} |")
        env.close()
    bar.close()
    table = "\n".join(lines)
    print(table)  # a development tool: the table is its output
    if args.out is not None:
        command = shlex.join(["python", "scripts/dev/command_space_cap.py", *(sys.argv[1:] if argv is None else argv)])
        atomic_write_text(args.out, f"{table}\n\nEpisodes: reset seeds {seeds.start}–{seeds.stop - 1}. "
                                    f"Command: `{command}`\n")
    return table


if __name__ == "__main__":
    main()
