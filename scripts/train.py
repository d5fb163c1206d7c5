"""Train PPO or SAC on a musclegym env with a full (dense) or a per-group policy.

One run = one (env, algo, policy kind, seed). The run folder ``<out>/<run_name>/`` holds:

* ``<i>.monitor.csv`` — one row per training episode of training env ``i`` (return ``r``,
  length ``l``, time ``t``),
* ``eval.csv``      — deterministic return on the fixed evaluation episodes (reset seeds
  ``--eval-seed`` .. ``+ --eval-episodes − 1``, default 100–119) at step 0, every
  ``--eval-every`` env steps and at the end (:func:`grouping.learn.evaluation.evaluate`, the
  evaluator of scripts/evaluate.py and the reference controllers),
* ``progress.csv`` and TensorBoard event files — SB3's training scalars,
* ``model.zip``     — the trained model (``PPO.load`` / ``GroupedPPO.load`` / ``SAC.load``),
* ``vecnormalize.pkl`` — observation-normalisation statistics (``VecNormalize.load``), unless
  ``--no-normalize``,
* ``grouping.json`` — the resolved grouping the policy was built from (grouped runs),
* ``summary.json``  — arguments, parameter counts, wall time, env steps/s, final evaluation.

PPO variants (``--algo ppo``): ``--obs full`` is SB3's PPO with a dense policy
(:class:`~grouping.learn.policies.ActivationActorCriticPolicy`); ``--obs grouped`` is a per-group
policy trained by :class:`~grouping.learn.ppo.GroupedPPO` with ``--advantage per_group`` (each
group's own reward, value head and GAE advantage) or ``shared`` (the total reward's advantage
for every group), or by SB3's plain PPO with ``--advantage joint`` (one joint ratio).

Action spaces (``--action-space``): ``muscles`` (one activation per muscle) or ``commands``
(:class:`~grouping.learn.commands.GroupCommandAction`: a few signed synergy commands and one
co-contraction command per group, with an optional per-muscle residual that ``--residual-ramp``
ramps in). ``--grouping-control random|singletons`` replaces the groups by random groups of the
same sizes or by one muscle per group (:mod:`grouping.learn.controls`), the controls that show
whether the groups matter. Any body: ``--env musclegym/Reach-v1 --body model.xml --hand-sites
tip`` (``--env-kwarg KEY=VALUE`` passes any other env keyword, VALUE read as JSON when it parses;
``--train-env-kwarg KEY=VALUE`` one for the training envs only, a reward shaping such as Reach's
``precision_weight=0.5``: every evaluation scores the task without it). ``--init-from RUN``
continues a finished group-command run, in the same or a finer command space (e.g.
``--command-variance 0.99`` over a default run: the commands both spaces share keep the trained
policy, the added ones start at their neutral value), for ``--steps`` more from its step count.

Examples::

    python scripts/train.py --env musclegym/ArmPose-v0 --algo ppo --obs grouped --steps 50000
    python scripts/train.py --env musclegym/MusashiPose-v0 --obs full --seed 1
    python scripts/train.py --env musclegym/MusashiPose-v0 --grouping result.json --algo sac
    python scripts/train.py --env musclegym/MusashiReach-v1 --action-space commands --advantage shared
"""
from __future__ import annotations

import copy
import dataclasses
import logging
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import torch
import tyro
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

import gymnasium as gym
import musclegym  # noqa: F401  (registers the env ids)
from grouping.learn.baselines import choose_rest_activation
from grouping.learn.commands import (PCA_VARIANCE, GroupCommandAction, ResidualRamp, command_correspondence,
                                     command_wrapper_kwargs, site_command_variances)
from grouping.learn.controls import control_groups
from grouping.learn.distributions import rest_dist_kwargs
from grouping.learn.evaluation import evaluate, model_policy
from grouping.learn.policies import (
    GROUPED_PPO_ARCH,
    GROUPED_SAC_ARCH,
    ActivationActorCriticPolicy,
    GroupedActorCriticPolicy,
    GroupedSACPolicy,
    count_parameters,
    transfer_grouped_policy,
)
from grouping.learn.ppo import GroupedPPO
from grouping.learn.runs import RunFolderError, command_kwargs_of, load_run, run_info
from grouping.learn.vecenv import SliceVecEnv
from grouping.learn.wrappers import GroupLayout
from musclegym.io import atomic_write_json, parse_key_values
from musclegym.model import body_groups_path


