"""What every training algorithm shares: the vmapped environment loop, episode records, the iteration log.

An algorithm (:mod:`mudpit.agents.tampo`, ``ppo``, ``sac``, ``ddpg``) is a frozen object with

* ``name`` and ``config`` (a frozen dataclass of its hyperparameters);
* ``init(key, env_params) -> TrainState``: a pytree holding network params, optimiser states, the
  :class:`EnvLoop` (environment states, observations, episode counters) and the RNG key;
* ``iteration(train_state, env_params) -> (train_state, IterationLog)``: pure and jittable, one rollout
  chunk of ``steps_per_iteration`` environment steps over the vmapped environments plus its updates;
* ``policy`` (a :class:`~mudpit.agents.policy.Policy`, deterministic for evaluation) and
  ``policy_params(train_state)``.

The environment params (the scenario bank) are an argument of ``init`` and ``iteration``, never closed
over, so the ~120 MB bank is not baked into the compiled program. :mod:`mudpit.experiments.training.train`
vmaps seeds, scans iterations and turns the :class:`IterationLog` into the per-episode log.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any, Protocol

import jax
import jax.numpy as jnp

from mudpit.env.functional import EnvParams, EnvState, MudPitEnv


class Algorithm(Protocol):
    name: str
    config: Any

    @property
    def steps_per_iteration(self) -> int: ...

    @property
    def policy(self): ...

    def init(self, key: jax.Array, env_params: EnvParams) -> Any: ...

    def iteration(self, train_state: Any, env_params: EnvParams) -> tuple[Any, IterationLog]: ...

    def policy_params(self, train_state: Any) -> Any: ...


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class EpisodeRecord:
    """Per (step, env): whether an episode ended there and, where it did, that episode's totals."""

    finished: jax.Array  # bool
    episode_return: jax.Array  # sum of the TICR reward r_total
    length: jax.Array  # int32, control steps
    success: jax.Array  # bool
    escape_time_s: jax.Array  # length * dt for a success, NaN otherwise (A.E.T. counts successes only)
    r_tae: jax.Array  # sum of the terrain-attribute exploration reward (Fig. 14's R_TAE)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class IterationLog:
    """One iteration: the (steps, envs) episode records and per-iteration scalars (losses, alpha, ...).

    Its shape is fixed by the algorithm's config, so ``lax.scan`` can stack iterations."""

    episodes: EpisodeRecord
    scalars: dict[str, jax.Array]


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class EnvLoop:
    """The vmapped environments between steps, with their running episode sums and global counters."""

    env_state: EnvState  # leaves (num_envs, ...)
    obs: jax.Array  # (num_envs, obs_dim)
    episode_return: jax.Array  # (num_envs,) running sums of the episode in progress
    episode_length: jax.Array  # (num_envs,) int32
    episode_r_tae: jax.Array  # (num_envs,)
    env_steps: jax.Array  # () int32, environment steps taken over all envs
    episodes: jax.Array  # () int32, episodes finished over all envs


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Transition:
    """What a learner needs from one vmapped step (leaves (num_envs, ...))."""

    obs: jax.Array  # the observation the action was chosen in
    action: jax.Array
    reward: jax.Array
    # gamma's multiplier for bootstrapping from next_obs: 0 on a true termination, 1 otherwise (a
    # truncation bootstraps); the environment reports it as info["discount"], whatever its timeout mode.
    discount: jax.Array
    done: jax.Array  # the episode ended here (terminated or truncated): GAE chains stop
    next_obs: jax.Array  # the observation after the action, before the auto-reset replaced it
    info: dict[str, jax.Array]  # the context entries learners read (d_star, r_progress, ...)


#: The info entries passed on to learners (TAMPO's context signals); the rest stays in the env.
LEARNER_INFO = ("d_star", "r_progress")


def env_loop_init(env: MudPitEnv, key: jax.Array, env_params: EnvParams, num_envs: int) -> EnvLoop:
    obs, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(key, num_envs), env_params)
    zeros = jnp.zeros(num_envs, jnp.float32)
    return EnvLoop(
        env_state=state,
        obs=obs,
        episode_return=zeros,
        episode_length=jnp.zeros(num_envs, jnp.int32),
        episode_r_tae=zeros,
        env_steps=jnp.int32(0),
        episodes=jnp.int32(0),
    )


def env_loop_step(
    env: MudPitEnv, loop: EnvLoop, action: jax.Array, key: jax.Array, env_params: EnvParams
) -> tuple[EnvLoop, Transition, EpisodeRecord]:
    """Step every environment once (gymnax auto-reset), update the episode sums, record finished ones."""
    num_envs = loop.obs.shape[0]
    step = jax.vmap(env.step, in_axes=(0, 0, 0, None))
    obs, state, reward, done, info = step(jax.random.split(key, num_envs), loop.env_state, action, env_params)
    ret = loop.episode_return + reward
    length = loop.episode_length + 1
    r_tae = loop.episode_r_tae + info["r_tae"]
    record = EpisodeRecord(
        finished=done,
        episode_return=ret,
        length=length,
        success=info["success"],
        escape_time_s=jnp.where(info["success"], length * env_params.config.dt, jnp.nan),
        r_tae=r_tae,
    )
    keep = lambda x: jnp.where(done, jnp.zeros_like(x), x)  # noqa: E731
    new_loop = EnvLoop(
        env_state=state,
        obs=obs,
        episode_return=keep(ret),
        episode_length=keep(length),
        episode_r_tae=keep(r_tae),
        env_steps=loop.env_steps + num_envs,
        episodes=loop.episodes + jnp.sum(done, dtype=jnp.int32),
    )
    transition = Transition(
        obs=loop.obs,
        action=action,
        reward=reward,
        discount=info["discount"],
        done=done,
        next_obs=info["final_obs"],
        info={k: info[k] for k in LEARNER_INFO},
    )
    return new_loop, transition, record


