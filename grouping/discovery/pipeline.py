"""One call from a body to scored groupings: babble → connections → partition → metrics.

:func:`run_grouping` is what ``musclegym group`` runs; it works on a bundled body or any MJCF
path with no configuration beyond the model-loading fixes. Trial ``t`` uses seed ``seed + t``
for babbling, the AutoEncoder, the distance noise and Algorithm 1.
"""
from __future__ import annotations

import inspect
import logging
import os
import re
import time
from dataclasses import asdict, dataclass, field, make_dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import tyro
from sklearn.base import clone
from sklearn.utils._param_validation import StrOptions

from grouping.discovery.affinity import SOURCE_WEIGHT
from grouping.discovery.babbling import DynamicConfig, babble
from grouping.discovery.babbling_data import BabblingData, load_babbling
from grouping.discovery.estimator import MuscleGrouper
from grouping.discovery.metrics import all_rates, group_table, merged_groups
from grouping.discovery.schemas import did_you_mean
from grouping.discovery.spatial import load_distances, muscle_distances
from grouping.discovery.truth import bundled_truth, derive_truth, identifiable_truth
from musclegym.model import available_bodies, body_groups_path, load_model, muscle_names

logger = logging.getLogger(__name__)

#: Result trials carry the muscle affinity matrix (rounded, moved muscles) up to this many muscles.
AFFINITY_MAX = 300
#: Posture babbling's default sample count: ``min(100_000, max(10_000, SAMPLE_BUDGET // M))``
#: — 100,000 up to 2000 muscles (the paper's count), 20,000 at 10,000 muscles (a samples ×
#: muscles budget of 2·10⁸ lengths: 0.8 GB in float32).
SAMPLE_BUDGET = 200_000_000
#: Above this many muscles posture babbling stores float32 lengths (the estimator keeps them).
FLOAT32_MIN_MUSCLES = 2000

__all__ = ["GrouperParams", "GroupingConfig", "run_grouping", "write_result", "default_samples",
           "n_groups_note"]

#: ``n_groups_note`` speaks when the chosen N is off the identifiable N by more than this share
#: of it (and by more than one group).
N_GROUPS_TOLERANCE = 0.25


def n_groups_note(chosen: int, identifiable: int, geometric: int, criterion: str) -> str | None:
    """A warning when the chosen number of groups is far from the identifiable one, else None."""
    if abs(chosen - identifiable) <= max(1, N_GROUPS_TOLERANCE * identifiable):
        return None
    side = "fewer" if chosen < identifiable else "more"
    return (f"{criterion} chose {chosen} groups, {side} than the {identifiable} the model's joints make "
            f"identifiable ({geometric} joint groups): "
            + ("the lengths did not separate some groups (see merged_groups)" if side == "fewer"
               else "the lengths split some joint groups (see group_table)"))


