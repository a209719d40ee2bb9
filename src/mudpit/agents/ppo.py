"""PPO baseline (Schulman et al. 2017; the paper's Table A2), in the same shape as TAMPO.

Same actor (diagonal Gaussian, tanh mean, bounded log-std) and critic (scalar) networks and the same
Adam as TAMPO (Section 4.1: "matched network architectures and optimizers"); the same vmapped
environment loop and GAE (Eq. 40). What makes it PPO is the clipped surrogate

    L^CLIP = E[min(r_t A_t, clip(r_t, 1 - eps, 1 + eps) A_t)],  r_t = pi(a_t|s_t) / pi_old(a_t|s_t),

with a fixed entropy coefficient and the value loss weighted by ``vf_coef``, over ``epochs`` passes of
minibatches of ``minibatch_size`` samples (Table A2: 10 epochs of 64). Written here rather than taken
from rejax: rejax's PPO owns its training loop, so it cannot give the per-episode log, checkpoints that
resume mid-run, or TAMPO's exact environment-step budget. Where Table A2 is silent the choices are
Stable-Baselines3's PPO defaults (the likely implementation behind the paper's table): advantages
normalised per minibatch, no value clipping, gradient-norm clip 0.5, one Adam over actor and critic.
The rollout (``num_envs`` x ``rollout_steps``) is TAMPO's, so both see the same data per update.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import optax

from mudpit.agents.networks import (
    ACTION_DIM,
    GaussianActor,
    ValueCritic,
    gaussian_entropy,
    gaussian_log_prob,
    gaussian_sample,
)
from mudpit.agents.shells import ActorCriticShell
from mudpit.agents.training import (
    EnvLoop,
    IterationLog,
    check_config_order,
    check_config_ranges,
    clipped_surrogate,
    env_loop_step,
    gae,
    td_errors,
)
from mudpit.env.functional import EnvParams, MudPitEnv


@dataclass(frozen=True)
class PPOConfig:
    """PPO's hyperparameters: Table A2 as defaults, then the documented choices (module docstring)."""

    # ---- Table A2
    gamma: float = 0.99
    learning_rate: float = 3e-4
    gae_lambda: float = 0.95
    clip_eps: float = 0.2
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    epochs: int = 10
    minibatch_size: int = 64
    # ---- where the paper is silent
    max_grad_norm: float = 0.5
    sigma_min: float = 0.05
    sigma_max: float = 1.0
    sigma_init: float = 0.5
    num_envs: int = 128
    rollout_steps: int = 64

    def __post_init__(self):
        check_config_ranges(
            self,
            unit=("gamma", "gae_lambda", "clip_eps"),
            positive=("learning_rate", "max_grad_norm", "sigma_min"),
            nonnegative=("ent_coef", "vf_coef"),
            counts=("epochs", "minibatch_size", "num_envs", "rollout_steps"),
        )
        # the actor's sigma bound is a tanh onto [log sigma_min, log sigma_max] from sigma_init, inside
        check_config_order(self, "sigma_min", "sigma_init", "sigma_max", strict=True)
        if (self.num_envs * self.rollout_steps) % self.minibatch_size:
            raise ValueError(
                f"num_envs * rollout_steps = {self.num_envs * self.rollout_steps} is not divisible by "
                f"minibatch_size = {self.minibatch_size}"
            )


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class PPOState:
    params: dict  # {"actor": ..., "critic": ...}
    opt: optax.OptState
    loop: EnvLoop
    key: jax.Array


