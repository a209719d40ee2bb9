"""Gymnasium adapters: registration, the environment checker, rendering, bad input, and the vector
environment against the functional one."""

import copy

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.utils.env_checker import check_env

import mudpit  # noqa: F401  (registers MudPitEscape-v0)
from mudpit.env.functional import reset_to, step_to
from mudpit.env.gym import MudPitEscapeEnv, MudPitEscapeVectorEnv
from mudpit.vehicle.geometry import vehicle_geometry
from tests.helpers import EASY, HARD, MEDIUM, SCENARIOS


@pytest.fixture(scope="module")
def genv():
    env = gymnasium.make("MudPitEscape-v0", scenario_ids=SCENARIOS, render_mode="rgb_array")
    yield env
    env.close()


def test_make_builds_the_jax_backed_env(genv):
    base = genv.unwrapped
    assert isinstance(base, MudPitEscapeEnv)
    assert base.env_params.scenario_ids == SCENARIOS
    assert genv.observation_space.shape == (9,) and genv.observation_space.dtype == np.float32
    assert genv.action_space.shape == (2,)
    np.testing.assert_array_equal(genv.action_space.low, [-1, -1])


def test_gymnasium_env_checker_passes(genv):
    check_env(genv.unwrapped)


def test_reset_options_and_step_info(genv):
    obs, info = genv.reset(seed=0, options={"scenario": EASY})
    assert info["scenario_id"] == EASY and genv.observation_space.contains(obs)
    obs, reward, terminated, truncated, info = genv.step(np.array([0.0, 1.0], np.float32))
    assert isinstance(reward, float) and not terminated and not truncated
    for key in ("r_progress", "r_tae", "d_t", "d_star", "mu_eff", "climb_height", "adhesion_zone", "success"):
        assert key in info
    assert isinstance(info["success"], bool) and isinstance(info["adhesion_zone"], int)
    with pytest.raises(ValueError, match="valid options: scenario, heading_index"):
        genv.reset(options={"level": 3})
    with pytest.raises(ValueError, match="not in this bank"):
        genv.reset(options={"scenario": "train-mu0.40-b2.0-d0.08"})
    with pytest.raises(ValueError, match=r"index in \[0, 4\)"):
        genv.reset(options={"scenario": 9})


def test_a_failed_first_reset_leaves_a_made_env_usable_with_the_checker_on():
    """Issue 36, 3: Gymnasium's passive checker marks its first reset checked before running it; a
    first reset that raised made every later first step a TypeError inside the checker."""
    env = gymnasium.make("MudPitEscape-v0", scenario_ids=SCENARIOS, disable_env_checker=False)
    checkers = []
    inner = env
    while isinstance(inner, gymnasium.Wrapper):
        checkers += [inner] * isinstance(inner, gymnasium.wrappers.PassiveEnvChecker)
        inner = inner.env
    assert checkers, "the env checker is on"
    with pytest.raises(ValueError, match="not in this bank"):
        env.reset(options={"scenario": "typo"})
    with pytest.raises(ValueError, match="heading_index must be an integer"):
        env.reset(options={"heading_index": -1})
    obs, _ = env.reset(seed=0, options={"scenario": EASY})
    obs, reward, terminated, truncated, _ = env.step(np.array([0.0, 1.0], np.float32))
    assert np.all(np.isfinite(obs)) and np.isfinite(reward) and not (terminated or truncated)
    env.step(np.array([0.0, 1.0], np.float32))
    env.close()


def test_the_episode_ends_in_success_on_the_easy_pit(genv):
    genv.reset(seed=1, options={"scenario": EASY})
    for _ in range(120):
        _, reward, terminated, truncated, info = genv.step(np.array([0.0, 1.0], np.float32))
        if terminated or truncated:
            break
    assert terminated and not truncated and info["success"]
    assert reward > 0.9 * genv.unwrapped.env_params.config.k_term  # Eq. (26) pays the escape
    # the ended episode takes no further step (it would pay the escape again) until a reset
    with pytest.raises(ResetNeeded, match=r"the episode has ended \(terminated\): call reset\(\)"):
        genv.step(np.array([0.0, 1.0], np.float32))
    genv.reset(seed=1, options={"scenario": EASY})
    assert genv.step(np.array([0.0, 1.0], np.float32))[1] < reward


