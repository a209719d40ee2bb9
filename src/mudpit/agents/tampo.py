"""TAMPO: Terrain-Adaptive Maximum-Entropy Policy Optimization (Section 3.2, Eqs. 28-43, Table 5).

An on-policy actor-critic read top to bottom in one file, PureJaxRL style:

1. **Rollout.** ``rollout_steps`` steps of ``num_envs`` vmapped environments with actions sampled from
   the diagonal-Gaussian actor (Eq. 41); one scenario is drawn uniformly per episode by the env's reset.
   Along the way the progress indicator eta_t of every environment is updated (Eq. 32).
2. **Context-aware temperature, Eq. (35), per sample:**
   alpha_t = max(alpha_min, alpha_0 exp(-beta_H t) (1 + lambda_D D*_t - lambda_eta eta_t
   + lambda_V sigma_V,t^nor)), with D*_t the env's smoothed terrain difficulty (Eq. 17) of the state the
   action was taken in, eta_t from Eq. (32), sigma_V^nor from Eqs. (33)-(34), and t the index of the
   training episode (the number of episodes finished so far): with beta_H = 1e-4 a per-step t would
   collapse alpha to alpha_min within the first episodes, an episode index decays it by e^-1 over the
   paper's 10,000-episode budget.
3. **Critic.** TD errors against the Polyak target critic (Eq. 36) for the critic's loss (Eqs. 37-38);
   every gradient step is followed by the Polyak update tau = 0.005 (Eq. 39). The advantages are GAE
   (Eq. 40) over the online critic's TD errors (Eq. 30) by default, or the target's (Eq. 36); see
   "Which delta Eq. (40) sums" below.
4. **Actor.** The entropy-regularised policy gradient, Eqs. (42)-(43): maximise
   E[log pi(a_t|s_t) A_t + alpha_t H(pi(.|s_t))], alpha_t per sample, with its policy term held inside
   a trust region by default (below).

**The policy term is clipped (``clip_eps``), a departure from Eq. (42) as printed**: PPO's ratio
min(r A, clip(r, 1 - eps, 1 + eps) A) in place of log pi(a|s) A, the same gradient at the rollout's
policy; without it every actor collapsed onto one corner command. docs/design.md §5 tells why;
``clip_eps = None`` restores Eq. (42) as printed.

**Why sigma_V is epistemic: an ensemble of value heads.** The sample standard deviation of *one*
network's output over states (or over noisy returns) measures how much values or returns vary, which is
mostly aleatoric: the scenario, the terrain noise, the policy's own randomness. What Eq. (35) wants to
raise exploration for is the critic not yet *knowing* the value. The standard proxy is the
disagreement of an ensemble: ``num_value_heads`` linear heads on one trunk, independently initialised
and each trained on its own bootstrap resample of every minibatch (a Bernoulli(``bootstrap_p``) mask
per sample and head, as Bootstrapped DQN, Osband et al. 2016). Where data is plentiful all heads fit
the same targets and agree; on states rarely visited they keep their different initial guesses, so the
spread shrinks with data as epistemic uncertainty does, while irreducible return noise moves every
head's mean alike. Heads on a shared trunk cost almost nothing beside K separate critics. The value
used for TD errors and GAE is the ensemble mean.

**Which delta Eq. (40) sums.** Eq. (30) defines GAE's TD error with V^pi at both ends; Eq. (36)
defines the critic's TD error with the Polyak target V_tgt(s'); Eq. (40) reuses "delta" without saying
which. ``gae_next_value = "online"`` (the default) sums Eq. (30)'s, and the target enters the critic's
loss alone (Eqs. 36-39, tau as printed). ``"target"`` sums Eq. (36)'s, as TAMPO did up to the
reproduction on docs/results.md: every advantage then carries the target's lag gamma (V_tgt(s') - V(s')),
summed over sum_k (gamma lambda)^k (about 12-16 steps), which at tau = 0.005 grows to half the
advantages' own spread within 1,000 episodes. Both keep every printed value; docs/design.md §5
measures them side by side and says why the default is Eq. (30)'s.
The iteration logs what tells them apart: ``target_gap`` (the mean of V_tgt(s') - V(s') over the
rollout), ``advantage_lag`` (the mean of A_target - A_online) and the advantages' mean and std.

**Choices where the paper is silent** (all in :class:`TAMPOConfig`, measured in the README's Training
section):

* ``critic_lambda``: the critic regresses onto the lambda-return built from the Eq. (36) TD errors,
  V(s_t) + sum_k (gamma lambda)^k delta_t+k. With ``critic_lambda = 0`` that target is
  r_t + gamma V_tgt(s_t+1), i.e. exactly Eq. (37)'s squared TD error; the default 0.95 (the GAE
  lambda) propagates a reward ~20 steps per update instead of one, which the budget of a few thousand
  gradient steps needs: a one-step target behind a tau = 0.005 Polyak lag moves value information
  about one control step per ~200 updates.
* Advantages enter Eq. (42) as they are, not normalised per minibatch (PPO implementations' habit):
  Table 5's alpha range (0.2 .. 0.01) is SAC's, set against raw returns. Measured: with normalised
  advantages the entropy bonus outweighs the policy gradient, sigma sits at sigma_max from the first
  iterations and the training success rate stays flat (~55 % over 1.1 M steps on the training set,
  ``benchmarks/tampo_choices.py ... normalize_advantages=True``).
* ``epochs = 2`` passes over each rollout in ``minibatches = 8`` steps. Measured without the trust
  region, a second pass learned faster per environment step than one (success 0.65 / 0.62 vs
  0.60 / 0.58 at 197k / 393k steps, ``benchmarks/tampo_choices.py``); with it, the importance ratio
  corrects the later steps for the data having come from the rollout's policy.
* eta_t restarts at 0 with every episode (it tracks progress in *this* pit); rho_eta = 0.9 (a ~1-s
  window, the same smoothing as the paper's rho_D for D*_t).
* sigma_min = 0.05 of the action's half range (the paper gives the floor, not its value), sigma_max = 1.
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
    Transition,
    check_config_order,
    check_config_ranges,
    clipped_surrogate,
    env_loop_step,
    gae,
    polyak_update,
    td_errors,
)
from mudpit.env.functional import EnvParams, MudPitEnv
from mudpit.options import TAMPO_VARIANTS

#: Which critic gives V(s') in the TD errors that GAE sums (module docstring, "Which delta Eq. (40) sums").
GAE_NEXT_VALUES = ("target", "online")


@dataclass(frozen=True)
class TAMPOConfig:
    """TAMPO's hyperparameters: Table 5's values as defaults, then the documented choices."""

    # ---- Table 5
    gamma: float = 0.99
    actor_lr: float = 3e-4  # eta_theta, Adam
    critic_lr: float = 1e-3  # eta_psi, Adam
    gae_lambda: float = 0.95  # Eq. (40)
    alpha_0: float = 0.2  # initial entropy coefficient, Eq. (35)
    beta_h: float = 1e-4  # time-decay rate per training episode, Eq. (35)
    alpha_min: float = 0.01  # lower bound of alpha, Eq. (35)
    lambda_d: float = 0.5  # weight of terrain difficulty D*_t
    lambda_eta: float = 0.2  # weight of progress efficacy eta_t
    lambda_v: float = 0.3  # weight of value uncertainty sigma_V^nor
    tau: float = 0.005  # Polyak factor, Eq. (39)
    # ---- where the paper is silent (module docstring)
    clip_eps: float | None = 0.2  # trust region on Eq. (42)'s policy term; None: Eq. (42) as printed
    rho_eta: float = 0.9  # EMA weight of Eq. (32)
    fixed_alpha: float | None = None  # the fixed-alpha ablation: this alpha for every sample
    critic_lambda: float = 0.95  # 0 gives Eq. (37)'s one-step TD target exactly
    num_value_heads: int = 5  # ensemble size for sigma_V
    bootstrap_p: float = 0.5  # per-head inclusion probability of a sample
    sigma_min: float = 0.05
    sigma_max: float = 1.0
    sigma_init: float = 0.5
    num_envs: int = 128
    rollout_steps: int = 64
    epochs: int = 2
    minibatches: int = 8
    max_grad_norm: float = 0.5
    normalize_advantages: bool = False
    # V(s') in the TD errors GAE sums (Eq. 40): "online" Eq. (30)'s V^pi, "target" Eq. (36)'s V_tgt
    gae_next_value: str = "online"

    def __post_init__(self):
        check_config_ranges(
            self,
            unit=("gamma", "gae_lambda", "critic_lambda", "rho_eta", "tau"),
            positive=("actor_lr", "critic_lr", "alpha_0", "alpha_min", "max_grad_norm", "sigma_min"),
            nonnegative=("beta_h", "lambda_d", "lambda_eta", "lambda_v"),  # Eq. (35)'s coefficients
            counts=("num_value_heads", "num_envs", "rollout_steps", "epochs", "minibatches"),
        )
        if self.clip_eps is not None and not 0.0 < self.clip_eps < 1.0:
            raise ValueError(f"TAMPOConfig.clip_eps must be in (0, 1) or None, got {self.clip_eps!r}")
        if self.fixed_alpha is not None and not self.fixed_alpha > 0.0:
            raise ValueError(f"TAMPOConfig.fixed_alpha must be > 0 or None, got {self.fixed_alpha!r}")
        if not 0.0 < self.bootstrap_p <= 1.0:
            raise ValueError(f"TAMPOConfig.bootstrap_p must be in (0, 1], got {self.bootstrap_p!r}")
        if self.gae_next_value not in GAE_NEXT_VALUES:
            raise ValueError(
                f"TAMPOConfig.gae_next_value must be one of {', '.join(GAE_NEXT_VALUES)}, "
                f"got {self.gae_next_value!r}"
            )
        # alpha decays from alpha_0 towards its floor alpha_min (Eq. 35); the actor's sigma bound is a
        # tanh onto [log sigma_min, log sigma_max] that starts at sigma_init, strictly inside
        check_config_order(self, "alpha_min", "alpha_0")
        check_config_order(self, "sigma_min", "sigma_init", "sigma_max", strict=True)
        if self.num_value_heads < 2 and self.lambda_v > 0.0:
            raise ValueError("sigma_V needs an ensemble: num_value_heads >= 2 when lambda_v > 0")
        if (self.num_envs * self.rollout_steps) % self.minibatches:
            raise ValueError(
                f"num_envs * rollout_steps = {self.num_envs * self.rollout_steps} is not divisible by "
                f"minibatches = {self.minibatches}"
            )


#: The ablations of Section 4.4 as config overrides (``mudpit train --variant``), kept in
#: :mod:`mudpit.options` so that the command line lists them without importing this module.
VARIANTS = TAMPO_VARIANTS


def variant_config(variant: str, config: TAMPOConfig = TAMPOConfig()) -> TAMPOConfig:
    if variant not in VARIANTS:
        raise ValueError(f"unknown TAMPO variant {variant!r}; valid variants: {', '.join(VARIANTS)}")
    return dataclasses.replace(config, **VARIANTS[variant])


# ---- the paper's equations, one function each ----------------------------------------------------------


def progress_indicator(eta_prev: jax.Array, r_progress: jax.Array, rho_eta: float) -> jax.Array:
    """Eq. (32): eta_t = rho_eta eta_{t-1} + (1 - rho_eta) max(0, r_progress,t)."""
    return rho_eta * eta_prev + (1.0 - rho_eta) * jnp.maximum(0.0, r_progress)


def normalized_value_uncertainty(sigma_v: jax.Array, sigma_v_max: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Eqs. (33)-(34) over a time-ordered sequence: sigma_V^max <- max(sigma_V^max, sigma_V,t) step by
    step, sigma_V,t^nor = sigma_V,t / sigma_V^max. ``sigma_v`` is (T, N): the max runs over time and the
    envs of each step. Returns (sigma_nor (T, N), the new running max)."""
    running = jnp.maximum(jax.lax.cummax(jnp.max(sigma_v, axis=1)), sigma_v_max)
    return sigma_v / jnp.maximum(running, 1e-12)[:, None], running[-1]


