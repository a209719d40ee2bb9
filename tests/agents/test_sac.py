"""SAC: the soft TD target, the squashed-Gaussian density, automatic temperature tuning, one update on
a fixed batch, and the collect-then-learn iteration on a one-scenario bank."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from mudpit.agents.networks import QCritic, SquashedGaussianActor, squashed_gaussian_sample
from mudpit.agents.replay import replay_add, replay_init
from mudpit.agents.sac import (
    SAC,
    SACConfig,
    actor_loss,
    critic_loss,
    soft_td_target,
    temperature_loss,
)
from mudpit.agents.training import Transition
from mudpit.env.functional import MudPitEnv
from tests.helpers import EASY


def test_soft_td_target_by_hand():
    reward = jnp.array([1.0, 1.0, -2.0])
    discount = jnp.array([0.0, 1.0, 1.0])  # a termination, then two bootstrapped steps
    next_q = jnp.array([[5.0, 3.0], [5.0, 3.0], [-1.0, 4.0]])
    next_log_prob = jnp.array([0.5, 0.5, -1.0])
    y = soft_td_target(reward, discount, next_q, next_log_prob, alpha=0.2, gamma=0.9)
    # min over the twins, minus alpha log pi, discounted; nothing past a termination
    np.testing.assert_allclose(y, [1.0, 1.0 + 0.9 * (3.0 - 0.1), -2.0 + 0.9 * (-1.0 + 0.2)], rtol=1e-6)


def test_squashed_gaussian_log_prob_is_the_change_of_variables():
    mean, log_std = jnp.array([0.3, -1.2]), jnp.array([-0.5, 0.2])
    a, log_prob = squashed_gaussian_sample(jax.random.key(0), mean, log_std)
    assert np.all(np.abs(a) < 1.0)
    u = np.arctanh(np.asarray(a, np.float64))
    sigma = np.exp(np.asarray(log_std, np.float64))
    gauss = -0.5 * ((u - np.asarray(mean)) / sigma) ** 2 - np.log(sigma) - 0.5 * math.log(2 * math.pi)
    expected = np.sum(gauss - np.log(1.0 - np.tanh(u) ** 2))  # p_a(a) = p_u(u) / |da/du|
    np.testing.assert_allclose(float(log_prob), expected, rtol=1e-4)


@pytest.mark.parametrize("target_entropy", [-2.0, -4.0])
def test_temperature_tuning_drives_entropy_to_the_target(target_entropy):
    """A state-free squashed Gaussian against Q(a) = -5 |a - a*|^2, which on its own would shrink the
    policy to a point: with the learnt alpha the policy's entropy settles at the target, from above."""
    a_star = jnp.array([0.4, -0.3])
    actor_tx, alpha_tx = optax.adam(1e-2), optax.adam(1e-2)

    def step(carry, key):
        theta, log_alpha, actor_opt, alpha_opt = carry
        alpha = jnp.exp(log_alpha)

        def objective(theta):
            keys = jax.random.split(key, 512)
            a, log_prob = jax.vmap(squashed_gaussian_sample, in_axes=(0, None, None))(keys, *theta)
            q = -5.0 * jnp.sum((a - a_star) ** 2, axis=-1, keepdims=True)
            return actor_loss(log_prob, q, alpha), log_prob

        (_, log_prob), grads = jax.value_and_grad(objective, has_aux=True)(theta)
        upd, actor_opt = actor_tx.update(grads, actor_opt)
        theta = optax.apply_updates(theta, upd)
        g = jax.grad(temperature_loss)(log_alpha, log_prob, target_entropy)
        upd, alpha_opt = alpha_tx.update(g, alpha_opt)
        return (theta, optax.apply_updates(log_alpha, upd), actor_opt, alpha_opt), -jnp.mean(log_prob)

    theta = (jnp.zeros(2), jnp.zeros(2))  # sigma 1: entropy far above either target
    log_alpha = jnp.float32(math.log(0.2))
    carry = (theta, log_alpha, actor_tx.init(theta), alpha_tx.init(log_alpha))
    _, entropy = jax.jit(lambda c, k: jax.lax.scan(step, c, k))(
        carry, jax.random.split(jax.random.key(1), 6000)
    )
    assert float(entropy[0]) > target_entropy + 1.0
    assert abs(float(jnp.mean(entropy[-1000:])) - target_entropy) < 0.1


def test_config_refuses_impossible_values():
    with pytest.raises(ValueError, match="gamma"):
        SACConfig(gamma=1.5)
    with pytest.raises(ValueError, match="whole number"):
        SACConfig(num_envs=3, rollout_steps=5, update_to_data=1 / 64)
    with pytest.raises(ValueError, match="buffer_size"):
        SACConfig(buffer_size=100)
    with pytest.raises(ValueError, match="SACConfig needs batch_size <= buffer_size"):
        SACConfig(num_envs=4, rollout_steps=8, buffer_size=64, batch_size=256, update_to_data=1 / 8)
    with pytest.raises(ValueError, match="SquashedGaussianActor needs log_std_min < log_std_max"):
        SquashedGaussianActor(log_std_min=2.0, log_std_max=-5.0)
    with pytest.raises(ValueError, match="QCritic needs num_critics >= 1"):
        QCritic(num_critics=0)


