"""The functional (gymnax) environment: reset, observation ranges, termination vs truncation, seeds,
bad input, info, and the gymnax interface."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from gymnax.environments import environment, spaces

from mudpit.env.config import EnvConfig
from mudpit.env.functional import (
    MudPitEnv,
    config_from_kwargs,
    heading_offsets,
    machine_points,
    make_params,
    measure,
    reset_to,
    resolve_scenarios,
)
from mudpit.vehicle.geometry import vehicle_geometry
from mudpit.vehicle.params import VehicleParams
from tests.helpers import EASY, HARD, MEDIUM, SCENARIOS

REWARD_TERMS = ("r_progress", "r_speed", "r_smooth", "r_time", "r_tae", "r_terminal")


def run(jstep, params, state, actions):
    """Step through a sequence of actions (no auto-reset); returns per-step (obs, reward, info)."""
    out = []
    for a in actions:
        obs, state, reward, info = jstep(params, state, jnp.asarray(a, jnp.float32))
        out.append((np.asarray(obs), float(reward), jax.tree.map(np.asarray, info)))
    return state, out


def test_is_a_gymnax_environment_with_box_spaces(env, params):
    assert isinstance(env, environment.Environment)
    a, o = env.action_space(params), env.observation_space(params)
    assert isinstance(a, spaces.Box) and isinstance(o, spaces.Box)
    assert a.shape == (2,) and float(a.low) == -1.0 and float(a.high) == 1.0
    assert o.shape == (9,)
    np.testing.assert_array_equal(np.asarray(o.low), [-1] * 6 + [0] * 3)
    assert params.max_steps_in_episode == 256 and params.n_scenarios == len(SCENARIOS)
    assert params.scenario_ids == SCENARIOS


def test_reset_is_the_settled_start_of_the_default_pose(params, jreset):
    """docs/design.md §4: the whole machine's centre of mass over the pit-bottom centre, the drum 1.10 m
    up the front wall, but one drum radius inside the rim in a narrow pit; heading +y, at rest, settled;
    t = 0."""
    assert params.config.start_pose == "cg-over-centre"
    lead = vehicle_geometry(params.vehicle).drum_ahead_of_cg_m
    for i, sid in enumerate(SCENARIOS):
        obs, state = jreset(params, i, 0)
        s = state.sensors
        sc = params.bank.scenarios[i]
        x, y = np.asarray(s.drum_pos[:2])
        assert abs(x) < 0.05 and -0.05 < y <= min(lead, sc.b_m - 0.8) + 0.02, sid
        wide = sc.b_m - 0.8 >= lead
        if wide:  # the full lead (pitch shortens it by a few centimetres)
            assert y == pytest.approx(lead, abs=0.08), sid
        # In the narrow pit the drum is placed 0.2 m up a wall of slope 0.38, steeper than its adhesion
        # (0.35): it slides back to the bottom and still creeps (and turns a little) at the end of the
        # 3-s settle.
        assert abs(float(s.drum_velocity_body[0])) < (0.05 if wide else 0.1), sid
        assert float(s.yaw) == pytest.approx(math.pi / 2, abs=0.02), sid
        assert abs(float(s.yaw_rate)) < (0.01 if wide else 0.03), sid
        assert int(state.time) == 0 and int(state.scenario) == i
        np.testing.assert_array_equal(np.asarray(state.command), [0.0, 0.0])
        # h_sink = the paraboloid's depth under the drum centre, d (1 - (y / b_m)^2), normalised by the
        # deepest pit of all sets (1.0 m); r_s = y maps [0, r_max] onto [-1, 1]
        h_sink = sc.depth * (1.0 - (y / sc.b_m) ** 2)
        assert float(obs[8]) == pytest.approx(h_sink / params.bounds.h_sink_max_m, abs=0.02), sid
        assert float(obs[4]) == pytest.approx(2.0 * abs(y) / params.bounds.r_max_m - 1.0, abs=0.02), sid


def test_machine_points_match_the_simulator(params, jreset):
    _, state = jreset(params, 0, 0)
    points = machine_points(params.vehicle, state.vehicle)
    np.testing.assert_allclose(points.drum, state.sensors.drum_pos, atol=1e-5)
    # rear wheels behind the joint, behind the drum, on the -y side, one track width apart
    wheels = np.asarray(points.rear_wheels)
    assert np.all(wheels[:, 1] < float(points.joint[1])) and float(points.joint[1]) < float(points.drum[1])
    assert np.linalg.norm(wheels[0] - wheels[1]) == pytest.approx(1.98, abs=0.01)


@pytest.fixture(scope="module")
def random_rollout(env, params):
    """64 steps of uniform random actions in 8 vmapped environments, through gymnax's auto-reset."""
    n, steps = 8, 64
    key = jax.random.PRNGKey(3)
    obs, state = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(key, n), params)

    @jax.jit
    def go(state, key):
        def body(c, k):
            s = c
            k_a, k_s = jax.random.split(k)
            a = jax.random.uniform(k_a, (n, 2), minval=-1.0, maxval=1.0)
            vstep = jax.vmap(env.step, in_axes=(0, 0, 0, None))
            o, s, r, _, info = vstep(jax.random.split(k_s, n), s, a, params)
            return s, (o, r, info)

        return jax.lax.scan(body, state, jax.random.split(key, steps))

    _, (o, r, info) = go(state, key)
    return np.asarray(obs), np.asarray(o), np.asarray(r), jax.tree.map(np.asarray, info)