def td_errors(reward, discount, value, next_target_value, gamma: float) -> jax.Array:
    """Eqs. (30)/(36): delta_t = r_t + gamma V'(s_t+1) - V(s_t), V' the critic (PPO) or TAMPO's Polyak
    target critic; ``discount`` (0 on a true termination) stops the bootstrap, a truncation keeps it."""
    return reward + gamma * discount * next_target_value - value


def gae(deltas: jax.Array, done: jax.Array, gamma: float, lam: float) -> jax.Array:
    """Eq. (40): A_t = sum_k (gamma lambda)^k delta_t+k, the sum stopping where an episode ended.

    ``deltas`` and ``done`` are (T, ...), time first; a reverse ``lax.scan``."""

    def back(acc, x):
        delta, d = x
        acc = delta + gamma * lam * (1.0 - d) * acc
        return acc, acc

    _, adv = jax.lax.scan(back, jnp.zeros_like(deltas[0]), (deltas, done.astype(deltas.dtype)), reverse=True)
    return adv


def clipped_surrogate(log_prob, old_log_prob, advantage, clip_eps: float) -> jax.Array:
    """PPO's L^CLIP (Schulman et al. 2017, maximised): E[min(r A, clip(r, 1 - eps, 1 + eps) A)] with
    r = pi(a|s) / pi_old(a|s). Shared by PPO and TAMPO's trust region (``TAMPOConfig.clip_eps``)."""
    ratio = jnp.exp(log_prob - old_log_prob)
    return jnp.mean(
        jnp.minimum(ratio * advantage, jnp.clip(ratio, 1.0 - clip_eps, 1.0 + clip_eps) * advantage)
    )


def check_config_ranges(
    config,
    *,
    unit=(),
    positive=(),
    nonnegative=(),
    counts=(),
    nonnegative_counts=(),
) -> None:
    """Refuse a hyperparameter outside its range with a ValueError naming the config, field and value.

    ``unit``: in [0, 1]; ``positive``: > 0; ``nonnegative``: >= 0; ``counts``: integers >= 1;
    ``nonnegative_counts``: integers >= 0. Every algorithm's config calls it from ``__post_init__``."""
    cls = type(config).__name__
    checks = (
        (unit, lambda v: 0.0 <= v <= 1.0, "in [0, 1]"),
        (positive, lambda v: v > 0.0, "> 0"),
        (nonnegative, lambda v: v >= 0.0, ">= 0"),
        (counts, lambda v: isinstance(v, int) and v >= 1, "an integer >= 1"),
        (nonnegative_counts, lambda v: isinstance(v, int) and v >= 0, "an integer >= 0"),
    )
    for names, ok, wanted in checks:
        for name in names:
            value = getattr(config, name)
            if not ok(value):
                raise ValueError(f"{cls}.{name} must be {wanted}, got {value!r}")


def check_config_order(config, *names: str, strict: bool = False) -> None:
    """Refuse fields that are out of order (``names`` from the smallest up: each <= the next, or < with
    ``strict``) with a ValueError naming the config, the fields and their values, so that a pair such
    as alpha_min above alpha_0 is refused with the config, not found out in training (or never)."""
    values = [getattr(config, name) for name in names]
    ordered = all(a < b if strict else a <= b for a, b in itertools.pairwise(values))
    if not ordered:
        relation = " < " if strict else " <= "
        shown = ", ".join(f"{name} = {value!r}" for name, value in zip(names, values, strict=True))
        raise ValueError(f"{type(config).__name__} needs {relation.join(names)}, got {shown}")


def off_policy_updates_per_iteration(config) -> int:
    """Gradient updates per iteration of a replay-based learner (SAC, DDPG): one iteration's
    ``num_envs * rollout_steps`` transitions times ``update_to_data``, which must be a whole number >= 1,
    and the iteration must fit in the replay buffer."""
    transitions = config.num_envs * config.rollout_steps
    if transitions > config.buffer_size:
        raise ValueError(f"one iteration's {transitions} transitions exceed buffer_size {config.buffer_size}")
    updates = transitions * config.update_to_data
    if abs(updates - round(updates)) > 1e-9 or round(updates) < 1:
        raise ValueError(
            f"num_envs * rollout_steps * update_to_data = {updates:g} must be a whole number >= 1 "
            "of gradient updates per iteration"
        )
    return round(updates)


def polyak_update(target, online, tau):
    """Eq. (39): psi_tgt <- (1 - tau) psi_tgt + tau psi, leaf by leaf."""
    return jax.tree.map(lambda t, o: (1.0 - tau) * t + tau * o, target, online)


@dataclass(frozen=True)
class ActorPolicy:
    """A trained actor as a :class:`~mudpit.agents.policy.Policy` for evaluation: the deterministic
    action, i.e. the actor's first output (the Gaussian's mean for a :class:`GaussianActor`, the action
    itself for a deterministic actor). ``params`` are the actor's flax params."""

    actor: Any  # a flax module (frozen, hashable)

    def init(self, key: jax.Array) -> tuple:
        return ()

    def act(self, params, pstate, obs, key, env_state=None, env_params=None):
        out = self.actor.apply(params, obs)
        return (out[0] if isinstance(out, tuple) else out), pstate