@dataclass
class Args:
    env: str = "musclegym/MusashiPose-v0"
    """Gymnasium id of the musclegym environment."""
    body: str | None = None
    """Body of a generic id (musclegym/Pose-v0, Reach-v1, ...): a bundled name or an MJCF path."""
    hand_sites: list[str] | None = None
    """Reach tasks: the sites to bring to targets (default: the env's)."""
    env_kwarg: list[str] = dataclasses.field(default_factory=list)
    """More env keywords, each KEY=VALUE (VALUE parsed as JSON when it parses, e.g. fix_lengthrange=true)."""
    train_env_kwarg: list[str] = dataclasses.field(default_factory=list)
    """Env keywords of the training envs only, each KEY=VALUE (reward shaping, e.g. precision_weight=0.5): every evaluation, and scripts/evaluate.py, runs the task without them."""
    algo: Literal["ppo", "sac"] = "ppo"
    """Learning algorithm."""
    obs: Literal["full", "grouped"] = "grouped"
    """Policy kind: full (one dense network) or grouped (one sub-network per muscle group)."""
    advantage: Literal["per_group", "shared", "split", "joint"] = "per_group"
    """Grouped PPO's credit assignment: per_group (own reward, value head, GAE per group), shared (total reward's advantage for every group), split (the total reward in equal shares, own value head and GAE per group: a VDN-style value decomposition), joint (SB3's PPO: one joint ratio)."""
    grouping: str | None = None
    """Grouping file (a `musclegym group` result JSON or a groups.json); default: the body's groups.json."""
    trial: int | None = None
    """Trial of a result JSON to use (default: the best one)."""
    overlap: Literal["first", "duplicate"] = "first"
    """Rule for muscles listed in two groups (duplicate: observations only)."""
    grouping_control: Literal["none", "random", "singletons", "whole"] = "none"
    """Replace the groups by a control: random groups of the same sizes (seeded by --control-seed), one muscle per group, or one group of every muscle (whole: with --action-space commands, whole-body PCA synergies; match the command count with --command-max-per-group)."""
    control_seed: int = 0
    """Seed of the random control grouping."""
    action_space: Literal["muscles", "commands"] = "muscles"
    """muscles: one activation per muscle; commands: per-group synergy + co-contraction commands (GroupCommandAction)."""
    synergies: Literal["pca", "equal"] = "pca"
    """Command weights: signed PCA of each group's babbled lengths, or one equal command per group."""
    command_variance: float = PCA_VARIANCE
    """Share of each group's standardised length variance its PCA commands keep (GroupCommandAction's variance): more commands, finer control."""
    command_max_per_group: int | None = None
    """Most PCA direction commands per group (GroupCommandAction's max_per_group; default: no limit)."""
    site_command_variance: float | None = None
    """Reach tasks: the groups whose muscles move the hand sites keep this share instead, the others --command-variance (site_command_variances): finer commands where the task is, coarse ones elsewhere (0.99 with --command-variance 0.5 learned worse than the default on both humanoids, docs/results.md)."""
    command_full_gain_variance: float | None = None
    """PCA commands beyond this share of the variance get gains sqrt(eigenvalue ratio) below 1, so their noise moves the muscles less (default: all gains 1)."""
    init_from: str | None = None
    """Start from a trained run folder of this script (PPO, grouped, group commands, the same env, groups and seed) instead of from scratch: its trunks, critic, observation statistics and the policy of every command both spaces share are copied, the commands only this run has start at their neutral value, and training goes on from its step count for --steps more (e.g. a default run widened into --command-variance 0.99)."""
    residual: float = 0.0
    """Per-muscle residual scale of the command action space (0: pure group commands)."""
    command_init: Literal["neutral", "rest"] = "neutral"
    """PPO over commands: start every command at its neutral value (signed commands at 0.5, GroupCommandAction.action_dist_kwargs) or at the activation default (rest: Beta(1.5, 10), mode 0.05)."""
    residual_ramp: tuple[int, int] | None = None
    """Ramp the residual scale from 0 to --residual linearly between these two env steps (DynSyn's scheme)."""
    use_sde: bool = False
    """State-dependent exploration (gSDE) for the full policy (SB3's use_sde; gaussian actions for PPO)."""
    net_arch: list[int] | None = None
    """Hidden widths: per group for grouped policies (default 24 for PPO, 64 64 for SAC), whole network for full ones (SB3's 64 64)."""
    critic: Literal["grouped", "full"] = "grouped"
    """Critic of a grouped policy: grouped (sum of per-group values) or full (dense)."""
    critic_arch: list[int] | None = None
    """Hidden widths of the critic alone (per group for a grouped critic, whole network for a dense one; default: those of --net-arch)."""
    action_dist: Literal["beta", "sigmoid", "gaussian"] = "beta"
    """PPO action distribution over the [0, 1] activations (gaussian: SB3's, clipped)."""
    observe_error: bool = True
    """Pose tasks: add the normalised length error (l - l*)/span to the observation (env option observe_error)."""
    frame_skip: int | None = None
    """Physics steps per env step (the env's control period; default: the env's 10)."""
    episode_steps: int | None = None
    """Env steps per episode (TimeLimit; default: the registered one). With --frame-skip 50, 40 keeps the 4 s episode."""
    seed: int = 0
    """Seed of the env, the network initialisation and the algorithm."""
    steps: int = 100_000
    """Environment steps to train for (all envs together)."""
    n_envs: int = 8
    """Training environments per learner."""
    vec: Literal["dummy", "subproc", "slice"] = "dummy"
    """VecEnv: dummy (one process), subproc (one process per env) or slice (one slice of envs per CPU, the first in this process: grouping.learn.vecenv.SliceVecEnv; the best raw VecEnv rate of the three, end to end within the noise of dummy, docs/results.md). The same envs learn the same with each."""
    learning_rate: float = 1e-3
    """Adam learning rate."""
    lr_schedule: Literal["constant", "linear"] = "constant"
    """Learning rate over training: constant, or linear from --learning-rate down to 0 at --steps (with
    --init-from: over this run's --steps, from its first update)."""
    n_steps: int = 128
    """PPO rollout length per env and update (the rollout holds n_steps * n_envs steps)."""
    gamma: float = 0.95
    """Discount factor."""
    gae_lambda: float = 0.95
    """PPO: GAE lambda."""
    n_epochs: int = 10
    """PPO: optimisation epochs per rollout."""
    batch_size: int = 256
    """Mini-batch size (PPO and SAC)."""
    learning_starts: int = 1000
    """SAC: random steps before learning starts."""
    gradient_steps: int = 1
    """SAC: gradient steps after each step of the n_envs envs (SB3's default 1: one per n_envs transitions, what docs/results.md's SAC runs used; -1: one per transition, SAC's usual ratio, several times slower with 8 envs)."""
    log_std_init: float = -1.0
    """Initial log std of the gaussian / sigmoid distributions (unused by beta)."""
    activation_init: float | Literal["auto"] | None = None
    """PPO over muscle activations (beta / sigmoid): the activation the policy starts at on every muscle (default: the distribution's, 0.05); auto: the best constant activation of 0.05 / 0.02 / 0.01 / 0.005 on 5 episodes apart from the evaluation ones (grouping.learn.baselines.choose_rest_activation)."""
    normalize: bool = True
    """Normalise observations with running statistics (VecNormalize; saved as vecnormalize.pkl)."""
    norm_reward: bool = False
    """Also scale rewards by VecNormalize's running return std (GroupedPPO scales group rewards alike)."""
    eval_episodes: int = 20
    """Deterministic evaluation episodes (reset seeds eval_seed, eval_seed+1, ...; 0: skip)."""
    eval_seed: int = 100
    """First evaluation reset seed (the same episodes for every run and checkpoint)."""
    eval_every: int = 0
    """Evaluate every this many env steps (0: only at step 0 and at the end)."""
    out: str = "runs"
    """Folder that receives the run folder."""
    run_name: str | None = None
    """Run folder name (default: <env>__<algo>_<obs>__<seed>)."""
    threads: int = 1
    """torch CPU threads."""
    progress: bool = True
    """Show SB3's progress bar (rich)."""