def test_observations_stay_in_their_ranges(random_rollout):
    obs0, obs, _, info = random_rollout
    low = np.array([-1] * 6 + [0] * 3, np.float32)
    for o in (obs0, obs.reshape(-1, 9)):
        assert o.dtype == np.float32
        assert np.all(np.isfinite(o)) and np.all(o >= low) and np.all(o <= 1.0)
    # the random drive actually moves the machine: the velocity entries are not all zero
    assert np.max(np.abs(obs[..., 0])) > 0.05
    # the normalised r_s and h_sink are the affine maps of the reported raw values
    r_max, h_max = 2 * 0.96 / 0.35 + 0.8, 1.0
    np.testing.assert_allclose(obs[..., 4], 2 * info["r_s"] / r_max - 1, atol=1e-5)
    np.testing.assert_allclose(obs[..., 8], np.clip(info["h_sink"] / h_max, 0, 1), atol=1e-5)


def test_info_reports_every_term_and_they_sum_to_the_reward(random_rollout):
    _, _, reward, info = random_rollout
    required = {
        *REWARD_TERMS,
        "r_self",
        "r_total",
        "d_t",
        "d_star",
        "mu_eff",
        "climb_height",
        "adhesion_zone",
        "success",
        "failure",
        "truncated",
        "terminated",
        "discount",
    }
    assert required <= set(info)
    np.testing.assert_allclose(sum(info[k] for k in REWARD_TERMS), reward, rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(info["r_total"], reward)
    # the forfeit is a part of r_terminal, not a summand of its own: it is 0 wherever there is no failure
    assert np.all(info["r_forfeit"][~info["failure"]] == 0.0)
    assert np.all((info["d_t"] >= 0) & (info["d_t"] <= 1) & (info["d_star"] >= 0) & (info["d_star"] <= 1))
    # zones follow mu_rel = (mu - mu_base) / A_perlin with the +-1/3 edges
    zone, rel = info["adhesion_zone"], info["mu_rel_point"]
    np.testing.assert_array_equal(zone, np.where(rel < -1 / 3, 0, np.where(rel > 1 / 3, 2, 1)))
    assert np.all(np.abs(rel) <= 1.0 + 1e-4)
    # climb height = d - h_sink
    assert np.all(info["climb_height"] >= -0.05)


def test_timeout_is_a_terminal_failure_by_default(params, jreset, jstep):
    """The hardest pit at a standstill: at step 256 the paper's timeout, -k_term, terminated, discount 0."""
    _, state = jreset(params, SCENARIOS.index(HARD), 0)
    _, out = run(jstep, params, state, [[0.0, 0.0]] * 256)
    infos = [o[2] for o in out]
    assert not any(bool(i["timeout"]) or bool(i["terminated"]) or bool(i["truncated"]) for i in infos[:-1])
    last = infos[-1]
    assert bool(last["timeout"]) and bool(last["terminated"]) and not bool(last["truncated"])
    assert not bool(last["failure"]) and not bool(last["success"])  # a timeout, not an early failure
    assert float(last["discount"]) == 0.0 and int(last["step"]) == 256
    assert float(last["r_terminal"]) == -params.config.k_term  # Eq. (26): timeout pays -k_term
    assert float(last["r_forfeit"]) == 0.0  # nothing was cut short


def test_escape_is_a_successful_termination(params, jreset, jstep):
    _, state = jreset(params, SCENARIOS.index(EASY), 0)
    _, out = run(jstep, params, state, [[0.0, 1.0]] * 120)
    done = [bool(o[2]["terminated"]) for o in out]
    assert any(done)
    last = out[done.index(True)][2]
    assert bool(last["success"]) and not bool(last["failure"]) and not bool(last["truncated"])
    assert float(last["discount"]) == 0.0 and float(last["r_terminal"]) == params.config.k_term
    assert not bool(last["timeout"])
    # the drum centre left the rim ellipse (a = b = 5 m here) and the climb height reached d
    assert float(last["r_s"]) > 5.0 and float(last["climb_height"]) == pytest.approx(0.16, abs=0.01)


def test_same_seed_same_trajectory_and_auto_reset(env, params):
    """gymnax step with auto-reset: same key -> identical trajectories; the scenario draw follows the key."""

    @jax.jit
    def episode(key):
        obs, state = env.reset(key, params)

        def body(s, k):
            o, s, r, d, _ = env.step(k, s, jnp.array([0.3, 1.0]), params)
            return s, (o, r, d, s.scenario)

        return obs, jax.lax.scan(body, state, jax.random.split(key, 80))[1]

    a, b = episode(jax.random.PRNGKey(11)), episode(jax.random.PRNGKey(11))
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    starts = {int(episode(jax.random.PRNGKey(k))[1][3][0]) for k in range(12)}
    assert len(starts) > 1  # resets draw different scenarios for different keys


def test_nan_or_misshaped_action_is_flagged_and_fails(params, jreset, jstep):
    _, state = jreset(params, SCENARIOS.index(MEDIUM), 0)
    for bad in (jnp.array([jnp.nan, 0.5]), jnp.array([0.1, 0.2, 0.3]), jnp.zeros((1, 2))):
        obs, new, reward, info = jstep(params, state, bad)
        assert bool(info["invalid_action"]) and bool(info["failure"]) and bool(info["terminated"]), bad
        # -k_term and the forfeit of the 255 steps the failure cut short
        forfeit = -params.config.forfeit_rate * 255
        assert float(info["r_forfeit"]) == pytest.approx(forfeit, rel=1e-5)
        assert float(info["r_terminal"]) == pytest.approx(-params.config.k_term + forfeit, rel=1e-5)
        assert np.all(np.isfinite(np.asarray(obs))) and np.isfinite(float(reward))
        # the simulator got the safe command (straight, stop), never the NaN
        assert not bool(new.vehicle.nonfinite)
    obs, new, reward, info = jstep(params, state, jnp.array([0.1, 0.2]))
    assert not bool(info["invalid_action"]) and not bool(info["terminated"])


def test_out_of_box_actions_are_clipped_not_failed(params, jreset, jstep):
    _, state = jreset(params, SCENARIOS.index(MEDIUM), 0)
    _, a, _, ia = jstep(params, state, jnp.array([3.0, 7.0]))
    _, b, _, _ = jstep(params, state, jnp.array([1.0, 1.0]))
    assert not bool(ia["invalid_action"])
    np.testing.assert_allclose(np.asarray(a.command), np.asarray(b.command))


def test_filter_and_mapping_reach_the_simulator(params, jreset, jstep):
    """Eqs. (10)-(11): a = (0.5, 1) from rest gives theta~ = 0.25 * 750 deg, v~ = 0.25 * V_max,f."""
    cfg = params.config
    _, state = jreset(params, 0, 0)
    _, s1, _, _ = jstep(params, state, jnp.array([0.5, 1.0]))
    w = 0.75  # textbook filter form: weight 1 - k_A = T_f / (T_f + dt) on the previous value
    np.testing.assert_allclose(
        np.asarray(s1.command), [(1 - w) * 0.5 * cfg.sw_max_deg, (1 - w) * cfg.v_max_forward_mps], rtol=1e-5
    )
    _, s2, _, _ = jstep(params, s1, jnp.array([-1.0, -1.0]))
    expected = [
        w * s1.command[0] - (1 - w) * cfg.sw_max_deg,
        w * s1.command[1] - (1 - w) * cfg.v_max_reverse_mps,
    ]
    np.testing.assert_allclose(np.asarray(s2.command), expected, rtol=1e-5)


def test_is_terminal_and_discount_follow_the_outcome(env, params, jreset, jstep):
    _, state = jreset(params, SCENARIOS.index(EASY), 0)
    assert not bool(env.is_terminal(state, params)) and float(env.discount(state, params)) == 1.0
    for _ in range(120):
        _, state, _, info = jstep(params, state, jnp.array([0.0, 1.0]))
        if bool(info["terminated"]):
            break
    assert bool(env.is_terminal(state, params)) and float(env.discount(state, params)) == 0.0
    # the same observation, up to float32 rounding of two compiled programs
    np.testing.assert_allclose(
        np.asarray(env.get_obs(state, params)), np.asarray(info["final_obs"]), rtol=1e-6, atol=1e-7
    )


def test_bad_names_are_refused_with_the_choices():
    with pytest.raises(ValueError, match="valid sets: train, interp, extrap"):
        MudPitEnv("validation")
    with pytest.raises(ValueError, match="unknown scenario id 'train-mu9'"):
        resolve_scenarios(scenario_ids=["train-mu9"])
    with pytest.raises(ValueError, match=r"unknown EnvConfig key\(s\) 'k_pp'; valid keys: dt, t_max"):
        config_from_kwargs(k_pp=1.0)
    assert config_from_kwargs(k_term=50.0).k_term == 50.0


def test_params_refuse_a_steering_range_beyond_the_simulator():
    with pytest.raises(ValueError, match=r"sw_max_deg = 2000\.0 exceeds the simulator's steering-wheel"):
        make_params(resolve_scenarios(scenario_ids=[EASY]), EnvConfig(sw_max_deg=2000.0))
    with pytest.raises(ValueError, match="must equal the simulator's control step"):
        make_params(resolve_scenarios(scenario_ids=[EASY]), EnvConfig(dt=0.05), VehicleParams())


def test_heading_offsets_are_normal_quantiles():
    np.testing.assert_array_equal(heading_offsets(0.0, 8), [0.0])
    h = heading_offsets(0.1, 4)
    # N(0, 1) quantiles at 1/8, 3/8, 5/8, 7/8
    np.testing.assert_allclose(h, 0.1 * np.array([-1.1503494, -0.3186394, 0.3186394, 1.1503494]), rtol=1e-6)
    with pytest.raises(ValueError, match="heading_samples must be >= 2"):
        heading_offsets(0.1, 1)


@pytest.fixture(scope="module")
def variant():
    """Every option beside the paper's MDP in one program: heading noise, the extended observation, the
    stricter success, the shaped task reward and a history of three frames two steps apart, on two pits."""
    cfg = EnvConfig(
        heading_noise_rad=0.1,
        observation="extended",
        success_mode="whole_machine",
        reward="task-climb",
        history_frames=3,
        history_stride=2,
    )
    env = MudPitEnv(config=cfg, scenario_ids=[EASY, MEDIUM], heading_samples=4)
    return env, env.default_params


def test_heading_noise_gives_distinct_settled_starts(variant):
    env, params = variant
    assert params.n_headings == 4
    yaws = np.asarray(params.start_sensors.yaw[0])
    np.testing.assert_allclose(yaws, math.pi / 2 + heading_offsets(0.1, 4), atol=0.02)
    drawn = {round(float(env.reset(jax.random.PRNGKey(k), params)[1].sensors.yaw), 4) for k in range(16)}
    assert len(drawn) > 1 and drawn <= {round(float(y), 4) for y in yaws}


def test_extended_observation_and_whole_machine_success(variant, jreset, jstep):
    env, params = variant
    assert env.observation_space(params).shape == (45,)  # three frames of 15
    obs, state = jreset(params, 0, 1)
    assert obs.shape == (45,) and np.all(np.asarray(obs) >= -1.0) and np.all(np.asarray(obs) <= 1.0)
    obs = obs[:15]  # the newest frame
    assert float(state.sensors.yaw) == pytest.approx(math.pi / 2 + heading_offsets(0.1, 4)[1], abs=0.02)
    # entry 9 is the heading relative to the outward radial direction pi/2 - phi_s, over pi
    s = state.sensors
    phi = math.atan2(float(s.drum_pos[0]), float(s.drum_pos[1]))
    rel = math.remainder(float(s.yaw) - (math.pi / 2 - phi), 2 * math.pi)
    assert float(obs[9]) == pytest.approx(rel / math.pi, abs=1e-4)
    first_rim_exit = None
    for t in range(200):
        obs, state, _, info = jstep(params, state, jnp.array([0.0, 1.0]))
        if first_rim_exit is None and float(info["r_s"]) > 5.0:
            first_rim_exit = t
        if bool(info["terminated"]):
            break
    assert bool(info["success"])
    # the rear wheels leave the pit well after the drum (the 3.18 m wheelbase at ~1.5 m/s)
    assert t - first_rim_exit >= 15


def test_progress_cannot_be_farmed_by_rocking(params, jreset, jstep):
    """Eq. (12) telescopes: rocking forward and back earns k_p (r_final - r_0), however often it turns,
    so the progress of a rocking episode is no more than that of driving straight to where it ended."""
    _, state = jreset(params, SCENARIOS.index(MEDIUM), 0)
    r0 = float(np.hypot(*np.asarray(state.sensors.drum_pos[:2])))
    rocking = ([[0.0, 1.0]] * 10 + [[0.0, -1.0]] * 14) * 3
    _, out = run(jstep, params, state, rocking)
    progress = np.array([float(o[2]["r_progress"]) for o in out])
    r_final = float(out[-1][2]["r_s"])
    assert np.sum(progress > 0.05) >= 10 and np.sum(progress < -0.05) >= 10  # it really went back and forth
    assert progress.sum() == pytest.approx(params.config.k_p * (r_final - r0), abs=1e-3)
    # the forward legs alone paid several units more; the reverse legs took exactly that back
    assert progress[progress > 0].sum() > progress.sum() + 3.0


def test_a_reset_onto_the_machines_own_map_is_virgin_soil(env, params, jstep):
    """A reset reuses the machine's rut map in a new epoch instead of clearing it: after an episode has
    rutted the pit, the reset machine steps exactly as one on a fresh map, and the old ruts are still
    in the map, in the old epoch. gymnax's auto-reset (``env.step`` at ``done``) resets that way."""
    scenario = SCENARIOS.index(MEDIUM)
    _, used = reset_to(params, scenario, 0)
    used, _ = run(jstep, params, used, [[0.6, 1.0]] * 30)
    old_map = np.asarray(used.vehicle.soil)
    assert (old_map[..., 0] > 0.05).sum() > 50  # the drum and tyres have rutted the pit
    _, fresh = reset_to(params, scenario, 0)
    _, again = reset_to(params, scenario, 0, previous=used)
    assert float(again.vehicle.soil_epoch) == float(used.vehicle.soil_epoch) + 1
    np.testing.assert_array_equal(np.asarray(again.vehicle.soil), old_map)
    actions = [[-0.4, 1.0]] * 10
    for (o_fresh, r_fresh, _), (o_again, r_again, _) in zip(
        run(jstep, params, fresh, actions)[1], run(jstep, params, again, actions)[1], strict=True
    ):
        np.testing.assert_array_equal(o_again, o_fresh)
        assert r_again == r_fresh

    # the auto-reset: a state whose step ends the episode (it already ran out of time)
    timed_out = dataclasses.replace(
        used, reward=dataclasses.replace(used.reward, step=jnp.int32(params.max_steps_in_episode))
    )
    _, reset, _, done, _ = env.step(jax.random.PRNGKey(0), timed_out, jnp.zeros(2), params)
    assert bool(done)
    assert float(reset.vehicle.soil_epoch) == float(used.vehicle.soil_epoch) + 1
    assert int(reset.reward.step) == 0


def test_history_stacks_past_frames_and_a_reset_shows_none_of_the_last_episode(variant, jreset, jstep):
    """Three frames two steps apart, with the shaped task reward, over an escape and the episode after
    it: each observation holds its own frame and those of 2 and 4 steps before, the first observations
    of an episode only its reset's frame, and the escape's discounted shaping is -Phi of its start."""
    _, params = variant
    cfg = params.config
    obs, state = jreset(params, 0, 0)
    frames, shaping, ends, climb0 = [np.asarray(obs).reshape(3, 15)], [], [], []
    climb0.append(float(measure(params, state.scenario, state.vehicle, state.sensors).climb_height))
    for t in range(1, 161):
        obs, state, reward, info = jstep(params, state, jnp.array([0.3, 1.0]))
        assert float(reward) == pytest.approx(float(info["r_terminal"] + info["r_climb_shaping"]), abs=1e-4)
        shaping.append(float(info["r_climb_shaping"]))
        frames.append(np.asarray(obs).reshape(3, 15))
        if bool(info["terminated"]):
            ends.append(t)
            obs, state = jreset(params, 0, 0)  # the next episode; its first observation replaces this one
            frames[-1] = np.asarray(obs).reshape(3, 15)
            climb0.append(float(measure(params, state.scenario, state.vehicle, state.sensors).climb_height))
    assert ends, "the easy pit is left within the rollout"
    starts = np.array([0, *ends])  # observation index of every reset
    for t in range(161):
        since = t - starts[starts <= t].max()  # steps since this episode's reset
        for f in (1, 2):
            np.testing.assert_array_equal(frames[t][f], frames[max(t - 2 * f, t - since)][0])
    shaping = np.array(shaping)
    for begin, end, h0 in zip(starts, ends, climb0, strict=False):
        discounted = np.sum(cfg.shaping_gamma ** np.arange(end - begin) * shaping[begin:end])
        assert discounted == pytest.approx(-cfg.k_climb * h0, rel=1e-4, abs=1e-3)
