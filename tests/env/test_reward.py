import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mudpit.env.config import REWARD_SCALE, EnvConfig
from mudpit.env.reward import (
    RewardSignals,
    adaptive_speed_limit,
    adhesion_ema,
    climb_potential,
    exploration_reward,
    failure_forfeit,
    instantaneous_difficulty,
    potential_shaping,
    progress_reward,
    relative_adhesion,
    reward_init,
    reward_step,
    smooth_difficulty,
    smoothness_reward,
    speed_reward,
    terminal_reward,
    time_reward,
)
from mudpit.tables import PAPER_TABLE6

CFG = EnvConfig()
S = REWARD_SCALE  # the default weights are their base-unit values times this
#: The exploration-reward cases below are worked by hand with a gain of 50 (the equations, not the default)
TAE = dict(k_mu=50.0, eta_mu=0.9, t_win=10, eps_h_m=0.02)


def signals(**kw):
    base = dict(
        r_s=0.0,
        mu_eff=0.4,
        mu_base=0.4,
        g_c=0.0,
        g_max=1.2,
        v_forward_mps=0.0,
        climb_height_m=0.0,
        theta_sw_filtered_deg=0.0,
        v_filtered_mps=0.0,
        success=False,
        failure=False,
        timeout=False,
    )
    base.update(kw)
    return RewardSignals(**{k: jnp.asarray(v) for k, v in base.items()})


def run(cfg, seq, init=None):
    """reward_step over a list of signal dicts (jitted once per cfg); returns the list of terms."""
    step = jax.jit(lambda r, s: reward_step(r, s, cfg))
    state = reward_init(signals(**(init or {})), cfg)
    out = []
    for kw in seq:
        state, terms = step(state, signals(**kw))
        out.append(terms)
    return state, out


# ---- single equations --------------------------------------------------------------------------------


def test_progress_eq12():
    assert float(progress_reward(1.30, 1.25, 100.0)) == pytest.approx(5.0)  # 100 * 0.05
    assert float(progress_reward(1.20, 1.25, 100.0)) == pytest.approx(-5.0)  # backward: penalty


def test_difficulty_eq15_16():
    # mu_nor = (0.455 - 0.35) / 0.35 = 0.3, g_nor = 0.48 / 1.2 = 0.4
    assert float(instantaneous_difficulty(0.455, 0.48, 1.2, CFG)) == pytest.approx(0.5 * 0.7 + 0.5 * 0.4)
    cfg = EnvConfig(alpha_d=0.7, beta_d=0.3)
    assert float(instantaneous_difficulty(0.455, 0.48, 1.2, cfg)) == pytest.approx(0.49 + 0.12)
    # normalised values are clipped to [0, 1]: mu_eff below mu_min and g_c above g_max give D = 1
    assert float(instantaneous_difficulty(0.33, 1.5, 1.2, CFG)) == pytest.approx(1.0)
    # easiest possible: mu_eff above mu_max on flat ground gives D = 0
    assert float(instantaneous_difficulty(0.72, 0.0, 1.2, CFG)) == pytest.approx(0.0)


def test_smoothing_eq17():
    assert float(smooth_difficulty(0.2, 0.55, 0.9)) == pytest.approx(0.9 * 0.2 + 0.1 * 0.55)  # 0.235


def test_adaptive_speed_limit_eq14():
    assert float(adaptive_speed_limit(0.0, CFG)) == pytest.approx(1.5)
    assert float(adaptive_speed_limit(0.5, CFG)) == pytest.approx(1.5 * (1 - 0.6 * 0.5))  # 1.05
    assert float(adaptive_speed_limit(1.0, CFG)) == pytest.approx(0.6)
    # the floor: 1.5 * (1 - 0.9) = 0.15 < v_min_eff = 0.2
    assert float(adaptive_speed_limit(1.0, EnvConfig(k_t=0.9))) == pytest.approx(0.2)


