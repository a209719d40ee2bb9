"""DDPG, the deterministic policy-gradient baseline (Lillicrap et al. 2016; the paper's Table A3).

An off-policy actor-critic read top to bottom in one file, CleanRL style:

1. **Collect.** ``rollout_steps`` steps of ``num_envs`` vmapped environments with actions
   clip(mu(s) + x_t, -1, 1), x_t an Ornstein-Uhlenbeck process per environment and action
   (theta 0.15, sigma 0.2, restarted at 0 with every episode; :func:`ou_noise_step`); uniform random
   actions for the first ``learning_starts`` transitions; every transition into the replay buffer
   (the clipped action, i.e. the one the environment executed).
2. **Update**, ``updates_per_iteration`` times on ``batch_size`` transitions drawn uniformly: the critic
   regresses onto r + gamma d Q'(s', mu'(s')) with the target actor and critic (:func:`td_target`),
   the actor ascends Q(s, mu(s)) (:func:`actor_loss`), both targets follow by Polyak averaging,
   tau = 0.005. One critic, the actor updated at every step, no target-policy smoothing: DDPG, not TD3.

The TD target uses the transition's ``discount`` (0 on a true termination, 1 on a bootstrapped
truncation) and the pre-reset observation, so DDPG is right under either timeout semantics.

**Written by hand, not rejax.** rejax 0.1.3 has no DDPG; its ``TD3`` could be reduced to one (one
critic, policy delay 1, no target noise), but it hard-codes (64, 64) hidden layers, explores with
independent Gaussian noise (an OU process needs per-environment noise state in the training state),
and shares the limits listed in :mod:`mudpit.agents.sac` (truncation learnt as termination, one
learning rate where Table A3 has 1e-4 and 1e-3, no training-episode log). This file is the rewrite, in
the shape of :mod:`mudpit.agents.sac`.

**Ornstein-Uhlenbeck noise.** dx = theta (mu - x) dt + sigma dW with the time unit one control step
(dt = 1, as Lillicrap et al. used theta and sigma per step), stepped with the *exact* transition of the
process, x' = mu + (x - mu) e^(-theta) + sigma sqrt((1 - e^(-2 theta)) / (2 theta)) z, so its
stationary law is that of the continuous process, N(mu, sigma^2 / (2 theta)) (std 0.365 in action
units), with autocorrelation e^(-theta k) at lag k (a 0.67-s memory: steering and speed perturbations
long enough to move the 22-t machine, which white noise at 10 Hz would not).

**Choices where the paper is silent** (all in :class:`DDPGConfig`): ``update_to_data`` = 1/32
(16 updates of batch 128 per 512 transitions: each transition in 4 minibatch samples on average, the
same replay ratio as SAC's default; one DDPG update, batch 128 through one critic and a deterministic
actor, is ~0.6 GFLOP, a third of SAC's, see :mod:`mudpit.agents.sac`), ``num_envs`` = 32 and
``rollout_steps`` = 16 as SAC, ``learning_starts`` = 5,000 (CleanRL's), Adam without gradient
clipping as SAC.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import optax

from mudpit.agents.networks import ACTION_DIM, DeterministicActor, QCritic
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
class DDPGConfig(OffPolicyConfig):
    """DDPG's hyperparameters: Table A3's values as defaults, then the documented choices."""

    # ---- Table A3
    gamma: float = 0.99
    actor_lr: float = 1e-4
    critic_lr: float = 1e-3
    tau: float = 0.005  # target smoothing coefficient (actor and critic)
    batch_size: int = 128
    buffer_size: int = 1_000_000
    ou_theta: float = 0.15  # per control step
    ou_sigma: float = 0.2  # per sqrt(control step), in action units
    # ---- where the paper is silent (module docstring)
    num_envs: int = 32
    rollout_steps: int = 16
    update_to_data: float = 1.0 / 32.0  # gradient updates per environment transition
    learning_starts: int = 5_000  # transitions of uniform random actions before the first update

    def __post_init__(self):
        check_config_ranges(
            self,
            unit=("gamma", "tau"),
            positive=("actor_lr", "critic_lr", "ou_theta", "update_to_data"),
            nonnegative=("ou_sigma",),
            counts=("buffer_size", "batch_size", "num_envs", "rollout_steps"),
            nonnegative_counts=("learning_starts",),
        )
        # a batch larger than the buffer would repeat transitions in every batch, however long it trains
        check_config_order(self, "batch_size", "buffer_size")
        off_policy_updates_per_iteration(self)


# ---- exploration noise and losses, one function each ------------------------------------------------------


def ou_noise_step(x: jax.Array, key: jax.Array, theta: float, sigma: float, mu: float = 0.0) -> jax.Array:
    """One control step (dt = 1) of the Ornstein-Uhlenbeck process dx = theta (mu - x) dt + sigma dW,
    by its exact transition: x' = mu + (x - mu) e^(-theta) + sigma sqrt((1 - e^(-2 theta)) / (2 theta)) z,
    z ~ N(0, I). Stationary law N(mu, sigma^2 / (2 theta)); lag-k autocorrelation e^(-theta k)."""
    decay = math.exp(-theta)
    scale = sigma * math.sqrt((1.0 - decay**2) / (2.0 * theta))
    return mu + (x - mu) * decay + scale * jax.random.normal(key, jnp.shape(x))


def td_target(reward, discount, next_q, gamma: float) -> jax.Array:
    """y = r + gamma d Q'(s', mu'(s')) with the target networks (Lillicrap et al. 2016, Eq. 5);
    ``next_q`` is (..., 1), the one critic; ``discount`` d is 0 on a true termination only."""
    return reward + gamma * discount * next_q[..., 0]


def critic_loss(q: jax.Array, target: jax.Array) -> jax.Array:
    """E[(Q(s, a) - y)^2], y held fixed (Lillicrap et al. 2016, Eq. 4)."""
    return jnp.mean((q[..., 0] - jax.lax.stop_gradient(target)) ** 2)


def actor_loss(q: jax.Array) -> jax.Array:
    """-E[Q(s, mu(s))]: its gradient through the critic is the deterministic policy gradient (Silver
    et al. 2014; Lillicrap et al. 2016, Eq. 6)."""
    return -jnp.mean(q[..., 0])


# ---- state ----------------------------------------------------------------------------------------------


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class DDPGState:
    actor_params: dict
    critic_params: dict
    target_actor_params: dict
    target_critic_params: dict
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    noise: jax.Array  # (num_envs, action_dim) the OU process of each environment
    buffer: ReplayBuffer
    loop: EnvLoop
    key: jax.Array


@dataclass(frozen=True)
class DDPG(ReplayShell):
    """DDPG on a :class:`~mudpit.env.functional.MudPitEnv` (see the module docstring)."""

    config: DDPGConfig = DDPGConfig()
    env: MudPitEnv = dataclasses.field(default_factory=MudPitEnv, compare=False)
    name: str = "ddpg"

    @property
    def actor(self) -> DeterministicActor:
        return DeterministicActor(ACTION_DIM)

    @property
    def critic(self) -> QCritic:
        return QCritic(num_critics=1)

    def _optimisers(self):
        return optax.adam(self.config.actor_lr), optax.adam(self.config.critic_lr)

    def init(self, key: jax.Array, env_params: EnvParams) -> DDPGState:
        c = self.config
        actor_params, critic_params, loop, key = self.init_networks(key, env_params, critic_takes_action=True)
        actor_tx, critic_tx = self._optimisers()
        return DDPGState(
            actor_params=actor_params,
            critic_params=critic_params,
            target_actor_params=actor_params,
            target_critic_params=critic_params,
            actor_opt=actor_tx.init(actor_params),
            critic_opt=critic_tx.init(critic_params),
            noise=jnp.zeros((c.num_envs, ACTION_DIM), jnp.float32),
            buffer=replay_init(dummy_transition(self.env, env_params), c.buffer_size),
            loop=loop,
            key=key,
        )

    def _collect(self, ts: DDPGState, env_params: EnvParams, key: jax.Array):
        """``rollout_steps`` vmapped steps; the transitions go into the buffer in one write afterwards
        (a write per step inside the scan would copy the whole buffer every step)."""
        c = self.config

        def one_step(carry, k):
            loop, noise = carry
            k_noise, k_uniform, k_env = jax.random.split(k, 3)
            noise = ou_noise_step(noise, k_noise, c.ou_theta, c.ou_sigma)
            action = jnp.clip(self.actor.apply(ts.actor_params, loop.obs) + noise, -1.0, 1.0)
            uniform = jax.random.uniform(k_uniform, action.shape, minval=-1.0, maxval=1.0)
            action = jnp.where(loop.env_steps < c.learning_starts, uniform, action)
            loop, transition, record = env_loop_step(self.env, loop, action, k_env, env_params)
            noise = jnp.where(transition.done[:, None], 0.0, noise)  # a new episode, a new noise path
            return (loop, noise), (dataclasses.replace(transition, info={}), record)

        (loop, noise), (traj, records) = jax.lax.scan(
            one_step, (ts.loop, ts.noise), jax.random.split(key, c.rollout_steps)
        )
        flat = jax.tree.map(lambda x: x.reshape((-1, *x.shape[2:])), traj)
        return loop, noise, replay_add(ts.buffer, flat), records

    def _gradient_step(self, ts: DDPGState, key: jax.Array) -> tuple[DDPGState, jax.Array]:
        """One update of critic, actor and both targets on one sampled minibatch."""
        c = self.config
        actor_tx, critic_tx = self._optimisers()
        mb = replay_sample(ts.buffer, key, c.batch_size)

        next_action = self.actor.apply(ts.target_actor_params, mb.next_obs)
        next_q = self.critic.apply(ts.target_critic_params, mb.next_obs, next_action)
        target = td_target(mb.reward, mb.discount, next_q, c.gamma)

        def critic_objective(params):
            return critic_loss(self.critic.apply(params, mb.obs, mb.action), target)

        q_loss, grads = jax.value_and_grad(critic_objective)(ts.critic_params)
        updates, critic_opt = critic_tx.update(grads, ts.critic_opt, ts.critic_params)
        critic_params = optax.apply_updates(ts.critic_params, updates)

        def actor_objective(params):
            return actor_loss(self.critic.apply(critic_params, mb.obs, self.actor.apply(params, mb.obs)))

        pi_loss, grads = jax.value_and_grad(actor_objective)(ts.actor_params)
        updates, actor_opt = actor_tx.update(grads, ts.actor_opt, ts.actor_params)
        actor_params = optax.apply_updates(ts.actor_params, updates)

        new_ts = dataclasses.replace(
            ts,
            actor_params=actor_params,
            critic_params=critic_params,
            target_actor_params=polyak_update(ts.target_actor_params, actor_params, c.tau),
            target_critic_params=polyak_update(ts.target_critic_params, critic_params, c.tau),
            actor_opt=actor_opt,
            critic_opt=critic_opt,
        )
        return new_ts, jnp.stack([q_loss, pi_loss, jnp.mean(target)])

    def _update(self, ts: DDPGState, key: jax.Array) -> tuple[DDPGState, dict]:
        return self.replay_updates(ts, key, ("critic_loss", "actor_loss", "q_target"))

    @functools.partial(jax.jit, static_argnums=0)
    def iteration(self, ts: DDPGState, env_params: EnvParams) -> tuple[DDPGState, IterationLog]:
        key, k_collect, k_update = jax.random.split(ts.key, 3)
        loop, noise, buffer, records = self._collect(ts, env_params, k_collect)
        ts = dataclasses.replace(ts, loop=loop, noise=noise, buffer=buffer, key=key)
        ts, scalars = self._update(ts, k_update)
        return ts, IterationLog(episodes=records, scalars=scalars)
