"""Training runs end to end on a tiny budget: the log, resume after a stop, refusal of bad checkpoints."""

import json
import shutil

import jax
import numpy as np
import pytest
from tinyrun import RUN_CHUNK as CHUNK
from tinyrun import RUN_EPISODES as EPISODES
from tinyrun import RUN_T_MAX as T_MAX
from tinyrun import SMALL, TRAIN_SCENARIOS

from mudpit.env.config import EnvConfig
from mudpit.env.functional import MudPitEnv
from mudpit.experiments import checkpoint
from mudpit.experiments.train import make_algorithm, parse_seeds, step_budget, train

#: tinyrun.py's MDP and config: episodes of T_max = 16 steps, so that a tiny budget ends many: 32 episodes
#: x 16 = 512 steps per seed; 8 envs x 16 steps = 128 steps per iteration -> 4 iterations in 2 chunks, 64
#: steps per env. These runs use seeds 0 and 1.


@pytest.fixture(scope="module")
def env():
    return MudPitEnv(scenario_ids=TRAIN_SCENARIOS, config=EnvConfig(t_max=T_MAX))


@pytest.fixture(scope="module")
def env_params(env):
    return env.default_params


@pytest.fixture(scope="module")
def algo(env):
    return make_algorithm("tampo", env, **SMALL)


@pytest.fixture(scope="module")
def full_run(tmp_path_factory, algo, env_params):
    out = tmp_path_factory.mktemp("full")
    result = train(algo, env_params, (0, 1), EPISODES, out, chunk_iterations=CHUNK, show_progress=False)
    return out, result


@pytest.fixture(scope="module")
def resumed_run(tmp_path_factory, algo, env_params):
    out = tmp_path_factory.mktemp("resumed")
    first = train(algo, env_params, (0, 1), EPISODES, out, CHUNK, show_progress=False, stop_after_chunks=1)
    second = train(algo, env_params, (0, 1), EPISODES, out, CHUNK, show_progress=False)
    return out, first, second


def test_budget_is_episodes_times_t_max(full_run, env_params):
    _, result = full_run
    assert step_budget(EPISODES, T_MAX) == 512
    assert result.env_steps_per_seed == 512
    assert result.plan.iterations == 4


def test_log_holds_every_finished_episode(full_run):
    out, result = full_run
    with np.load(out / "episodes.npz") as f:
        cols = {k: f[k] for k in f.files}
    assert set(cols) >= {"seed", "episode", "episode_return", "length", "success", "escape_time_s", "r_tae"}
    assert {"alpha", "actor_loss", "critic_loss"} <= set(cols)
    assert [int(np.sum(cols["seed"] == s)) for s in (0, 1)] == result.episodes_per_seed
    # 64 steps per env: every env ends at least 64 / T_max episodes (more if some end early)
    assert min(result.episodes_per_seed) >= 8 * 64 // T_MAX
    assert np.all(cols["length"] >= 1) and np.all(cols["length"] <= T_MAX)
    assert np.all(np.isnan(cols["escape_time_s"]) == ~cols["success"])
    for s in (0, 1):
        np.testing.assert_array_equal(
            cols["episode"][cols["seed"] == s], np.arange(result.episodes_per_seed[s])
        )