def context_temperature(
    episode_index: jax.Array,
    d_star: jax.Array,
    eta: jax.Array,
    sigma_v_nor: jax.Array,
    config: TAMPOConfig,
) -> jax.Array:
    """Eq. (35): alpha_t = max(alpha_min, alpha_0 e^(-beta_H t) (1 + lambda_D D*_t - lambda_eta eta_t
    + lambda_V sigma_V,t^nor)); ``config.fixed_alpha`` replaces it by a constant (the ablation)."""
    if config.fixed_alpha is not None:
        return jnp.full(jnp.shape(d_star), config.fixed_alpha, jnp.float32)
    context = 1.0 + config.lambda_d * d_star - config.lambda_eta * eta + config.lambda_v * sigma_v_nor
    return jnp.maximum(config.alpha_min, config.alpha_0 * jnp.exp(-config.beta_h * episode_index) * context)


def actor_objective(log_prob, advantage, entropy, alpha, old_log_prob=None, clip_eps=None) -> jax.Array:
    """Eq. (42): J(theta) = E[log pi(a_t|s_t) A_t + alpha_t H(pi(.|s_t))] (maximised). With ``clip_eps``
    the policy term is PPO's clipped ratio against ``old_log_prob`` (the rollout policy's), whose
    gradient at theta_old is Eq. (42)'s (module docstring); the entropy term is unchanged."""
    if clip_eps is None:
        return jnp.mean(log_prob * advantage + alpha * entropy)
    return clipped_surrogate(log_prob, old_log_prob, advantage, clip_eps) + jnp.mean(alpha * entropy)