def parse_args(argv: list[str] | None = None) -> Args:
    return tyro.cli(Args, args=argv, description=__doc__.split("\n\n")[0])


class SeededEvalCallback(BaseCallback):
    """Deterministic evaluations on the same episodes, at step 0, every ``eval_freq`` calls and at the end.

    Each evaluation is :func:`grouping.learn.evaluation.evaluate` of the current policy on
    ``eval_env`` (one env, reset with ``seeds`` in turn), observations normalised with the
    training ``VecNormalize``'s current statistics (not updated); scripts/evaluate.py runs the
    same evaluator on the saved run. Every evaluation is appended to ``csv_path``
    (``step,return_mean,return_std,success,reached``): ``success`` is the share of episodes whose
    last step has ``info["success"]`` (Reach: every hand within the success threshold at the
    episode's end; Pose: the RMS length error below it), ``reached`` the share with it at any step.
    """

    def __init__(self, eval_env: gym.Env, seeds, csv_path: Path, eval_freq: int, normalizer=None):
        super().__init__()
        self.eval_env, self.seeds, self.csv_path = eval_env, list(seeds), Path(csv_path)
        self.eval_freq, self.normalizer = int(eval_freq), normalizer
        self.seconds = 0.0  # wall time spent evaluating
        self.results: list[dict] = []  # one evaluate() summary per evaluation
        self.csv_path.write_text("step,return_mean,return_std,success,reached\n")

    def _evaluate(self) -> None:
        start = time.perf_counter()
        result = evaluate(self.eval_env, model_policy(self.model, self.normalizer), self.seeds)
        self.seconds += time.perf_counter() - start
        result["step"] = int(self.num_timesteps)
        self.results.append(result)
        with open(self.csv_path, "a") as f:
            f.write(f"{self.num_timesteps},{result['return_mean']:.6f},{result['return_std']:.6f},"
                    f"{result['success']:.4f},{result['reached']:.4f}\n")

    def _on_training_start(self) -> None:
        self._evaluate()  # the untrained policy

    def _on_step(self) -> bool:
        # the last rollout's evaluation waits for _on_training_end: the algorithm still updates
        # the policy after its last step, and the saved model is the updated one
        final = self.num_timesteps >= self.model._total_timesteps
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0 and not final:
            self._evaluate()
        return True

    def _on_training_end(self) -> None:
        self.num_timesteps = self.model.num_timesteps
        if self.results[-1]["step"] != self.num_timesteps:
            self._evaluate()


