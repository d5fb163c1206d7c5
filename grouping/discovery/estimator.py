"""``MuscleGrouper``: babbling data (+ muscle distances) → muscle groups, scikit-learn style.

Like :class:`sklearn.cluster.FeatureAgglomeration` it groups the *columns* of the data: one
label per muscle. The model-derived distance matrix is passed to :meth:`MuscleGrouper.fit` as
data (see :func:`grouping.discovery.spatial.muscle_distances`), never a model to ``__init__``.
"""
from __future__ import annotations

import logging

import numpy as np

from grouping.discovery.validate import check_lengths
from grouping.discovery.partition import (
    BASELINES,
    COMBINES,
    RANDOMIZED_BASELINES,
    CONNECTIONS,
    PartitionError,
    baseline_partition,
    build_graph,
    check_feasible,
    evaluate_objective,
    labels_to_groups,
    muscle_affinity,
    normalized_cut,
    paper_partition,
)

logger = logging.getLogger(__name__)

__all__ = ["MuscleGrouper", "FUNCTIONALS", "METHODS"]

FUNCTIONALS = ("autoencoder", "correlation", "mutual_info")
METHODS = ("paper",) + tuple(BASELINES)


class MuscleGrouper:
    """Group muscles from babbling data with functional and spatial connections.

    Args:
        n_groups: number of groups ``N_g``.
        connections: ``"both"`` (paper's Both), ``"func"`` or ``"spac"``.
        functional: ``"correlation"`` (default: ``|corr(l_i, l_j)|``), ``"mutual_info"``
            (muscle–muscle affinities; no latent vertices) or ``"autoencoder"`` (the paper's:
            decoder weights, a bipartite x–z graph).
        n_latent: AutoEncoder bottleneck ``N_z``.
        method: ``"spectral"`` (default; scikit-learn spectral clustering of the muscle
            affinity), ``"paper"`` (Algorithm 1) or another library baseline:
            ``"stoer_wagner"``, ``"kruskal"``, ``"agglomerative"``, ``"kmedoids"``.
        combine, spatial_floor, spatial_scale: how the partitioners other than ``"paper"``
            join the two connections (:func:`grouping.discovery.partition.muscle_affinity`): default
            ``"gated"``, ``A = (F + spatial_floor) · exp(-(d/σ)²)`` with σ = ``spatial_scale``
            × the median muscle distance; ``"mean"`` averages them.
        n_iter, alpha, min_x, min_z: Algorithm 1's ``N_iter``, ``α``, ``N_x^min``, ``N_z^min``.
        use_abs: functional weights ``|W|`` (True) or signed ``W``.
        distance_noise_std: Gaussian noise (model units; paper 100 mm) added to the distances
            in ``fit`` (0 to use them as given).
        beta_scale: multiplies β = mean|W| / mean d (see grouping.discovery.spatial). Default 0.3: with
            the literal β (``beta_scale=1``) the spatial term outweighs the functional one
            ~50:1 at α = 10 (the paper says the spatial term should be "near 0" and α > 1
            balances it); 0.3 measured best on musashi (see the report/README).
        n_restarts: Algorithm 1 runs with different seeds (default 10, ~0.07 s each; the paper
            runs once: ``n_restarts=1``); with ``restart_select="objective"``
            the run with the highest objective is kept, with ``"consensus"`` the muscles are
            cut by average linkage on how often two muscles share a group over the runs.
            Randomized baselines (spectral, kmedoids) restart too and keep the labels with
            the lowest normalized cut (:func:`grouping.discovery.partition.normalized_cut`).
        epochs: AutoEncoder epochs; None (default) = enough for ~16,000 updates, i.e. 20 at
            100,000 samples and ~670 at 3000 (the paper used 3000 epochs for its 3000 robot
            samples), between 20 and 3000; early-stopping patience then grows to epochs/20.
        patience, max_samples, lr, batch_size, hidden: AutoEncoder schedule (see
            :class:`grouping.discovery.functional.AutoEncoderConnection`; the defaults are its fast
            schedule, ``epochs=300, patience=None, max_samples=None, lr=1e-3`` is the paper's).
        progress: tqdm bars for training.
        random_state: seed (int, Generator or None), resolved in ``fit``.

    Attributes (after ``fit``):
        labels_: group label per muscle (``M``).
        groups_: muscle names (or indices without ``muscle_names``) per group.
        latent_labels_: group of each latent unit (paper method with an AutoEncoder), else None.
        functional_weights_: ``W`` (``Nz × M``) or the ``M × M`` affinity; None for Spac.
        spatial_weights_: ``-β d`` (``M × M``) with the noisy distances; None for Func.
        distances_: the (noisy) distances used; beta_: β.
        score_: Algorithm 1's objective (mean CalcEval of every vertex in its own group) for
            the paper method; the mean within-group affinity for baselines.
        connection_: the fitted AutoEncoder (or None).
    """

    def __init__(self, n_groups: int = 14, connections: str = "both", functional: str = "correlation",
                 n_latent: int = 30, method: str = "spectral", combine: str = "gated",
                 spatial_floor: float = 0.2, spatial_scale: float = 1.0,
                 n_iter: int = 30000, alpha: float = 10.0,
                 min_x: int = 2, min_z: int = 1, use_abs: bool = True, distance_noise_std: float = 0.1,
                 beta_scale: float = 0.3,
                 n_restarts: int = 10, restart_select: str = "objective", epochs: int | None = None,
                 patience: int | None = 5, max_samples: int | None = None, lr: float = 2e-3,
                 batch_size: int = 100, hidden: int = 300, progress: bool = False, random_state=None):
        self.n_groups = n_groups
        self.connections = connections
        self.functional = functional
        self.n_latent = n_latent
        self.method = method
        self.combine = combine
        self.spatial_floor = spatial_floor
        self.spatial_scale = spatial_scale
        self.n_iter = n_iter
        self.alpha = alpha
        self.min_x = min_x
        self.min_z = min_z
        self.use_abs = use_abs
        self.distance_noise_std = distance_noise_std
        self.beta_scale = beta_scale
        self.n_restarts = n_restarts
        self.restart_select = restart_select
        self.epochs = epochs
        self.patience = patience
        self.max_samples = max_samples
        self.lr = lr
        self.batch_size = batch_size
        self.hidden = hidden
        self.progress = progress
        self.random_state = random_state

    # -- parameter checks --------------------------------------------------------------
    def _check_params(self, n_muscles: int) -> None:
        if self.connections not in CONNECTIONS:
            raise ValueError(f"connections must be one of {', '.join(CONNECTIONS)}, got {self.connections!r}")
        if self.functional not in FUNCTIONALS:
            raise ValueError(f"functional must be one of {', '.join(FUNCTIONALS)}, got {self.functional!r}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.combine not in COMBINES:
            raise ValueError(f"combine must be one of {', '.join(COMBINES)}, got {self.combine!r}")
        if self.restart_select not in ("objective", "consensus"):
            raise ValueError(f"restart_select must be 'objective' or 'consensus', got {self.restart_select!r}")
        if int(self.n_restarts) < 1:
            raise ValueError(f"n_restarts must be ≥ 1, got {self.n_restarts}")
        if self.method == "paper":
            n_z = int(self.n_latent) if self._uses_latents() else 0
            check_feasible(n_muscles, n_z, int(self.n_groups), self.min_x, self.min_z)
        else:  # the paper's N_x^min holds for every partitioner: a group is an antagonist set
            check_feasible(n_muscles, 0, int(self.n_groups), self.min_x, self.min_z)

    def _uses_latents(self) -> bool:
        return self.connections in ("func", "both") and self.functional == "autoencoder"

    def check_feasible(self, n_muscles: int) -> None:
        """Raise (before any work) if these parameters cannot group ``n_muscles`` muscles."""
        self._check_params(n_muscles)

    # -- fit -------------------------------------------------------------------------
    def fit(self, lengths: np.ndarray, distances: np.ndarray | None = None,
            muscle_names: list[str] | None = None,
            functional_weights: np.ndarray | None = None) -> "MuscleGrouper":
        """Group the columns of ``lengths`` (samples × muscles).

        Args:
            lengths: babbling data.
            distances: ``M × M`` muscle path centre distances (needed for Spac/Both).
            muscle_names: names for ``groups_`` and error messages.
            functional_weights: precomputed functional connection (``Nz × M`` AutoEncoder
                ``W`` or ``M × M`` affinity, as ``functional_weights_`` of an earlier fit);
                skips computing it, e.g. to compare Func and Both on one trained AutoEncoder.
        """
        from grouping.discovery.spatial import add_distance_noise, spatial_weights, validate_distances

        X = check_lengths(lengths, muscle_names)
        m = X.shape[1]
        self._check_params(m)
        rng = np.random.default_rng(self.random_state)
        seeds = rng.integers(0, 2**31 - 1, size=3 + int(self.n_restarts)).tolist()
        need_func = self.connections in ("func", "both")
        need_spac = self.connections in ("spac", "both")

        self.connection_ = None
        W = None
        if need_func and functional_weights is not None:
            W = np.asarray(functional_weights, dtype=float)
            if W.ndim != 2 or W.shape[1] != m or not np.all(np.isfinite(W)):
                raise ValueError(f"functional_weights must be a finite (Nz or M) × {m} matrix, got shape {W.shape}")
            if self._uses_latents() and W.shape[0] != int(self.n_latent):
                raise ValueError(f"functional_weights has {W.shape[0]} latent rows, n_latent is {self.n_latent}")
        elif need_func:
            W = self._functional(X, muscle_names, seeds[0])
        self.functional_weights_ = W

        self.distances_ = self.spatial_weights_ = self.beta_ = None
        if need_spac:
            if distances is None:
                raise ValueError(f"connections={self.connections!r} needs the muscle distance matrix")
            d = validate_distances(distances, m)
            if self.distance_noise_std and self.distance_noise_std > 0:
                d = add_distance_noise(d, float(self.distance_noise_std), seeds[1])
            self.distances_ = d
            S, beta = spatial_weights(d, np.abs(W) if W is not None else None)
            self.beta_ = beta * float(self.beta_scale)
            self.spatial_weights_ = S * float(self.beta_scale)

        if self.method == "paper":
            self._fit_paper(W, seeds[3:])
        else:
            A = muscle_affinity(W, self.distances_, self.connections, combine=self.combine,
                                spatial_floor=float(self.spatial_floor), spatial_scale=float(self.spatial_scale))
            self.affinity_ = A
            self._fit_baseline(A, seeds[2:])
        self.labels_ = _relabel(self.labels_)
        idx_groups = labels_to_groups(self.labels_)
        self.groups_ = ([[muscle_names[i] for i in g] for g in idx_groups]
                        if muscle_names is not None else idx_groups)
        self.n_features_in_ = m
        return self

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
                n_latent=int(self.n_latent), hidden=int(self.hidden), epochs=epochs,
                batch_size=int(self.batch_size), lr=float(self.lr), patience=patience,
                max_samples=self.max_samples, progress=self.progress, random_state=seed)
            ae.fit(X, muscle_names=names)
            self.connection_ = ae
            return ae.weights_
        if self.functional == "correlation":
            return correlation_affinity(X, names)
        return mutual_info_affinity(X, names, random_state=seed)

    def _fit_paper(self, W, seeds: list[int]) -> None:
        graph = build_graph(W, self.spatial_weights_, self.connections, use_abs=self.use_abs)
        runs = []
        for s in seeds:
            lab = paper_partition(graph, int(self.n_groups), int(self.n_iter), float(self.alpha),
                                  self.min_x, self.min_z, random_state=s)
            runs.append((evaluate_objective(graph, lab, float(self.alpha)), lab))
        self.restart_scores_ = [r[0] for r in runs]
        m = graph.n_x
        if self.restart_select == "consensus" and len(runs) > 1:
            labels = _consensus([lab[:m] for _, lab in runs], int(self.n_groups))
            self.labels_ = labels
            self.latent_labels_ = None
            self.score_ = float(np.mean(self.restart_scores_))
            return
        best = int(np.argmax(self.restart_scores_))
        score, lab = runs[best]
        self.labels_ = lab[:m]
        self.latent_labels_ = lab[m:] if graph.n_z else None
        self.score_ = float(score)

    def _fit_baseline(self, A: np.ndarray, seeds: list[int]) -> None:
        # randomized partitioners restart; the lowest normalized cut wins
        runs = seeds[: int(self.n_restarts)] if self.method in RANDOMIZED_BASELINES else seeds[:1]
        results = []
        for s in runs:
            labels = baseline_partition(self.method, A, int(self.n_groups), s)
            results.append((normalized_cut(A, labels), labels))
        self.restart_scores_ = [-r[0] for r in results]
        best = int(np.argmin([r[0] for r in results]))
        self.labels_ = results[best][1]
        self.latent_labels_ = None
        self.score_ = _within_affinity(A, self.labels_)

    def fit_predict(self, lengths, distances=None, muscle_names=None) -> np.ndarray:
        return self.fit(lengths, distances, muscle_names).labels_

    def get_params(self, deep: bool = True) -> dict:
        import inspect

        names = [p for p in inspect.signature(type(self).__init__).parameters if p != "self"]
        return {n: getattr(self, n) for n in names}

    def set_params(self, **params) -> "MuscleGrouper":
        valid = self.get_params()
        for k, v in params.items():
            if k not in valid:
                raise ValueError(f"invalid parameter {k!r} for MuscleGrouper")
            setattr(self, k, v)
        return self

    def __repr__(self) -> str:
        defaults = type(self)().get_params()
        changed = {k: v for k, v in self.get_params().items() if defaults.get(k) != v}
        return "MuscleGrouper(" + ", ".join(f"{k}={v!r}" for k, v in changed.items()) + ")"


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
