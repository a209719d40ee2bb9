"""TAMPO's equations against hand-computed values, its networks' bounds and its ablation switches."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mudpit.agents.networks import GaussianActor, ValueCritic, gaussian_entropy, gaussian_log_prob
from mudpit.agents.tampo import (
    VARIANTS,
    TAMPOConfig,
    actor_objective,
    context_temperature,
    normalized_value_uncertainty,
    progress_indicator,
    variant_config,
)
from mudpit.agents.training import gae, polyak_update, td_errors

CFG = TAMPOConfig()


def test_table5_defaults():
    c = CFG
    assert (c.gamma, c.actor_lr, c.critic_lr, c.gae_lambda) == (0.99, 3e-4, 1e-3, 0.95)
    assert (c.alpha_0, c.beta_h, c.alpha_min) == (0.2, 1e-4, 0.01)
    assert (c.lambda_d, c.lambda_eta, c.lambda_v, c.tau) == (0.5, 0.2, 0.3, 0.005)


@pytest.mark.parametrize(
    "t, d_star, eta, sigma, expected",
    [
        # 0.2 * (1 + 0.5*0.6 - 0.2*0.5 + 0.3*0.4) = 0.2 * 1.32
        (0, 0.6, 0.5, 0.4, 0.264),
        # the time decay over training episodes: e^(-1e-4 * 5000) = e^-0.5
        (5000, 0.6, 0.5, 0.4, 0.264 * math.exp(-0.5)),
        # plain alpha_0 without context
        (0, 0.0, 0.0, 0.0, 0.2),
        # strong progress drives the bracket negative: the alpha_min clamp
        (0, 0.6, 10.0, 0.4, 0.01),
        # decayed below alpha_min: 0.2 * e^-5 * 1 = 0.00135 -> 0.01
        (50000, 0.0, 0.0, 0.0, 0.01),
    ],
)
def test_eq35_context_temperature(t, d_star, eta, sigma, expected):
    alpha = context_temperature(
        jnp.float32(t), jnp.float32(d_star), jnp.float32(eta), jnp.float32(sigma), CFG
    )
    assert float(alpha) == pytest.approx(expected, rel=1e-5)


def test_eq35_is_per_sample():
    d_star = jnp.array([0.0, 0.5, 1.0])
    alpha = context_temperature(jnp.zeros(3), d_star, jnp.zeros(3), jnp.zeros(3), CFG)
    np.testing.assert_allclose(alpha, 0.2 * (1 + 0.5 * d_star), rtol=1e-6)


@pytest.mark.parametrize(
    "variant, signal", [("no-terrain", "d_star"), ("no-progress", "eta"), ("no-uncertainty", "sigma")]
)
def test_each_ablation_removes_its_term(variant, signal):
    base = {"d_star": 0.2, "eta": 0.3, "sigma": 0.1}
    moved = {**base, signal: base[signal] + 0.5}

    def alpha(cfg, s):
        return float(context_temperature(jnp.float32(100), s["d_star"], s["eta"], s["sigma"], cfg))

    full, ablated = variant_config("full"), variant_config(variant)
    assert alpha(full, moved) != pytest.approx(alpha(full, base))  # the full rule reads the signal ...
    assert alpha(ablated, moved) == pytest.approx(alpha(ablated, base))  # ... the variant does not
    others = [k for k in base if k != signal]  # and keeps the other two
    for other in others:
        assert alpha(ablated, {**base, other: base[other] + 0.5}) != pytest.approx(alpha(ablated, base))


def test_fixed_alpha_ignores_context_and_time():
    cfg = variant_config("fixed-alpha")
    alpha = context_temperature(jnp.array([0.0, 9000.0]), jnp.array([0.0, 1.0]), jnp.array([5.0, 0.0]),
                                jnp.array([0.0, 1.0]), cfg)  # fmt: skip
    np.testing.assert_allclose(alpha, VARIANTS["fixed-alpha"]["fixed_alpha"])
    assert VARIANTS["fixed-alpha"]["fixed_alpha"] == pytest.approx(0.2 * (1 - math.exp(-1)), abs=1e-3)


def test_unknown_variant_and_bad_config_are_refused():
    with pytest.raises(ValueError, match="valid variants"):
        variant_config("no-such")
    with pytest.raises(ValueError, match="alpha_min"):
        TAMPOConfig(alpha_min=0.0)
    with pytest.raises(ValueError, match="ensemble"):
        TAMPOConfig(num_value_heads=1)
    with pytest.raises(ValueError, match="clip_eps"):
        TAMPOConfig(clip_eps=0.0)
    with pytest.raises(ValueError, match="divisible"):
        TAMPOConfig(num_envs=3, rollout_steps=3, minibatches=2)


def test_fields_that_bound_each_other_are_checked_with_the_config():
    """Issue 36, 4: alpha_min above alpha_0 trained; sigma_min above sigma_max passed the config and was
    refused only when the actor was built."""
    assert TAMPOConfig(alpha_min=0.2, alpha_0=0.2).alpha_min == 0.2  # a constant alpha is fine
    with pytest.raises(ValueError, match=r"TAMPOConfig needs alpha_min <= alpha_0, got alpha_min = 0.5"):
        TAMPOConfig(alpha_min=0.5)
    for bad in ({"sigma_min": 2.0}, {"sigma_init": 1.0}, {"sigma_init": 0.01}, {"sigma_max": 0.3}):
        with pytest.raises(ValueError, match="TAMPOConfig needs sigma_min < sigma_init < sigma_max"):
            TAMPOConfig(**bad)
    with pytest.raises(ValueError, match="GaussianActor needs 0 < sigma_min < sigma_init < sigma_max"):
        GaussianActor(sigma_min=0.5, sigma_max=0.4, sigma_init=0.45)  # on construction, not on init
    with pytest.raises(ValueError, match="ValueCritic needs num_heads >= 1"):
        ValueCritic(num_heads=0)


def test_eq42_objective_hand_values_and_its_trust_region():
    log_prob = jnp.log(jnp.array([1.5, 0.5]))  # ratios 1.5 and 0.5 against old log-probs 0
    old = jnp.zeros(2)
    adv, entropy, alpha = jnp.array([1.0, -1.0]), jnp.array([2.0, 3.0]), jnp.array([0.1, 0.2])
    bonus = (0.1 * 2.0 + 0.2 * 3.0) / 2
    eq42 = (math.log(1.5) * 1.0 + math.log(0.5) * -1.0) / 2 + bonus
    assert float(actor_objective(log_prob, adv, entropy, alpha)) == pytest.approx(eq42, rel=1e-6)
    # clipped: min(1.5, 1.2) * 1 = 1.2 and min(-0.5, -0.8) = -0.8; the entropy term untouched
    clipped = (1.2 - 0.8) / 2 + bonus
    got = actor_objective(log_prob, adv, entropy, alpha, old, clip_eps=0.2)
    assert float(got) == pytest.approx(clipped, rel=1e-6)


def test_trust_region_gradient_is_eq42s_at_the_rollout_policy():
    """At theta_old (r = 1) the clipped objective's gradient equals Eq. (42)'s, so the trust region
    only bounds how far the later minibatch steps move the policy; beyond 1 + eps it passes none."""
    adv, entropy, alpha = jnp.array([1.0, -2.0, 0.5]), jnp.ones(3), jnp.full(3, 0.1)
    old = jnp.log(jnp.array([0.3, 0.2, 0.4]))
    eq42 = jax.grad(lambda lp: actor_objective(lp, adv, entropy, alpha))(old)
    clipped = jax.grad(lambda lp: actor_objective(lp, adv, entropy, alpha, old, 0.2))(old)
    np.testing.assert_allclose(clipped, eq42, rtol=1e-6)
    moved = old + jnp.log(1.5)  # every ratio 1.5: a positive advantage gains nothing more
    g = jax.grad(lambda lp: actor_objective(lp, adv, entropy, alpha, old, 0.2))(moved)
    assert float(g[0]) == 0.0 and float(g[2]) == 0.0 and float(g[1]) < 0.0


def test_eq32_progress_indicator():
    eta = progress_indicator(jnp.float32(2.0), jnp.float32(5.0), 0.9)
    assert float(eta) == pytest.approx(0.9 * 2.0 + 0.1 * 5.0)
    # backward motion (negative r_progress) only decays eta: max(0, r_progress)
    assert float(progress_indicator(jnp.float32(2.0), jnp.float32(-7.0), 0.9)) == pytest.approx(1.8)


def test_eqs33_34_running_max_normalisation():
    sigma = jnp.array([[1.0, 2.0], [0.5, 0.5], [4.0, 1.0]])  # (T, N)
    nor, new_max = normalized_value_uncertainty(sigma, jnp.float32(3.0))
    # running max over time and envs: 3 (prior), 3, 4
    expected = np.array([[1 / 3, 2 / 3], [0.5 / 3, 0.5 / 3], [1.0, 0.25]])
    np.testing.assert_allclose(nor, expected, rtol=1e-6)
    assert float(new_max) == 4.0
    assert float(jnp.max(nor)) <= 1.0


def _gae_reference(deltas, dones, gamma, lam):
    """Plain-Python Eq. (40), one environment: sum_k (gamma lambda)^k delta_{t+k} up to the episode end."""
    out = [0.0] * len(deltas)
    for t in range(len(deltas)):
        acc, factor = 0.0, 1.0
        for k in range(t, len(deltas)):
            acc += factor * deltas[k]
            if dones[k]:
                break
            factor *= gamma * lam
        out[t] = acc
    return out


def test_eq40_gae_matches_plain_python():
    rng = np.random.default_rng(0)
    deltas = rng.normal(size=(12, 3)).astype(np.float32)
    dones = rng.random((12, 3)) < 0.25
    got = np.asarray(gae(jnp.asarray(deltas), jnp.asarray(dones), 0.99, 0.95))
    for env in range(3):
        ref = _gae_reference(list(deltas[:, env]), list(dones[:, env]), 0.99, 0.95)
        np.testing.assert_allclose(got[:, env], ref, rtol=1e-5, atol=1e-6)


def test_eq36_td_error_bootstraps_only_where_discount_says():
    reward, value, next_v = jnp.float32(1.0), jnp.float32(2.0), jnp.float32(10.0)
    assert float(td_errors(reward, 1.0, value, next_v, 0.99)) == pytest.approx(1.0 + 9.9 - 2.0)  # truncation
    assert float(td_errors(reward, 0.0, value, next_v, 0.99)) == pytest.approx(1.0 - 2.0)  # termination


def test_eq39_polyak_update():
    target = {"w": jnp.array([0.0, 1.0]), "b": jnp.float32(2.0)}
    online = {"w": jnp.array([1.0, 1.0]), "b": jnp.float32(0.0)}
    new = polyak_update(target, online, 0.005)
    np.testing.assert_allclose(new["w"], [0.005, 1.0])
    assert float(new["b"]) == pytest.approx(2.0 * 0.995)
    copied = polyak_update(target, online, 1.0)
    np.testing.assert_allclose(copied["w"], online["w"])


def test_actor_sigma_bounds_and_tanh_mean_hold_for_extreme_weights():
    actor = GaussianActor(sigma_min=0.05, sigma_max=1.0)
    params = actor.init(jax.random.PRNGKey(0), jnp.zeros(9))
    huge = jax.tree.map(lambda x: x * 1e3, params)
    obs = jax.random.normal(jax.random.PRNGKey(1), (64, 9)) * 10
    for p in (params, huge):
        mean, log_std = actor.apply(p, obs)
        assert mean.shape == (64, 2) and bool(jnp.all(jnp.abs(mean) <= 1.0))
        sigma = jnp.exp(log_std)
        assert bool(jnp.all(sigma >= 0.05 * (1 - 1e-5))) and bool(jnp.all(sigma <= 1.0 + 1e-6))
    _, log_std0 = actor.apply(params, obs)
    np.testing.assert_allclose(jnp.exp(log_std0), 0.5, rtol=0.05)  # sigma_init


def test_networks_have_the_paper_topology():
    critic = ValueCritic(num_heads=5)
    params = critic.init(jax.random.PRNGKey(0), jnp.zeros(9))
    kernels = sorted(p["kernel"].shape for p in jax.tree.leaves(params, is_leaf=lambda x: "kernel" in x))
    assert kernels == sorted([(9, 400), (400, 300), (300, 200), (200, 100), (100, 5)])


def test_gaussian_log_prob_and_entropy():
    mean, log_std = jnp.array([0.1, -0.3]), jnp.log(jnp.array([0.5, 0.2]))
    a = jnp.array([0.4, 0.0])
    ref = jax.scipy.stats.norm.logpdf(a, mean, jnp.exp(log_std)).sum()
    assert float(gaussian_log_prob(mean, log_std, a)) == pytest.approx(float(ref), rel=1e-6)
    ref_h = sum(0.5 * math.log(2 * math.pi * math.e * s**2) for s in (0.5, 0.2))
    assert float(gaussian_entropy(log_std)) == pytest.approx(ref_h, rel=1e-6)


def test_variants_config_roundtrip():
    for name, overrides in VARIANTS.items():
        cfg = variant_config(name)
        for k, v in overrides.items():
            assert getattr(cfg, k) == v
        assert dataclasses.replace(cfg) == cfg


# ---- learning ---------------------------------------------------------------------------------------------

#: Easy training scenarios: the highest adhesion, the widest pits, the shallowest depths.
EASY = (
    "train-mu0.70-b5.0-d0.08",
    "train-mu0.70-b4.5-d0.08",
    "train-mu0.65-b5.0-d0.08",
    "train-mu0.70-b5.0-d0.16",
)
#: The policy first escapes all four at iteration 4 (seed 0, checked on this CPU; it escapes all four at
#: iterations 4, 5 and 6 too): the default run trains 6, two iterations beyond; the slow run 12.
LEARN_ITERATIONS, LEARN_ITERATIONS_SLOW = 6, 12


def _trained_against_random(iterations, repeats):
    """(trained, random) success rates on the four easy pits after ``iterations`` of TAMPO (seed 0), each
    pit evaluated ``repeats`` times with one key."""
    from mudpit.agents.policy import RandomPolicy
    from mudpit.agents.tampo import TAMPO
    from mudpit.env.functional import MudPitEnv
    from mudpit.experiments.evaluation.rollout import run_episodes

    env = MudPitEnv(scenario_ids=EASY)
    params = env.default_params
    algo = TAMPO(TAMPOConfig(num_envs=32, rollout_steps=32, minibatches=4), env)
    ts = algo.init(jax.random.PRNGKey(0), params)
    for _ in range(iterations):
        ts, _ = algo.iteration(ts, params)
    scenarios = jnp.tile(jnp.arange(len(EASY)), repeats)
    key = jax.random.PRNGKey(7)
    trained = run_episodes(params, algo.policy, algo.policy_params(ts), key, scenarios)
    random = run_episodes(params, RandomPolicy(), (), key, scenarios)
    rate = lambda out: float(jnp.mean(jnp.any(out["success"] & out["alive"], axis=1)))  # noqa: E731
    print(f"success: trained {rate(trained):.2f}, random {rate(random):.2f}")
    return rate(trained), rate(random)


def test_short_tampo_run_escapes_more_often_than_random():
    """Six iterations (~6k steps) on four easy pits, fixed seed: TAMPO's deterministic policy escapes
    clearly more often than the uniform random policy on the same pits, one episode per pit (the
    trained policy and the settled start are deterministic, so repeats of a pit repeat its outcome)."""
    trained, random = _trained_against_random(LEARN_ITERATIONS, repeats=1)
    assert trained >= random + 0.5


@pytest.mark.slow  # ~3.5 min on one core: twice the iterations and four episodes per pit
def test_longer_tampo_run_escapes_more_often_than_random():
    """The check above with a dozen iterations (~12k steps) and four episodes per pit."""
    trained, random = _trained_against_random(LEARN_ITERATIONS_SLOW, repeats=4)
    assert trained >= random + 0.5


@pytest.mark.parametrize("reading", ["online", "target"])
def test_eq40_sums_eq30s_online_deltas_by_default_or_eq36s_and_the_critic_keeps_the_target(
    hard_params, reading
):
    """GAE over r + gamma V(s') - V(s) with V(s') the online critic's (Eq. 30, the default) or the Polyak
    target's (Eq. 36); the critic's lambda-return always over Eq. (36)'s deltas; the logged lag is the
    mean of the two advantages' difference. Checked against plain Python on a hand-made rollout whose
    target critic differs from the online one."""
    from mudpit.agents.tampo import TAMPO
    from mudpit.agents.training import Transition
    from mudpit.env.functional import MudPitEnv

    t, n = 5, 2
    config = TAMPOConfig(num_envs=n, rollout_steps=t, minibatches=1, gae_next_value=reading)
    assert TAMPOConfig().gae_next_value == "online"
    algo = TAMPO(config, MudPitEnv(config=hard_params.config))
    ts = algo.init(jax.random.PRNGKey(0), hard_params)
    ts = dataclasses.replace(
        ts, target_critic_params=jax.tree.map(lambda x: 1.1 * x + 0.01, ts.critic_params)
    )
    rng = np.random.default_rng(0)
    obs, next_obs = (jnp.asarray(rng.normal(size=(t, n, 9)), jnp.float32) for _ in range(2))
    reward = jnp.asarray(rng.normal(size=(t, n)), jnp.float32)
    done = jnp.zeros((t, n), bool).at[2, 0].set(True)
    discount = jnp.where(done, 0.0, 1.0)
    traj = Transition(obs, jnp.zeros((t, n, 2)), reward, discount, done, next_obs, {})
    zeros = jnp.zeros((t, n))
    context = {"log_prob": zeros, "d_star": zeros, "eta": zeros, "episode_index": zeros, "steer_mean": zeros}
    batch, _, logged = algo._batch(ts, traj, context, jax.random.PRNGKey(1))

    value_of = lambda p, x: np.asarray(algo.critic.apply(p, x).mean(-1))  # noqa: E731
    v, v_next, v_next_tgt = (
        value_of(ts.critic_params, obs),
        value_of(ts.critic_params, next_obs),
        value_of(ts.target_critic_params, next_obs),
    )
    r, disc, dn = np.asarray(reward), np.asarray(discount), np.asarray(done)
    online_deltas, target_deltas = r + 0.99 * disc * v_next - v, r + 0.99 * disc * v_next_tgt - v
    per_env = lambda deltas, lam: np.stack(  # noqa: E731
        [_gae_reference(list(deltas[:, e]), list(dn[:, e]), 0.99, lam) for e in range(n)], axis=1
    )
    a_online, a_target = per_env(online_deltas, 0.95), per_env(target_deltas, 0.95)
    expected = a_online if reading == "online" else a_target
    np.testing.assert_allclose(np.asarray(batch.advantage), expected.reshape(-1), rtol=1e-4, atol=1e-4)
    critic_target = v + per_env(target_deltas, config.critic_lambda)  # Eqs. (36)-(38) in either reading
    np.testing.assert_allclose(
        np.asarray(batch.value_target), critic_target.reshape(-1), rtol=1e-4, atol=1e-4
    )
    assert float(logged["advantage_lag"]) == pytest.approx(float(np.mean(a_target - a_online)), rel=1e-3)
    assert float(logged["target_gap"]) == pytest.approx(float(np.mean(v_next_tgt - v_next)), rel=1e-3)
    assert abs(float(logged["advantage_lag"])) > 1e-3  # the target differs, so the readings do
