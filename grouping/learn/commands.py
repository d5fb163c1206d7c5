"""A grouped action space: a few commands per muscle group instead of one activation per muscle.

:class:`GroupCommandAction` replaces a musclegym env's ``Box(0, 1, (n_muscles,))`` action by a
shorter ``Box(0, 1, (n_commands,))`` command vector (a synergy action space in the manner of
DynSyn, ICML 2024, and SAR, RSS 2023). Each group of a grouping gets ``k_g`` *direction*
commands, optionally one *co-contraction* command, and optionally each muscle a *residual*
entry whose weight can be ramped in during training (:class:`ResidualRamp`, DynSyn's scheme).
The commands stay in ``[0, 1]``, so the Beta / sigmoid / clipped-Gaussian activation policies of
:mod:`grouping.learn.policies` work unchanged; :meth:`GroupCommandAction.policy_kwargs` gives the
grouped policies one sub-network per group over the *command* vector.

Synergy weights
---------------
``synergies="pca"`` (default). Per group, the lengths of its muscles — ``lengths`` if given,
else posture babbling (:func:`grouping.discovery.babbling.babble`, kinematics only: data the
robot records about itself, no geometric model) — are standardised (each muscle divided by its
standard deviation; a muscle of constant length gets weight 0) and decomposed by PCA (numpy SVD;
each component's sign is fixed by making its largest-magnitude loading positive, the first
such muscle in model order on a tie within 1e-9). The group
keeps the fewest components that explain at least ``variance`` of its standardised variance
(at least 1, at most ``max_per_group`` and at most its number of moving muscles); ``variance``
is one share for every group, or a share per group (:func:`site_command_variances`: finer
commands for the groups that move a Reach task's hand sites, coarser ones elsewhere). Its weight
matrix ``W_g`` (group muscles × ``k_g``) is the loadings, each column scaled to max ``|w| = 1``
(with ``full_gain_variance``, the minor components' columns to less: :func:`pca_synergies`).

Why signed PCA weights: under posture babbling a group's length principal components are its
joint axes (a muscle's length changes with the joint angles through its moment arms). A
muscle's loading sign says on which side of the axis it pulls, so a *signed* command drives the
agonists and relaxes the antagonists (reciprocal activation); one equal command per group could
only co-contract the whole group. The co-contraction command adds the stiffening that signed
commands cancel.

A group whose muscles all have constant length (e.g. the ``unmoved`` group) has nothing for PCA
to find: it gets one direction command with all weights 1 (still signed: commands below 0.5
relax it) and ``explained_variance`` NaN.

``synergies="equal"``: one command per group, all weights 1 (DynSyn's equal initialisation).
That single command is *unsigned* (a signed equal command could only relax every muscle at once,
which zero activation already does). With ``cocontraction=True`` the co-contraction command
duplicates it; pass ``cocontraction=False`` for DynSyn's one command per group.

Command vector and mapping
--------------------------
Layout, in :class:`~grouping.learn.wrappers.GroupLayout` group order: for each group its ``k_g``
direction commands, then (``cocontraction=True``) its co-contraction command; then
(``residual > 0``) one residual entry per muscle, in model order. With

* a direction command ``c ∈ [0, 1]`` → signed ``s = 2c − 1`` (``"pca"``) or ``s = c`` (``"equal"``),
* the group's co-contraction command ``u ∈ [0, 1]``,
* a residual entry ``ρ_i ∈ [0, 1]`` → ``2ρ_i − 1``,

muscle ``i`` of group ``g`` gets the activation

    a_i = clip( Σ_k W_ik s_k + cocontraction_scale · u_g + residual_scale · (2ρ_i − 1), 0, 1 ).

So under ``"pca"`` the all-0.5 command activates every muscle at ``cocontraction_scale / 2``
(0.25 by default; 0 with ``cocontraction=False``): the direction commands cancel, the
co-contraction commands do not. :attr:`~GroupCommandAction.neutral_command` (signed commands and
residual entries at 0.5, co-contraction and unsigned commands at 0) activates nothing, and
:meth:`~GroupCommandAction.action_dist_kwargs` starts a PPO policy there (measured on
MusashiReach-v1: a policy started at the activation default, every command at 0.05, begins 22
below zero activation and needs 60k steps to climb back; docs/results.md, issue 14). Commands outside ``[0, 1]`` are clipped first; a NaN command, or a command vector of
the wrong shape, is an error naming it.

Residual ramp
-------------
``residual`` is the initial ``residual_scale``; ``residual=0`` (default) means no residual
entries at all (the pure group command). With ``residual > 0`` the entries exist and
``residual_scale`` may be changed at any time, e.g. held at 0 and ramped in by
:class:`ResidualRamp`; set it with :meth:`GroupCommandAction.set_residual_scale` (through
``VecEnv.env_method``, which reaches through other wrappers — ``VecEnv.set_attr`` would set the
attribute on the outermost wrapper, e.g. SB3's ``Monitor``, and change nothing).
"""
from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback

