"""The scripted manoeuvre family: its schedule and its steering."""

import jax
import numpy as np
import pytest

from mudpit.agents.manoeuvres import (
    FAMILY_NAMES,
    ScriptedManoeuvre,
    family,
    manoeuvre,
)
from mudpit.env.functional import reset_to


@pytest.mark.parametrize(
    "kwargs", [{"throttle": 0.0}, {"throttle": 1.5}, {"forward_steps": 10}, {"reverse_steps": 5}]
)
def test_impossible_members_are_refused(kwargs):
    with pytest.raises(ValueError):
        manoeuvre(**kwargs)


def test_family_stacks_members_and_names_unknown_ones():
    fam = family()
    assert fam.throttle.shape == (len(FAMILY_NAMES),)
    with pytest.raises(ValueError, match="valid"):
        family(["straight-1.0", "wheelie"])


def _actions(member, params, steps):
    """The actions a member emits from the settled start of scenario 0 (state held fixed)."""
    pol = ScriptedManoeuvre()
    _, state = reset_to(params, 0)
    act = jax.jit(pol.act)
    p, out = pol.init(jax.random.PRNGKey(0)), []
    for _ in range(steps):
        a, p = act(member, p, None, jax.random.PRNGKey(0), state, params)
        out.append(np.asarray(a))
    return np.array(out)


def test_rocking_alternates_forward_and_full_reverse(hard_params):
    a = _actions(manoeuvre(0.7, 4, 2), hard_params, 12)
    np.testing.assert_allclose(a[:, 1], [0.7] * 4 + [-1.0] * 2 + [0.7] * 4 + [-1.0] * 2)
    np.testing.assert_array_equal(a[:, 0], 0.0)  # straight: the steering is held


def test_long_axis_turn_steers_toward_the_plus_x_end(hard_params):
    # From the pit centre facing +y, the +x end of the long axis lies 90 deg to the right (negative yaw):
    # full right lock (a_sw = -1, the steering wheel turns right) at full throttle.
    a = _actions(manoeuvre(1.0, long_axis=True), hard_params, 2)
    np.testing.assert_allclose(a, [[-1.0, 1.0], [-1.0, 1.0]])


def test_oscillation_is_a_sine_of_time_and_rolls_back_straight(hard_params):
    # amplitude 0.6 over a 0.8-s period at dt 0.1 s: the steering action is 0.6 sin(2 pi t / 8 steps)
    dt = hard_params.config.dt
    a = _actions(manoeuvre(1.0, steer_amplitude=0.6, steer_period_s=8 * dt), hard_params, 8)
    np.testing.assert_allclose(a[:, 0], 0.6 * np.sin(2 * np.pi * np.arange(8) / 8), atol=1e-6)
    np.testing.assert_allclose(a[:, 1], 1.0)
    rocking = _actions(manoeuvre(1.0, 4, 2, steer_amplitude=1.0, steer_period_s=8 * dt), hard_params, 6)
    np.testing.assert_allclose(rocking[:4, 0], np.sin(2 * np.pi * np.arange(4) / 8), atol=1e-6)
    np.testing.assert_array_equal(rocking[4:, 0], 0.0)  # the reverse phase rolls back straight


def test_oscillation_around_the_long_axis_turn_stays_inside_the_steering_range(hard_params):
    # the pursuit holds full right lock here (test above); the oscillation cannot push it past -1
    a = _actions(manoeuvre(1.0, long_axis=True, steer_amplitude=0.6, steer_period_s=0.4), hard_params, 4)
    assert np.all(a[:, 0] >= -1.0) and np.all(a[:, 0] <= 1.0)
    np.testing.assert_allclose(
        a[:, 0], np.clip(-1.0 + 0.6 * np.sin(2 * np.pi * np.arange(4) / 4), -1, 1), atol=1e-6
    )


@pytest.mark.parametrize(
    "kwargs", [{"steer_amplitude": -0.1}, {"steer_amplitude": 1.5}, {"steer_period_s": 0.0}]
)
def test_impossible_oscillations_are_refused(kwargs):
    with pytest.raises(ValueError, match="oscillation"):
        manoeuvre(**kwargs)


def test_recorded_actions_replay_the_episode_they_were_recorded_from(hard_params):
    """A policy's episode, recorded and played back open loop, is the same episode (the environment is
    deterministic from a settled start)."""
    import jax.numpy as jnp

    from mudpit.agents.manoeuvres import RecordedActions
    from mudpit.experiments.evaluation.rollout import run_episodes

    idx = jnp.arange(1)
    first = run_episodes(
        hard_params,
        ScriptedManoeuvre(),
        manoeuvre(0.7, 4, 2, steer_amplitude=0.6),
        jax.random.PRNGKey(0),
        idx,
    )
    actions = jnp.zeros((hard_params.n_scenarios, *first["action"].shape[1:]), jnp.float32)
    again = run_episodes(
        hard_params, RecordedActions(), actions.at[0].set(first["action"][0]), jax.random.PRNGKey(1), idx
    )
    np.testing.assert_array_equal(np.asarray(again["action"]), np.asarray(first["action"]))
    np.testing.assert_array_equal(np.asarray(again["climb_height"]), np.asarray(first["climb_height"]))
