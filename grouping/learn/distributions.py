"""Action distributions for muscle activations in ``[0, 1]``, as stable-baselines3 distributions.

SB3's default for a Box action is a Gaussian whose samples are clipped to the bounds. For
activations in ``[0, 1]`` with the mean starting at 0 and ``std = exp(log_std_init)`` of
0.37–1.0, half or more of the sampled activations land outside ``[0, 1]`` and are clipped: the
policy gradient of those samples says nothing about the effect of the action. The two
distributions here have their support inside ``[0, 1]``:

* :class:`BetaDistribution` — ``a ~ Beta(α, β)`` per muscle, ``α = 1 + softplus(x_α + c_α)``,
  ``β = 1 + softplus(x_β + c_β)`` (both > 1: unimodal, finite density at the bounds); the network
  outputs ``2 n`` numbers ``(x_α, x_β)``; the constants ``c`` set the distribution at
  initialisation (a network output of 0) to ``Beta(alpha0, beta0)``. The deterministic action is
  the mode ``(α − 1) / (α + β − 2)``.
* :class:`SigmoidGaussianDistribution` — ``a = σ(u)``, ``u ~ N(μ + logit(a0), exp(log_std))``:
  SB3's squashed Gaussian with a logistic instead of ``tanh`` and the squash centred on ``a0``
  (the activation at initialisation). The deterministic action is ``σ(μ + logit(a0))``.

Both compute the log-probability of an action clamped to ``[eps, 1 − eps]`` (so it is finite
at the bounds, where a replayed or clipped action may sit) and provide
:meth:`log_prob_per_action` (one column per action) for per-group PPO
(:mod:`grouping.learn.ppo`).
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import numpy as np

import torch as th
from stable_baselines3.common.distributions import DiagGaussianDistribution, Distribution
from torch import nn

__all__ = [
    "ActionDistName",
    "BetaDistribution",
    "SigmoidGaussianDistribution",
    "make_activation_distribution",
    "log_prob_per_action",
    "rest_dist_kwargs",
]

ActionDistName = Literal["gaussian", "beta", "sigmoid"]
ACTION_DISTS = ("gaussian", "beta", "sigmoid")


def _per_action(name: str, value: float | Sequence[float], action_dim: int) -> np.ndarray:
    """A scalar, or one value per action, as an array of ``action_dim`` floats."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return np.full(action_dim, float(arr))
    if arr.shape != (action_dim,):
        raise ValueError(f"{name} has {arr.size} values for {action_dim} actions: give one number or one per action")
    return arr


class _LogBetaAndDigammas(th.autograd.Function):
    """``log B(α, β)`` and ``ψ(α), ψ(β), ψ(α + β)`` in one pass, for the Beta's log-probability and entropy.

    The gradient of ``lgamma`` is the digamma, the very values the entropy needs, so each is
    computed once instead of twice; the trigamma (the digamma's gradient) only where the entropy
    gets a gradient. PPO's loss has ``ent_coef · entropy``, and at SB3's default ``ent_coef = 0``
    that gradient is all zeros: skipping it there changes nothing. Together these were a third of
    a PPO update's time (scripts/bench/bench_update.py).
    """

    @staticmethod
    def forward(ctx, a: th.Tensor, b: th.Tensor):
        ab = a + b
        lbeta = th.lgamma(a) + th.lgamma(b) - th.lgamma(ab)
        psi_a, psi_b, psi_ab = th.digamma(a), th.digamma(b), th.digamma(ab)
        ctx.save_for_backward(a, b, psi_a, psi_b, psi_ab)
        ctx.set_materialize_grads(False)  # outputs nobody used get None, not zeros
        return lbeta, psi_a, psi_b, psi_ab

    @staticmethod
    @th.autograd.function.once_differentiable
    def backward(ctx, g_lbeta, g_psi_a, g_psi_b, g_psi_ab):
        a, b, psi_a, psi_b, psi_ab = ctx.saved_tensors
        grad_a, grad_b = th.zeros_like(a), th.zeros_like(b)
        if g_lbeta is not None:
            grad_a += g_lbeta * (psi_a - psi_ab)
            grad_b += g_lbeta * (psi_b - psi_ab)
        if _nonzero(g_psi_a):
            grad_a += g_psi_a * th.polygamma(1, a)
        if _nonzero(g_psi_b):
            grad_b += g_psi_b * th.polygamma(1, b)
        if _nonzero(g_psi_ab):
            g = g_psi_ab * th.polygamma(1, a + b)
            grad_a += g
            grad_b += g
        return (grad_a if ctx.needs_input_grad[0] else None), (grad_b if ctx.needs_input_grad[1] else None)


def _nonzero(grad: th.Tensor | None) -> bool:
    return grad is not None and bool(grad.any())