def env_kwargs(args: Args, training: bool = False) -> dict:
    """``gym.make`` keywords of the run's env: the task (evaluation), and with ``training`` the
    training envs' (the task's, then ``--train-env-kwarg``)."""
    kwargs: dict = {"observe_error": True} if args.observe_error and "Pose" in args.env else {}
    if args.body is not None:
        kwargs["body"] = args.body
    if args.hand_sites:
        kwargs["hand_sites"] = list(args.hand_sites)
    if args.frame_skip is not None:
        kwargs["frame_skip"] = args.frame_skip
    if args.episode_steps is not None:
        kwargs["max_episode_steps"] = args.episode_steps
    try:
        kwargs.update(parse_key_values(args.env_kwarg))
        if training:
            kwargs.update(parse_key_values(args.train_env_kwarg))
    except ValueError as err:
        raise SystemExit(str(err)) from None
    return kwargs


def make_envs(args: Args, n_envs: int, seed: int, monitor_dir: str | None, wrapper_kwargs: dict | None = None):
    vec_cls = {"dummy": DummyVecEnv, "subproc": SubprocVecEnv, "slice": SliceVecEnv}[args.vec] if n_envs > 1 else DummyVecEnv
    wrapper = None
    if wrapper_kwargs is not None:  # the command action space, the same weights in every env
        wrapper, wrapper_kwargs = GroupCommandAction, dict(wrapper_kwargs)
    return make_vec_env(args.env, n_envs=n_envs, seed=seed, vec_env_cls=vec_cls, monitor_dir=monitor_dir,
                        env_kwargs=env_kwargs(args, training=True), wrapper_class=wrapper, wrapper_kwargs=wrapper_kwargs)


def resolve_layout(args: Args, env: gym.Env) -> tuple[GroupLayout, str]:
    """The run's groups as a layout of ``env``'s flat observation: the grouping file (default:
    the body's groups.json), or the control grouping built from it; and where they came from."""
    source = args.grouping
    if source is None:
        path = body_groups_path(env.unwrapped.body)
        if path is None:
            raise SystemExit(f"{env.unwrapped.body} is not a bundled body: pass --grouping result.json "
                             "(from `musclegym group BODY --out result.json`)")
        source = str(path)
    try:
        layout = GroupLayout.from_env(env, source, overlap=args.overlap, trial=args.trial, check_action=False,
                                      check_observation=False)
    except (ValueError, KeyError, OSError) as err:
        raise SystemExit(f"--grouping {source}: {err}") from None
    if args.grouping_control != "none":
        groups = control_groups(args.grouping_control, layout.groups_by_name(), layout.muscle_names,
                                args.control_seed)
        layout = GroupLayout.from_env(env, groups, overlap="error", check_action=False, check_observation=False)
        source = f"{source} ({args.grouping_control} control, seed {args.control_seed})"
    return layout, source


def learning_rate(args: Args, start_steps: int = 0):
    """SB3's learning_rate argument: the constant, or a schedule of the remaining progress,
    which SB3 calls before each update. A run continued from ``start_steps`` (``--init-from``)
    decays over its own ``--steps``: SB3's progress counts from step 0 to ``start_steps + steps``,
    so its remaining share is rescaled to this run's (1 at its first update, 0 at its end)."""
    if args.lr_schedule == "constant":
        return args.learning_rate
    start, scale = float(args.learning_rate), (start_steps + args.steps) / args.steps
    return lambda progress_remaining: start * min(1.0, progress_remaining * scale)