def test_speed_band_eq13_penalises_both_sides_and_is_zero_inside():
    v_adap = 1.05
    assert float(speed_reward(0.05, v_adap, CFG)) == pytest.approx(-S * 0.15)  # below v_min_eff
    assert float(speed_reward(-0.5, v_adap, CFG)) == pytest.approx(-S * 0.7)  # reversing
    assert float(speed_reward(1.30, v_adap, CFG)) == pytest.approx(-S * 0.25)  # above v_max_adap
    for v in (0.2, 0.8, 1.05):
        assert float(speed_reward(v, v_adap, CFG)) == 0.0
    # the band on |v|: reversing inside it is free, a stall either way and an overspeed in reverse are not
    speed = EnvConfig(speed_band="speed")
    assert float(speed_reward(-0.5, v_adap, speed)) == 0.0
    assert float(speed_reward(-0.05, v_adap, speed)) == pytest.approx(-S * 0.15)
    assert float(speed_reward(-1.30, v_adap, speed)) == pytest.approx(-S * 0.25)
    assert float(speed_reward(0.05, v_adap, speed)) == float(speed_reward(0.05, v_adap, CFG))


def test_smoothness_eq18():
    cfg = EnvConfig(v_max_forward_mps=2.0, k_a=0.5)  # V_max = max(2.0, 1.0) = 2
    # d_sw = 150 / 1500 = 0.1, d_v = 0.4 / 2 = 0.2: -0.5 (0.01 + 0.04) = -0.025
    assert float(smoothness_reward(450.0, 300.0, 0.9, 0.5, cfg)) == pytest.approx(-0.025)
    cfg = EnvConfig(v_max_forward_mps=2.0, v_max_reverse_mps=2.5)  # V_max = 2.5, default k_a = 4
    assert float(smoothness_reward(450.0, 300.0, 0.9, 0.5, cfg)) == pytest.approx(-4.0 * S * (0.01 + 0.0256))
    # the default weight's reference point: a full steering reversal through the textbook filter moves
    # the filtered command by 0.25 * 2 = 0.5 of its range and costs 1 base unit
    assert float(smoothness_reward(750.0, 0.0, 0.0, 0.0, CFG)) == pytest.approx(-S)
    assert float(smoothness_reward(300.0, 300.0, 0.5, 0.5, cfg)) == 0.0


def test_time_eq19():
    assert time_reward(CFG) == pytest.approx(-0.1 * S)


def test_terminal_eq26_signs():
    f, t = False, True
    values = [
        terminal_reward(t, f, f, 200.0),  # success
        terminal_reward(f, t, f, 200.0),  # failure
        terminal_reward(f, f, t, 200.0),  # timeout
        terminal_reward(f, f, f, 200.0),  # running
        terminal_reward(t, t, f, 200.0),  # success and rollover at once: failure
    ]
    np.testing.assert_allclose(values, [200.0, -200.0, -200.0, 0.0, -200.0])


def test_failure_forfeit_charges_the_steps_cut_short():
    # the default rate: k_t,eff + k_v (v_min_eff + V_max,b) = 0.1 + 1.0 * (0.2 + 1.0) = 1.3 base units a step
    assert CFG.forfeit_rate == pytest.approx(1.3 * S)
    assert EnvConfig(failure_charge="eq26").forfeit_rate == 0.0
    assert float(failure_forfeit(True, 200, 1.3)) == pytest.approx(-260.0)
    assert float(failure_forfeit(False, 200, 1.3)) == 0.0
    assert float(failure_forfeit(True, -3, 1.3)) == 0.0  # never a bonus
    # inside the step: a failure at step 1 of 256 forfeits 255 steps; a timeout forfeits nothing
    _, (t,) = run(CFG, [dict(failure=True)])
    assert float(t.forfeit) == pytest.approx(-1.3 * S * 255, rel=1e-6)
    assert float(t.terminal) == pytest.approx(-CFG.k_term - 1.3 * S * 255, rel=1e-6)
    _, (t,) = run(CFG, [dict(timeout=True)])
    assert float(t.forfeit) == 0.0 and float(t.terminal) == -CFG.k_term