from grouping.learn.wrappers import GroupLayout, OverlapRule

logger = logging.getLogger(__name__)

__all__ = ["PCA_VARIANCE", "GroupCommandAction", "ResidualRamp", "pca_synergies", "site_command_variances",
           "command_correspondence", "command_wrapper_kwargs"]

_SYNERGIES = ("pca", "equal")


#: the share of a group's standardised length variance its PCA commands keep, by default (issue 14:
#: the oracle through commands of 0.99 reaches more of the way on KengoroReach-v1, but a learner
#: over them learned more slowly and ended lower at 600k steps, and so did one over 0.99 only in
#: the groups that move the hands, with one command in the others; docs/results.md)
PCA_VARIANCE = 0.95


def pca_synergies(lengths: np.ndarray, variance: float = PCA_VARIANCE, max_components: int | None = None,
                  full_gain_variance: float | None = None) -> tuple[np.ndarray, float]:
    """Signed synergy weights of one group from its muscles' lengths (``n_samples × n``).

    Returns ``(W, explained)``: ``W`` (``n × k``) the standardised-length PCA loadings, each
    column with its largest-magnitude entry positive and scaled to max ``|w| = 1``, constant
    muscles 0; ``explained`` the fraction of the standardised variance the ``k`` components
    explain. ``k`` is the fewest components explaining ≥ ``variance`` (at least 1, at most
    ``max_components`` and the number of moving muscles). A group with no moving muscle gives
    ``W`` = one column of ones and ``explained`` NaN (module docstring).

    ``full_gain_variance``: the components beyond the fewest that explain this share keep their
    direction but get the gain ``√(λ_k / λ_r)`` (``λ`` the eigenvalues, ``r`` the last component
    within the share): a minor component's column is scaled to max ``|w|`` below 1, so a command
    of it, and the exploration noise on it, moves the muscles less. ``None``: every gain 1.
    """
    x = np.asarray(lengths, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] < 2:
        raise ValueError(f"lengths must be n_samples × n_muscles with n_samples ≥ 2, got shape {x.shape}")
    n = x.shape[1]
    std = x.std(axis=0)
    scale = np.maximum(np.abs(x).max(axis=0), 1.0)
    moving = std > 1e-9 * scale
    if not moving.any():
        return np.ones((n, 1)), float("nan")
    z = (x[:, moving] - x[:, moving].mean(axis=0)) / std[moving]
    _, sv, vt = np.linalg.svd(z, full_matrices=False)
    eig = sv**2
    ratio = np.cumsum(eig) / eig.sum()
    k = int(np.searchsorted(ratio, variance - 1e-12) + 1)
    k_max = int(moving.sum()) if max_components is None else min(int(max_components), int(moving.sum()))
    k = max(1, min(k, k_max, len(eig)))
    load = vt[:k].T  # (moving, k)
    mag = np.abs(load)
    top = np.argmax(mag >= mag.max(axis=0) * (1 - 1e-9), axis=0)  # a near-tie goes to the first muscle
    load = load * np.sign(load[top, np.arange(k)])
    load = load / np.abs(load).max(axis=0)
    if full_gain_variance is not None:
        if not 0.0 < float(full_gain_variance) <= 1.0:
            raise ValueError(f"full_gain_variance must be in (0, 1] or None, got {full_gain_variance}")
        r = int(np.searchsorted(ratio, float(full_gain_variance) - 1e-12) + 1)  # components at full gain
        gains = np.ones(k)
        if r < k:
            gains[r:] = np.sqrt(eig[r:k] / eig[r - 1])
        load = load * gains
    w = np.zeros((n, k))
    w[moving] = load
    return w, float(ratio[k - 1])


