"""DDPG: Ornstein-Uhlenbeck statistics, the TD target, one update on a fixed batch, the noisy collection."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mudpit.agents.ddpg import DDPG, DDPGConfig, critic_loss, ou_noise_step, td_target
from mudpit.agents.replay import replay_add, replay_init
from mudpit.agents.training import Transition
from mudpit.env.functional import MudPitEnv
from tests.helpers import EASY

THETA, SIGMA = 0.15, 0.2  # Table A3


@pytest.fixture(scope="module")
def ou_path():
    """(steps, chains) of the OU process from x = 0, with the first 100 steps (15 time constants) dropped."""

    def step(x, key):
        x = ou_noise_step(x, key, THETA, SIGMA)
        return x, x

    keys = jax.random.split(jax.random.key(0), 20_100)
    _, xs = jax.jit(lambda k: jax.lax.scan(step, jnp.zeros(256), k))(keys)
    return np.asarray(xs[100:], np.float64)


def test_ou_stationary_mean_and_std(ou_path):
    std = SIGMA / math.sqrt(2.0 * THETA)  # 0.365: the continuous process's stationary std, dt = 1
    # 20,000 steps x 256 chains, correlation time ~7 steps: ~7e5 effective samples
    assert abs(ou_path.mean()) < 5 * std / math.sqrt(ou_path.size / 13.0)
    assert ou_path.std() == pytest.approx(std, rel=0.01)


@pytest.mark.parametrize("lag", [1, 5, 20])
def test_ou_autocorrelation_decays_as_exp_minus_theta_lag(ou_path, lag):
    x = ou_path - ou_path.mean()
    rho = np.mean(x[lag:] * x[:-lag]) / np.mean(x * x)
    assert rho == pytest.approx(math.exp(-THETA * lag), abs=0.01)


def test_td_target_by_hand():
    y = td_target(jnp.array([1.0, -1.0]), jnp.array([0.0, 1.0]), jnp.array([[7.0], [2.0]]), gamma=0.9)
    np.testing.assert_allclose(y, [1.0, -1.0 + 0.9 * 2.0])


def test_config_refuses_impossible_values():
    with pytest.raises(ValueError, match="ou_theta"):
        DDPGConfig(ou_theta=0.0)
    with pytest.raises(ValueError, match="whole number"):
        DDPGConfig(update_to_data=1 / 1000)
    with pytest.raises(ValueError, match="DDPGConfig needs batch_size <= buffer_size"):
        DDPGConfig(num_envs=4, rollout_steps=8, buffer_size=64, batch_size=128, update_to_data=1 / 8)


# ---- on a one-scenario bank ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def env():
    return MudPitEnv(scenario_ids=(EASY,))


@pytest.fixture(scope="module")
def env_params(env):
    return env.default_params


@pytest.fixture(scope="module")
def algo(env):
    small = DDPGConfig(num_envs=4, rollout_steps=8, buffer_size=256, batch_size=32, update_to_data=1 / 8)
    return DDPG(dataclasses.replace(small, learning_starts=0), env)


@pytest.fixture(scope="module")
def state(algo, env_params):
    return algo.init(jax.random.key(0), env_params)  # eager, as train.py does: a jitted init compiles slowly


def test_one_update_reduces_td_error_raises_q_and_moves_both_targets(algo, state):
    n = algo.config.batch_size
    obs_dim = state.loop.obs.shape[-1]
    keys = jax.random.split(jax.random.key(3), 4)
    batch = Transition(
        obs=jax.random.uniform(keys[0], (n, obs_dim), minval=-1.0, maxval=1.0),
        action=jax.random.uniform(keys[1], (n, 2), minval=-1.0, maxval=1.0),
        reward=jax.random.normal(keys[2], (n,)),
        discount=(jnp.arange(n) % 4 != 0).astype(jnp.float32),
        done=jnp.arange(n) % 4 == 0,
        next_obs=jax.random.uniform(keys[3], (n, obs_dim), minval=-1.0, maxval=1.0),
        info={},
    )
    ts = dataclasses.replace(
        state, buffer=replay_add(replay_init(jax.tree.map(lambda x: x[0], batch), n), batch)
    )
    next_q = algo.critic.apply(
        ts.target_critic_params, batch.next_obs, algo.actor.apply(ts.target_actor_params, batch.next_obs)
    )
    y = td_target(batch.reward, batch.discount, next_q, algo.config.gamma)
    td = lambda critic: float(critic_loss(algo.critic.apply(critic, batch.obs, batch.action), y))  # noqa: E731
    q_of_policy = lambda actor, critic: float(  # noqa: E731
        jnp.mean(algo.critic.apply(critic, batch.obs, algo.actor.apply(actor, batch.obs)))
    )

    new, _ = jax.jit(algo._gradient_step)(ts, jax.random.key(4))
    assert td(new.critic_params) < td(ts.critic_params)
    # the deterministic policy gradient step ascends the (updated) critic
    assert q_of_policy(new.actor_params, new.critic_params) > q_of_policy(ts.actor_params, new.critic_params)
    tau = algo.config.tau
    for online, target, old in (
        (new.critic_params, new.target_critic_params, ts.target_critic_params),
        (new.actor_params, new.target_actor_params, ts.target_actor_params),
    ):
        for o, t, t0 in zip(
            jax.tree.leaves(online), jax.tree.leaves(target), jax.tree.leaves(old), strict=True
        ):
            np.testing.assert_allclose(t, (1 - tau) * t0 + tau * o, rtol=1e-6, atol=1e-7)


def test_evaluation_policy_is_the_noise_free_actor(algo, state):
    obs = state.loop.obs[0]
    action, _ = algo.policy.act(algo.policy_params(state), (), obs, jax.random.key(0))
    np.testing.assert_array_equal(action, algo.actor.apply(state.actor_params, obs))


def test_iteration_explores_with_ou_noise_inside_the_action_box(algo, state, env_params):
    c = algo.config
    ts, log = algo.iteration(state, env_params)
    assert int(ts.buffer.size) == c.num_envs * c.rollout_steps
    stored = np.asarray(ts.buffer.storage.action[: int(ts.buffer.size)])
    assert np.all(np.abs(stored) <= 1.0)
    # the initial actor is near zero (tanh head, gain 0.01): what varies is the noise, with OU's scale
    assert 0.1 < stored.std() < 0.6
    assert np.all(np.isfinite(np.asarray(ts.noise))) and np.any(np.asarray(ts.noise) != 0.0)
    for name in ("critic_loss", "actor_loss", "q_target"):
        assert np.isfinite(float(log.scalars[name])), name
