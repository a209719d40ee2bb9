import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mudpit.env.actions import (
    action_is_valid,
    filter_command,
    map_action,
    previous_weight,
    sanitize_action,
    smoothing_factor,
)
from mudpit.env.config import EnvConfig

CFG = EnvConfig()  # SW_max 1500 deg, V_max,f 1.667 m/s, V_max,b 1.0 m/s, dt 0.1 s, T_f 0.3 s


def test_map_action_eq10_separate_forward_and_reverse_limits():
    a = jnp.array([[0.5, 0.5], [-0.2, -0.5], [1.0, 0.0], [-1.0, -1.0], [0.0, 1.0]])
    theta, v = map_action(a, CFG)
    np.testing.assert_allclose(theta, [750.0, -300.0, 1500.0, -1500.0, 0.0], rtol=1e-6)
    # forward 0.5 * 1.667 = 0.8335; reverse 0.5 * 1.0 = -0.5; a_vel = 0 -> 0 (forward branch)
    np.testing.assert_allclose(v, [0.8335, -0.5, 0.0, -1.0, 1.667], rtol=1e-6)


def test_out_of_box_actions_are_clipped_to_the_limits():
    theta, v = map_action(jnp.array([2.0, -3.0]), CFG)
    assert float(theta) == pytest.approx(1500.0) and float(v) == pytest.approx(-1.0)
    theta, v = map_action(jnp.array([-7.0, 1.2]), CFG)
    assert float(theta) == pytest.approx(-1500.0) and float(v) == pytest.approx(1.667)


def test_nan_actions_are_flagged_and_do_not_reach_the_commands():
    a = jnp.array([[jnp.nan, 0.3], [0.1, jnp.inf], [0.1, 0.2]])
    np.testing.assert_array_equal(action_is_valid(a), [False, False, True])
    theta, v = jax.jit(lambda x: map_action(x, CFG))(a)
    assert np.all(np.isfinite(theta)) and np.all(np.isfinite(v))
    np.testing.assert_allclose(theta, [0.0, 150.0, 150.0], rtol=1e-6)
    np.testing.assert_allclose(v, [0.3 * 1.667, 0.0, 0.2 * 1.667], rtol=1e-6)
    np.testing.assert_array_equal(sanitize_action(jnp.array([jnp.nan, -jnp.inf])), [0.0, 0.0])


def test_action_is_valid_checks_the_shape():
    assert action_is_valid(jnp.zeros((4, 3))).shape == (4,)
    assert not np.any(action_is_valid(jnp.zeros((4, 3))))
    assert np.all(action_is_valid(jnp.zeros((4, 2))))
    assert not bool(action_is_valid(jnp.zeros(())))


def test_smoothing_factor_is_dt_over_tf_plus_dt():
    assert smoothing_factor(CFG) == pytest.approx(0.1 / 0.4)  # 0.25
    assert previous_weight(CFG) == pytest.approx(0.25)  # paper form: k_A on the previous value
    tc = EnvConfig(filter_form="time_constant")
    assert previous_weight(tc) == pytest.approx(0.75)
    assert smoothing_factor(EnvConfig(t_f=0.0)) == 1.0


def test_filter_eq11_as_printed():
    # filtered_t = k_A filtered_{t-1} + (1 - k_A) raw_t with k_A = 0.25:
    # theta: 0.25 * 100 + 0.75 * 200 = 175; v: 0.25 * 1.0 + 0.75 * 0.0 = 0.25
    out = filter_command((jnp.float32(100.0), jnp.float32(1.0)), (jnp.float32(200.0), jnp.float32(0.0)), CFG)
    assert float(out[0]) == pytest.approx(175.0) and float(out[1]) == pytest.approx(0.25)
    # the conventional lag: 0.75 * 100 + 0.25 * 200 = 125; 0.75 * 1.0 = 0.75
    tc = EnvConfig(filter_form="time_constant")
    out = filter_command(jnp.array([100.0, 1.0]), jnp.array([200.0, 0.0]), tc)
    np.testing.assert_allclose(out, [125.0, 0.75], rtol=1e-6)


def test_filter_step_response_converges_geometrically():
    # unit step from 0: after n steps 1 - w^n, w = previous weight (0.25 paper, 0.75 time-constant)
    for cfg, w in ((CFG, 0.25), (EnvConfig(filter_form="time_constant"), 0.75)):
        y = jnp.float32(0.0)
        for n in range(1, 6):
            y = filter_command(y, jnp.float32(1.0), cfg)
            assert float(y) == pytest.approx(1.0 - w**n, rel=1e-6)
