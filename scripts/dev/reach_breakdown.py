"""Development tool: what a Reach run's return is made of, beside the target-posture oracle's (issue 14).

For each run folder of scripts/train.py, the run's own evaluation episodes (its ``eval_seed`` and
``eval_episodes``, deterministic actions, as scripts/evaluate.py runs them:
:func:`grouping.learn.runs.load_run_policy`) are split into
the env's reward terms (``info["reward_*"]``, summed over each episode and averaged), and the same
is done for the oracle on the same episodes and env keywords. The gap to the oracle's return is
then the sum of its columns: the distance term; the success bonus (paid while every hand is
inside the threshold), lost in episodes the run never arrives in, by arriving later than the
oracle, and by leaving the target after arriving; and the activation cost.

Prints a markdown table (and writes it to ``--out``, with the command that made it), then one
line per run with the episodes it ends without success: every hand's distance at the end and its
closest in the episode (a near miss, or one hand that never gets there).

    python scripts/dev/reach_breakdown.py runs/musashi_reach_600k/runs/* --out out/breakdown.md
"""
from __future__ import annotations

import logging
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import tyro


@dataclass
class Args:
    runs: Annotated[list[Path], tyro.conf.Positional]
    """scripts/train.py run folders (model.zip, summary.json) of a Reach task."""
    out: Path | None = None
    """Also write the table here (markdown)."""


def _success_steps(episodes: list[dict]) -> float:
    """Mean number of steps with success per episode."""
    return sum(e["success_rate"] * e["length"] for e in episodes) / len(episodes)


def _row(name: str, ev: dict, oracle: dict | None) -> str:
    terms = ev["reward_terms"]
    bonus_steps = _success_steps(ev["episodes"])
    cells = [name, f"{ev['return']:+.2f}", f"{terms.get('reward_distance', 0.0):+.2f}", f"{bonus_steps:.1f}",
             "—" if ev["first"] is None else f"{ev['first']:.1f}", f"{100 * ev['reached']:.0f} / {100 * ev['success']:.0f} %",
             f"{100 * ev['final_error']:.2f}"]
    if oracle is None:
        return "| " + " | ".join(cells + [""] * 6) + " |"
    gap = oracle["return"] - ev["return"]
    o_terms = oracle["reward_terms"]
    bonus = o_terms.get("reward_success", 0.0) / max(_success_steps(oracle["episodes"]), 1e-12)  # per step
    lost_distance = o_terms.get("reward_distance", 0.0) - terms.get("reward_distance", 0.0)
    lost_ctrl = o_terms.get("reward_ctrl", 0.0) - terms.get("reward_ctrl", 0.0)
    # the oracle's bonus in the episodes the run never arrives in; the bonus it misses by
    # arriving later than the oracle, episode by episode; the rest of the lost bonus is steps
    # it spent outside the threshold after it had arrived (negative where the oracle spent more)
    pairs = list(zip(ev["episodes"], oracle["episodes"]))
    never = sum(o["reward_terms"].get("reward_success", 0.0) for e, o in pairs if not e["reached"]) / len(pairs)
    late = bonus * sum(max(0, _first(e) - _first(o)) for e, o in pairs if e["reached"]) / len(pairs)
    lost_bonus = o_terms.get("reward_success", 0.0) - terms.get("reward_success", 0.0)
    cells += [f"{gap:.2f}", f"{lost_distance:.2f}", f"{never:.2f}", f"{late:.2f}", f"{lost_bonus - never - late:.2f}",
              f"{lost_ctrl:.2f}"]
    return "| " + " | ".join(cells) + " |"


def _first(episode: dict) -> int:
    """The step an episode first had success; one past its end when it never did."""
    return episode["first_success_step"] or episode["length"] + 1


def _failed(episode: dict) -> str:
    """``seed (final / closest, ...)``: each hand's distance in cm at the episode's end and at its closest."""
    final, closest = episode["final_hand_distances"], episode["closest_hand_distances"]
    if final is None:
        return f"{episode['seed']}"
    return f"{episode['seed']} (" + ", ".join(f"{100 * f:.1f} / {100 * c:.1f}" for f, c in zip(final, closest)) + ")"


def _summary(result: dict) -> dict:
    """The parts of an :func:`~grouping.learn.evaluation.evaluate` result the table reads."""
    return {"episodes": result["episodes"], "return": result["return_mean"], "reward_terms": result["reward_terms_mean"],
            "first": result["first_success_step_mean"], "reached": result["reached"],
            "success": result["success"], "final_error": result["final_error_mean"]}


def main(argv: list[str] | None = None) -> str:
    args = tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    import gymnasium as gym
    import torch

    from grouping.learn.baselines import controller_policy
    from grouping.learn.evaluation import evaluate
    from grouping.learn.runs import RunFolderError, load_run_policy, run_info
    from musclegym.io import atomic_write_text

    torch.set_num_threads(1)

    rows, oracles, failed = [], {}, []
    for run in args.runs:
        try:  # the run's own evaluation episodes, as scripts/evaluate.py runs them
            info, env, act = load_run_policy(run_info(run))
        except RunFolderError as err:
            raise SystemExit(str(err)) from None
        result = evaluate(env, act, range(info["seed"], info["seed"] + info["episodes"]))
        env.close()
        if "reward_distance" not in result["reward_terms_mean"]:
            raise SystemExit(f"{run}: {info['env']} reports no reward_distance term: not a Reach task")
        key = (info["env"], repr(sorted(info["env_kwargs"].items())), tuple(result["seeds"]))
        if key not in oracles:  # one oracle per env configuration and episode set, evaluated alike
            env = gym.make(info["env"], **info["env_kwargs"])
            oracles[key] = _summary(evaluate(env, controller_policy(env, "oracle"), result["seeds"]))
            env.close()
            rows.append(_row(f"oracle ({info['env'].split('/')[-1]})", oracles[key], None))
        rows.append(_row(run.name, _summary(result), oracles[key]))
        failed.append(f"- {run.name}: " + (", ".join(_failed(e) for e in result["episodes"] if not e["success"])
                                           or "none failed"))
    header = ("| run | return | distance term | bonus steps | first step within | reached / success | final distance (cm) "
              "| gap to the oracle | of it: distance | bonus: never arrived | arrived later | left the target "
              "| activation cost |\n" + "|---" * 13 + "|")
    table = header + "\n" + "\n".join(rows) + "\n"
    table += ("\nEpisodes ended without success (reset seed: every hand's final distance / its closest, cm):\n\n"
              + "\n".join(failed) + "\n")
    print(table)
    if args.out is not None:
        command = shlex.join(["python", "scripts/dev/reach_breakdown.py", *(argv if argv is not None else sys.argv[1:])])
        atomic_write_text(args.out, table + f"\nCommand: `{command}`\n")
    return table


if __name__ == "__main__":
    main()