def drive_straight_diagnostics(alpha, steer_mean, advantage, target_gap, advantage_lag) -> dict:
    """What a rollout says about why a policy settles on the straight climb (docs/design.md §5): alpha's
    spread over samples (Eq. 35 per sample), the spread of the mean steering command across the visited
    states (0 for a policy that steers the same everywhere), the advantages' mean and std, the mean
    lag of the Polyak target behind the online critic at s' and the mean advantage bias it makes."""
    return {
        "alpha_std": alpha.std(),
        "alpha_p10": jnp.percentile(alpha, 10.0),
        "alpha_p90": jnp.percentile(alpha, 90.0),
        "steer_mean_abs": jnp.abs(steer_mean).mean(),
        "steer_mean_std": steer_mean.std(),
        "advantage_mean": advantage.mean(),
        "advantage_std": advantage.std(),
        "target_gap": target_gap.mean(),
        "advantage_lag": advantage_lag.mean(),
    }


# ---- state ----------------------------------------------------------------------------------------------


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class TAMPOState:
    actor_params: dict
    critic_params: dict
    target_critic_params: dict
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    loop: EnvLoop
    eta: jax.Array  # (num_envs,) Eq. (32) of each environment's episode in progress
    sigma_v_max: jax.Array  # () Eq. (34)'s running maximum
    key: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class _Batch:
    obs: jax.Array
    action: jax.Array
    log_prob: jax.Array  # under the rollout's actor, for the trust region
    advantage: jax.Array
    value_target: jax.Array
    alpha: jax.Array
    head_mask: jax.Array  # (num_value_heads,) bootstrap inclusion of this sample per head