def test_adhesion_ema_and_relative_adhesion_eq21():
    assert float(adhesion_ema(0.40, 0.43, 0.7)) == pytest.approx(0.409)
    assert float(relative_adhesion(0.415, 0.40, 0.03)) == pytest.approx(0.5, rel=1e-5)
    assert float(relative_adhesion(0.50, 0.40, 0.03)) == 1.0  # clipped to the stated [-1, 1]


def test_exploration_reward_eq23_25_single_evaluations():
    # window end: decayed record 0.9 * 0.5 = 0.45; 0.8 > 0.45 + 0.05 and climbed 5 cm >= 2 cm:
    # R = 50 (0.8 - 0.45 - 0.05) = 15, record -> 0.8
    cfg = EnvConfig(**TAE)
    r, m_best, fired = exploration_reward(0.8, 0.5, 0.05, True, cfg)
    assert (float(r), float(m_best), bool(fired)) == (pytest.approx(15.0), pytest.approx(0.8), True)
    # no climb (1 cm < eps_h): nothing, the record only decays
    r, m_best, fired = exploration_reward(0.8, 0.5, 0.01, True, cfg)
    assert (float(r), float(m_best), bool(fired)) == (0.0, pytest.approx(0.45), False)
    # climbed, but 0.49 does not beat 0.45 + 0.05
    r, m_best, fired = exploration_reward(0.49, 0.5, 0.05, True, cfg)
    assert (float(r), float(m_best), bool(fired)) == (0.0, pytest.approx(0.45), False)
    # between window ends nothing is evaluated and nothing decays
    r, m_best, fired = exploration_reward(0.8, 0.5, 0.05, False, cfg)
    assert (float(r), float(m_best), bool(fired)) == (0.0, 0.5, False)


# ---- the stateful step -------------------------------------------------------------------------------


def test_first_step_every_term_by_hand():
    # Reset: mu_eff 0.4 -> mu_nor 0.05 / 0.35, g_c 0: D_0 = 0.5 (1 - 0.142857) = 0.428571 = D*_0.
    # Step: r_s 0.1, mu_eff 0.4105 (mu_nor 0.172857), g_c 0.3 (g_nor 0.25), v 0.5, theta~ 150, v~ 0.5.
    state, (t,) = run(
        CFG,
        [dict(r_s=0.1, mu_eff=0.4105, g_c=0.3, v_forward_mps=0.5, climb_height_m=0.02,
              theta_sw_filtered_deg=150.0, v_filtered_mps=0.5)],
    )  # fmt: skip
    d1 = 0.5 * (1 - 0.0605 / 0.35) + 0.5 * 0.25  # 0.538571
    d_star = 0.9 * 0.5 * (1 - 0.05 / 0.35) + 0.1 * d1  # 0.439571
    v_adap = 1.5 * (1 - 0.6 * d_star)  # 1.104386, v = 0.5 inside the band
    smooth = -4.0 * S * ((150 / 1500) ** 2 + (0.5 / 1.667) ** 2)  # -0.399856 base units
    assert float(t.progress) == pytest.approx(0.667 * S, rel=1e-5)  # 6.67 base units per m * 0.1 m
    assert float(t.difficulty) == pytest.approx(d1, rel=1e-5)
    assert float(t.difficulty_smoothed) == pytest.approx(d_star, rel=1e-5)
    assert float(t.v_max_adap) == pytest.approx(v_adap, rel=1e-5)
    assert float(t.speed) == 0.0
    assert float(t.smooth) == pytest.approx(smooth, rel=1e-5)
    assert float(t.time) == pytest.approx(-0.1 * S)
    assert float(t.self_) == pytest.approx((0.667 - 0.1) * S + smooth, rel=1e-5)
    assert float(t.mu_rel) == pytest.approx((0.7 * 0.4 + 0.3 * 0.4105 - 0.4) / 0.03, rel=1e-4)  # 0.105
    assert float(t.tae) == 0.0 and float(t.terminal) == 0.0
    assert float(t.total) == pytest.approx((0.667 - 0.1) * S + smooth, rel=1e-5)
    assert int(state.step) == 1 and float(state.r_s_prev) == pytest.approx(0.1)