def _group_variances(variance: float | Mapping[str, float], group_names) -> dict[str, float]:
    """group → PCA variance share from one share or a mapping naming every group, checked."""
    names = list(group_names)
    if isinstance(variance, Mapping):
        missing = [g for g in names if g not in variance]
        extra = [g for g in variance if g not in names]
        if missing or extra:
            raise ValueError("variance mapping must name every group once: "
                             + (f"missing {missing}" if missing else "") + ("; " if missing and extra else "")
                             + (f"unknown {extra} (groups: {names})" if extra else ""))
        out = {g: float(variance[g]) for g in names}
    else:
        out = dict.fromkeys(names, float(variance))
    for g, v in out.items():
        if not 0.0 < v <= 1.0:
            raise ValueError(f"variance must be in (0, 1], got {v}" + (f" for group {g!r}" if isinstance(variance, Mapping) else ""))
    return out


def site_command_variances(model, layout: GroupLayout, sites, moving: float, other: float, *,
                           n_postures: int = 200, rtol: float = 1e-3, seed: int = 0) -> dict[str, float]:
    """A per-group ``variance`` for :class:`GroupCommandAction`: ``moving`` for the groups that can
    move ``sites``, ``other`` for the rest.

    A group moves the sites when one of its muscles has a moment arm (above ``rtol`` of its own
    largest, at any of ``n_postures`` postures drawn in the joint ranges, as the geometric truth
    :func:`grouping.discovery.truth.derive_truth` measures it) on a DOF of the kinematic chain
    from the world to a site's body (:func:`musclegym.kinematics.site_chain_dofs`). On a Reach
    task only these groups change the hand positions; the others act only on the effort term, so
    their commands can be coarser and the moving groups' finer for about the same command count
    (on the humanoids' Reach-v1 that raised the oracle's ceiling through the commands, and a
    learner over them ended lower at 600k steps: docs/results.md). On a floating-base body the
    free joint is on every chain, so every group moves the sites.
    """
    from musclegym.kinematics import site_chain_dofs, spanned_dofs
    from musclegym.model import MuscleInfo

    dofs = site_chain_dofs(model, sites)
    info = MuscleInfo.from_model(model)
    tendons = info.tendon_ids[[info.index(m) for m in layout.muscle_names]]
    moves = spanned_dofs(model, tendons, n_postures, rtol, seed)[:, dofs].any(axis=1)
    out = {g: float(moving) if moves[layout.action_indices[g]].any() else float(other) for g in layout.group_names}
    _group_variances(out, layout.group_names)  # the same checks as the wrapper's
    return out


