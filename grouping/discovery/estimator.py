"""``MuscleGrouper``: babbling data (+ muscle distances) → muscle groups, a scikit-learn estimator.

Like :class:`sklearn.cluster.FeatureAgglomeration` it groups the *columns* of the data: one
label per muscle. The model-derived distance matrix is passed to :meth:`MuscleGrouper.fit` as
data (see :func:`grouping.discovery.spatial.muscle_distances`), never a model to ``__init__``.

The constructor's parameters are the one definition of the grouping hyperparameters:
:class:`grouping.discovery.pipeline.GrouperParams` (and through it ``musclegym group``'s
flags) is generated from this signature and docstring.
"""
from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from numbers import Integral, Real
from typing import Literal

import numpy as np
from sklearn.base import BaseEstimator, ClusterMixin
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted, validate_data

from grouping.discovery.schemas import GROUPS_FORMAT
from grouping.discovery.validate import split_unmoved
from grouping.discovery.overlap import (
    ICA_SOLVER,
    ICA_SOLVERS,
    OVERLAP_DISTANCE,
    OVERLAP_MIN_R2,
    OVERLAP_R2_JOIN,
    OVERLAP_THRESHOLD,
    REASSIGN_MARGIN,
    SOURCE_PURITY,
    choose_n_groups,
    overlap_memberships,
    overlapping_groups,
    reassign_primary,
    source_shares,
)
from grouping.discovery.functional import PAPER_SCHEDULE
from grouping.discovery.affinity import (
    COMBINES,
    SOURCE_FLOOR,
    SOURCE_WEIGHT,
    SPATIAL_FLOOR,
    SPATIAL_SCALE,
    add_source_affinity,
    muscle_affinity,
    source_factors,
)
from grouping.discovery.partition import (
    BASELINES,
    RANDOMIZED_BASELINES,
    CONNECTIONS,
    PartitionError,
    baseline_partition,
    build_graph,
    check_feasible,
    evaluate_objective,
    labels_to_groups,
    normalized_cut,
    paper_partition,
    refine_normalized_cut,
    spectral_labels,
)

logger = logging.getLogger(__name__)

__all__ = ["MuscleGrouper", "FUNCTIONALS", "METHODS", "DEFAULT_LATENT", "GROUPS_FORMAT", "PRESETS"]

FUNCTIONALS = ("autoencoder", "correlation", "mutual_info")
METHODS = ("paper",) + tuple(BASELINES)
#: Overlapping groups need at least this many babbling samples per muscle (ICA of fewer is noise).
MIN_SAMPLES_PER_MUSCLE = 10
#: ``fit`` runs on one BLAS thread up to this many muscles (small products; see ``fit``).
SINGLE_BLAS_THREAD_MUSCLES = 2000
#: Above this many muscles spectral clustering factorises the affinity in place and the
#: affinity is then built again (10,000 muscles: 800 MB less at the peak for a few seconds);
#: the labels and ``affinity_`` are the same either way (tested).
INPLACE_SPECTRAL_MIN_MUSCLES = 2000
#: ``n_latent=None``: this many latent units, fewer for bodies with < 30 + N_g muscles.
DEFAULT_LATENT = 30

_PAPER_METHOD = dict(functional="autoencoder", method="paper", overlap="none")
#: The paper's method by name: :class:`MuscleGrouper` parameters, the one table the CLI
#: (``--paper``) and the scripts (``reproduce_paper.py``, ``bench/bench_synthetic.py``) read.
#: Each says which AutoEncoder schedule it trains with:
#:
#: * ``paper`` — literal: AutoEncoder + Algorithm 1, β as published, one run, the paper's
#:   schedule (300 epochs, lr 1e-3, no early stopping: hours at 100,000 samples on 2 cores);
#: * ``paper-fast`` — the same method on the default fast schedule
#:   (:data:`grouping.discovery.functional.FAST_SCHEDULE`: ~16,000 updates, early stopping);
#:   what the scripts run, for time;
#: * ``paper+`` — ``paper-fast`` with β × 0.3 and 10 restarts (Algorithm 1 keeps the best).
PRESETS: dict[str, dict] = {
    "paper": {**_PAPER_METHOD, "beta_scale": 1.0, "n_restarts": 1, **PAPER_SCHEDULE},
    "paper-fast": {**_PAPER_METHOD, "beta_scale": 1.0, "n_restarts": 1},
    "paper+": {**_PAPER_METHOD, "beta_scale": 0.3, "n_restarts": 10},
}