def test_d_star_smooths_a_step_in_difficulty():
    # reset on easy ground (D_0 = 0), then D = 1 every step: D*_n = 1 - 0.9^n
    _, terms = run(CFG, [dict(mu_eff=0.30, g_c=1.2)] * 5, init=dict(mu_eff=0.75))
    got = [float(t.difficulty_smoothed) for t in terms]
    np.testing.assert_allclose(got, [1 - 0.9**n for n in range(1, 6)], rtol=1e-5)
    np.testing.assert_allclose([float(t.difficulty) for t in terms], 1.0)


def test_window_max_is_over_exactly_the_last_t_win_steps():
    cfg = EnvConfig(t_win=4, rho_mu=0.0)  # no EMA: mu_rel_t = (mu_eff_t - 0.4) / 0.03
    # reset value (mu_rel 1.0) is not part of any window; spike 0.9 at step 3, 0.3 otherwise
    seq = [dict(mu_eff=0.4 + 0.03 * (0.9 if k == 3 else 0.3)) for k in range(1, 10)]
    _, terms = run(cfg, seq, init=dict(mu_eff=0.43))
    m = [float(t.window_max) for t in terms]
    # steps 1, 2: 0.3 (the reset value is excluded); 3..6 include step 3; 7.. do not
    np.testing.assert_allclose(m, [0.3, 0.3, 0.9, 0.9, 0.9, 0.9, 0.3, 0.3, 0.3], rtol=1e-5)


def test_record_decays_by_eta_each_window_and_holds_between():
    cfg = EnvConfig(t_win=4, eta_mu=0.9)  # no climb, so R_TAE never fires and only forgetting acts
    _, terms = run(cfg, [dict(mu_eff=0.43)] * 12)
    m_best = [float(t.m_best) for t in terms]
    expect = [1.0] * 3 + [0.9] * 4 + [0.81] * 4 + [0.729]
    np.testing.assert_allclose(m_best, expect, rtol=1e-6)
    assert [bool(t.window_end) for t in terms] == [k % 4 == 0 for k in range(1, 13)]
    assert all(float(t.tae) == 0.0 for t in terms)


def _tae_case(mu_rel, climb_per_step):
    cfg = EnvConfig(**{**TAE, "t_win": 2, "eta_mu": 0.5}, rho_mu=0.0)  # k_mu 50, delta_mu 0.05, eps_h 0.02
    seq = [dict(mu_eff=0.4 + 0.03 * mu_rel, climb_height_m=climb_per_step * k) for k in range(1, 7)]
    _, terms = run(cfg, seq, init=dict(mu_eff=0.4 + 0.03 * mu_rel))
    return [float(t.tae) for t in terms], [float(t.m_best) for t in terms], [bool(t.tae_fired) for t in terms]


def test_tae_fires_only_when_record_and_climb_both_hold():
    # record and climb (5 cm per step, 10 cm per window): window 1 (t=2): decayed 0.5, 0.8 > 0.55:
    # 50 (0.8 - 0.5 - 0.05) = 12.5, record 0.8; window 2 (t=4): decayed 0.4: 50 (0.8 - 0.4 - 0.05) = 17.5
    tae, m_best, fired = _tae_case(0.8, 0.05)
    np.testing.assert_allclose(tae, [0.0, 12.5, 0.0, 17.5, 0.0, 17.5], rtol=1e-4)
    np.testing.assert_allclose(m_best, [1.0, 0.8, 0.8, 0.8, 0.8, 0.8], rtol=1e-5)
    assert fired == [False, True, False, True, False, True]
    # record but no climb: never, the record only decays 1 -> 0.5 -> 0.25 -> 0.125
    tae, m_best, fired = _tae_case(0.8, 0.0)
    assert tae == [0.0] * 6 and not any(fired)
    np.testing.assert_allclose(m_best, [1.0, 0.5, 0.5, 0.25, 0.25, 0.125], rtol=1e-6)
    # climb 0.9 cm per step = 1.8 cm per window < eps_h = 2 cm: never
    tae, _, fired = _tae_case(0.8, 0.009)
    assert tae == [0.0] * 6 and not any(fired)
    # climb but a low window max 0.25: 0.25 > 0.5 + 0.05 no, > 0.25 + 0.05 no, > 0.125 + 0.05 yes (t=6):
    # 50 (0.25 - 0.125 - 0.05) = 3.75
    tae, m_best, fired = _tae_case(0.25, 0.05)
    np.testing.assert_allclose(tae, [0.0] * 5 + [3.75], rtol=1e-4)
    assert fired == [False] * 5 + [True]
    assert m_best[-1] == pytest.approx(0.25, rel=1e-5)