@dataclass(frozen=True)
class TAMPO(ActorCriticShell):
    """TAMPO on a :class:`~mudpit.env.functional.MudPitEnv` (see the module docstring)."""

    config: TAMPOConfig = TAMPOConfig()
    env: MudPitEnv = dataclasses.field(default_factory=MudPitEnv, compare=False)
    name: str = "tampo"

    @property
    def actor(self) -> GaussianActor:
        c = self.config
        return GaussianActor(ACTION_DIM, c.sigma_min, c.sigma_max, c.sigma_init)

    @property
    def critic(self) -> ValueCritic:
        return ValueCritic(self.config.num_value_heads)

    def _optimisers(self):
        c = self.config
        clip = optax.clip_by_global_norm(c.max_grad_norm)
        return optax.chain(clip, optax.adam(c.actor_lr)), optax.chain(clip, optax.adam(c.critic_lr))

    def init(self, key: jax.Array, env_params: EnvParams) -> TAMPOState:
        actor_params, critic_params, loop, key = self.init_networks(key, env_params)
        actor_tx, critic_tx = self._optimisers()
        return TAMPOState(
            actor_params=actor_params,
            critic_params=critic_params,
            target_critic_params=critic_params,
            actor_opt=actor_tx.init(actor_params),
            critic_opt=critic_tx.init(critic_params),
            loop=loop,
            eta=jnp.zeros(self.config.num_envs, jnp.float32),
            sigma_v_max=jnp.float32(0.0),
            key=key,
        )

    def _rollout(self, ts: TAMPOState, env_params: EnvParams, key: jax.Array):
        c = self.config

        def one_step(carry, k):
            loop, eta = carry
            k_act, k_env = jax.random.split(k)
            mean, log_std = self.actor.apply(ts.actor_params, loop.obs)
            action = gaussian_sample(k_act, mean, log_std)
            context = {
                "log_prob": gaussian_log_prob(mean, log_std, action),
                "d_star": loop.env_state.reward.d_star,  # D*_t of the state the action is taken in
                "eta": eta,
                "episode_index": jnp.broadcast_to(loop.episodes, eta.shape),
                "steer_mean": mean[..., 0],  # the actor's mean steering (action axis 0, Eq. 10)
            }
            loop, transition, record = env_loop_step(self.env, loop, action, k_env, env_params)
            eta_next = progress_indicator(eta, transition.info["r_progress"], c.rho_eta)
            eta_next = jnp.where(transition.done, 0.0, eta_next)
            return (loop, eta_next), (transition, context, record)

        (loop, eta), (traj, context, records) = jax.lax.scan(
            one_step, (ts.loop, ts.eta), jax.random.split(key, c.rollout_steps)
        )
        return loop, eta, traj, context, records

    def _batch(self, ts: TAMPOState, traj: Transition, context: dict, key: jax.Array):
        """Values, TD errors, GAE, sigma_V and alpha for a whole rollout, evaluated batched."""
        c = self.config
        heads = self.critic.apply(ts.critic_params, traj.obs)  # (T, N, K)
        value = heads.mean(-1)
        next_target = self.critic.apply(ts.target_critic_params, traj.next_obs).mean(-1)
        next_online = self.critic.apply(ts.critic_params, traj.next_obs).mean(-1)
        deltas = td_errors(traj.reward, traj.discount, value, next_target, c.gamma)  # Eq. (36)
        online_deltas = td_errors(traj.reward, traj.discount, value, next_online, c.gamma)  # Eq. (30)
        target_advantage = gae(deltas, traj.done, c.gamma, c.gae_lambda)
        online_advantage = gae(online_deltas, traj.done, c.gamma, c.gae_lambda)
        advantage = target_advantage if c.gae_next_value == "target" else online_advantage
        value_target = value + gae(deltas, traj.done, c.gamma, c.critic_lambda)
        sigma_v = heads.std(-1, ddof=1) if c.num_value_heads > 1 else jnp.zeros_like(value)
        sigma_nor, sigma_v_max = normalized_value_uncertainty(sigma_v, ts.sigma_v_max)
        alpha = context_temperature(context["episode_index"], context["d_star"], context["eta"], sigma_nor, c)
        head_mask = jax.random.bernoulli(key, c.bootstrap_p, (*value.shape, c.num_value_heads))
        flat = lambda x: x.reshape((-1, *x.shape[2:]))  # noqa: E731
        batch = _Batch(
            obs=flat(traj.obs),
            action=flat(traj.action),
            log_prob=flat(context["log_prob"]),
            advantage=flat(advantage),
            value_target=flat(value_target),
            alpha=flat(alpha),
            head_mask=flat(head_mask.astype(jnp.float32)),
        )
        diagnostics = {
            "alpha": alpha.mean(),
            "sigma_v_nor": sigma_nor.mean(),
            "eta": context["eta"].mean(),
            "d_star": context["d_star"].mean(),
            **drive_straight_diagnostics(
                alpha,
                context["steer_mean"],
                advantage,
                next_target - next_online,
                target_advantage - online_advantage,
            ),
        }
        return batch, sigma_v_max, diagnostics

    def _losses(self, actor_params, critic_params, mb: _Batch):
        c = self.config
        mean, log_std = self.actor.apply(actor_params, mb.obs)
        log_prob = gaussian_log_prob(mean, log_std, mb.action)
        entropy = gaussian_entropy(log_std)
        adv = mb.advantage
        if c.normalize_advantages:
            adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        actor_loss = -actor_objective(log_prob, adv, entropy, mb.alpha, mb.log_prob, c.clip_eps)
        heads = self.critic.apply(critic_params, mb.obs)
        # Eq. (37) per head on its bootstrap resample (the head mask), averaged over the ensemble.
        sq = mb.head_mask * (mb.value_target[:, None] - heads) ** 2
        critic_loss = jnp.sum(sq) / jnp.maximum(jnp.sum(mb.head_mask), 1.0)
        return actor_loss, critic_loss, entropy.mean(), jnp.exp(log_std).mean()

    def _update(self, ts: TAMPOState, batch: _Batch, key: jax.Array):
        c = self.config
        actor_tx, critic_tx = self._optimisers()
        n = batch.obs.shape[0]
        mb_size = n // c.minibatches

        def grad_step(params_opt, mb):
            actor_params, critic_params, target, actor_opt, critic_opt = params_opt

            def total(ap, cp):
                a_loss, c_loss, ent, sig = self._losses(ap, cp, mb)
                return a_loss + c_loss, (a_loss, c_loss, ent, sig)

            (_, aux), (g_actor, g_critic) = jax.value_and_grad(total, argnums=(0, 1), has_aux=True)(
                actor_params, critic_params
            )
            upd, actor_opt = actor_tx.update(g_actor, actor_opt, actor_params)
            actor_params = optax.apply_updates(actor_params, upd)
            upd, critic_opt = critic_tx.update(g_critic, critic_opt, critic_params)
            critic_params = optax.apply_updates(critic_params, upd)
            target = polyak_update(target, critic_params, c.tau)  # Eq. (39), after every critic step
            return (actor_params, critic_params, target, actor_opt, critic_opt), jnp.stack(aux)

        def epoch(params_opt, k):
            perm = jax.random.permutation(k, n)
            shuffled = jax.tree.map(lambda x: x[perm].reshape((c.minibatches, mb_size, *x.shape[1:])), batch)
            return jax.lax.scan(grad_step, params_opt, shuffled)

        start = (ts.actor_params, ts.critic_params, ts.target_critic_params, ts.actor_opt, ts.critic_opt)
        final, aux = jax.lax.scan(epoch, start, jax.random.split(key, c.epochs))
        means = aux.reshape(-1, 4).mean(0)
        losses = {"actor_loss": means[0], "critic_loss": means[1], "entropy": means[2], "sigma": means[3]}
        return final, losses

    @functools.partial(jax.jit, static_argnums=0)
    def iteration(self, ts: TAMPOState, env_params: EnvParams) -> tuple[TAMPOState, IterationLog]:
        key, k_roll, k_mask, k_update = jax.random.split(ts.key, 4)
        loop, eta, traj, context, records = self._rollout(ts, env_params, k_roll)
        batch, sigma_v_max, diagnostics = self._batch(ts, traj, context, k_mask)
        updated, losses = self._update(ts, batch, k_update)
        actor_params, critic_params, target, actor_opt, critic_opt = updated
        new_ts = TAMPOState(
            actor_params=actor_params,
            critic_params=critic_params,
            target_critic_params=target,
            actor_opt=actor_opt,
            critic_opt=critic_opt,
            loop=loop,
            eta=eta,
            sigma_v_max=sigma_v_max,
            key=key,
        )
        return new_ts, IterationLog(episodes=records, scalars={**losses, **diagnostics})