@dataclass(frozen=True)
class PPO(ActorCriticShell):
    config: PPOConfig = PPOConfig()
    env: MudPitEnv = dataclasses.field(default_factory=MudPitEnv, compare=False)
    name: str = "ppo"

    @property
    def actor(self) -> GaussianActor:
        c = self.config
        return GaussianActor(ACTION_DIM, c.sigma_min, c.sigma_max, c.sigma_init)

    @property
    def critic(self) -> ValueCritic:
        return ValueCritic(1)

    def policy_params(self, train_state: PPOState):
        return train_state.params["actor"]

    def _optimiser(self):
        c = self.config
        return optax.chain(optax.clip_by_global_norm(c.max_grad_norm), optax.adam(c.learning_rate))

    def init(self, key: jax.Array, env_params: EnvParams) -> PPOState:
        actor_params, critic_params, loop, key = self.init_networks(key, env_params)
        params = {"actor": actor_params, "critic": critic_params}
        return PPOState(params=params, opt=self._optimiser().init(params), loop=loop, key=key)

    def _value(self, params, obs):
        return self.critic.apply(params["critic"], obs)[..., 0]

    def _loss(self, params, mb: dict):
        c = self.config
        mean, log_std = self.actor.apply(params["actor"], mb["obs"])
        log_prob = gaussian_log_prob(mean, log_std, mb["action"])
        adv = mb["advantage"]
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        policy_loss = -clipped_surrogate(log_prob, mb["log_prob"], adv, c.clip_eps)
        entropy = gaussian_entropy(log_std).mean()
        value_loss = jnp.mean((mb["return"] - self._value(params, mb["obs"])) ** 2)
        total = policy_loss - c.ent_coef * entropy + c.vf_coef * value_loss
        scalars = {
            "actor_loss": policy_loss,
            "critic_loss": value_loss,
            "entropy": entropy,
            "sigma": jnp.exp(log_std).mean(),
        }
        return total, scalars

    def _act_and_step(self, params: dict, loop, key: jax.Array, env_params: EnvParams):
        """One step of every environment under the stochastic policy: (loop, transition, log pi(a|s),
        episode record)."""
        k_act, k_env = jax.random.split(key)
        mean, log_std = self.actor.apply(params["actor"], loop.obs)
        action = gaussian_sample(k_act, mean, log_std)
        log_prob = gaussian_log_prob(mean, log_std, action)
        loop, transition, record = env_loop_step(self.env, loop, action, k_env, env_params)
        return loop, transition, log_prob, record

    def _rollout(self, ts: PPOState, env_params: EnvParams, key: jax.Array):
        """``rollout_steps`` steps: (the state with its new loop, trajectory, log-probs, episode records,
        arrays (steps, envs, ...) shuffled into the minibatches beside the trajectory: none in PPO, the
        student's cloning samples)."""

        def one_step(loop, k):
            loop, transition, log_prob, record = self._act_and_step(ts.params, loop, k, env_params)
            return loop, (transition, log_prob, record)

        keys = jax.random.split(key, self.config.rollout_steps)
        loop, (traj, log_prob, records) = jax.lax.scan(one_step, ts.loop, keys)
        return dataclasses.replace(ts, loop=loop), traj, log_prob, records, {}

    @functools.partial(jax.jit, static_argnums=0)
    def iteration(self, ts: PPOState, env_params: EnvParams) -> tuple[PPOState, IterationLog]:
        c = self.config
        key, k_roll, k_update = jax.random.split(ts.key, 3)
        rolled, traj, log_prob, records, beside = self._rollout(ts, env_params, k_roll)
        value = self._value(ts.params, traj.obs)
        deltas = td_errors(traj.reward, traj.discount, value, self._value(ts.params, traj.next_obs), c.gamma)
        advantage = gae(deltas, traj.done, c.gamma, c.gae_lambda)
        flat = lambda x: x.reshape((-1, *x.shape[2:]))  # noqa: E731
        batch = {
            "obs": flat(traj.obs),
            "action": flat(traj.action),
            "log_prob": flat(log_prob),
            "advantage": flat(advantage),
            "return": flat(advantage + value),
            **{name: flat(x) for name, x in beside.items()},
        }
        n = batch["obs"].shape[0]
        n_mb = n // c.minibatch_size
        tx = self._optimiser()

        def grad_step(carry, mb):
            params, opt = carry
            (_, aux), grads = jax.value_and_grad(self._loss, has_aux=True)(params, mb)
            updates, opt = tx.update(grads, opt, params)
            return (optax.apply_updates(params, updates), opt), aux

        def epoch(carry, k):
            perm = jax.random.permutation(k, n)
            mbs = jax.tree.map(lambda x: x[perm].reshape((n_mb, c.minibatch_size, *x.shape[1:])), batch)
            return jax.lax.scan(grad_step, carry, mbs)

        (params, opt), aux = jax.lax.scan(epoch, (ts.params, ts.opt), jax.random.split(k_update, c.epochs))
        scalars = jax.tree.map(jnp.mean, aux)
        ts = dataclasses.replace(rolled, params=params, opt=opt, key=key)
        return ts, IterationLog(records, scalars)