def test_initial_record_of_one_needs_forgetting_first():
    # mu_rel = 1 (the top of its range), climbing. eta 0.97: window 1 bar = 0.97 + 0.05 > 1, no reward;
    # window 2 bar = 0.9409 + 0.05 < 1: 50 (1 - 0.9409 - 0.05) = 0.455
    cfg = EnvConfig(**{**TAE, "t_win": 3, "eta_mu": 0.97}, rho_mu=0.0)
    seq = [dict(mu_eff=0.43, climb_height_m=0.05 * k) for k in range(1, 7)]
    _, terms = run(cfg, seq, init=dict(mu_eff=0.43))
    np.testing.assert_allclose([float(t.tae) for t in terms], [0, 0, 0, 0, 0, 0.455], atol=2e-4)


def test_climb_of_the_window_spans_exactly_t_win_steps():
    # t_win 3. The whole climb (0.1 m) happens in step 4, the first step of window 2 (steps 4-6), so
    # Delta h(t=6) = h_6 - h_3 = 0.1 must see it; window 1 (t=3) saw none: h_3 - h_0 = 0.
    cfg = EnvConfig(**{**TAE, "t_win": 3, "eta_mu": 0.5}, rho_mu=0.0)
    heights = [0.0, 0.0, 0.0, 0.1, 0.1, 0.1]
    seq = [dict(mu_eff=0.4 + 0.03 * 0.9, climb_height_m=h) for h in heights]
    _, terms = run(cfg, seq, init=dict(mu_eff=0.4))
    # Delta h_t = h_t - h_(t-3), with h_0 = 0 from the reset
    np.testing.assert_allclose([float(t.window_climb) for t in terms], [0, 0, 0, 0.1, 0.1, 0.1], atol=1e-7)
    fired = [bool(t.tae_fired) for t in terms]
    assert fired == [False, False, False, False, False, True]
    # window 2: record 1 -> 0.5 -> 0.25: 50 (0.9 - 0.25 - 0.05) = 30
    assert float(terms[-1].tae) == pytest.approx(30.0, rel=1e-4)
    # the same climb one step later (step 7) falls outside window 2, and step 7 ends no window
    heights = [0.0] * 6 + [0.1]
    seq = [dict(mu_eff=0.4 + 0.03 * 0.9, climb_height_m=h) for h in heights]
    _, terms = run(cfg, seq, init=dict(mu_eff=0.4))
    assert not any(bool(t.tae_fired) for t in terms)
    assert float(terms[5].window_climb) == 0.0 and float(terms[6].window_climb) == pytest.approx(0.1)


def test_total_is_the_sum_of_the_terms_and_terminal_is_added():
    _, (t,) = run(CFG, [dict(r_s=0.2, v_forward_mps=2.0, theta_sw_filtered_deg=300.0, success=True)])
    assert float(t.terminal) == CFG.k_term == pytest.approx(50.0 * S)
    assert float(t.self_) == pytest.approx(float(t.progress + t.speed + t.smooth + t.time), rel=1e-6)
    assert float(t.total) == pytest.approx(float(t.self_ + t.tae + t.terminal), rel=1e-6)
    assert float(t.speed) < 0.0  # 2.0 m/s is above any v_max_adap
    _, (t,) = run(CFG, [dict(timeout=True)])
    assert float(t.terminal) == pytest.approx(-50.0 * S)