#: SB3's own default hidden widths of its dense policies (ActorCriticPolicy, SACPolicy).
SB3_DENSE_ARCH = {"ppo": (64, 64), "sac": (256, 256)}


def net_arch_kwarg(args: Args) -> list[int] | dict[str, list[int]]:
    """The policies' ``net_arch``: one list for actor and critic, or, with --critic-arch, SB3's
    ``dict(pi=..., vf=...)`` (``qf`` for SAC) with the actor's default filled in (SB3's dense
    networks take an absent ``pi`` as no hidden layer, not as their default)."""
    if not args.critic_arch:
        return list(args.net_arch)
    if args.net_arch:
        actor = list(args.net_arch)
    elif args.obs == "grouped":
        actor = list(GROUPED_PPO_ARCH if args.algo == "ppo" else GROUPED_SAC_ARCH)
    else:
        actor = list(SB3_DENSE_ARCH[args.algo])
    return {"pi": actor, ("qf" if args.algo == "sac" else "vf"): list(args.critic_arch)}


def variant_name(args: Args) -> str:
    """What distinguishes this run's learner, for run names and tables."""
    parts = [args.obs if args.obs == "full" or args.algo == "sac" else f"grouped-{args.advantage}"]
    if args.action_space == "commands":
        parts.append(f"commands-{args.synergies}" + (f"-var{args.command_variance:g}" if args.command_variance != PCA_VARIANCE else "")
                     + (f"-max{args.command_max_per_group}" if args.command_max_per_group is not None else "")
                     + (f"-site{args.site_command_variance:g}" if args.site_command_variance is not None else "")
                     + (f"-gain{args.command_full_gain_variance:g}" if args.command_full_gain_variance is not None else "")
                     + (f"-res{args.residual:g}" if args.residual else "")
                     + ("-rest" if args.command_init == "rest" else ""))
    if args.use_sde:
        parts.append("sde")
    if args.obs == "grouped" and args.critic != "grouped":
        parts.append(f"critic{args.critic}")
    if args.critic_arch:
        parts.append("vf" + "x".join(str(w) for w in args.critic_arch))
    if args.lr_schedule != "constant":
        parts.append(f"lr{args.lr_schedule}")
    if args.train_env_kwarg:
        parts.append("shaped")
    if args.init_from is not None:
        parts.append("continued")
    if args.activation_init is not None:
        parts.append(f"start{args.activation_init}" if args.activation_init == "auto" else f"start{args.activation_init:g}")
    if args.grouping_control != "none":
        parts.append(f"{args.grouping_control}{args.control_seed if args.grouping_control == 'random' else ''}")
    return "-".join(parts)


def layout_muscles(vec_env) -> int:
    return len(vec_env.get_attr("muscle_names", indices=[0])[0])


def actor_parameters(policy) -> int:
    """Parameters used at deployment: SAC's actor, or PPO's actor trunk, action head and log-std."""
    if hasattr(policy, "actor"):
        return count_parameters(policy.actor)
    n = count_parameters(policy.mlp_extractor.policy_net) + count_parameters(policy.action_net)
    return n + (policy.log_std.numel() if hasattr(policy, "log_std") else 0)


def check_init_folder(folder: Path) -> None:
    """Exit early, with a pointer, when ``--init-from`` names a folder that holds no finished run
    (e.g. a compare.py output folder, whose runs sit in its ``runs/``)."""
    if folder.is_dir() and not (folder / "summary.json").is_file():
        inside = sorted(p.name for p in (folder / "runs").glob("*") if (p / "summary.json").is_file())
        hint = f"; compare.py keeps its runs in {folder / 'runs'}: {', '.join(inside[:4])}" if inside else ""
        raise SystemExit(f"--init-from {folder}: not a finished run folder of scripts/train.py (no summary.json){hint}")