class BetaDistribution(Distribution):
    """Independent Beta distributions on ``[0, 1]`` (see the module docstring).

    Args:
        action_dim: number of actions.
        alpha0, beta0: the distribution at a network output of 0 (all > 1), one number or one per
            action. The default ``Beta(1.5, 10)`` has mean 0.13 and mode 0.05: low activations, as
            muscles at rest. Actions whose neutral value is 0.5 (a signed group command) start at
            ``alpha0 = beta0`` (:meth:`grouping.learn.commands.GroupCommandAction.action_dist_kwargs`).
        eps: actions are clamped to ``[eps, 1 − eps]`` for the log-probability and sampling.
    """

    def __init__(self, action_dim: int, alpha0: float | Sequence[float] = 1.5,
                 beta0: float | Sequence[float] = 10.0, eps: float = 1e-4):
        super().__init__()
        self.action_dim = int(action_dim)
        a0, b0 = _per_action("alpha0", alpha0, self.action_dim), _per_action("beta0", beta0, self.action_dim)
        if not (np.all(a0 > 1) and np.all(b0 > 1)):
            raise ValueError(f"alpha0 and beta0 must be > 1, got {alpha0}, {beta0}")
        self.alpha0, self.beta0, self.eps = alpha0, beta0, float(eps)
        # softplus^-1(a0 - 1): the network output 0 gives Beta(alpha0, beta0)
        self._offset = tuple(th.as_tensor(np.log(np.expm1(v - 1.0)), dtype=th.float32) for v in (a0, b0))
        self._terms: tuple[th.Tensor, ...] | None = None
        self._torch_beta: th.distributions.Beta | None = None

    @property
    def n_params(self) -> int:
        """Network outputs per action vector: ``(x_α, x_β)`` for every action."""
        return 2 * self.action_dim

    def proba_distribution_net(self, latent_dim: int) -> nn.Module:
        return nn.Linear(latent_dim, self.n_params)

    def proba_distribution(self, params: th.Tensor) -> "BetaDistribution":
        x_a, x_b = th.split(params, self.action_dim, dim=-1)
        off_a, off_b = (o.to(dtype=params.dtype, device=params.device) for o in self._offset)
        self.alpha = 1.0 + nn.functional.softplus(x_a + off_a)
        self.beta = 1.0 + nn.functional.softplus(x_b + off_b)
        self._terms = None
        self._torch_beta = None
        return self

    @property
    def distribution(self) -> th.distributions.Beta:
        """torch's Beta with the same parameters, built on first use (sampling needs it; the
        log-probability and the entropy are computed in closed form, see :meth:`log_prob_per_action`)."""
        if self._torch_beta is None:
            self._torch_beta = th.distributions.Beta(self.alpha, self.beta, validate_args=False)
        return self._torch_beta

    @distribution.setter
    def distribution(self, value: th.distributions.Beta | None) -> None:
        # older SB3 releases (the version floor) set ``self.distribution = None`` in Distribution.__init__
        self._torch_beta = value

    def _beta_terms(self) -> tuple[th.Tensor, th.Tensor, th.Tensor, th.Tensor]:
        # log B(α, β) and ψ(α), ψ(β), ψ(α + β), shared by the log-probability and the entropy of
        # one minibatch: PPO's update asks for both (see _LogBetaAndDigammas)
        if self._terms is None:
            self._terms = _LogBetaAndDigammas.apply(self.alpha, self.beta)
        return self._terms

    def _log_beta_function(self) -> th.Tensor:
        if self._terms is None and not (th.is_grad_enabled() and (self.alpha.requires_grad or self.beta.requires_grad)):
            # no gradient (a rollout step): the digammas serve only the gradient and the entropy, so skip
            # them; the same expression as _LogBetaAndDigammas.forward, so the same bits
            return th.lgamma(self.alpha) + th.lgamma(self.beta) - th.lgamma(self.alpha + self.beta)
        return self._beta_terms()[0]

    def _clamp(self, actions: th.Tensor) -> th.Tensor:
        return actions.clamp(self.eps, 1.0 - self.eps)

    def log_prob_per_action(self, actions: th.Tensor) -> th.Tensor:
        # the Beta density in closed form: the same value as torch's Beta, which goes through a
        # two-component Dirichlet (stacking, then lgamma of both and of their sum again)
        x = self._clamp(actions)
        return (self.alpha - 1.0) * th.log(x) + (self.beta - 1.0) * th.log1p(-x) - self._log_beta_function()

    def log_prob(self, actions: th.Tensor) -> th.Tensor:
        return self.log_prob_per_action(actions).sum(dim=-1)

    def entropy(self) -> th.Tensor:
        a, b = self.alpha, self.beta
        lbeta, psi_a, psi_b, psi_ab = self._beta_terms()
        h = lbeta - (a - 1.0) * psi_a - (b - 1.0) * psi_b + (a + b - 2.0) * psi_ab
        return h.sum(dim=-1)

    def sample(self) -> th.Tensor:
        return self._clamp(self.distribution.rsample())

    def mode(self) -> th.Tensor:
        return (self.alpha - 1.0) / (self.alpha + self.beta - 2.0)

    def actions_from_params(self, params: th.Tensor, deterministic: bool = False) -> th.Tensor:
        self.proba_distribution(params)
        return self.get_actions(deterministic=deterministic)

    def log_prob_from_params(self, params: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        actions = self.actions_from_params(params)
        return actions, self.log_prob(actions)


class SigmoidGaussianDistribution(DiagGaussianDistribution):
    """``a = σ(u)``, ``u ~ N(mean + logit(a0), std)``: a Gaussian squashed into ``(0, 1)``.

    Args:
        action_dim: number of actions.
        a0: the activation at a network output of 0 (the squash's centre), in ``(0, 1)``; one
            number or one per action.
        eps: actions are clamped to ``[eps, 1 − eps]`` before inverting the squash.
    """

    def __init__(self, action_dim: int, a0: float | Sequence[float] = 0.05, eps: float = 1e-6):
        super().__init__(action_dim)
        centre = _per_action("a0", a0, int(action_dim))
        if not np.all((centre > 0) & (centre < 1)):
            raise ValueError(f"a0 must be in (0, 1), got {a0}")
        self.a0, self.eps = a0, float(eps)
        self._shift = th.as_tensor(np.log(centre / (1.0 - centre)), dtype=th.float32)

    @property
    def n_params(self) -> int:
        return self.action_dim

    def proba_distribution(self, mean_actions: th.Tensor, log_std: th.Tensor) -> "SigmoidGaussianDistribution":
        return super().proba_distribution(mean_actions + self._shift.to(mean_actions), log_std)

    def log_prob_per_action(self, actions: th.Tensor) -> th.Tensor:
        a = actions.clamp(self.eps, 1.0 - self.eps)
        u = th.log(a) - th.log1p(-a)
        return self.distribution.log_prob(u) - th.log(a) - th.log1p(-a)

    def log_prob(self, actions: th.Tensor) -> th.Tensor:
        return self.log_prob_per_action(actions).sum(dim=-1)

    def entropy(self) -> th.Tensor | None:
        return None  # no closed form: PPO then uses -mean(log_prob)

    def sample(self) -> th.Tensor:
        return th.sigmoid(super().sample())

    def mode(self) -> th.Tensor:
        return th.sigmoid(super().mode())

    def log_prob_from_params(self, mean_actions: th.Tensor, log_std: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        actions = self.actions_from_params(mean_actions, log_std)
        return actions, self.log_prob(actions)


def make_activation_distribution(name: str, action_dim: int, **kwargs: Any) -> Distribution | None:
    """The distribution called ``name`` (``None`` for ``"gaussian"``: SB3's own is kept)."""
    if name == "gaussian":
        if kwargs:
            raise ValueError(f"action_dist='gaussian' takes no dist_kwargs, got {sorted(kwargs)}")
        return None
    if name == "beta":
        return BetaDistribution(action_dim, **kwargs)
    if name == "sigmoid":
        return SigmoidGaussianDistribution(action_dim, **kwargs)
    raise ValueError(f"action_dist must be one of {ACTION_DISTS}, not {name!r}")


def rest_dist_kwargs(name: str, activation: float) -> dict[str, Any]:
    """``dist_kwargs`` that start a policy's deterministic action at ``activation`` on every muscle.

    Beta: ``Beta(1.5, 1 + 0.5 (1 − m) / m)``, the default's ``alpha0`` with the mode moved to
    ``m`` (``m ≈ 0.05`` is the default ``Beta(1.5, 10)``; the mean is ``≈ 2.6 m``, so a lower
    start also samples lower activations); sigmoid: ``a0 = m``. A lower start suits bodies whose
    muscles are strong for their segments, where the default's 0.05 already pulls the body away
    from its posture (:func:`grouping.learn.baselines.choose_rest_activation` picks it).
    """
    m = float(activation)
    if not 0.0 < m < 0.5:
        raise ValueError(f"the starting activation must be in (0, 0.5), got {activation}")
    if name == "beta":
        return {"alpha0": 1.5, "beta0": 1.0 + 0.5 * (1.0 - m) / m}
    if name == "sigmoid":
        return {"a0": m}
    raise ValueError(f"a starting activation needs action_dist 'beta' or 'sigmoid', not {name!r}")


def log_prob_per_action(dist: Distribution, actions: th.Tensor) -> th.Tensor:
    """Log-probability of each action component, shape ``(B, n_actions)``."""
    if hasattr(dist, "log_prob_per_action"):
        return dist.log_prob_per_action(actions)
    if isinstance(dist, DiagGaussianDistribution):
        return dist.distribution.log_prob(actions)
    raise TypeError(f"no per-action log-probability for {type(dist).__name__}")
