"""SAC, the soft actor-critic baseline (Haarnoja et al. 2018; the paper's Table A1 hyperparameters).

An off-policy actor-critic read top to bottom in one file, CleanRL style:

1. **Collect.** ``rollout_steps`` steps of ``num_envs`` vmapped environments, actions a = tanh(u),
   u ~ N(mu(s), sigma(s)^2) from the squashed-Gaussian actor (uniform random actions for the first
   ``learning_starts`` transitions), every transition written to the replay ring buffer.
2. **Update**, ``updates_per_iteration`` times, each on ``batch_size`` transitions drawn uniformly from
   the buffer: the twin critics regress onto the soft TD target with the Polyak target critics
   (:func:`soft_td_target`); the actor minimises alpha log pi - min Q (:func:`actor_loss`); the
   temperature alpha = exp(log alpha) follows the automatic entropy tuning of Haarnoja et al.
   (2018b) toward the target entropy -dim(A) = -2 (:func:`temperature_loss`); the target critics
   follow by Polyak averaging, tau = 0.005.

The TD target uses the transition's ``discount`` (0 on a true termination, 1 on a bootstrapped
truncation) and the observation before the auto-reset, so SAC is right under either timeout semantics.

**Written by hand, not rejax.** rejax 0.1.3's ``SAC`` (checked in its source) keeps the env params as a
pytree field, so they could be a jit argument, and ``train(train_state=...)`` can continue a run; but
(1) it bootstraps with ``1 - done`` from gymnax's ``done``, which is also true on a truncation, and
stores the post-reset observation as ``next_obs``, so a bootstrapped time limit would be learnt as a
termination in a random new pit; (2) one learning rate serves actor, critics and temperature, where
Table A1 has 3e-4 and 1e-3; (3) the temperature starts at 1 (log alpha = 0), Table A1 says 0.2;
(4) ``collect_transitions`` drops the step's ``info``, so the per-episode log (success, escape time,
R_TAE) of the training episodes cannot be had without rewriting it; (5) its training loop is a scan
over evaluation periods with its own evaluation callback, not the iteration shape every algorithm here
shares for checkpoints and logs. Fixing all five is rewriting the algorithm; this file is that
rewrite, in the shape of :mod:`mudpit.agents.tampo`.

**Choices where the paper is silent** (all in :class:`SACConfig`):

* ``update_to_data``, gradient updates per environment transition. The original SAC does one update
  of batch 256 per environment step. One such update of the twin 400-300-200-100 critics and the actor
  is ~1.9 GFLOP, so over the 2.56 M environment steps of the 10,000-episode budget a ratio of 1 would
  take about a day on a 2-core CPU (docs/benchmarks.md has the timing). The
  default 1/64 (8 updates per 512 transitions) uses each transition in 256/64 = 4 minibatch samples on
  average, the same replay ratio as DDPG's default (1/32 at batch 128).
  ``benchmarks/offpolicy_update_ratio.py`` trains at r and 2r on a 16-scenario subset for the same
  76,800 steps per seed: late training success 100.0 % at r and 99.9 % at 2r (two seeds each), so
  twice the updates buy nothing measurable there.
* ``num_envs`` = 32 and ``rollout_steps`` = 16: 512 transitions, then the updates, per iteration; few
  enough environments that the policy changes every 512 transitions, enough to keep the vmapped
  simulator efficient.
* ``learning_starts`` = 5,000 uniform-random transitions before the first update (CleanRL's default).
* ``alpha_lr`` = 1e-3: the table gives no temperature learning rate; CleanRL uses the critic's.
* Adam as for TAMPO, without gradient-norm clipping (none of the reference SAC implementations
  clip: it is a PPO-family device, and it would slow the critics' regression onto targets of the
  order of k_term).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import optax

from mudpit.agents.networks import ACTION_DIM, QCritic, SquashedGaussianActor, squashed_gaussian_sample
from mudpit.agents.replay import ReplayBuffer, replay_add, replay_init, replay_sample
from mudpit.agents.shells import OffPolicyConfig, ReplayShell, dummy_transition
from mudpit.agents.training import (
    EnvLoop,
    IterationLog,
    check_config_order,
    check_config_ranges,
    env_loop_step,
    off_policy_updates_per_iteration,
    polyak_update,
)
from mudpit.env.functional import EnvParams, MudPitEnv


@dataclass(frozen=True)
class SACConfig(OffPolicyConfig):
    """SAC's hyperparameters: Table A1's values as defaults, then the documented choices."""

    # ---- Table A1
    gamma: float = 0.99
    actor_lr: float = 3e-4
    critic_lr: float = 1e-3
    buffer_size: int = 1_000_000
    batch_size: int = 256
    tau: float = 0.005  # target smoothing coefficient
    initial_alpha: float = 0.2
    target_entropy: float = -float(ACTION_DIM)  # -dim(A) = -2, entropy tuning on
    # ---- where the paper is silent (module docstring)
    alpha_lr: float = 1e-3
    num_critics: int = 2  # the twin critics of Fujimoto et al. (2018) that SAC uses
    num_envs: int = 32
    rollout_steps: int = 16
    update_to_data: float = 1.0 / 64.0  # gradient updates per environment transition
    learning_starts: int = 5_000  # transitions of uniform random actions before the first update

    def __post_init__(self):
        check_config_ranges(
            self,
            unit=("gamma", "tau"),
            positive=("actor_lr", "critic_lr", "alpha_lr", "initial_alpha", "update_to_data"),
            counts=("buffer_size", "batch_size", "num_critics", "num_envs", "rollout_steps"),
            nonnegative_counts=("learning_starts",),
        )
        # a batch larger than the buffer would repeat transitions in every batch, however long it trains
        check_config_order(self, "batch_size", "buffer_size")
        off_policy_updates_per_iteration(self)


# ---- the losses, one function each --------------------------------------------------------------------


def soft_td_target(reward, discount, next_q, next_log_prob, alpha, gamma: float) -> jax.Array:
    """y = r + gamma d (min_i Q'_i(s', a') - alpha log pi(a'|s')), a' ~ pi(.|s') (Haarnoja et al. 2018,
    Eqs. 3 and 5, with the twin-critic minimum). ``next_q`` is (..., num_critics); ``discount`` d is 0
    on a true termination only."""
    return reward + gamma * discount * (jnp.min(next_q, axis=-1) - alpha * next_log_prob)


def critic_loss(q: jax.Array, target: jax.Array) -> jax.Array:
    """0.5 sum_i E[(Q_i(s, a) - y)^2] over the critics (last axis of ``q``), y held fixed."""
    return 0.5 * jnp.sum(jnp.mean((q - jax.lax.stop_gradient(target)[..., None]) ** 2, axis=0))


def actor_loss(log_prob: jax.Array, q: jax.Array, alpha) -> jax.Array:
    """E[alpha log pi(a|s) - min_i Q_i(s, a)], a ~ pi(.|s) reparameterised (Haarnoja et al. 2018, Eq. 7)."""
    return jnp.mean(alpha * log_prob - jnp.min(q, axis=-1))


def temperature_loss(log_alpha: jax.Array, log_prob: jax.Array, target_entropy: float) -> jax.Array:
    """J(alpha) = E[-log alpha (log pi(a|s) + H_target)] (Haarnoja et al. 2018b, Eq. 18, in log alpha as
    SB3 does): its gradient -(H_target - H) lowers alpha while the policy's entropy H = -E[log pi] is
    above the target and raises it below."""
    return -jnp.mean(log_alpha * jax.lax.stop_gradient(log_prob + target_entropy))


# ---- state ----------------------------------------------------------------------------------------------


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class SACState:
    actor_params: dict
    critic_params: dict
    target_critic_params: dict
    log_alpha: jax.Array  # ()
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    alpha_opt: optax.OptState
    buffer: ReplayBuffer
    loop: EnvLoop
    key: jax.Array


@dataclass(frozen=True)
class SAC(ReplayShell):
    """SAC on a :class:`~mudpit.env.functional.MudPitEnv` (see the module docstring)."""

    config: SACConfig = SACConfig()
    env: MudPitEnv = dataclasses.field(default_factory=MudPitEnv, compare=False)
    name: str = "sac"

    @property
    def actor(self) -> SquashedGaussianActor:
        return SquashedGaussianActor(ACTION_DIM)

    @property
    def critic(self) -> QCritic:
        return QCritic(self.config.num_critics)

    def _optimisers(self):
        c = self.config
        return optax.adam(c.actor_lr), optax.adam(c.critic_lr), optax.adam(c.alpha_lr)

    def init(self, key: jax.Array, env_params: EnvParams) -> SACState:
        c = self.config
        actor_params, critic_params, loop, key = self.init_networks(key, env_params, critic_takes_action=True)
        log_alpha = jnp.float32(math.log(c.initial_alpha))
        actor_tx, critic_tx, alpha_tx = self._optimisers()
        return SACState(
            actor_params=actor_params,
            critic_params=critic_params,
            target_critic_params=critic_params,
            log_alpha=log_alpha,
            actor_opt=actor_tx.init(actor_params),
            critic_opt=critic_tx.init(critic_params),
            alpha_opt=alpha_tx.init(log_alpha),
            buffer=replay_init(dummy_transition(self.env, env_params), c.buffer_size),
            loop=loop,
            key=key,
        )

    def _collect(self, ts: SACState, env_params: EnvParams, key: jax.Array):
        """``rollout_steps`` vmapped steps; the transitions go into the buffer in one write afterwards
        (a write per step inside the scan would copy the whole buffer every step)."""
        c = self.config

        def one_step(loop, k):
            k_act, k_uniform, k_env = jax.random.split(k, 3)
            _, mean, log_std = self.actor.apply(ts.actor_params, loop.obs)
            action, _ = squashed_gaussian_sample(k_act, mean, log_std)
            uniform = jax.random.uniform(k_uniform, action.shape, minval=-1.0, maxval=1.0)
            action = jnp.where(loop.env_steps < c.learning_starts, uniform, action)
            loop, transition, record = env_loop_step(self.env, loop, action, k_env, env_params)
            return loop, (dataclasses.replace(transition, info={}), record)

        loop, (traj, records) = jax.lax.scan(one_step, ts.loop, jax.random.split(key, c.rollout_steps))
        flat = jax.tree.map(lambda x: x.reshape((-1, *x.shape[2:])), traj)
        return loop, replay_add(ts.buffer, flat), records

    def _gradient_step(self, ts: SACState, key: jax.Array) -> tuple[SACState, jax.Array]:
        """One update of critics, actor, temperature and target critics on one sampled minibatch."""
        c = self.config
        actor_tx, critic_tx, alpha_tx = self._optimisers()
        k_sample, k_next, k_pi = jax.random.split(key, 3)
        mb = replay_sample(ts.buffer, k_sample, c.batch_size)
        alpha = jnp.exp(ts.log_alpha)

        _, next_mean, next_log_std = self.actor.apply(ts.actor_params, mb.next_obs)
        next_action, next_log_prob = squashed_gaussian_sample(k_next, next_mean, next_log_std)
        next_q = self.critic.apply(ts.target_critic_params, mb.next_obs, next_action)
        target = soft_td_target(mb.reward, mb.discount, next_q, next_log_prob, alpha, c.gamma)

        def critic_objective(params):
            return critic_loss(self.critic.apply(params, mb.obs, mb.action), target)

        q_loss, grads = jax.value_and_grad(critic_objective)(ts.critic_params)
        updates, critic_opt = critic_tx.update(grads, ts.critic_opt, ts.critic_params)
        critic_params = optax.apply_updates(ts.critic_params, updates)

        def actor_objective(params):
            _, mean, log_std = self.actor.apply(params, mb.obs)
            action, log_prob = squashed_gaussian_sample(k_pi, mean, log_std)
            q = self.critic.apply(critic_params, mb.obs, action)
            return actor_loss(log_prob, q, alpha), log_prob

        (pi_loss, log_prob), grads = jax.value_and_grad(actor_objective, has_aux=True)(ts.actor_params)
        updates, actor_opt = actor_tx.update(grads, ts.actor_opt, ts.actor_params)
        actor_params = optax.apply_updates(ts.actor_params, updates)

        a_loss, grad = jax.value_and_grad(temperature_loss)(ts.log_alpha, log_prob, c.target_entropy)
        updates, alpha_opt = alpha_tx.update(grad, ts.alpha_opt, ts.log_alpha)
        log_alpha = optax.apply_updates(ts.log_alpha, updates)

        new_ts = dataclasses.replace(
            ts,
            actor_params=actor_params,
            critic_params=critic_params,
            target_critic_params=polyak_update(ts.target_critic_params, critic_params, c.tau),
            log_alpha=log_alpha,
            actor_opt=actor_opt,
            critic_opt=critic_opt,
            alpha_opt=alpha_opt,
        )
        metrics = jnp.stack([q_loss, pi_loss, a_loss, -jnp.mean(log_prob), jnp.mean(target)])
        return new_ts, metrics

    def _update(self, ts: SACState, key: jax.Array) -> tuple[SACState, dict]:
        names = ("critic_loss", "actor_loss", "alpha_loss", "entropy", "q_target")
        ts, means = self.replay_updates(ts, key, names)
        return ts, {**means, "alpha": jnp.exp(ts.log_alpha)}

    @functools.partial(jax.jit, static_argnums=0)
    def iteration(self, ts: SACState, env_params: EnvParams) -> tuple[SACState, IterationLog]:
        key, k_collect, k_update = jax.random.split(ts.key, 3)
        loop, buffer, records = self._collect(ts, env_params, k_collect)
        ts, scalars = self._update(dataclasses.replace(ts, loop=loop, buffer=buffer, key=key), k_update)
        return ts, IterationLog(episodes=records, scalars=scalars)
