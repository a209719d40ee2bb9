"""The student: its returns and cloning loss against hand values, demonstrations that are the teacher's
own escapes, a start nearer the teacher than PPO's, and a policy that runs without the pit. Its PPO
iterations are PPO's own (tests/agents/test_ppo.py); `mudpit train --algo student` trains, resumes and
exports through the machinery every algorithm shares (tests/experiments/training/)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mudpit.agents.heuristic import RecoveryHeuristic
from mudpit.agents.ppo import PPO
from mudpit.agents.registry import make_algorithm
from mudpit.agents.student import (
    StudentConfig,
    behaviour_cloning_loss,
    demonstration_buffer,
    discounted_returns,
)
from mudpit.env.functional import MudPitEnv
from mudpit.experiments.evaluation.rollout import run_episodes
from tests.helpers import EASY, HARD

SMALL = dict(
    num_envs=4,
    rollout_steps=16,
    minibatch_size=32,
    epochs=2,
    bc_epochs=4,
    bc_minibatch_size=64,
    bc_buffer_size=256,
)


def test_discounted_returns_and_cloning_loss_by_hand():
    reward = jnp.array([[1.0, 2.0, 3.0, 4.0]])
    alive = jnp.array([[True, True, True, False]])  # the episode ended at its third step
    # G_2 = 3, G_1 = 2 + 0.5 * 3 = 3.5, G_0 = 1 + 0.5 * 3.5 = 2.75; nothing after the end
    np.testing.assert_allclose(discounted_returns(reward, alive, 0.5), [[2.75, 3.5, 3.0, 0.0]])
    mean = jnp.array([[0.0, 0.0], [1.0, 1.0], [0.5, -0.5]])
    teacher = jnp.array([[1.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    weight = jnp.array([1.0, 1.0, 0.0])  # the third step is not a demonstration
    assert float(behaviour_cloning_loss(mean, teacher, weight)) == pytest.approx((1.0 + 1.0) / 2)


def test_bad_config_is_refused():
    with pytest.raises(ValueError, match=r"StudentConfig\.teacher must be one of heuristic"):
        StudentConfig(teacher="planner9")
    with pytest.raises(ValueError, match="bc_epochs"):
        StudentConfig(bc_epochs=-1)
    with pytest.raises(ValueError, match="bc_coef"):
        StudentConfig(bc_coef=-0.1)
    with pytest.raises(ValueError, match="bc_half_life_steps"):
        StudentConfig(bc_half_life_steps=0.0)


@pytest.fixture(scope="module")
def student():
    env = MudPitEnv(scenario_ids=(EASY, HARD))
    params = env.default_params
    algo = make_algorithm("student", env, **SMALL)
    return algo, params, algo.demonstrations(params)


def test_demonstrations_are_the_teachers_escapes_step_for_step(student):
    """The teacher driven by the evaluation's own rollout gives the same actions, and only the steps of
    the episodes it escaped weigh: the easy pit's, not the hard one's (the heuristic leaves it in no
    attempt within T_max)."""
    _, params, demos = student
    traj = run_episodes(params, RecoveryHeuristic(), (), jax.random.PRNGKey(0), jnp.arange(2))
    t_max = params.config.t_max
    escaped = np.asarray(traj["success"]).any(axis=1)
    assert escaped.tolist() == [True, False]
    weight = np.asarray(demos["weight"]).reshape(2, t_max)
    alive = np.asarray(traj["alive"])
    np.testing.assert_array_equal(weight, alive & escaped[:, None])
    action = np.asarray(demos["action"]).reshape(2, t_max, 2)
    # two compiled programs of one rollout agree to float32 rounding, which 256 steps of soil amplify
    # (measured: at most 2e-4 of the action's unit range, in the hard pit)
    np.testing.assert_allclose(action[alive], np.asarray(traj["action"])[alive], atol=1e-3)


def test_the_start_is_nearer_the_teacher_than_ppos_and_the_policy_needs_no_pit(student):
    algo, params, demos = student
    ts = algo.init(jax.random.PRNGKey(0), params)
    plain = make_algorithm("ppo", algo.env, **{k: v for k, v in SMALL.items() if not k.startswith("bc")})
    ts0 = plain.init(jax.random.PRNGKey(0), params)

    def cloning_error(actor_params):
        mean, _ = algo.actor.apply(actor_params, demos["obs"])
        return float(behaviour_cloning_loss(mean, demos["action"], demos["weight"]))

    assert cloning_error(ts.params["actor"]) < 0.5 * cloning_error(ts0.params["actor"])
    # the student acts on its observation alone: without the environment's state or params
    obs = demos["obs"][:3]
    action, _ = jax.vmap(lambda o: algo.policy.act(algo.policy_params(ts), (), o, None, None, None))(obs)
    assert action.shape == (3, 2) and bool(jnp.all(jnp.isfinite(action)))


def test_the_cloning_term_in_ppos_loss_by_hand(student):
    """DAPG's decaying term: the student's loss is PPO's plus bc_coef 2^(-steps/half-life) times the
    cloning loss of the demonstrations in the minibatch, and it logs that cloning loss."""
    algo, params, demos = student
    ts = algo.init(jax.random.PRNGKey(0), params)
    # the buffer draws the escaped steps only, each of weight 1, and keeps its shape without any
    kept = ts.demos
    assert kept["obs"].shape == (algo.config.bc_buffer_size, demos["obs"].shape[1])
    assert bool(jnp.all(kept["weight"] == 1.0))
    escaped = {tuple(row) for row in np.asarray(demos["obs"])[np.asarray(demos["weight"]) > 0]}
    assert {tuple(row) for row in np.asarray(kept["obs"])} <= escaped
    none = demonstration_buffer(
        {**demos, "weight": jnp.zeros_like(demos["weight"])}, 8, jax.random.PRNGKey(0)
    )
    assert none["obs"].shape[0] == 8 and not bool(jnp.any(none["weight"]))
    coached = make_algorithm("student", algo.env, **{**SMALL, "bc_coef": 2.0, "bc_half_life_steps": 1000.0})
    assert float(coached.cloning_weight(jnp.int32(0))) == pytest.approx(2.0)
    assert float(coached.cloning_weight(jnp.int32(2000))) == pytest.approx(0.5)
    n = 8
    mb = {
        "obs": kept["obs"][:n],
        "action": kept["action"][:n],
        "log_prob": jnp.zeros(n),
        "advantage": jnp.linspace(-1.0, 1.0, n),
        "return": jnp.ones(n),
        **coached._extra_samples(ts, n, jax.random.PRNGKey(1)),
    }
    ppo_total, _ = PPO._loss(coached, ts.params, mb)
    total, scalars = coached._loss(ts.params, mb)
    mean, _ = coached.actor.apply(ts.params["actor"], mb["demo_obs"])
    cloning = float(jnp.mean(jnp.sum((mean - mb["demo_action"]) ** 2, axis=-1)))
    assert float(scalars["cloning_loss"]) == pytest.approx(cloning, rel=1e-5)
    assert float(total) == pytest.approx(float(ppo_total) + 2.0 * cloning, rel=1e-5)


def test_the_student_trains_and_resumes_bit_for_bit_with_its_demonstrations(tmp_path):
    """Its state carries the teacher's steps, and a training stopped after its first chunk and resumed
    logs the episodes (and the cloning loss) of one that ran straight through."""
    from mudpit.env.config import EnvConfig
    from mudpit.experiments.evaluation.trained import read_trained
    from mudpit.experiments.training.train import train
    from tests.experiments.tinyrun import RUN_CHUNK, RUN_EPISODES, RUN_T_MAX, TRAIN_SCENARIOS

    env = MudPitEnv(scenario_ids=TRAIN_SCENARIOS, config=EnvConfig(t_max=RUN_T_MAX))
    algo = make_algorithm(
        "student",
        env,
        num_envs=8,
        rollout_steps=16,
        minibatch_size=64,
        epochs=2,
        bc_epochs=2,
        bc_coef=1.0,
        bc_buffer_size=256,
    )
    logs = []
    for name, stops in (("straight", None), ("resumed", 1)):
        out = tmp_path / name
        run = dict(chunk_iterations=RUN_CHUNK, show_progress=False, tensorboard=False)
        if stops:
            first = train(algo, env.default_params, (0,), RUN_EPISODES, out, stop_after_chunks=stops, **run)
        result = train(algo, env.default_params, (0,), RUN_EPISODES, out, **run)
        with np.load(out / "episodes.npz") as f:
            logs.append({k: f[k] for k in ("episode_return", "cloning_loss")})
    assert first.env_steps_per_seed < result.env_steps_per_seed
    # an evaluation loads it on other pits than it trained on (the state's template is built there)
    trained = read_trained(tmp_path / "straight").load(MudPitEnv(scenario_ids=(EASY, HARD)).default_params)
    assert trained.seeds == [0]
    assert result.resumed_from_iteration == RUN_CHUNK
    for column in ("episode_return", "cloning_loss"):
        np.testing.assert_array_equal(logs[0][column], logs[1][column], err_msg=column)
    assert np.all(np.isfinite(logs[0]["cloning_loss"]))