def continued_run(args: Args, probe: gym.Env, commands: GroupCommandAction):
    """``(model, normalizer, action_map)`` of the ``--init-from`` run: its model and frozen
    observation statistics, and for each of this run's commands the one of that run it continues
    (:func:`~grouping.learn.commands.command_correspondence`, −1 for a new one). Every mismatch
    with this run exits with a message naming it, before anything is written."""
    try:
        info = run_info(args.init_from)
    except RunFolderError as err:
        raise SystemExit(f"--init-from {args.init_from}: {err}") from None
    saved = info["args"]
    wanted = {"env": args.env, "algo": "ppo", "obs": "grouped", "action_space": "commands", "seed": args.seed,
              "action_dist": args.action_dist, "critic": args.critic, "net_arch": args.net_arch,
              "critic_arch": args.critic_arch}
    for key, value in wanted.items():
        if saved.get(key) != value:
            raise SystemExit(f"--init-from {args.init_from}: it ran with {key} {saved.get(key)!r}, this run has "
                             f"{value!r}")
    if info["env_kwargs"] != env_kwargs(args):
        raise SystemExit(f"--init-from {args.init_from}: its env keywords {info['env_kwargs']} differ from this "
                         f"run's {env_kwargs(args)}")
    if bool(saved.get("normalize", True)) != args.normalize:
        raise SystemExit(f"--init-from {args.init_from}: it ran with normalize {saved.get('normalize')}, this run "
                         f"with {args.normalize}")
    try:
        model, normalizer = load_run(info["model_dir"], info["env"], "ppo", info["env_kwargs"], info["grouped_ppo"])
        source_commands = GroupCommandAction(probe, **command_kwargs_of(info))  # only its model is read
        action_map = command_correspondence(source_commands, commands)
    except (RunFolderError, ValueError) as err:
        raise SystemExit(f"--init-from {args.init_from}: {err}") from None
    if not (action_map >= 0).any():
        raise SystemExit(f"--init-from {args.init_from}: none of its commands is one of this run's (another "
                         "babbling seed or other weights)")
    return model, normalizer, action_map


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    if args.use_sde and args.obs == "grouped":
        raise SystemExit("--use-sde: the grouped policies do not support gSDE (use it with --obs full)")
    for flag, share in (("--command-variance", args.command_variance),
                        ("--site-command-variance", args.site_command_variance),
                        ("--command-full-gain-variance", args.command_full_gain_variance)):
        if share is not None and not 0.0 < share <= 1.0:
            raise SystemExit(f"{flag} must be in (0, 1], got {share}")
    if args.init_from is not None:
        if args.algo != "ppo" or args.obs != "grouped" or args.action_space != "commands":
            raise SystemExit("--init-from needs --algo ppo --obs grouped --action-space commands (a grouped PPO over "
                             "group commands continues one)")
        check_init_folder(Path(args.init_from))
    if args.command_max_per_group is not None and (args.action_space != "commands" or args.command_max_per_group < 1):
        raise SystemExit(f"--command-max-per-group needs --action-space commands and a value >= 1, got "
                         f"{args.command_max_per_group}")
    if args.site_command_variance is not None and args.action_space != "commands":
        raise SystemExit("--site-command-variance needs --action-space commands")
    if args.residual_ramp is not None and (args.action_space != "commands" or args.residual <= 0):
        raise SystemExit("--residual-ramp needs --action-space commands and --residual > 0")
    if args.activation_init is not None and (args.algo != "ppo" or args.action_space != "muscles" or args.use_sde
                                             or args.action_dist == "gaussian"):
        raise SystemExit("--activation-init needs PPO over muscle activations with --action-dist beta or sigmoid "
                         "(commands start at their neutral values: --command-init)")
    if isinstance(args.activation_init, float) and not 0.0 < args.activation_init < 0.5:
        raise SystemExit(f"--activation-init must be in (0, 0.5) or auto, got {args.activation_init}")
    variant = variant_name(args)
    run_name = args.run_name or f"{args.env.split('/')[-1]}__{args.algo}_{variant}__{args.seed}"
    run_dir = Path(args.out) / run_name

    # seeding: one block (envs: make_vec_env seeds env i with seed + i)
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    np.random.seed(args.seed)

    # the groups, and the command action space, are resolved once on a probe env of the run's
    # configuration (an unknown body, site or muscle fails here, before any run file is written)
    try:  # the training configuration: a bad --train-env-kwarg fails here too
        probe = gym.make(args.env, **env_kwargs(args, training=True))
    except Exception as err:  # gym.make re-raises the env's own errors: name them, no traceback
        raise SystemExit(f"--env {args.env} {env_kwargs(args, training=True)}: {type(err).__name__}: {err}") from None
    body = probe.unwrapped.body
    layout = grouping_source = None
    if args.obs == "grouped" or args.action_space == "commands":
        layout, grouping_source = resolve_layout(args, probe)
    wrapper_kwargs = commands = command_config = None
    if args.action_space == "commands":
        # JSON-able, stored in summary.json: scripts/evaluate.py rebuilds the same wrapper from it
        variance = args.command_variance
        if args.site_command_variance is not None:
            sites = getattr(probe.unwrapped, "hand_sites", None)
            if not sites:
                raise SystemExit(f"--site-command-variance: {args.env} has no hand sites (a Reach task has)")
            variance = site_command_variances(probe.unwrapped.model, layout, sites, args.site_command_variance,
                                              args.command_variance)
        command_config = dict(groups=layout.groups_by_name(), synergies=args.synergies, variance=variance,
                              max_per_group=args.command_max_per_group,
                              full_gain_variance=args.command_full_gain_variance, residual=args.residual,
                              overlap="error", babbling_samples=20_000, random_state=args.seed)
        wrapper_kwargs = command_wrapper_kwargs(probe.unwrapped.model, command_config)
        commands = GroupCommandAction(probe, **wrapper_kwargs)
    source = source_norm = action_map = None
    if args.init_from is not None:
        source, source_norm, action_map = continued_run(args, probe, commands)
    rest_activation, rest_scores = args.activation_init, None
    if rest_activation == "auto":
        rest_activation, rest_scores = choose_rest_activation(probe)
        logging.info("--activation-init auto: %g (constant activations' mean returns: %s)", rest_activation,
                     ", ".join(f"{a:g}: {r:.2f}" for a, r in rest_scores.items()))
    if args.train_env_kwarg:  # shaping may change the reward, not what the policy sees or does
        task = gym.make(args.env, **env_kwargs(args))
        same = task.observation_space == probe.observation_space and task.action_space == probe.action_space
        task.close()
        if not same:
            raise SystemExit(f"--train-env-kwarg {' '.join(args.train_env_kwarg)}: changes the observation or action "
                             "space, so the policy could not be evaluated on the task; shape only the reward")
    probe.close()
    run_dir.mkdir(parents=True, exist_ok=True)  # after every input check: a failed start leaves nothing

    vec_env = make_envs(args, args.n_envs, args.seed, str(run_dir), wrapper_kwargs)  # Monitor: raw returns
    eval_env = None
    if args.eval_episodes > 0:
        eval_env = gym.make(args.env, **env_kwargs(args))
        if wrapper_kwargs is not None:
            eval_env = GroupCommandAction(eval_env, **wrapper_kwargs)
    if args.normalize:
        vec_env = VecNormalize(vec_env, norm_obs=True, norm_reward=args.norm_reward, gamma=args.gamma)
        if source_norm is not None:  # the statistics the continued policy was trained under
            vec_env.obs_rms = copy.deepcopy(source_norm.obs_rms)

    policy_kwargs: dict = {}
    if layout is not None:
        record = {
            "env": args.env, "body": body, "source": grouping_source, "trial": args.trial, "overlap": args.overlap,
            "control": args.grouping_control, "muscles": list(layout.muscle_names), "groups": layout.groups_by_name(),
            "observed": {g: [layout.muscle_names[i] for i in layout.group_indices[g]] for g in layout.group_names},
        }
        if commands is not None:
            record["commands_per_group"] = dict(commands.commands_per_group)
            record["n_commands"] = int(commands.n_commands)
        atomic_write_json(run_dir / "grouping.json", record)
    if args.obs == "grouped":
        base = commands.policy_kwargs(layout) if commands is not None else layout.policy_kwargs()
        policy_kwargs = {**base, "critic": args.critic}
    if args.net_arch or args.critic_arch:
        policy_kwargs["net_arch"] = net_arch_kwarg(args)

    source_steps = 0 if source is None else int(source.num_timesteps)  # where a continued run starts
    if args.algo == "ppo":
        action_dist = "gaussian" if args.use_sde else args.action_dist
        policy_kwargs.update(action_dist=action_dist)
        if action_dist != "beta":
            policy_kwargs["log_std_init"] = args.log_std_init
        if commands is not None and args.command_init == "neutral":
            policy_kwargs["action_dist_kwargs"] = commands.action_dist_kwargs(action_dist)
        if rest_activation is not None:
            policy_kwargs["action_dist_kwargs"] = rest_dist_kwargs(action_dist, rest_activation)
        common = dict(learning_rate=learning_rate(args, source_steps), n_steps=args.n_steps, batch_size=args.batch_size,
                      gamma=args.gamma, gae_lambda=args.gae_lambda, n_epochs=args.n_epochs,
                      policy_kwargs=policy_kwargs, seed=args.seed, device="cpu", verbose=0)
        if args.obs == "full":
            model = PPO(ActivationActorCriticPolicy, vec_env, use_sde=args.use_sde, **common)
        elif args.advantage == "joint":
            model = PPO(GroupedActorCriticPolicy, vec_env, **common)
        else:
            model = GroupedPPO(GroupedActorCriticPolicy, vec_env, advantage=args.advantage, **common)
    else:
        policy = GroupedSACPolicy if args.obs == "grouped" else "MlpPolicy"
        model = SAC(policy, vec_env, learning_rate=learning_rate(args, source_steps), batch_size=args.batch_size, gamma=args.gamma,
                    learning_starts=args.learning_starts, gradient_steps=args.gradient_steps,
                    policy_kwargs=policy_kwargs, seed=args.seed, device="cpu",
                    use_sde=args.use_sde, verbose=0)
    init_from = None
    if source is not None:
        gaussian = policy_kwargs.get("action_dist") == "gaussian"  # its new commands' means: their neutral value
        transfer = transfer_grouped_policy(source.policy, model.policy, action_map,
                                           commands.neutral_command if gaussian else None)
        model.num_timesteps = int(source.num_timesteps)  # learn(reset_num_timesteps=False) goes on from here
        init_from = {"run": str(args.init_from), "steps": int(source.num_timesteps),
                     "commands_kept": transfer["kept"], "commands_new": transfer["new"]}
        logging.info("--init-from %s: %d of %d commands continue its policy, %d new; from step %d", args.init_from,
                     transfer["kept"], transfer["kept"] + transfer["new"], transfer["new"], source.num_timesteps)
    start_steps = int(model.num_timesteps)
    model.set_logger(configure(str(run_dir), ["csv", "tensorboard"]))
    n_params = count_parameters(model.policy)
    n_actor = actor_parameters(model.policy)
    logging.info("%s: %s %s policy, %d parameters (%d in the actor)", run_name, args.algo, variant, n_params, n_actor)

    callback = None
    callbacks = []
    if eval_env is not None:
        every = args.eval_every if args.eval_every > 0 else args.steps  # calls = env steps / n_envs
        callback = SeededEvalCallback(eval_env, range(args.eval_seed, args.eval_seed + args.eval_episodes),
                                      run_dir / "eval.csv", eval_freq=max(1, every // args.n_envs),
                                      normalizer=vec_env if args.normalize else None)
        callbacks.append(callback)
    if args.residual_ramp is not None:
        callbacks.append(ResidualRamp(*args.residual_ramp, final_scale=args.residual, initial_scale=0.0))
    start = time.perf_counter()
    try:
        model.learn(total_timesteps=args.steps, callback=callbacks, progress_bar=args.progress,
                    reset_num_timesteps=source is None)
    except KeyboardInterrupt:
        raise SystemExit(f"{run_name}: interrupted at {model.num_timesteps} steps; nothing saved") from None
    seconds = time.perf_counter() - start
    model.save(run_dir / "model.zip")
    if args.normalize:
        vec_env.save(str(run_dir / "vecnormalize.pkl"))

    eval_mean = eval_std = eval_success = eval_reached = None
    eval_seconds = 0.0
    if callback is not None:
        last = callback.results[-1]
        eval_mean, eval_std, eval_success = last["return_mean"], last["return_std"], last["success"]
        eval_reached = last["reached"]
        eval_seconds = callback.seconds
    summary = {
        "args": dataclasses.asdict(args), "run_name": run_name, "variant": variant, "body": body,
        "grouping": grouping_source, "parameters": n_params, "actor_parameters": n_actor, "seconds": seconds,
        "steps": int(model.num_timesteps), "eval_seconds": eval_seconds,
        "steps_per_second": (model.num_timesteps - start_steps) / max(seconds - eval_seconds, 1e-9),
        "init_from": init_from,
        "advantage_used": getattr(model, "advantage_used", None),
        "eval_return_mean": eval_mean, "eval_return_std": eval_std, "eval_success": eval_success,
        "eval_reached": eval_reached,
        "n_actions": int(np.prod(vec_env.action_space.shape)), "n_muscles": int(layout_muscles(vec_env)),
        "env_kwargs": env_kwargs(args), "train_env_kwargs": env_kwargs(args, training=True),
        "commands": command_config, "load_average": list(os.getloadavg()),
        "activation_start": rest_activation, "activation_start_scores": rest_scores,
        "command": " ".join([os.path.basename(sys.executable), "scripts/train.py",
                             *(argv if argv is not None else sys.argv[1:])]),
    }
    atomic_write_json(run_dir / "summary.json", summary)
    vec_env.close()
    if eval_env is not None:
        eval_env.close()
    logging.info("%s: %.0f s (%.0f training steps/s, evaluations excluded), eval return %s, success %s", run_name,
                 seconds, summary["steps_per_second"], eval_mean, eval_success)
    return summary


if __name__ == "__main__":
    main()
