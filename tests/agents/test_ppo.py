"""PPO: Table A2's values, the clipped surrogate against hand values, one iteration on a tiny bank."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mudpit.agents.ppo import PPO, PPOConfig
from mudpit.agents.training import clipped_surrogate
from mudpit.env.functional import MudPitEnv
from tests.helpers import EASY


def test_table_a2_defaults():
    c = PPOConfig()
    assert (c.gamma, c.learning_rate, c.gae_lambda, c.clip_eps) == (0.99, 3e-4, 0.95, 0.2)
    assert (c.ent_coef, c.vf_coef, c.epochs, c.minibatch_size) == (0.01, 0.5, 10, 64)


def test_clipped_surrogate_hand_values():
    old = jnp.zeros(4)
    # ratios 1.5, 1.5, 0.5, 0.5 with advantages +1, -1, +1, -1
    log_prob = jnp.log(jnp.array([1.5, 1.5, 0.5, 0.5]))
    adv = jnp.array([1.0, -1.0, 1.0, -1.0])
    # min(r A, clip(r) A): +1.2 (clipped), -1.5 (unclipped, pessimistic), +0.5, -0.8 (clipped)
    expected = np.mean([1.2, -1.5, 0.5, -0.8])
    assert float(clipped_surrogate(log_prob, old, adv, 0.2)) == pytest.approx(expected, rel=1e-6)


def test_bad_config_is_refused():
    with pytest.raises(ValueError, match="divisible"):
        PPOConfig(num_envs=3, rollout_steps=5, minibatch_size=64)
    with pytest.raises(ValueError, match="clip_eps"):
        PPOConfig(clip_eps=1.5)
    with pytest.raises(ValueError, match="PPOConfig needs sigma_min < sigma_init < sigma_max"):
        PPOConfig(sigma_min=1.5)  # issue 36, 4: refused by the config, not when the actor is built


def test_one_iteration_updates_params_and_counts_steps():
    env = MudPitEnv(scenario_ids=(EASY,))  # the SAC and DDPG tests' pit: one settled bank for all
    params = env.default_params
    algo = PPO(PPOConfig(num_envs=4, rollout_steps=16, epochs=2, minibatch_size=32), env)
    ts = algo.init(jax.random.PRNGKey(0), params)
    new, log = algo.iteration(ts, params)
    assert int(new.loop.env_steps) == 64
    assert log.episodes.finished.shape == (16, 4)
    for v in log.scalars.values():
        assert np.isfinite(float(v))
    moved = jax.tree.map(lambda a, b: float(jnp.max(jnp.abs(a - b))), ts.params, new.params)
    assert max(jax.tree.leaves(moved)) > 0.0
    action, _ = algo.policy.act(algo.policy_params(new), (), jnp.zeros(9), jax.random.PRNGKey(1))
    assert action.shape == (2,) and bool(jnp.all(jnp.abs(action) <= 1.0))
