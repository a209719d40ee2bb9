"""The networks every learning agent shares (Section 3.2.4): one MLP trunk, the heads on top of it.

All four algorithms use the paper's topology so that the comparison is fair ("matched network
architectures and optimizers", Section 4.1): four fully connected hidden layers 400-300-200-100 with
ReLU, the 9-D normalised Eq. (7) observation as input.

* :class:`GaussianActor` - the diagonal Gaussian of Eq. (41): a tanh mean head (actions live in
  [-1, 1]^2) and a log-std head, bounded so that sigma >= sigma_min (the paper's exploration floor) and
  sigma <= sigma_max (an entropy bonus grows without bound with sigma; beyond the action box's half
  width a wider Gaussian only clips more samples to the box edges).
* :class:`ValueCritic` - V(s) from the same trunk; ``num_heads > 1`` makes it an ensemble of linear
  value heads on one trunk, whose spread is TAMPO's epistemic sigma_V (see :mod:`mudpit.agents.tampo`).

Initialisation follows the PPO implementation study the JAX baselines copy (CleanRL, PureJaxRL):
orthogonal weights with gain sqrt(2) in the ReLU layers, 0.01 on the policy-mean head (a near-zero
mean at the start, so early behaviour is the Gaussian's, not an arbitrary saturated tanh), 1 on value
heads, zero biases.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

#: Hidden layer widths of every actor and critic (Section 3.2.4).
HIDDEN_SIZES = (400, 300, 200, 100)
#: Action dimension: (a_sw, a_vel), Eq. (8).
ACTION_DIM = 2


def dense(features: int, gain: float = math.sqrt(2.0)) -> nn.Dense:
    """A fully connected layer with orthogonal weights of the given gain and zero bias."""
    return nn.Dense(features, kernel_init=nn.initializers.orthogonal(gain), bias_init=nn.initializers.zeros)


class MLP(nn.Module):
    """The shared trunk: Dense + ReLU for each hidden width (400-300-200-100 by default)."""

    hidden_sizes: Sequence[int] = HIDDEN_SIZES

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for width in self.hidden_sizes:
            x = nn.relu(dense(width)(x))
        return x


class GaussianActor(nn.Module):
    """pi(a|s) = N(mu(s), diag(sigma(s)^2)), Eq. (41), with sigma_min <= sigma(s) <= sigma_max.

    Returns ``(mean, log_std)``, each of shape (..., action_dim). The raw log-std output is mapped
    smoothly onto [log sigma_min, log sigma_max] with a tanh (as CleanRL's SAC does), so the bound holds
    exactly and the gradient never vanishes at a hard clip. The log-std bias starts at ``sigma_init``.
    """

    action_dim: int = ACTION_DIM
    sigma_min: float = 0.05
    sigma_max: float = 1.0
    sigma_init: float = 0.5
    hidden_sizes: Sequence[int] = HIDDEN_SIZES

    def __post_init__(self):
        # checked when the module is built, not when it first runs (inside a jitted init)
        if not 0.0 < self.sigma_min < self.sigma_init < self.sigma_max:
            raise ValueError(
                "GaussianActor needs 0 < sigma_min < sigma_init < sigma_max, got "
                f"{self.sigma_min}, {self.sigma_init}, {self.sigma_max}"
            )
        super().__post_init__()

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        h = MLP(self.hidden_sizes)(obs)
        mean = jnp.tanh(dense(self.action_dim, gain=0.01)(h))
        lo, hi = math.log(self.sigma_min), math.log(self.sigma_max)
        raw_init = math.atanh(2.0 * (math.log(self.sigma_init) - lo) / (hi - lo) - 1.0)
        raw = nn.Dense(
            self.action_dim,
            kernel_init=nn.initializers.orthogonal(0.01),
            bias_init=nn.initializers.constant(raw_init),
        )(h)
        log_std = lo + 0.5 * (hi - lo) * (jnp.tanh(raw) + 1.0)
        return mean, log_std


class ValueCritic(nn.Module):
    """V(s): the trunk and ``num_heads`` linear value heads; returns shape (..., num_heads).

    With one head it is the usual scalar critic (take ``[..., 0]``); with several, the heads' mean is
    the value estimate and their standard deviation the ensemble's disagreement.
    """

    num_heads: int = 1
    hidden_sizes: Sequence[int] = HIDDEN_SIZES

    def __post_init__(self):
        if self.num_heads < 1:
            raise ValueError(f"ValueCritic needs num_heads >= 1, got {self.num_heads}")
        super().__post_init__()

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        return dense(self.num_heads, gain=1.0)(MLP(self.hidden_sizes)(obs))


# ---- the diagonal Gaussian ------------------------------------------------------------------------------

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


def gaussian_log_prob(mean: jax.Array, log_std: jax.Array, action: jax.Array) -> jax.Array:
    """log N(action; mean, diag(exp(log_std)^2)), summed over the last axis."""
    z = (action - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z**2 - log_std - _LOG_SQRT_2PI, axis=-1)


def gaussian_entropy(log_std: jax.Array) -> jax.Array:
    """H(N(mu, diag(sigma^2))) = sum(log sigma + 0.5 log(2 pi e)), over the last axis."""
    return jnp.sum(log_std + 0.5 + _LOG_SQRT_2PI, axis=-1)


def gaussian_sample(key: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """One draw of the Gaussian. It may leave [-1, 1]^2; the environment clips it (the standard for
    Gaussian policies, :func:`mudpit.env.actions.sanitize_action`) and the log-probability is that of
    the unclipped draw, as PPO implementations do."""
    return mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)


# ---- the off-policy baselines' networks (SAC, DDPG) -------------------------------------------------------


class SquashedGaussianActor(nn.Module):
    """SAC's policy (Haarnoja et al. 2018, Appendix C): a = tanh(u), u ~ N(mu(s), diag(sigma(s)^2)).

    Returns ``(tanh(mean), mean, log_std)``: first the deterministic action used for evaluation (as
    every actor's first output, see :class:`mudpit.agents.training.ActorPolicy`), then the pre-squash
    Gaussian, from which :func:`squashed_gaussian_sample` draws an action and its log-probability.
    The tanh on the sample (not on the mean, as in :class:`GaussianActor`) keeps every
    draw inside the action box, so the critic is never asked about clipped actions and the
    reparameterised gradient never meets a clip. log sigma is mapped smoothly onto [-5, 2] (CleanRL's
    SAC range: wide enough for the target entropy of -2 nats, which needs sigma near 0.1).
    """

    action_dim: int = ACTION_DIM
    log_std_min: float = -5.0
    log_std_max: float = 2.0
    hidden_sizes: Sequence[int] = HIDDEN_SIZES

    def __post_init__(self):
        if not self.log_std_min < self.log_std_max:
            raise ValueError(
                "SquashedGaussianActor needs log_std_min < log_std_max, got "
                f"{self.log_std_min}, {self.log_std_max}"
            )
        super().__post_init__()

    @nn.compact
    def __call__(self, obs: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
        h = MLP(self.hidden_sizes)(obs)
        mean = dense(self.action_dim, gain=0.01)(h)
        raw = dense(self.action_dim, gain=0.01)(h)
        log_std = self.log_std_min + 0.5 * (self.log_std_max - self.log_std_min) * (jnp.tanh(raw) + 1.0)
        return jnp.tanh(mean), mean, log_std


def squashed_gaussian_sample(key: jax.Array, mean: jax.Array, log_std: jax.Array):
    """(a, log pi(a|s)) for a = tanh(u), u ~ N(mean, sigma^2): the Gaussian log-density less the tanh's
    log-Jacobian, sum log(1 - tanh(u)^2) = sum 2 (log 2 - u - softplus(-2 u)) (the overflow-free form)."""
    u = gaussian_sample(key, mean, log_std)
    log_jacobian = jnp.sum(2.0 * (math.log(2.0) - u - jax.nn.softplus(-2.0 * u)), axis=-1)
    return jnp.tanh(u), gaussian_log_prob(mean, log_std, u) - log_jacobian


class DeterministicActor(nn.Module):
    """DDPG's policy mu(s) in [-1, 1]^2: the trunk and a tanh head (initial gain 0.01: a near-zero start,
    so early behaviour is the exploration noise's)."""

    action_dim: int = ACTION_DIM
    hidden_sizes: Sequence[int] = HIDDEN_SIZES

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        return jnp.tanh(dense(self.action_dim, gain=0.01)(MLP(self.hidden_sizes)(obs)))


class QCritic(nn.Module):
    """Q(s, a) on the trunk, the action concatenated to the observation; ``num_critics`` independent
    networks (SAC's twin critics: 2; DDPG: 1) vmapped over their parameters. Returns (..., num_critics)."""

    num_critics: int = 1
    hidden_sizes: Sequence[int] = HIDDEN_SIZES

    def __post_init__(self):
        if self.num_critics < 1:
            raise ValueError(f"QCritic needs num_critics >= 1, got {self.num_critics}")
        super().__post_init__()

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        ensemble = nn.vmap(
            _QNetwork,
            variable_axes={"params": 0},
            split_rngs={"params": True},
            in_axes=None,
            out_axes=-1,
            axis_size=self.num_critics,
        )
        return ensemble(self.hidden_sizes)(jnp.concatenate([obs, action], axis=-1))


class _QNetwork(nn.Module):
    hidden_sizes: Sequence[int]

    @nn.compact
    def __call__(self, obs_action: jax.Array) -> jax.Array:
        return dense(1, gain=1.0)(MLP(self.hidden_sizes)(obs_action))[..., 0]