def test_nonfinite_signals_give_a_finite_reward_and_keep_the_memory():
    cfg = EnvConfig(failure_charge="eq26")
    state0 = reward_init(signals(r_s=0.5), cfg)
    state, t = jax.jit(lambda r, s: reward_step(r, s, cfg))(
        state0, signals(r_s=jnp.nan, mu_eff=jnp.inf, failure=True)
    )
    assert bool(t.nonfinite)
    assert float(t.total) == -cfg.k_term and float(t.progress) == 0.0 and float(t.tae) == 0.0
    assert float(state.r_s_prev) == 0.5 and float(state.mu_ema) == pytest.approx(0.4)
    assert int(state.step) == 1
    assert all(bool(jnp.all(jnp.isfinite(x))) for x in (state.r_s_prev, state.d_star, state.m_best))


# ---- the shaped task reward beside the TICR -----------------------------------------------------------


def test_potential_shaping_by_hand_and_zero_potential_at_the_end():
    k, gamma = 225.0, 0.99
    assert float(climb_potential(0.4, k)) == pytest.approx(90.0)
    # F = gamma Phi(s') - Phi(s): climbing 0.1 -> 0.3 m, then a terminal step (Phi(s') = 0, NaN unread)
    assert float(potential_shaping(22.5, 67.5, False, gamma)) == pytest.approx(0.99 * 67.5 - 22.5)
    assert float(potential_shaping(67.5, jnp.nan, True, gamma)) == pytest.approx(-67.5)


def test_the_shaped_task_reward_returns_minus_the_start_potential_for_any_climb():
    """Ng, Harada and Russell (1999): the discounted shaping of a whole episode is -Phi(s_0), whatever
    the path: here a climb that backs off and retries twice and one that climbs straight, through
    reward_step itself, whose reward is then the terminal reward plus a shaping the learner cannot farm."""
    cfg = EnvConfig(reward="task-climb")
    start = 0.05
    straight = [0.1, 0.2, 0.3, 0.4]
    rocking = [0.1, 0.2, 0.05, 0.15, 0.3, 0.1, 0.25, 0.4]
    for path in (straight, rocking):
        seq = [dict(climb_height_m=h) for h in path[:-1]] + [dict(climb_height_m=path[-1], success=True)]
        _, terms = run(cfg, seq, init=dict(climb_height_m=start))
        shaping = np.array([float(t.climb_shaping) for t in terms])
        discounted = float(np.sum(cfg.shaping_gamma ** np.arange(len(path)) * shaping))
        assert discounted == pytest.approx(-cfg.k_climb * start, rel=1e-5)
        rewards = np.array([float(t.reward) for t in terms])
        np.testing.assert_allclose(rewards[:-1], shaping[:-1], rtol=1e-6)  # no dense TICR term in it
        assert rewards[-1] == pytest.approx(cfg.k_term + shaping[-1], rel=1e-6)
        assert float(terms[-1].total) != pytest.approx(rewards[-1])  # Eq. (27) is still reported apart
    # the default learner reward is Eq. (27)'s total; "ticr-climb" adds the same shaping to it
    _, (t,) = run(CFG, [dict(climb_height_m=0.2)])
    assert float(t.reward) == float(t.total)
    _, (both,) = run(EnvConfig(reward="ticr-climb"), [dict(climb_height_m=0.2)])
    assert float(both.total) == pytest.approx(float(t.total), rel=1e-6)
    assert float(both.reward) == pytest.approx(float(t.total) + float(both.climb_shaping), rel=1e-6)
    assert float(both.climb_shaping) != 0.0