class MuscleGrouper(ClusterMixin, BaseEstimator):
    """Group muscles from babbling data with functional and spatial connections.

    Args:
        n_groups: number of groups N_g; ``None`` (the default) or ``"auto"`` chooses it from
            the data: the largest drop in the dendrogram of the independent sources of the
            lengths (:func:`grouping.discovery.overlap.choose_n_groups`), at most M/min_x.
            ``musclegym group`` gives None another meaning: the number of ground-truth groups.
        muscle_names: the muscle (column) names, when ``X`` is not a DataFrame; they become
            ``feature_names_in_`` and the members of ``groups_``.
        connections: ``both`` (the paper's Both), ``func`` or ``spac``; ``both`` and ``spac``
            need the muscle distances (``fit(X, distances=...)``; ``musclegym group`` passes
            the model's, or ``--distances``).
        functional: ``correlation`` (|corr(l_i, l_j)|), ``mutual_info`` (muscle–muscle
            affinities, no latent vertices) or ``autoencoder`` (the paper's decoder weights,
            a bipartite x–z graph).
        n_latent: AutoEncoder bottleneck N_z; None = 30, or M - N_g for bodies with fewer than
            30 + N_g muscles (Algorithm 1 needs N_g ≤ N_z ≤ M - N_g).
        method: partitioner: ``spectral`` (scikit-learn spectral clustering of the muscle
            affinity), ``paper`` (Algorithm 1) or another library baseline (``stoer_wagner``,
            ``kruskal``, ``agglomerative``, ``kmedoids``).
        combine: how the partitioners other than ``paper`` join the two connections
            (:func:`grouping.discovery.affinity.muscle_affinity`): ``additive``,
            A = F + spatial_floor·exp(-(d/σ)²); ``gated``, A = (F + spatial_floor)·exp(-(d/σ)²),
            which also damps functional links between far-apart muscles (dynamic couplings);
            ``mean`` (their average); ``auto`` (default): ``additive`` here, and in
            ``musclegym group`` ``additive`` for posture and ``gated`` for dynamic babbling.
        spatial_floor: additive/gated: the weight of space alone.
        spatial_scale: additive/gated: σ in units of the median muscle distance.
        source_weight: weight of the between-source affinity added to the library
            partitioners' affinity: muscles driven by different ICA sources of the lengths
            are linked as much as their sources are, by shared muscles and by place
            (:func:`grouping.discovery.affinity.add_source_affinity`; it joins the axes of one
            multi-DOF joint, whose muscles' lengths are uncorrelated); 0 turns it off;
            ``auto`` (default): 1 (``musclegym group``: in both babbling modes). Needs ≥ 10
            samples per muscle, as the overlap does.
        source_floor: the weight of place (the spatial kernel averaged over two sources'
            muscles) in the between-source affinity.
        source_floor_rule: which source pairs get that floor: ``all``, or ``isolated``
            (scaled by how little the more isolated of the two shares muscles with any other
            source: place links what nothing functional links).
        n_iter: Algorithm 1's N_iter.
        alpha: Algorithm 1's α (weight of the spatial term).
        min_x: N_x^min, the fewest muscles per group (every partitioner).
        min_z: N_z^min, the fewest latent units per group (Algorithm 1 with an AutoEncoder).
        use_abs: functional weights |W| (True) or the signed W.
        distance_noise_std: Gaussian noise std (model units; the paper: 100 mm) added to the
            distances in fit; 0 uses them as given.
        beta_scale: multiplies β = mean|W| / mean d; with the literal β (1) the spatial term
            outweighs the functional one ~50:1 at α = 10; 0.3 measured best on musashi.
        n_restarts: runs with different seeds (the paper: 1). Algorithm 1 keeps the highest
            objective (or see restart_select); kmedoids the lowest normalized cut (spectral
            clustering runs once: its restarts differed only in ARPACK's start vector).
        restart_select: Algorithm 1's restarts: ``objective`` keeps the best run,
            ``consensus`` cuts the muscles by how often two share a group over the runs.
        refine: the partitioners other than ``paper``: then move one muscle at a time to
            another group while that lowers the normalized cut of the affinity, keeping every
            group at ≥ min_x muscles (:func:`grouping.discovery.partition.refine_normalized_cut`;
            spectral clustering rounds a relaxation of that cut, and can leave a muscle on the
            wrong side of a boundary).
        epochs: AutoEncoder epochs; None = enough for ~16,000 updates (20 at 100,000 samples,
            ~670 at 3000), between 20 and 3000; early-stopping patience then grows to epochs/20.
        patience: AutoEncoder early-stopping patience in epochs; None disables it (the paper).
        max_samples: AutoEncoder training subset size; None = all samples (the paper).
        lr: AutoEncoder Adam learning rate (the paper: 1e-3).
        batch_size: AutoEncoder minibatch size.
        hidden: AutoEncoder hidden layer width.
        overlap: ``ica``: besides its primary group a muscle joins every group from whose
            independent sources (ICA of the lengths) ≥ overlap_threshold of its variance
            comes (:mod:`grouping.discovery.overlap`; it assumes joints that move
            independently, as in posture babbling); ``none``: groups = the partition;
            ``auto`` (default): ``ica`` here, and in ``musclegym group`` ``ica`` for posture and
            ``none`` for dynamic babbling (whose joints move together through the dynamics).
        overlap_threshold: the part of a muscle's variance that makes it a member of a group.
        overlap_distance: an extra membership also needs (with distances) the muscle's path
            centre within this many typical within-group spacings of the group's nearest primary
            member
            (:func:`grouping.discovery.overlap.near_groups`); ``inf`` turns the test off.
        overlap_min_r2: ... and the lengths of the group's members that do not span the
            muscle's primary group to explain at least this part of its variance beyond chance
            (:func:`grouping.discovery.overlap.dependence_r2`); 0 turns the test off.
        overlap_r2_join: a muscle near a group whose length the group's members explain this
            well (the dependence test's R²) is listed there whatever its share: ICA can give the
            group's sources to another group or to none. ``inf`` (default): the share decides.
        source_purity: an independent source counts for a group only when ≥ this part of its
            loading mass lies in the group's primary members.
        reassign_margin: before the overlap, a muscle whose membership in another group
            exceeds its membership in its primary group by at least this much moves there
            (repeated while muscles move, at most 5 passes; no group drops below min_x
            members; :func:`grouping.discovery.overlap.reassign_primary`): the sources say the
            partition put it with joints it does not cross. A move passes the distance and
            dependence tests of an extra membership (overlap_distance, overlap_min_r2).
            ``inf`` turns it off; no effect without the ICA overlap.
        ica_solver: the ICA of the overlap and of the automatic N: ``picard`` (default:
            python-picard's Picard-O with the extended density, run to convergence) or
            ``fastica`` (scikit-learn's FastICA, 200 iterations, the default before issue 16;
            :func:`grouping.discovery.overlap.source_shares`).
        progress: tqdm bars while training.
        random_state: seed (int, Generator or None), resolved in fit.

    Attributes:
        labels_: primary group label per muscle (``M``), 0.. in order of first appearance;
            -1 for an unmoved muscle.
        primary_: ``{"group0": [muscles], ...}`` — the partition (each moved muscle in its main
            group): muscle names (column indices when no names are known), the mapping the
            grouped wrappers (:mod:`grouping.learn.wrappers`) take.
        groups_: the same groups, overlapping: a polyarticular muscle is listed in every group
            it moves with (equal to ``primary_`` with ``overlap="none"``).
        memberships_: ``M × N_g`` membership strengths (rows sum to 1; 0 for unmoved muscles).
        unmoved_: ``{muscle: reason}`` for the muscles whose length never changed; they are in
            no group (:func:`grouping.discovery.validate.split_unmoved`).
        n_groups_: the number of groups used; n_groups_criterion_: how it was chosen
            (``{"criterion": "given"}`` or the automatic choice's criterion and gap).
        source_shares_: ``moved muscles × sources`` ICA variance shares (None if not needed).
        feature_names_in_: the muscle names (from a DataFrame or ``muscle_names``), when known.
        n_features_in_: M.
        n_latent_: the latent size used (None without an AutoEncoder).
        latent_labels_: group of each latent unit (paper method with an AutoEncoder), else None.
        functional_weights_: W (Nz × M) or the M × M affinity; None for Spac.
        spatial_weights_: -β d (M × M) with the noisy distances; None for Func.
        distances_: the (noisy) distances used; beta_: β. None for Func. ``distances_`` and
            ``spatial_weights_`` are recomputed from the given distances (kept, not copied) when
            first read: the fit holds neither beyond the affinity (800 MB each at 10,000 muscles).
        affinity_: the M × M muscle affinity of the non-paper partitioners; None for paper.
        score_: Algorithm 1's objective for the paper method; the mean within-group affinity
            for the others. restart_scores_: one score per restart.
        refine_moves_: muscles moved by ``refine`` (0 without it; None for ``paper``).
        reassign_moves_: moves made by ``reassign_margin`` (0 when off or without the overlap).
        connection_: the fitted AutoEncoder (or None).

    Every fit resets all of them.

    scikit-learn: ``clone``, ``get_params``/``set_params``, ``check_is_fitted`` and
    ``sklearn.utils.estimator_checks.check_estimator`` work. ``check_estimator`` passes (in
    ``tests/test_estimator.py``) on ``MuscleGrouper(connections="func")``, every other
    parameter at its default: its random ``X`` carries no muscle distances, so the default
    ``connections="both"`` (and ``"spac"``) raise the ``ValueError`` that asks for them, on
    purpose — grouping by function alone when the distances are missing would silently run
    another method than the one asked for. Every check passes except those in
    :data:`EXPECTED_FAILED_CHECKS`: ``check_clustering`` expects one label per *sample*,
    while this estimator labels the features (muscles), like ``FeatureAgglomeration``,
    which scikit-learn exempts from that check.
    """

    _parameter_constraints: dict = {
        "n_groups": [Interval(Integral, 1, None, closed="left"), StrOptions({"auto"}), None],
        "muscle_names": ["array-like", None],
        "connections": [StrOptions(set(CONNECTIONS))],
        "functional": [StrOptions(set(FUNCTIONALS))],
        "n_latent": [Interval(Integral, 1, None, closed="left"), None],
        "method": [StrOptions(set(METHODS))],
        "combine": [StrOptions(set(COMBINES) | {"auto"})],
        "spatial_floor": [Interval(Real, 0, None, closed="left")],
        "spatial_scale": [Interval(Real, 0, None, closed="neither")],
        "source_weight": [Interval(Real, 0, None, closed="left"), StrOptions({"auto"})],
        "source_floor": [Interval(Real, 0, None, closed="left")],
        "source_floor_rule": [StrOptions({"all", "isolated"})],
        "n_iter": [Interval(Integral, 1, None, closed="left")],
        "alpha": [Interval(Real, 0, None, closed="left")],
        "min_x": [Interval(Integral, 1, None, closed="left")],
        "min_z": [Interval(Integral, 1, None, closed="left")],
        "use_abs": ["boolean"],
        "distance_noise_std": [Interval(Real, 0, None, closed="left")],
        "beta_scale": [Interval(Real, 0, None, closed="left")],
        "n_restarts": [Interval(Integral, 1, None, closed="left")],
        "restart_select": [StrOptions({"objective", "consensus"})],
        "refine": ["boolean"],
        "epochs": [Interval(Integral, 1, None, closed="left"), None],
        "patience": [Interval(Integral, 1, None, closed="left"), None],
        "max_samples": [Interval(Integral, 2, None, closed="left"), None],
        "lr": [Interval(Real, 0, None, closed="neither")],
        "batch_size": [Interval(Integral, 1, None, closed="left")],
        "hidden": [Interval(Integral, 1, None, closed="left")],
        "overlap": [StrOptions({"auto", "ica", "none"})],
        "overlap_threshold": [Interval(Real, 0, 1, closed="right")],
        "overlap_distance": [Interval(Real, 0, None, closed="right")],  # inf turns the test off
        "overlap_min_r2": [Interval(Real, 0, 1, closed="both")],
        "overlap_r2_join": [Interval(Real, 0, None, closed="right")],  # inf: off
        "source_purity": [Interval(Real, 0, 1, closed="both")],
        "reassign_margin": [Interval(Real, 0, None, closed="both")],  # inf turns it off
        "ica_solver": [StrOptions(set(ICA_SOLVERS))],
        "progress": ["boolean"],
        "random_state": ["random_state", np.random.Generator],
    }

    def __init__(self, n_groups: int | Literal["auto"] | None = None, *, muscle_names: Sequence[str] | None = None,
                 connections: str = "both", functional: str = "correlation",
                 n_latent: int | None = None, method: str = "spectral", combine: str = "auto",
                 spatial_floor: float = SPATIAL_FLOOR, spatial_scale: float = SPATIAL_SCALE,
                 source_weight: float | Literal["auto"] = "auto", source_floor: float = SOURCE_FLOOR,
                 source_floor_rule: str = "all",
                 n_iter: int = 30000, alpha: float = 10.0, min_x: int = 2, min_z: int = 1,
                 use_abs: bool = True, distance_noise_std: float = 0.1, beta_scale: float = 0.3,
                 n_restarts: int = 10, restart_select: str = "objective", refine: bool = False,
                 epochs: int | None = None,
                 patience: int | None = 5, max_samples: int | None = None, lr: float = 2e-3,
                 batch_size: int = 100, hidden: int = 300, overlap: str = "auto",
                 overlap_threshold: float = OVERLAP_THRESHOLD, overlap_distance: float = OVERLAP_DISTANCE,
                 overlap_min_r2: float = OVERLAP_MIN_R2, overlap_r2_join: float = OVERLAP_R2_JOIN,
                 source_purity: float = SOURCE_PURITY,
                 reassign_margin: float = REASSIGN_MARGIN, ica_solver: str = ICA_SOLVER, progress: bool = False,
                 random_state: int | None = None):
        self.n_groups = n_groups
        self.muscle_names = muscle_names
        self.connections = connections
        self.functional = functional
        self.n_latent = n_latent
        self.method = method
        self.combine = combine
        self.spatial_floor = spatial_floor
        self.spatial_scale = spatial_scale
        self.source_weight = source_weight
        self.source_floor = source_floor
        self.source_floor_rule = source_floor_rule
        self.n_iter = n_iter
        self.alpha = alpha
        self.min_x = min_x
        self.min_z = min_z
        self.use_abs = use_abs
        self.distance_noise_std = distance_noise_std
        self.beta_scale = beta_scale
        self.n_restarts = n_restarts
        self.restart_select = restart_select
        self.refine = refine
        self.epochs = epochs
        self.patience = patience
        self.max_samples = max_samples
        self.lr = lr
        self.batch_size = batch_size
        self.hidden = hidden
        self.overlap = overlap
        self.overlap_threshold = overlap_threshold
        self.overlap_distance = overlap_distance
        self.overlap_min_r2 = overlap_min_r2
        self.overlap_r2_join = overlap_r2_join
        self.source_purity = source_purity
        self.reassign_margin = reassign_margin
        self.ica_solver = ica_solver
        self.progress = progress
        self.random_state = random_state

    # -- parameter checks --------------------------------------------------------------
    def _uses_latents(self) -> bool:
        return self.connections in ("func", "both") and self.functional == "autoencoder"

    def _source_weight(self) -> float:
        """The between-source affinity's weight, 0 where it does not apply (Algorithm 1 reads no
        affinity; space alone has no sources)."""
        if self.method == "paper" or self.connections == "spac":
            return 0.0
        return SOURCE_WEIGHT if self.source_weight == "auto" else float(self.source_weight)

    def _auto_groups(self) -> bool:
        return self.n_groups is None or self.n_groups == "auto"

    def _resolved_groups(self) -> int:
        if self._auto_groups():
            chosen = getattr(self, "n_groups_", None)
            if chosen is None:
                raise ValueError("the number of groups is chosen from the data in fit (n_groups=None/'auto')")
            return int(chosen)
        return int(self.n_groups)

    def _resolved_latent(self, n_muscles: int) -> int | None:
        if not self._uses_latents():
            return None
        if self.n_latent is not None:
            return int(self.n_latent)
        n_groups = self._resolved_groups()
        if n_muscles < DEFAULT_LATENT + n_groups:
            n_latent = max(n_groups, n_muscles - n_groups)
            logger.info("latent size N_z=%d (%d needs ≥ %d muscles)", n_latent, DEFAULT_LATENT,
                        DEFAULT_LATENT + n_groups)
            return n_latent
        return DEFAULT_LATENT

    def check_feasible(self, n_muscles: int) -> None:
        """Raise (before any work) if these parameters cannot group ``n_muscles`` muscles."""
        self._validate_params()
        if self._auto_groups() and getattr(self, "n_groups_", None) is None:
            check_feasible(n_muscles, 0, 1, self.min_x, self.min_z)  # N is chosen in fit
            return
        n_groups = self._resolved_groups()
        n_z = self._resolved_latent(n_muscles) if self.method == "paper" else None
        # the paper's N_x^min holds for every partitioner: a group is an antagonist set
        check_feasible(n_muscles, n_z or 0, n_groups, self.min_x, self.min_z)

    # -- fit -------------------------------------------------------------------------
    def fit(self, X, y=None, *, distances: np.ndarray | None = None,
            functional_weights: np.ndarray | None = None) -> "MuscleGrouper":
        """Group the columns (muscles) of ``X`` (samples × muscles babbling lengths).

        Args:
            X: babbling lengths, an array or a DataFrame whose columns are the muscle names.
            y: ignored (scikit-learn's signature).
            distances: M × M muscle path centre distances (needed for Spac/Both).
            functional_weights: precomputed functional connection (Nz × M AutoEncoder W or
                M × M affinity, as ``functional_weights_`` of an earlier fit); skips computing
                it, e.g. to compare Func and Both on one trained AutoEncoder.
        """
        import contextlib

        from threadpoolctl import threadpool_limits

        # one BLAS thread up to SINGLE_BLAS_THREAD_MUSCLES muscles: the products are small and on
        # shared, busy cores OpenBLAS threads spin against each other (musashi, 100,000 × 74
        # lengths: |corr| 3.0 s with 2 threads, 0.3 s with 1)
        small = np.ndim(X) == 2 and np.shape(X)[1] <= SINGLE_BLAS_THREAD_MUSCLES
        with threadpool_limits(1, user_api="blas") if small else contextlib.nullcontext():
            return self._fit(X, distances=distances, functional_weights=functional_weights)

    def _fit(self, X, *, distances, functional_weights) -> "MuscleGrouper":
        """One step per stage of the data flow (docs/architecture.md), each in its own method."""
        self._reset()
        self._validate_params()
        # NaN/inf are checked by split_unmoved, which names the muscle
        # float32 stays float32 (babbling of large bodies: half the memory); else float64
        X = validate_data(self, X, dtype=[np.float64, np.float32], ensure_min_samples=2, ensure_all_finite=False)
        names = self._muscle_names(X.shape[1])
        seeds = np.random.default_rng(self.random_state).integers(0, 2**31 - 1, size=4 + int(self.n_restarts)).tolist()
        X, moved = self._fit_validate(X, names)                                   # validate
        n_groups = self._fit_n_groups(X, seeds[-1])                               # overlap: N (ICA shares)
        W = self._fit_functional(X, names, moved, functional_weights, seeds[0])   # functional
        plain_d = self._fit_spatial(distances, W, moved, seeds[1])                # spatial
        self.affinity_ = self._fit_affinity(W)                                    # affinity
        labels = self._fit_partition(W, n_groups, seeds)                          # partition
        self._fit_groups(X, labels, names, moved, plain_d, seeds[-1])             # overlap: groups
        return self

    def _infeasible(self, m: int) -> None:
        try:
            self.check_feasible(m)
        except PartitionError as err:
            raise PartitionError(f"X has {m} feature(s) (muscles) that move: {err}") from None

    def _fit_validate(self, X: np.ndarray, names) -> tuple[np.ndarray, np.ndarray]:
        """Validation: the unmoved muscles set aside (``unmoved_``); the moved columns and their indices."""
        moved, self.unmoved_ = split_unmoved(X, names)
        moved = np.asarray(moved, dtype=np.int64)
        if self.unmoved_:
            X = X[:, moved]
        self._infeasible(X.shape[1])
        return X, moved

    def _fit_n_groups(self, X: np.ndarray, seed: int) -> int:
        """The number of groups: given, or chosen from the ICA source shares (computed here when
        the overlap stage will need them, :mod:`grouping.discovery.overlap`)."""
        m = X.shape[1]
        self.source_shares_ = None
        wants_sources = self.overlap in ("ica", "auto") or self._source_weight() > 0
        self._enough_for_sources_ = not self._too_few(X)
        if (wants_sources and self._enough_for_sources_) or self._auto_groups():
            self.source_shares_ = source_shares(X, solver=self.ica_solver, random_state=seed)
        if self._auto_groups():
            n_auto, crit = choose_n_groups(self.source_shares_, max_groups=max(1, m // int(self.min_x)))
            self.n_groups_, self.n_groups_criterion_ = n_auto, crit
            logger.info("chose %d groups (%s, gap %.3f)", n_auto, crit["criterion"], crit["gap"])
        else:
            self.n_groups_, self.n_groups_criterion_ = int(self.n_groups), {"criterion": "given"}
        self._infeasible(m)
        self.n_latent_ = self._resolved_latent(m)
        return self._resolved_groups()

    def _too_few(self, X: np.ndarray) -> bool:
        """Overlapping groups from too few samples are discarded: they are then not computed."""
        return len(X) < MIN_SAMPLES_PER_MUSCLE * X.shape[1]

    def _fit_functional(self, X: np.ndarray, names, moved: np.ndarray, functional_weights, seed: int):
        """Functional connections (``functional_weights_``): given, or computed from the lengths."""
        self.connection_ = None
        W = None
        full_m = self.n_features_in_
        if self.connections not in ("func", "both"):
            pass
        elif functional_weights is not None:
            W = np.asarray(functional_weights, dtype=float)
            if W.ndim != 2 or W.shape[1] != full_m or not np.all(np.isfinite(W)):
                raise ValueError(f"functional_weights must be a finite (Nz or M) × {full_m} matrix, got shape {W.shape}")
            if self._uses_latents() and W.shape[0] != self.n_latent_:
                raise ValueError(f"functional_weights has {W.shape[0]} latent rows, n_latent is {self.n_latent_}")
            if self.unmoved_:
                W = W[np.ix_(moved, moved)] if W.shape[0] == full_m and not self._uses_latents() else W[:, moved]
        else:
            W = self._functional(X, None if names is None else [names[i] for i in moved], seed)
        self.functional_weights_ = W
        return W

    def _fit_spatial(self, distances, W, moved: np.ndarray, seed: int) -> np.ndarray | None:
        """Spatial connections (``distances_``, ``spatial_weights_``, ``beta_``); returns the
        distances without the added noise (the overlap stage's spatial test uses them).

        The noisy distances are held only while the affinity is built (the ``paper`` method also
        builds ``-β d`` then); afterwards ``distances_`` and ``spatial_weights_`` are recomputed
        from the given distances and the noise's seed when first read. At 10,000 muscles each is
        800 MB, and the partition needs neither."""
        from grouping.discovery.spatial import spatial_beta, validate_distances

        self.beta_ = self._plain_distances_ = self._distance_noise_seed_ = None
        self._distances_ = self._spatial_weights_ = None
        if self.connections not in ("spac", "both"):
            return None
        if distances is None:
            raise ValueError(f"connections={self.connections!r} needs the muscle distance matrix (fit(X, distances=...))")
        d = validate_distances(distances, self.n_features_in_)  # not a copy when it is valid as given
        if self.unmoved_:
            d = d[np.ix_(moved, moved)]
        self._plain_distances_, self._distance_noise_seed_ = d, seed
        noisy = self._noisy_distances()
        self.beta_ = spatial_beta(W, noisy) * float(self.beta_scale)
        self._distances_ = noisy  # until the affinity is built
        return d

    def _noisy_distances(self) -> np.ndarray:
        from grouping.discovery.spatial import add_distance_noise

        d = self._plain_distances_
        if self.distance_noise_std and self.distance_noise_std > 0:
            return add_distance_noise(d, float(self.distance_noise_std), self._distance_noise_seed_)
        return d

    def _check_spatial_fitted(self, name: str) -> None:
        if "_plain_distances_" not in vars(self):  # as an unset fitted attribute would
            raise AttributeError(f"{type(self).__name__} has no attribute {name!r} before fit")

    @property
    def distances_(self) -> np.ndarray | None:
        """The (noisy) distances used; None for Func (see :meth:`_fit_spatial`)."""
        self._check_spatial_fitted("distances_")
        if self._distances_ is None and self._plain_distances_ is not None:
            self._distances_ = self._noisy_distances()
        return self._distances_

    @property
    def spatial_weights_(self) -> np.ndarray | None:
        """``-β d`` (zero diagonal) on the noisy distances, times ``beta_scale``; None for Func."""
        self._check_spatial_fitted("spatial_weights_")
        if self._spatial_weights_ is None and self._plain_distances_ is not None:
            from grouping.discovery.spatial import spatial_weights

            S, _ = spatial_weights(self.distances_, self.functional_weights_)
            S *= float(self.beta_scale)
            self._spatial_weights_ = S
        return self._spatial_weights_

    def _fit_affinity(self, W) -> np.ndarray | None:
        """The affinity stage (:func:`grouping.discovery.affinity.muscle_affinity`) for the library
        partitioners; None for Algorithm 1, which reads the relational graph of W and S instead."""
        if self.method == "paper":
            return None
        A = self._build_affinity(W, self._distances_)
        self._distances_ = None  # recomputed when read (the affinity may now hold its memory)
        return A

    def _build_affinity(self, W, noisy: np.ndarray | None = None) -> np.ndarray:
        """The affinity from W and the noisy distances (drawn again when not given); built in
        the noisy distances' memory when they are a private copy."""
        if noisy is None and self._plain_distances_ is not None:
            noisy = self._noisy_distances()
        factors = self._source_factors(noisy)  # before the affinity may overwrite the distances
        combine = "additive" if self.combine == "auto" else self.combine
        A = muscle_affinity(W, noisy, self.connections, combine=combine,
                            spatial_floor=float(self.spatial_floor), spatial_scale=float(self.spatial_scale),
                            overwrite_distances=noisy is not None and noisy is not self._plain_distances_)
        if factors is not None:
            add_source_affinity(A, *factors, weight=self._source_weight())
        return A

    def _source_factors(self, noisy: np.ndarray | None):
        """The between-source affinity's factors (computed once a fit), or None when it is off
        or there are no usable ICA shares (too few samples)."""
        if (self._source_weight() <= 0 or self.source_shares_ is None or not self._enough_for_sources_
                or len(self.source_shares_) < 2):
            return None
        if getattr(self, "_source_factors_", None) is None:
            self._source_factors_ = source_factors(self.source_shares_, noisy, float(self.source_floor),
                                                   float(self.spatial_scale), floor_rule=self.source_floor_rule)
        return self._source_factors_

    def _fit_partition(self, W, n_groups: int, seeds: list[int]) -> np.ndarray:
        """Partition: primary labels of the moved muscles, 0.. in order of first appearance."""
        self.latent_labels_ = self.refine_moves_ = None
        if self.method == "paper":
            labels = self._fit_paper(W, n_groups, seeds[3:-1])
        else:
            labels = self._fit_baseline(self.affinity_, W, n_groups, seeds[2:-1])
        return _relabel(labels)

    def _fit_groups(self, X: np.ndarray, labels: np.ndarray, names, moved: np.ndarray, plain_d, seed: int) -> None:
        """Overlap and naming: memberships, ``labels_`` over all muscles, ``primary_`` and ``groups_``."""
        G = int(labels.max()) + 1
        m = X.shape[1]
        overlap = self.overlap in ("ica", "auto")
        if overlap and self._too_few(X):
            logger.warning("%d samples are too few for overlapping groups of %d muscles (need %d × muscles); "
                           "groups = the primary partition", len(X), m, MIN_SAMPLES_PER_MUSCLE)
            overlap = False
        self.reassign_moves_ = 0
        if overlap:
            labels, self.reassign_moves_ = reassign_primary(
                self.source_shares_, labels, float(self.reassign_margin), float(self.source_purity),
                min_size=int(self.min_x), distances=plain_d, max_distance=float(self.overlap_distance), lengths=X,
                min_r2=float(self.overlap_min_r2), random_state=seed)
            labels = _relabel(labels)
            memb = overlap_memberships(self.source_shares_, labels, float(self.source_purity))
            over = overlapping_groups(memb, labels, float(self.overlap_threshold), distances=plain_d,
                                      max_distance=float(self.overlap_distance), lengths=X,
                                      min_r2=float(self.overlap_min_r2), random_state=seed,
                                      r2_join=float(self.overlap_r2_join))
        else:
            memb = np.eye(G)[labels]
            over = labels_to_groups(labels)
        full_m = self.n_features_in_
        full = np.full(full_m, -1, dtype=np.int64)
        full[moved] = labels
        self.labels_ = full
        self.memberships_ = np.zeros((full_m, G))
        self.memberships_[moved] = memb
        members = names if names is not None else list(range(full_m))
        self.primary_ = {f"group{g}": [members[moved[i]] for i in idx]
                         for g, idx in enumerate(labels_to_groups(labels))}
        self.groups_ = {f"group{g}": [members[moved[i]] for i in idx] for g, idx in enumerate(over)}

    def _reset(self) -> None:
        """Forget every fitted attribute (``name_``) of an earlier fit."""
        params = set(self.get_params(deep=False))
        for key in list(vars(self)):
            if key.endswith("_") and not key.startswith("__") and key not in params:
                delattr(self, key)

    def _muscle_names(self, m: int) -> list[str] | None:
        given = None if self.muscle_names is None else [str(n) for n in self.muscle_names]
        if given is not None and len(given) != m:
            raise ValueError(f"muscle_names has {len(given)} names but X has {m} columns (muscles)")
        if given is not None and len(set(given)) != m:
            dup = sorted({n for n in given if given.count(n) > 1})
            raise ValueError(f"muscle_names lists {', '.join(dup)} more than once")
        frame = getattr(self, "feature_names_in_", None)  # set by validate_data from a DataFrame
        if frame is not None:
            frame = [str(n) for n in frame]
            if given is not None and given != frame:
                raise ValueError("muscle_names differ from the DataFrame's columns; pass one of them")
            return frame
        if given is not None:
            self.feature_names_in_ = np.asarray(given, dtype=object)
        return given

    def _functional(self, X: np.ndarray, names, seed: int) -> np.ndarray:
        from grouping.discovery.functional import AutoEncoderConnection, correlation_affinity, mutual_info_affinity

        if self.functional == "autoencoder":
            epochs, patience = self.epochs, self.patience
            if epochs is None:
                n = len(X) if self.max_samples is None else min(len(X), int(self.max_samples))
                epochs = auto_epochs(n, int(self.batch_size))
                if patience is not None:
                    patience = max(int(patience), epochs // 20)
            ae = AutoEncoderConnection(
                n_latent=int(self.n_latent_), hidden=int(self.hidden), epochs=epochs,
                batch_size=int(self.batch_size), lr=float(self.lr), patience=patience,
                max_samples=self.max_samples, progress=self.progress, random_state=seed)
            ae.fit(X, muscle_names=names)
            self.connection_ = ae
            return ae.weights_
        if self.functional == "correlation":
            return correlation_affinity(X, names)
        return mutual_info_affinity(X, names, random_state=seed)

    def _fit_paper(self, W, n_groups: int, seeds: list[int]) -> np.ndarray:
        graph = build_graph(W, self.spatial_weights_, self.connections, use_abs=self.use_abs)
        runs = []
        for s in seeds:
            lab = paper_partition(graph, n_groups, int(self.n_iter), float(self.alpha),
                                  self.min_x, self.min_z, random_state=s)
            runs.append((evaluate_objective(graph, lab, float(self.alpha)), lab))
        self.restart_scores_ = [r[0] for r in runs]
        m = graph.n_x
        if self.restart_select == "consensus" and len(runs) > 1:
            self.score_ = float(np.mean(self.restart_scores_))
            return _consensus([lab[:m] for _, lab in runs], n_groups)
        best = int(np.argmax(self.restart_scores_))
        score, lab = runs[best]
        self.latent_labels_ = lab[m:] if graph.n_z else None
        self.score_ = float(score)
        return lab[:m]

    def _fit_baseline(self, A: np.ndarray, W, n_groups: int, seeds: list[int]) -> np.ndarray:
        # randomized partitioners restart; the lowest normalized cut wins
        runs = seeds[: int(self.n_restarts)] if self.method in RANDOMIZED_BASELINES else seeds[:1]
        results = []
        if self.method == "spectral" and len(A) > INPLACE_SPECTRAL_MIN_MUSCLES:
            labels = spectral_labels(A, n_groups, runs[0], overwrite_a=True)
            # the partition factorised the affinity in place: let it go before it is built again
            del A
            self.affinity_ = None
            A = self.affinity_ = self._build_affinity(W)
            runs = []
            results.append((normalized_cut(A, labels), labels))
        for s in runs:
            labels = baseline_partition(self.method, A, n_groups, s)
            results.append((normalized_cut(A, labels), labels))
        self.restart_scores_ = [-r[0] for r in results]
        best = int(np.argmin([r[0] for r in results]))
        labels = results[best][1]
        self.refine_moves_ = 0
        if self.refine:
            labels, self.refine_moves_ = refine_normalized_cut(A, labels, min_size=int(self.min_x))
        self.score_ = _within_affinity(A, labels)
        return labels

    def fit_predict(self, X, y=None, *, distances: np.ndarray | None = None,
                    functional_weights: np.ndarray | None = None) -> np.ndarray:
        """:meth:`fit`, then ``labels_`` (one group label per muscle)."""
        return self.fit(X, y, distances=distances, functional_weights=functional_weights).labels_

    # -- files -----------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> "os.PathLike":
        """Write the grouping (with the muscle names and parameters) as JSON, atomically.

        ``groups`` is ``primary_`` (a partition of the moved muscles); ``overlapping_groups``,
        ``memberships`` (rows in ``muscles`` order), ``unmoved`` and the chosen ``n_groups``
        sit beside it. Read it back with :func:`grouping.load_groups` (the partition, the
        unmoved muscles as the last group) or :func:`grouping.discovery.schemas.read_grouping`.
        """
        from musclegym.io import atomic_write_json

        check_is_fitted(self, "groups_")
        muscles = [str(n) for n in self.feature_names_in_] if hasattr(self, "feature_names_in_") else None
        if muscles is None:
            raise ValueError("save needs muscle names: fit on a DataFrame or pass muscle_names=")
        params = {k: v for k, v in self.get_params(deep=False).items()
                  if k != "muscle_names" and (v is None or isinstance(v, (bool, int, float, str)))}
        return atomic_write_json(path, {"format": GROUPS_FORMAT, "version": 1, "muscles": muscles,
                                        "groups": self.primary_, "overlapping_groups": self.groups_,
                                        "memberships": np.round(self.memberships_, 4).tolist(),
                                        "unmoved": list(self.unmoved_), "n_groups": self.n_groups_,
                                        "n_groups_criterion": self.n_groups_criterion_, "params": params})

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.allow_nan = False
        return tags


#: ``check_estimator`` checks that cannot apply to a grouper of *features* (muscles), with why.
EXPECTED_FAILED_CHECKS = {
    "check_clustering": "labels the features (muscles), not the samples, as "
                        "FeatureAgglomeration does, which scikit-learn exempts from this check",
}


def auto_epochs(n_samples: int, batch_size: int = 100, updates: int = 16000,
                test_fraction: float = 0.2) -> int:
    """Epochs giving about ``updates`` optimizer steps, clipped to [20, 3000]."""
    per_epoch = max(1, int(np.ceil((1 - test_fraction) * n_samples / batch_size)))
    return int(np.clip(int(np.ceil(updates / per_epoch)), 20, 3000))


def _relabel(labels: np.ndarray) -> np.ndarray:
    """Labels renumbered 0.. in order of first appearance (empty groups vanish)."""
    mapping: dict[int, int] = {}
    return np.array([mapping.setdefault(int(g), len(mapping)) for g in labels], dtype=np.int64)


def _within_affinity(A: np.ndarray, labels: np.ndarray) -> float:
    same = labels[:, None] == labels[None, :]
    np.fill_diagonal(same, False)
    return float(A[same].mean()) if same.any() else 0.0


def _consensus(label_runs: list[np.ndarray], n_groups: int) -> np.ndarray:
    from sklearn.cluster import AgglomerativeClustering

    runs = np.asarray(label_runs)
    co = (runs[:, :, None] == runs[:, None, :]).mean(axis=0)
    D = 1.0 - co
    np.fill_diagonal(D, 0.0)
    model = AgglomerativeClustering(n_clusters=n_groups, metric="precomputed", linkage="average")
    return model.fit_predict(D).astype(np.int64)