def default_samples(mode: str, n_muscles: int) -> int:
    """Babbling samples when none are given: posture ``min(100_000, max(10_000, 2·10⁸ // M))``
    (:data:`SAMPLE_BUDGET`), dynamic 3000.

    With fewer than 10 samples per muscle the estimator groups without overlaps (its
    ``MIN_SAMPLES_PER_MUSCLE``): above 10,000 muscles pass ``--samples`` to get them."""
    if mode != "posture":
        return 3000
    return int(min(100_000, max(10_000, SAMPLE_BUDGET // max(int(n_muscles), 1))))


#: MuscleGrouper parameters that are not grouping hyperparameters of a run: the muscle names
#: come from the body, the seed from the trial, the progress bars from the run.
_NOT_HYPERPARAMETERS = ("muscle_names", "random_state", "progress")
#: The short flags ``musclegym group`` has always had, beside the generated long ones.
_ALIASES = {"n_groups": ("--groups",), "n_latent": ("--latent",), "n_iter": ("--iterations",),
            "n_restarts": ("--restarts",), "distance_noise_std": ("--distance-noise",),
            "use_abs": ("--signed-weights",)}
#: Flags whose meaning in ``musclegym group`` differs from the estimator's parameter.
_CLI_HELP = {
    "n_groups": "number of groups N_g. Without a value (the default): the identifiable number of "
                "ground-truth groups (--truth, the body's groups.json, or the groups derived from the "
                "model's joints; joint groups crossed by exactly the same muscles count once), fewer "
                "when the muscles cannot fill that many groups of 2; chosen from the "
                "data as with 'auto' when there is no ground truth. auto: chosen from the data, the "
                "largest drop in the dendrogram of the independent sources of the lengths, at most "
                "muscles/min_x (reported per trial as n_groups and n_groups_criterion).",
}
_SPHINX_ROLE = re.compile(r":(?:func|class|mod|meth|data|attr|obj):`~?([^`]+)`")


def plain_text(doc: str) -> str:
    """``doc`` without Sphinx markup (roles and double backquotes), for ``--help`` text."""
    return _SPHINX_ROLE.sub(r"\1", doc).replace("``", "")


def _grouper_params_class() -> type:
    """A dataclass with one field per :class:`MuscleGrouper` hyperparameter: same names, types,
    defaults and (through the class docstring) help, read from the estimator itself."""
    constraints = MuscleGrouper._parameter_constraints
    fields = []
    for name, param in inspect.signature(MuscleGrouper.__init__, eval_str=True).parameters.items():
        if name == "self" or name in _NOT_HYPERPARAMETERS:
            continue
        annotation = param.annotation
        options = [c for c in constraints.get(name, ()) if isinstance(c, StrOptions)]
        if options and annotation is str:  # choices on the command line (n_groups, source_weight keep X | "auto")
            annotation = Literal[tuple(sorted(options[0].options))]
        if name in _ALIASES or name in _CLI_HELP:
            annotation = Annotated[annotation, tyro.conf.arg(aliases=_ALIASES.get(name), help=_CLI_HELP.get(name))]
        fields.append((name, annotation, field(default=param.default)))
    cls = make_dataclass("GrouperParams", fields)
    cls.__module__ = __name__
    doc = inspect.getdoc(MuscleGrouper) or ""
    cls.__doc__ = plain_text("The MuscleGrouper hyperparameters (generated from its signature)."
                             + doc[doc.index("\n\nArgs:"):doc.index("\n\nAttributes:")])
    return cls


GrouperParams = _grouper_params_class()


def _grouper_params() -> Any:
    return GrouperParams()


@dataclass
class GroupingConfig:
    """Everything musclegym group can set; the grouper's part is GrouperParams."""

    trials: int = 1
    """Number of trials; trial t uses seed seed + t."""
    seed: int = 0
    """First seed S (trials use S, S+1, ...)."""
    mode: Literal["posture", "dynamic"] = "posture"
    """Babbling mode: posture (random postures, kinematics only) or dynamic (physics)."""
    samples: int | None = None
    """Babbling samples (default: posture min(100,000, max(10,000, 2e8 // muscles)), 3000 dynamic)."""
    data: str | None = None
    """Use this babbling .npz (from 'musclegym babble', all trials) instead of babbling."""
    distances: str | None = None
    """A muscle distance matrix (.npy/.csv) instead of the model's path centres."""
    truth: str | None = None
    """A ground-truth groups.json to score against (default: the bundled one, or derived)."""
    dynamic: Annotated[DynamicConfig, tyro.conf.Suppress] = field(default_factory=DynamicConfig)
    """Settings of dynamic babbling (mode dynamic only; ``musclegym group --dynamic.*``)."""
    grouper: Annotated[GrouperParams, tyro.conf.OmitArgPrefixes] = field(default_factory=_grouper_params)
    """The MuscleGrouper hyperparameters (their defaults are the estimator's; --groups differs:
    without a value it is the number of ground-truth groups)."""
    model_kwargs: Annotated[dict, tyro.conf.Suppress] = field(default_factory=dict)
    """Model-loading fixes (see musclegym.model.load_model)."""
    progress: Annotated[bool, tyro.conf.Suppress] = True


def _truth_for(body: str, model) -> tuple[dict[str, list[str]], str]:
    if body in available_bodies():
        truth = bundled_truth(body)
        if truth is not None:
            return truth, "groups.json"
    return derive_truth(model), "derived"


#: What the grouper's ``"auto"`` settings mean for each babbling mode. ICA overlap assumes joints
#: that move independently (posture babbling), and without the dynamics a correlation can only
#: come from a shared joint, so it needs no spatial gate; dynamic babbling couples far-apart
#: muscles through the whole body (docs/grouping.md §2, §4). The between-source affinity is on
#: in both modes (under dynamic babbling its sources are not clean joint axes, but on the
#: development presets it still raised PC by 0.03-0.04; docs/grouping.md §7).
AUTO_BY_MODE = {"posture": {"overlap": "ica", "combine": "additive", "source_weight": SOURCE_WEIGHT},
                "dynamic": {"overlap": "none", "combine": "gated", "source_weight": SOURCE_WEIGHT}}


def run_grouping(body: str | os.PathLike, config: GroupingConfig | None = None) -> dict[str, Any]:
    """Run all trials; return the result mapping of the ``musclegym group`` JSON contract."""
    cfg = config or GroupingConfig()
    body = str(body)
    if cfg.trials < 1:
        raise ValueError(f"--trials must be ≥ 1, got {cfg.trials}")
    model = load_model(body, **cfg.model_kwargs)
    names = muscle_names(model)
    if cfg.truth is not None:
        from grouping.discovery.schemas import load_truth_json

        truth, truth_source = load_truth_json(cfg.truth), str(cfg.truth)
    else:
        truth, truth_source = _truth_for(body, model)
    known = set(names)
    where = cfg.truth or (str(body_groups_path(body)) if truth_source == "groups.json" else body)
    for g, ms in truth.items():
        bad = [m for m in ms if m not in known]
        if bad:
            raise ValueError(f"{where}: ground-truth group {g!r} names muscle(s) that {body} lacks: "
                             f"{', '.join(bad)}{did_you_mean(bad[0], names)}")
    ident, merged_truth = identifiable_truth(truth) if truth else ({}, [])
    params = asdict(cfg.grouper) if not isinstance(cfg.grouper, dict) else dict(cfg.grouper)
    n_groups = params["n_groups"]
    if n_groups is None and truth:
        # the identifiable N: two joint groups under exactly the same muscles are one muscle set
        n_groups = len(ident)
        for merge in merged_truth:
            logger.info("%s: joint groups %s count as one group: %s", body, " and ".join(merge["joint_groups"]),
                        merge["reason"])
        if len(names) < 2 * n_groups:  # N_x^min = 2 holds for every partitioner
            n_groups = max(1, len(names) // 2)
            logger.warning("%s: %d muscles cannot fill %d ground-truth groups with ≥ 2 muscles "
                           "each; using %d groups", body, len(names), len(ident), n_groups)
    data: BabblingData | None = None
    if cfg.data is not None:
        data = load_babbling(cfg.data, muscle_names=names, model=body)
    mode = cfg.mode if data is None else data.mode  # recorded data: what the file says
    params.update({k: v for k, v in AUTO_BY_MODE[mode].items() if params.get(k) == "auto"})
    estimator = MuscleGrouper(**{**params, "n_groups": n_groups}, muscle_names=names, progress=cfg.progress)
    estimator.check_feasible(len(names))  # fail before any babbling
    if cfg.distances is not None:
        distances = load_distances(cfg.distances, len(names))
    else:
        distances = muscle_distances(model)
    trials = []
    from tqdm.auto import tqdm

    n_samples = cfg.samples if cfg.samples is not None else default_samples(cfg.mode, len(names))
    dtype = np.float32 if cfg.mode == "posture" and len(names) > FLOAT32_MIN_MUSCLES else np.float64
    for t in tqdm(range(cfg.trials), desc="trials", unit="trial", disable=not cfg.progress or cfg.trials == 1):
        seed = int(cfg.seed) + t
        start = time.perf_counter()
        trial_data = data if data is not None else babble(
            model, n_samples, mode=cfg.mode, seed=seed, progress=cfg.progress, model_name=body,
            dynamic=cfg.dynamic if cfg.mode == "dynamic" else None, dtype=dtype)
        babble_s = time.perf_counter() - start
        est = clone(estimator).set_params(random_state=seed)
        est.fit(trial_data.lengths, distances=distances)
        seconds = time.perf_counter() - start
        groups = list(est.groups_.values())
        primary = list(est.primary_.values())
        metrics = all_rates(truth, groups, names) if truth else {}
        if truth:
            logger.info("trial %d (seed %d): %d groups, A0=%.2f A1=%.2f ARI=%.3f PC=%.3f mA1=%.2f in %.1f s",
                        t, seed, est.n_groups_, metrics["A0"], metrics["A1"], metrics["ARI"],
                        metrics["PC"], metrics["mA1"], seconds)
        trial = {"seed": seed, "groups": groups, "primary": primary,
                 "memberships": {n: {f"group{g}": round(float(v), 4) for g, v in enumerate(row) if v >= 0.01}
                                 for n, row in zip(names, est.memberships_)},
                 "unmoved": list(est.unmoved_), "unmoved_reasons": dict(est.unmoved_),
                 "n_groups": int(est.n_groups_), "n_groups_criterion": est.n_groups_criterion_,
                 "reassign_moves": int(est.reassign_moves_), "metrics": metrics,
                 "primary_metrics": all_rates(truth, primary, names) if truth else {},
                 "seconds": round(seconds, 3), "babbling_seconds": round(babble_s, 3), "score": est.score_}
        if truth:
            # the per-group account is against the identifiable truth: a proposal cannot hold
            # two copies of one muscle set, so identical joint groups appear merged ("a+b")
            table = group_table(ident, groups, names, proposed_names=list(est.groups_))
            trial["group_table"] = table
            trial["merged_groups"] = merged_groups(ident, table, trial_data.lengths, trial_data.muscle_names)
            if merged_truth:
                trial["identifiable_metrics"] = all_rates(ident, groups, names)
            criterion = ("auto" if est.n_groups_criterion_.get("criterion") != "given"
                         else "--groups" if params["n_groups"] is not None else "the default N")
            trial["n_groups_note"] = n_groups_note(int(est.n_groups_), len(ident), len(truth), criterion)
        if est.affinity_ is not None and len(est.affinity_) <= AFFINITY_MAX:  # for the result PNG
            trial["affinity"] = np.round(est.affinity_, 3).tolist()
        if est.connection_ is not None:
            trial["autoencoder"] = {"best_epoch": est.connection_.best_epoch_,
                                    "best_test_loss": est.connection_.best_test_loss_,
                                    "epochs_run": len(est.connection_.test_loss_)}
        trials.append(trial)
    config = {k: v for k, v in asdict(cfg).items() if k not in ("progress", "grouper")}
    if mode != "dynamic" or data is not None:
        del config["dynamic"]  # not used (recorded data carries its own settings): say nothing about it
    config.update(params)
    config.update(n_groups=n_groups, n_latent=est.n_latent_, epochs=estimator.epochs if estimator.epochs is not None else "auto", samples=None if data is not None else n_samples,
        truth_source=truth_source, estimator=repr(clone(estimator).set_params(muscle_names=None)))
    truth_block = {"groups": truth, "n_groups": len(truth), "identifiable_n_groups": len(ident),
                   "identifiable_groups": ident, "identifiable_merges": merged_truth}
    return {"body": body, "muscles": names, "truth": truth_block, "trials": trials, "config": config}


def write_result(result: dict[str, Any], out: str | os.PathLike, model=None, plot: bool = True) -> tuple[Path, Path | None]:
    """Write the result JSON (atomically) and, beside it, ``<stem>.png``."""
    from musclegym.io import atomic_write_json

    out = Path(out)
    path = atomic_write_json(out, result)
    png = None
    if plot:
        from grouping.discovery.plotting import plot_result

        png = plot_result(result, out.with_suffix(".png"), model=model)
    return path, png