class GroupCommandAction(gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """Commands per muscle group (direction synergies, co-contraction, residual) → muscle activations.

    See the module docstring for the synergy weights, the command layout and the exact mapping
    ``a_i = clip(Σ_k W_ik s_k + cocontraction_scale·u_g + residual_scale·(2ρ_i − 1), 0, 1)``.

    Args:
        env: a musclegym env with the flat ``Box(0, 1, (n_muscles,))`` action (possibly under
            observation wrappers such as :class:`~grouping.learn.wrappers.GroupedObservation`).
        groups: anything :meth:`GroupLayout.from_env` accepts (mapping, grouping file, result,
            ``groups.json``); unmoved muscles form their own group.
        synergies: ``"pca"`` (signed PCA weights from babbled lengths) or ``"equal"`` (one
            unsigned command per group, weights 1).
        variance: fraction of a group's standardised length variance its commands must explain
            (``"pca"``), in (0, 1]: one for every group, or a mapping group → fraction naming
            every group (:func:`site_command_variances` builds one).
        max_per_group: most direction commands per group (``"pca"``); default: no limit.
        full_gain_variance: components beyond this share of the variance get gains below 1
            (:func:`pca_synergies`; ``"pca"``); default ``None``: every gain 1.
        cocontraction: one co-contraction command per group.
        cocontraction_scale: its weight on every muscle of the group.
        residual: the initial ``residual_scale``; 0 means no residual entries at all.
        babbling_samples: posture-babbling samples when ``lengths`` is not given.
        random_state: seed of that babbling (same seed → same weights).
        overlap, trial: as :meth:`GroupLayout.from_env`.
        lengths: muscle lengths (``n_samples × n_muscles``, model order) to use instead of babbling.

    Attributes:
        layout: the :class:`GroupLayout` (``action_indices`` partitions the muscles).
        weights: group → ``W_g`` (group muscles in model order × ``k_g``).
        commands_per_group: group → number of its commands (direction + co-contraction; residual
            entries not counted).
        command_indices: group → indices into the command vector of its direction and
            co-contraction commands, then of its muscles' residual entries.
        variance: group → the share its commands were asked to keep.
        explained_variance: group → explained fraction (``"pca"``; 1.0 for ``"equal"``, NaN for a
            group with no moving muscle).
        n_commands: length of the command vector.
    """

    def __init__(
        self,
        env: gym.Env,
        groups: Any,
        *,
        synergies: Literal["pca", "equal"] = "pca",
        variance: float | Mapping[str, float] = PCA_VARIANCE,
        max_per_group: int | None = None,
        full_gain_variance: float | None = None,
        cocontraction: bool = True,
        cocontraction_scale: float = 0.5,
        residual: float = 0.0,
        babbling_samples: int = 20000,
        random_state: int | None = 0,
        overlap: OverlapRule = "auto",
        trial: int | None = None,
        lengths: np.ndarray | None = None,
    ):
        gym.utils.RecordConstructorArgs.__init__(
            self, groups=groups, synergies=synergies, variance=variance, max_per_group=max_per_group,
            full_gain_variance=full_gain_variance, cocontraction=cocontraction, cocontraction_scale=cocontraction_scale,
            residual=residual,
            babbling_samples=babbling_samples, random_state=random_state, overlap=overlap, trial=trial,
            lengths=lengths,
        )
        super().__init__(env)
        box = env.action_space
        if not isinstance(box, spaces.Box) or len(box.shape) != 1:
            raise TypeError(f"GroupCommandAction needs a flat Box action (one activation per muscle), got {box}")
        if synergies not in _SYNERGIES:
            raise ValueError(f"synergies must be one of {', '.join(_SYNERGIES)}, not {synergies!r}")
        if max_per_group is not None and int(max_per_group) < 1:
            raise ValueError(f"max_per_group must be ≥ 1 (or None), got {max_per_group}")
        residual = float(residual)
        if not np.isfinite(residual) or residual < 0:
            raise ValueError(f"residual must be a finite number ≥ 0, got {residual}")
        if not np.isfinite(cocontraction_scale):
            raise ValueError(f"cocontraction_scale must be finite, got {cocontraction_scale}")
        self.layout = GroupLayout.from_env(env, groups, overlap=overlap, trial=trial, check_observation=False)
        n = len(self.layout.muscle_names)
        self.variance = _group_variances(variance, self.layout.group_names)
        self.synergies = synergies
        self.cocontraction = bool(cocontraction)
        self.cocontraction_scale = float(cocontraction_scale)
        self.has_residual = residual > 0
        self._residual_scale = residual

        if synergies == "pca":
            data = self._lengths(lengths, babbling_samples, random_state)
        self.weights: dict[str, np.ndarray] = {}
        self.explained_variance: dict[str, float] = {}
        for g in self.layout.group_names:
            idx = self.layout.action_indices[g]
            if synergies == "equal":
                w, ev = np.ones((len(idx), 1)), 1.0
            else:
                w, ev = pca_synergies(data[:, idx], self.variance[g], max_per_group, full_gain_variance)
            self.weights[g], self.explained_variance[g] = w, ev

        # a = clip(M @ c[:n_group_commands] + offset + residual_scale * (2 c[n_group_commands:] - 1), 0, 1)
        self.commands_per_group: dict[str, int] = {}
        starts: dict[str, int] = {}
        pos = 0
        for g in self.layout.group_names:
            starts[g] = pos
            self.commands_per_group[g] = self.weights[g].shape[1] + int(self.cocontraction)
            pos += self.commands_per_group[g]
        self.n_group_commands = pos
        self.n_commands = pos + (n if self.has_residual else 0)
        self._matrix = np.zeros((n, self.n_group_commands))
        self._offset = np.zeros(n)
        self.command_indices: dict[str, np.ndarray] = {}
        # the command value that changes nothing: 0.5 for signed direction commands and residual
        # entries, 0 for co-contraction and unsigned ("equal") commands
        self.neutral_command = np.zeros(self.n_commands)
        self.neutral_command[self.n_group_commands:] = 0.5
        signed = 2.0 if synergies == "pca" else 1.0
        for g in self.layout.group_names:
            idx, w, s = self.layout.action_indices[g], self.weights[g], starts[g]
            k = w.shape[1]
            self._matrix[np.ix_(idx, np.arange(s, s + k))] = signed * w
            if synergies == "pca":
                self._offset[idx] -= w.sum(axis=1)
                self.neutral_command[s: s + k] = 0.5
            if self.cocontraction:
                self._matrix[idx, s + k] = self.cocontraction_scale
            own = np.arange(s, s + self.commands_per_group[g], dtype=np.int64)
            if self.has_residual:
                own = np.concatenate([own, self.n_group_commands + idx.astype(np.int64)])
            self.command_indices[g] = own
        self._n_muscles = n
        self._dtype = box.dtype
        self.action_space = spaces.Box(0.0, 1.0, (self.n_commands,), dtype=np.float32)
        logger.info("GroupCommandAction: %d muscles → %d commands (%s)", n, self.n_commands,
                    ", ".join(f"{g}: {k}" for g, k in self.commands_per_group.items()))

    def _lengths(self, lengths: np.ndarray | None, n_samples: int, seed: int | None) -> np.ndarray:
        n = len(self.layout.muscle_names)
        if lengths is not None:
            data = np.asarray(lengths, dtype=np.float64)
            if data.ndim != 2 or data.shape[1] != n or data.shape[0] < 2:
                raise ValueError(f"lengths must have shape (n_samples ≥ 2, {n}) (one column per muscle, model order), "
                                 f"got {data.shape}")
            if not np.isfinite(data).all():
                col = int(np.flatnonzero(~np.isfinite(data).all(axis=0))[0])
                raise ValueError(f"lengths are not finite for muscle {self.layout.muscle_names[col]!r}")
            return data
        base = self.env.unwrapped
        if not hasattr(base, "model"):
            raise TypeError(f"{type(base).__name__} has no 'model' to babble: pass lengths= or synergies='equal'")
        from grouping.discovery.babbling import babble

        babbled = babble(base.model, int(n_samples), seed=seed)
        if list(babbled.muscle_names) != list(self.layout.muscle_names):
            order = {m: i for i, m in enumerate(babbled.muscle_names)}
            return babbled.lengths[:, [order[m] for m in self.layout.muscle_names]]
        return babbled.lengths

    # ------------------------------------------------------------------ residual
    @property
    def residual_scale(self) -> float:
        """Weight of the per-muscle residual entries (0 when there are none)."""
        return self._residual_scale

    @residual_scale.setter
    def residual_scale(self, value: float) -> None:
        value = float(value)
        if not np.isfinite(value) or value < 0:
            raise ValueError(f"residual_scale must be a finite number ≥ 0, got {value}")
        if value > 0 and not self.has_residual:
            raise ValueError("this GroupCommandAction has no residual entries (constructed with residual=0); "
                             "construct it with residual > 0 to ramp a residual in")
        self._residual_scale = value

    def set_residual_scale(self, value: float) -> None:
        """Set :attr:`residual_scale` (a method, for ``VecEnv.env_method``)."""
        self.residual_scale = value

    # ------------------------------------------------------------------ mapping
    @property
    def n_muscles(self) -> int:
        return self._n_muscles

    @property
    def action_ratio(self) -> float:
        """``n_commands / n_muscles``: the policy's action size relative to the raw action."""
        return self.n_commands / self._n_muscles

    def action(self, action: np.ndarray) -> np.ndarray:
        return self.activations(action)

    def activations(self, command: np.ndarray) -> np.ndarray:
        """The muscle activations (model order) of a command vector (module docstring)."""
        c = np.asarray(command, dtype=np.float64)
        if c.shape != (self.n_commands,):
            raise ValueError(f"command has shape {c.shape}, expected ({self.n_commands},) "
                             f"({self.n_group_commands} group commands"
                             + (f" + {self._n_muscles} residual entries)" if self.has_residual else ")"))
        if not np.isfinite(c).all():
            i = int(np.flatnonzero(~np.isfinite(c))[0])
            raise ValueError(f"command {i} ({self.describe_command(i)}) is not finite: {c[i]}")
        c = np.clip(c, 0.0, 1.0)
        a = self._matrix @ c[: self.n_group_commands] + self._offset
        if self.has_residual and self._residual_scale:
            a += self._residual_scale * (2.0 * c[self.n_group_commands:] - 1.0)
        return np.clip(a, 0.0, 1.0).astype(self._dtype, copy=False)

    def nearest_command(self, activations: np.ndarray) -> np.ndarray:
        """The command (in ``[0, 1]``) whose activations come nearest ``activations`` (model order).

        Bounded least squares (``scipy.optimize.lsq_linear``) on the mapping before its final
        clip, residual entries included at the current :attr:`residual_scale`. It is what the
        command space can express of an activation vector: the model-based oracle passed through
        it (:func:`grouping.learn.baselines.controller_policy`'s ``"oracle-commands"``) estimates
        what a policy over these commands can reach (not a bound: other commands may do better).
        """
        from scipy.optimize import lsq_linear

        a = np.asarray(activations, dtype=np.float64)
        if a.shape != (self._n_muscles,):
            raise ValueError(f"activations have shape {a.shape}, expected ({self._n_muscles},) (one per muscle)")
        if not np.isfinite(a).all():
            i = int(np.flatnonzero(~np.isfinite(a))[0])
            raise ValueError(f"activation of muscle {self.layout.muscle_names[i]!r} is not finite: {a[i]}")
        matrix, target = self._matrix, a - self._offset
        if self.has_residual:
            scale = self._residual_scale
            matrix = np.hstack([matrix, 2.0 * scale * np.eye(self._n_muscles)])
            target = target + scale
        if not matrix.any():  # nothing to solve for (no command moves a muscle)
            return self.neutral_command.astype(np.float32)
        command = lsq_linear(matrix, target, bounds=(0.0, 1.0), method="bvls").x
        if self.has_residual and not self._residual_scale:
            command[self.n_group_commands:] = 0.5  # entries that change nothing: their neutral value
        return np.clip(command, 0.0, 1.0).astype(np.float32)

    def describe_command(self, i: int) -> str:
        """What command ``i`` is, e.g. ``"elbow direction 1"``, ``"elbow co-contraction"``."""
        i = int(i)
        if i >= self.n_group_commands:
            return f"residual of muscle {self.layout.muscle_names[i - self.n_group_commands]!r}"
        for g in self.layout.group_names:
            own = self.command_indices[g]
            if i in own[: self.commands_per_group[g]]:
                k = i - int(own[0])
                if k == self.weights[g].shape[1]:
                    return f"{g} co-contraction"
                return f"{g} direction {k}"
        raise IndexError(i)

    # ------------------------------------------------------------------ policies
    def policy_kwargs(self, observation_layout: GroupLayout | None = None, **extra: Any) -> dict[str, Any]:
        """``policy_kwargs`` for :class:`~grouping.learn.policies.GroupedActorCriticPolicy` /
        :class:`~grouping.learn.policies.GroupedSACPolicy` over the command vector.

        Each group's sub-network reads ``observation_layout.agent_obs_indices(g)`` (its muscles'
        observations, then the shared blocks; default: this wrapper's layout, which describes
        the env's flat observation) and outputs ``command_indices[g]``. ``extra`` is added; with
        an ``action_dist`` and no ``action_dist_kwargs`` the latter are :meth:`action_dist_kwargs`
        (every command starts at its neutral value).
        """
        obs = self.layout if observation_layout is None else observation_layout
        if tuple(obs.group_names) != tuple(self.layout.group_names):
            raise ValueError(f"observation layout groups {list(obs.group_names)} differ from the command groups "
                             f"{list(self.layout.group_names)}")
        kwargs = dict(
            group_names=list(self.layout.group_names),
            obs_indices=[obs.agent_obs_indices(g).tolist() for g in self.layout.group_names],
            action_indices=[self.command_indices[g].tolist() for g in self.layout.group_names],
        )
        kwargs.update(extra)
        if "action_dist" in extra and "action_dist_kwargs" not in extra:
            kwargs["action_dist_kwargs"] = self.action_dist_kwargs(extra["action_dist"])
        return kwargs

    def action_dist_kwargs(self, action_dist: str = "beta") -> dict[str, Any]:
        """``action_dist_kwargs`` that start a policy over these commands at rest.

        A policy's initial distribution (:mod:`grouping.learn.distributions`) is centred on low
        values, as muscles at rest are; a signed direction command at 0.05, though, is a strong
        drive (``2c − 1 = −0.9``). Here each command starts centred on its neutral value
        (:attr:`neutral_command`): Beta(5.75, 5.75) (mode 0.5, the concentration of the default
        Beta(1.5, 10)) or a sigmoid centred on 0.5 for signed commands and residual entries, the
        default for co-contraction and unsigned commands; ``{}`` for ``"gaussian"`` (SB3's own).
        """
        signed = self.neutral_command == 0.5
        if action_dist == "beta":
            return {"alpha0": np.where(signed, 5.75, 1.5).tolist(), "beta0": np.where(signed, 5.75, 10.0).tolist()}
        if action_dist == "sigmoid":
            return {"a0": np.where(signed, 0.5, 0.05).tolist()}
        if action_dist == "gaussian":
            return {}
        raise ValueError(f"unknown action_dist {action_dist!r}: beta, sigmoid or gaussian")


class ResidualRamp(BaseCallback):
    """SB3 callback: ramp :attr:`GroupCommandAction.residual_scale` linearly over training steps.

    ``residual_scale`` is ``initial_scale`` until ``start_step`` (model ``num_timesteps``), then
    rises linearly to ``final_scale`` at ``end_step`` and stays there (DynSyn holds the
    per-muscle weights at 0 for the first 1M steps, then ramps them in). It is set on every env of
    the training VecEnv through ``env_method("set_residual_scale", value)`` — which reaches the
    wrapper under SB3's ``Monitor`` and through ``VecNormalize`` / ``SubprocVecEnv`` — at
    training start and whenever it has moved by ``tolerance × |final − initial|`` (so a
    ``SubprocVecEnv`` is not messaged every step). The envs must have been built with
    ``GroupCommandAction(..., residual > 0)`` (e.g. ``residual=1e-6`` to start near zero, with
    ``initial_scale=0``). :attr:`scale` is the value last set.
    """

    def __init__(self, start_step: int, end_step: int, final_scale: float, *, initial_scale: float = 0.0,
                 tolerance: float = 1e-3, verbose: int = 0):
        super().__init__(verbose)
        if int(end_step) < int(start_step) or int(start_step) < 0:
            raise ValueError(f"need 0 ≤ start_step ≤ end_step, got {start_step}, {end_step}")
        if min(float(final_scale), float(initial_scale)) < 0:
            raise ValueError("residual scales must be ≥ 0")
        self.start_step, self.end_step = int(start_step), int(end_step)
        self.final_scale, self.initial_scale = float(final_scale), float(initial_scale)
        self.tolerance = float(tolerance)
        self.scale: float | None = None

    def value_at(self, step: int) -> float:
        """The scheduled residual scale after ``step`` env steps."""
        if step <= self.start_step:
            return self.initial_scale
        if step >= self.end_step:
            return self.final_scale
        t = (step - self.start_step) / (self.end_step - self.start_step)
        return self.initial_scale + t * (self.final_scale - self.initial_scale)

    def _set(self, value: float) -> None:
        try:
            self.training_env.env_method("set_residual_scale", value)
        except AttributeError as err:
            raise TypeError("ResidualRamp needs envs wrapped in GroupCommandAction (no 'set_residual_scale')") from err
        self.scale = value
        if self.verbose:
            print(f"residual_scale = {value:.4g} at step {self.num_timesteps}")
        if self.logger is not None:
            self.logger.record("train/residual_scale", value)

    def _on_training_start(self) -> None:
        self._set(self.value_at(self.num_timesteps))

    def _on_step(self) -> bool:
        value = self.value_at(self.num_timesteps)
        step = self.tolerance * abs(self.final_scale - self.initial_scale)
        if self.scale is None or abs(value - self.scale) > step or (value != self.scale and value in
                                                                     (self.final_scale, self.initial_scale)):
            self._set(value)
        return True


def command_correspondence(source: GroupCommandAction, target: GroupCommandAction, *,
                           atol: float = 1e-6) -> np.ndarray:
    """For each command of ``target``, the index of the ``source`` command that does the same, or −1.

    Two commands do the same when they belong to the same group and drive its muscles alike:
    direction ``k`` of group ``g`` in both with the same weight column (``atol``), both groups'
    co-contraction commands (same ``cocontraction_scale``), or both residual entries of one muscle.
    A finer command space of the same babbling keeps a group's first PCA components, so a
    policy over ``source`` carries over to ``target`` with only the added commands new
    (:func:`grouping.learn.policies.transfer_grouped_policy`). The two must group the same muscles
    into the same named groups: anything else is an error that names the first difference.
    """
    src, tgt = source.layout, target.layout
    if list(src.muscle_names) != list(tgt.muscle_names):
        diff = sorted(set(src.muscle_names) ^ set(tgt.muscle_names))
        raise ValueError("the two command spaces act on different muscles"
                         + (f": {diff[:5]}" if diff else " (same muscles, another order)"))
    if list(src.group_names) != list(tgt.group_names):
        raise ValueError(f"the two command spaces have different groups: {list(src.group_names)} and "
                         f"{list(tgt.group_names)}")
    for g in tgt.group_names:
        if not np.array_equal(src.action_indices[g], tgt.action_indices[g]):
            raise ValueError(f"group {g!r} holds different muscles in the two command spaces")
    if source.synergies != target.synergies:
        raise ValueError(f"synergies differ: {source.synergies!r} and {target.synergies!r}")
    mapping = np.full(target.n_commands, -1, dtype=np.int64)
    for g in tgt.group_names:
        ws, wt = source.weights[g], target.weights[g]
        s_own, t_own = source.command_indices[g], target.command_indices[g]
        for k in range(min(ws.shape[1], wt.shape[1])):
            if np.allclose(ws[:, k], wt[:, k], rtol=0.0, atol=atol):
                mapping[t_own[k]] = s_own[k]
        if source.cocontraction and target.cocontraction and source.cocontraction_scale == target.cocontraction_scale:
            mapping[t_own[wt.shape[1]]] = s_own[ws.shape[1]]
    if source.has_residual and target.has_residual:
        mapping[target.n_group_commands:] = source.n_group_commands + np.arange(target.n_muscles)
    return mapping


def command_wrapper_kwargs(model, config: Mapping[str, Any]) -> dict[str, Any]:
    """:class:`GroupCommandAction` keywords from a JSON-able ``config`` (what a run folder stores).

    ``config`` holds the wrapper's keywords except ``lengths``, plus ``babbling_samples`` and
    ``random_state``; for ``"pca"`` synergies the lengths are babbled here once, on ``model``
    (the same seed gives the same lengths, hence the same weights), so that a VecEnv's many
    copies of the wrapper share them instead of each babbling its own.
    """
    kwargs = dict(config)
    if kwargs.get("synergies", "pca") == "pca" and kwargs.get("lengths") is None:
        from grouping.discovery.babbling import babble

        kwargs["lengths"] = babble(model, int(kwargs.get("babbling_samples", 20000)),
                                   seed=kwargs.get("random_state", 0)).lengths
    return kwargs