def test_bad_actions_raise_clear_errors(genv):
    genv.reset(seed=0, options={"scenario": MEDIUM})
    base = genv.unwrapped
    with pytest.raises(ValueError, match="must be finite"):
        base.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        base.step(np.array([0.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match="numeric"):
        base.step("forward")
    base.step(np.array([0.0, 0.5]))  # a good action still works after the refusals


def test_unknown_config_keys_and_sets_are_refused():
    with pytest.raises(ValueError, match=r"unknown EnvConfig key\(s\) 'kp'; valid keys:"):
        gymnasium.make("MudPitEscape-v0", scenario_ids=[EASY], kp=1.0)
    with pytest.raises(ValueError, match="valid sets: train, interp, extrap"):
        gymnasium.make("MudPitEscape-v0", scenario_set="test")
    with pytest.raises(ValueError, match="render_mode must be one of"):
        MudPitEscapeEnv(scenario_ids=[EASY], render_mode="human")


def test_config_overrides_reach_the_params():
    env = gymnasium.make("MudPitEscape-v0", scenario_ids=SCENARIOS, k_term=80.0)
    assert env.unwrapped.env_params.config.k_term == 80.0


def test_render_draws_the_roller_in_the_pit(genv):
    genv.reset(seed=0, options={"scenario": EASY})
    first = genv.render()
    for _ in range(20):
        genv.step(np.array([0.5, 1.0], np.float32))
    later = genv.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    assert len(np.unique(first.reshape(-1, 3), axis=0)) > 20  # a drawing, not a blank canvas
    assert np.mean(np.abs(first.astype(int) - later.astype(int))) > 0.5  # the machine moved


@pytest.fixture(scope="module")
def venv():
    env = gymnasium.make_vec("MudPitEscape-v0", num_envs=4, scenario_ids=SCENARIOS)
    yield env
    env.close()


def test_make_vec_is_one_batched_jax_env(venv):
    assert isinstance(venv, MudPitEscapeVectorEnv)  # not a SyncVectorEnv of Python copies
    assert venv.num_envs == 4
    assert venv.observation_space.shape == (4, 9) and venv.action_space.shape == (4, 2)
    assert venv.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.SAME_STEP


def test_vector_env_equals_the_functional_env(venv):
    """Same starts and actions: the batched step gives the functional step's numbers, env by env, to the
    bit against the functional step batched by ``jax.vmap`` (against four single programs only to float32
    noise, which the soil's stick law, a stiff implicit damper at low speed, amplifies over steps)."""
    params = venv.env_params
    obs, _ = venv.reset(seed=0, options={"scenario": list(SCENARIOS)})
    starts = [reset_to(params, i, 0) for i in range(4)]
    np.testing.assert_allclose(obs, np.stack([np.asarray(o) for o, _ in starts]), atol=1e-6)
    states = jax.tree.map(lambda *x: jnp.stack(x), *[s for _, s in starts])
    jstep = jax.jit(jax.vmap(step_to, in_axes=(None, 0, 0)))
    rng = np.random.default_rng(0)
    for _ in range(12):
        actions = rng.uniform(-1, 1, (4, 2)).astype(np.float32)
        obs, reward, term, trunc, infos = venv.step(actions)
        o, states, r, info = jstep(params, states, jnp.asarray(actions))
        np.testing.assert_array_equal(obs, np.asarray(o))
        np.testing.assert_array_equal(reward, np.asarray(r))
        np.testing.assert_array_equal(term, np.asarray(info["terminated"]))
        np.testing.assert_array_equal(trunc, np.asarray(info["truncated"]))
        np.testing.assert_array_equal(infos["climb_height"], np.asarray(info["climb_height"]))
        assert infos["_climb_height"].all()


def test_vector_env_resets_finished_envs_in_the_same_step(venv):
    venv.reset(seed=3, options={"scenario": [EASY, HARD, HARD, HARD]})
    for _ in range(120):
        obs, _, term, _, infos = venv.step(np.tile([0.0, 1.0], (4, 1)).astype(np.float32))
        if term[0]:
            break
    assert term[0] and infos["final_info"]["success"][0] and not term[1:].any()
    assert infos["_final_obs"].tolist() == infos["_final_info"].tolist() == [True, False, False, False]
    assert infos["_success"].tolist() == [False, True, True, True]  # the finished one's is in final_info
    final = infos["final_obs"][0]
    assert final.shape == (9,) and final[4] > -0.5  # the last observation: r_s far from the centre
    # the returned one: a fresh start (of a drawn scenario): at rest, at most the pose's drum lead from
    # the pit centre
    lead = vehicle_geometry(venv.env_params.vehicle).drum_ahead_of_cg_m
    np.testing.assert_allclose(obs[0][:3], 0.0, atol=0.02)
    assert obs[0][4] <= 2.0 * lead / venv.env_params.bounds.r_max_m - 1.0 + 0.02


def test_vector_env_bad_input(venv):
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(4, 2\)"):
        venv.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="must be finite"):
        venv.step(np.full((4, 2), np.inf))
    with pytest.raises(ValueError, match="num_envs must be a positive integer"):
        MudPitEscapeVectorEnv(num_envs=0, scenario_ids=[EASY])


def test_vector_infos_follow_gymnasium_sync_vector_env(genv, venv):
    """Same starts and actions as Gymnasium's own SyncVectorEnv (same-step autoreset) over copies of the
    single env: the same info keys, masks and values, final_obs and final_info included. Only the
    scenario drawn for the next episode may differ (each draws it with its own RNG)."""
    base = genv.unwrapped  # copies share its params (no second bank) and keep their own episodes
    sync = gymnasium.vector.SyncVectorEnv(
        [lambda: copy.copy(base)] * 4, autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP
    )
    options = {"scenario": EASY, "heading_index": 0}
    (obs, infos), (sync_obs, sync_infos) = venv.reset(seed=0, options=options), sync.reset(options=options)
    np.testing.assert_allclose(obs, sync_obs, atol=1e-6)
    assert_same_infos(infos, sync_infos)
    actions = np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]], np.float32)  # one escapes
    for _ in range(120):
        obs, reward, term, trunc, infos = venv.step(actions)
        sync_obs, sync_reward, sync_term, sync_trunc, sync_infos = sync.step(actions)
        np.testing.assert_array_equal(term, sync_term)
        np.testing.assert_array_equal(trunc, sync_trunc)
        # one batched program against four single ones: float32 noise (test above)
        np.testing.assert_allclose(reward, sync_reward, rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(obs[~term], sync_obs[~term], rtol=1e-4, atol=1e-5)
        assert_same_infos(infos, sync_infos, new_episode=term | trunc)
        if term[0]:
            break
    assert term.tolist() == [True, False, False, False]
    np.testing.assert_allclose(infos["final_obs"][0], sync_infos["final_obs"][0], atol=1e-5)
    assert infos["scenario_id"][0] == SCENARIOS[infos["scenario"][0]]
    sync.close()


def assert_same_infos(infos: dict, expected: dict, new_episode=None):
    """``infos`` has ``expected``'s keys and masks and its values where a mask is set (final_obs is
    compared by the caller; the scenario of a new episode is drawn)."""
    assert set(infos) == set(expected)
    for key, value in expected.items():
        if key.startswith("_"):
            np.testing.assert_array_equal(infos[key], value, err_msg=key)
        elif isinstance(value, dict):
            assert_same_infos(infos[key], value)
        elif key != "final_obs":
            compared = expected[f"_{key}"].copy()
            if key in ("scenario", "scenario_id") and new_episode is not None:
                compared &= ~new_episode
            got, want = infos[key][compared], value[compared]
            if value.dtype == object:
                assert got.tolist() == want.tolist(), key
            else:
                np.testing.assert_allclose(  # float32 noise, as above
                    got.astype(float), want.astype(float), rtol=1e-4, atol=1e-4, err_msg=key
                )