def test_jit_vmap_over_64_states_matches_single_calls():
    cfg = EnvConfig(t_win=3, eta_mu=0.6)
    n, steps = 64, 7
    rng = np.random.default_rng(0)
    rand = lambda lo, hi, shape=(steps, n): jnp.asarray(rng.uniform(lo, hi, shape), jnp.float32)  # noqa: E731
    seq = RewardSignals(
        r_s=jnp.cumsum(rand(-0.05, 0.15), axis=0),
        mu_eff=rand(0.38, 0.44),
        mu_base=jnp.broadcast_to(rand(0.40, 0.42, (n,)), (steps, n)),
        g_c=rand(0.0, 1.0),
        g_max=jnp.full((steps, n), 1.2),
        v_forward_mps=rand(-1.0, 1.8),
        climb_height_m=jnp.cumsum(rand(-0.01, 0.04), axis=0),
        theta_sw_filtered_deg=rand(-1500.0, 1500.0),
        v_filtered_mps=rand(-1.0, 1.667),
        success=jnp.asarray(rng.uniform(size=(steps, n)) < 0.1),
        failure=jnp.asarray(rng.uniform(size=(steps, n)) < 0.1),
        timeout=jnp.zeros((steps, n), bool),
    )
    init_sig = jax.tree_util.tree_map(lambda x: x[0], seq)
    batched_step = jax.jit(jax.vmap(lambda r, s: reward_step(r, s, cfg)))
    state = jax.vmap(lambda s: reward_init(s, cfg))(init_sig)
    assert state.mu_rel_buf.shape == (n, 3)
    batched = []
    for k in range(steps):
        state, terms = batched_step(state, jax.tree_util.tree_map(lambda x, k=k: x[k], seq))
        batched.append(terms)

    single_step = jax.jit(lambda r, s: reward_step(r, s, cfg))
    fired_any = False
    for i in range(n):
        pick = lambda tree, i=i: jax.tree_util.tree_map(lambda x: x[i], tree)  # noqa: E731
        s_state = reward_init(pick(init_sig), cfg)
        for k in range(steps):
            s_state, s_terms = single_step(s_state, pick(jax.tree_util.tree_map(lambda x, k=k: x[k], seq)))
            for f in dataclasses.fields(s_terms):
                np.testing.assert_allclose(
                    getattr(s_terms, f.name), getattr(batched[k], f.name)[i], rtol=1e-6, atol=1e-6,
                    err_msg=f"{f.name} env {i} step {k}",
                )  # fmt: skip
            fired_any |= bool(s_terms.tae_fired)
        for f in dataclasses.fields(s_state):
            np.testing.assert_allclose(getattr(s_state, f.name), getattr(state, f.name)[i], rtol=1e-6)
    assert fired_any  # the comparison covered R_TAE events, not only zeros


def test_the_reward_scale_multiplies_every_term_and_keeps_their_balance():
    # the defaults divided by REWARD_SCALE are the base-unit weights: every term, the terminal reward and
    # the forfeit of an early failure scale by the one factor
    weights = ("k_p", "k_v", "k_a", "k_t_eff", "k_mu", "k_term")
    base = EnvConfig(**{w: getattr(CFG, w) / S for w in weights})
    seq = [
        dict(r_s=0.05 * i, v_forward_mps=0.1 * i, theta_sw_filtered_deg=100.0 * i, mu_eff=0.4 + 0.01 * i)
        for i in range(12)
    ] + [dict(failure=True)]
    for scaled, unit in zip(run(CFG, seq)[1], run(base, seq)[1], strict=True):
        for term in ("progress", "speed", "smooth", "time", "tae", "terminal", "forfeit", "total"):
            assert float(getattr(scaled, term)) == pytest.approx(
                S * float(getattr(unit, term)), rel=1e-5, abs=1e-6
            )
    assert CFG.forfeit_rate == pytest.approx(S * base.forfeit_rate)


def test_the_paper_prices_a_success_several_hundred_above_a_failure():
    # REWARD_SCALE's source: the slope of Table 6's A.C.R. over S.R. across the four algorithms, per test
    # set, is what a success adds over a failure on the paper's scale (docs/design.md, "The reward's scale")
    for name, spread in (("interp", 676.1), ("extrap", 909.9)):
        rows = [r for (algo, s), r in PAPER_TABLE6.items() if s == name]
        slope = np.polyfit([r.sr_pct / 100.0 for r in rows], [r.acr for r in rows], 1)[0]
        assert slope == pytest.approx(spread, abs=0.1)