# ---- on a one-scenario bank ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def env():
    return MudPitEnv(scenario_ids=(EASY,))


@pytest.fixture(scope="module")
def env_params(env):
    return env.default_params


SMALL = SACConfig(num_envs=4, rollout_steps=8, buffer_size=256, batch_size=32, update_to_data=1 / 8)


@pytest.fixture(scope="module")
def algo(env):
    return SAC(dataclasses.replace(SMALL, learning_starts=2 * 4 * 8), env)


@pytest.fixture(scope="module")
def state(algo, env_params):
    return algo.init(jax.random.key(0), env_params)  # eager, as train.py does: a jitted init compiles slowly


def fixed_batch(key, n, obs_dim):
    k_obs, k_act, k_rew, k_next = jax.random.split(key, 4)
    return Transition(
        obs=jax.random.uniform(k_obs, (n, obs_dim), minval=-1.0, maxval=1.0),
        action=jax.random.uniform(k_act, (n, 2), minval=-1.0, maxval=1.0),
        reward=jax.random.normal(k_rew, (n,)),
        discount=(jnp.arange(n) % 4 != 0).astype(jnp.float32),
        done=jnp.arange(n) % 4 == 0,
        next_obs=jax.random.uniform(k_next, (n, obs_dim), minval=-1.0, maxval=1.0),
        info={},
    )


def test_one_update_reduces_the_td_error_and_moves_the_targets_by_polyak(algo, state):
    """On a buffer holding exactly one fixed batch: the critics' TD loss against the (fixed) target drops,
    the target critics move by exactly tau toward the updated critics."""
    n = algo.config.batch_size
    batch = fixed_batch(jax.random.key(3), n, state.loop.obs.shape[-1])
    ts = dataclasses.replace(
        state, buffer=replay_add(replay_init(jax.tree.map(lambda x: x[0], batch), n), batch)
    )

    def td_loss(critic_params, ts):
        _, mean, log_std = algo.actor.apply(ts.actor_params, batch.next_obs)
        a_next, logp_next = squashed_gaussian_sample(jax.random.key(9), mean, log_std)
        next_q = algo.critic.apply(state.target_critic_params, batch.next_obs, a_next)
        y = soft_td_target(batch.reward, batch.discount, next_q, logp_next, jnp.exp(state.log_alpha), 0.99)
        return critic_loss(algo.critic.apply(critic_params, batch.obs, batch.action), y)

    new, metrics = jax.jit(algo._gradient_step)(ts, jax.random.key(4))
    assert float(td_loss(new.critic_params, ts)) < float(td_loss(ts.critic_params, ts))
    tau = algo.config.tau
    expected = jax.tree.map(lambda t, o: (1 - tau) * t + tau * o, ts.target_critic_params, new.critic_params)
    for got, want in zip(jax.tree.leaves(new.target_critic_params), jax.tree.leaves(expected), strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-7)
    assert np.all(np.isfinite(np.asarray(metrics)))
    assert float(new.log_alpha) != float(ts.log_alpha)


def test_evaluation_policy_is_the_squashed_mean(algo, state):
    obs = state.loop.obs[0]
    action, _ = algo.policy.act(algo.policy_params(state), (), obs, jax.random.key(0))
    _, mean, _ = algo.actor.apply(state.actor_params, obs)
    np.testing.assert_allclose(action, jnp.tanh(mean), rtol=1e-6)
    again, _ = algo.policy.act(algo.policy_params(state), (), obs, jax.random.key(1))
    np.testing.assert_array_equal(action, again)  # deterministic: no sampling in evaluation


def test_iteration_collects_uniform_actions_then_learns(algo, state, env_params):
    c = algo.config
    ts1, log1 = algo.iteration(state, env_params)
    assert log1.episodes.finished.shape == (c.rollout_steps, c.num_envs)
    assert int(ts1.buffer.size) == c.num_envs * c.rollout_steps == int(ts1.loop.env_steps)
    # before learning_starts: no update at all, the actor is the initial one and the losses say so
    assert all(
        np.array_equal(a, b)
        for a, b in zip(jax.tree.leaves(ts1.actor_params), jax.tree.leaves(state.actor_params), strict=True)
    )
    assert np.isnan(float(log1.scalars["critic_loss"]))
    stored = np.asarray(ts1.buffer.storage.action[: int(ts1.buffer.size)])
    assert np.all(np.abs(stored) <= 1.0) and stored.std() > 0.4  # uniform on [-1, 1]: std 0.577
    ts2, _ = algo.iteration(ts1, env_params)
    ts3, log3 = algo.iteration(ts2, env_params)  # learning_starts reached: updates run
    assert not np.array_equal(jax.tree.leaves(ts3.actor_params)[0], jax.tree.leaves(state.actor_params)[0])
    for name in ("critic_loss", "actor_loss", "alpha", "entropy"):
        assert np.isfinite(float(log3.scalars[name])), name
    assert all(np.all(np.isfinite(leaf)) for leaf in jax.tree.leaves(ts3.critic_params))