def test_resume_ends_with_the_same_episodes_and_a_finite_state(full_run, resumed_run, algo, env_params):
    full_out, full = full_run
    out, first, second = resumed_run
    assert first.env_steps_per_seed == 256 and second.resumed_from_iteration == 2
    assert second.env_steps_per_seed == 512
    assert second.episodes_per_seed == full.episodes_per_seed
    with np.load(full_out / "episodes.npz") as a, np.load(out / "episodes.npz") as b:
        np.testing.assert_array_equal(a["episode_return"], b["episode_return"])
    template = jax.tree.map(lambda x: np.stack([x, x]), algo.init(jax.random.PRNGKey(0), env_params))
    identity_meta = json.loads((out / checkpoint.METADATA).read_text())
    state, _ = checkpoint.load(out, template, checkpoint.Identity(**{k: identity_meta[k] for k in (
        "algorithm", "variant", "config_hash", "package_version")}))  # fmt: skip
    # networks, optimiser moments, TAMPO's context; the env state is left out: its adhesion ring buffer
    # marks unseen slots with -inf on purpose
    learner = (state.actor_params, state.critic_params, state.target_critic_params, state.actor_opt,
               state.critic_opt, state.eta, state.sigma_v_max, state.loop.obs)  # fmt: skip
    for leaf in jax.tree.leaves(learner):
        if np.issubdtype(np.asarray(leaf).dtype, np.floating):
            assert np.all(np.isfinite(leaf))
    assert len(list(out.glob("state-*.msgpack"))) == 1  # older states are removed
    # the checkpoint's training time is both sittings', the second adding its own to the first's
    assert 0.0 < first.total_wall_s < second.total_wall_s
    assert identity_meta["total_wall_s"] == round(second.total_wall_s, 1)


def test_truncated_checkpoint_is_refused(full_run, tmp_path, algo, env_params):
    out = tmp_path / "run"
    shutil.copytree(full_run[0], out)
    state_file = next(out.glob("state-*.msgpack"))
    state_file.write_bytes(state_file.read_bytes()[:1000])
    with pytest.raises(checkpoint.CheckpointError, match="truncated or corrupt"):
        train(algo, env_params, (0, 1), EPISODES, out, CHUNK, show_progress=False)


def test_corrupt_metadata_is_refused(full_run, tmp_path, algo, env_params):
    out = tmp_path / "run"
    shutil.copytree(full_run[0], out)
    (out / checkpoint.METADATA).write_text("{ not json")
    with pytest.raises(checkpoint.CheckpointError, match="unreadable"):
        train(algo, env_params, (0, 1), EPISODES, out, CHUNK, show_progress=False)


def test_mismatched_checkpoint_is_refused(full_run, tmp_path, env, env_params):
    out = tmp_path / "run"
    shutil.copytree(full_run[0], out)
    other = make_algorithm("tampo", env, **{**SMALL, "critic_lambda": 0.0})
    with pytest.raises(checkpoint.CheckpointError, match="config_hash"):
        train(other, env_params, (0, 1), EPISODES, out, CHUNK, show_progress=False)
    ppo = make_algorithm("ppo", env, num_envs=8, rollout_steps=16, minibatch_size=64)
    with pytest.raises(checkpoint.CheckpointError, match="algorithm 'tampo'"):
        train(ppo, env_params, (0, 1), EPISODES, out, CHUNK, show_progress=False)


def test_bad_inputs_are_refused(env):
    with pytest.raises(ValueError, match="valid algorithms"):
        make_algorithm("a3c", env)
    with pytest.raises(ValueError, match="TAMPO ablation"):
        make_algorithm("ppo", env, variant="no-terrain")
    with pytest.raises(ValueError, match="valid keys"):
        make_algorithm("tampo", env, num_env=3)
    assert parse_seeds("0-4") == (0, 1, 2, 3, 4) and parse_seeds("1,5") == (1, 5)
    for bad in ("a-b", "3,3", ""):
        with pytest.raises(ValueError, match="--seeds"):
            parse_seeds(bad)


def test_a_world_description_that_predates_a_knob_counts_it_at_its_neutral_value():
    from mudpit.experiments.train import same_world

    here = {"tractive_fraction": 0.45, "bottom_moduli_ratio": 1.0}
    assert same_world({"tractive_fraction": 0.45}, here)
    assert same_world(here, here)
    assert not same_world({"tractive_fraction": 0.45}, {**here, "bottom_moduli_ratio": 0.8})
    assert not same_world({"tractive_fraction": 0.40}, here)
