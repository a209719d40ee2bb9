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
from mudpit.env.config import EnvConfig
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
    with pytest.raises(ValueError, match=r"StudentConfig\.bc_states must be one of escapes, visited"):
        StudentConfig(bc_states="everywhere")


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
    """The student's loss is PPO's plus bc_coef 2^(-steps/half-life) times the cloning loss, on the
    demonstrations drawn beside each sample (DAPG) or on the teacher's labels of the visited states
    (DAgger); both cloning losses are logged."""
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
    n = 8
    mb = {
        "obs": kept["obs"][:n],
        "action": kept["action"][:n],
        "log_prob": jnp.zeros(n),
        "advantage": jnp.linspace(-1.0, 1.0, n),
        "return": jnp.ones(n),
        "teacher_action": jnp.zeros((n, 2)),
        "demo_obs": kept["obs"][n : 2 * n],
        "demo_action": kept["action"][n : 2 * n],
        "demo_weight": jnp.ones(n),
        "cloning_weight": jnp.full(n, 0.5),
    }
    sq = lambda a, b: float(jnp.mean(jnp.sum((a - b) ** 2, axis=-1)))  # noqa: E731
    mean = lambda obs: algo.actor.apply(ts.params["actor"], obs)[0]  # noqa: E731
    escapes, visited = sq(mean(mb["demo_obs"]), mb["demo_action"]), sq(mean(mb["obs"]), 0.0)
    for states, cloning in (("escapes", escapes), ("visited", visited)):
        coached = make_algorithm("student", algo.env, **{**SMALL, "bc_coef": 2.0, "bc_states": states})
        ppo_total, _ = PPO._loss(coached, ts.params, mb)
        total, scalars = coached._loss(ts.params, mb)
        assert float(scalars["cloning_escapes"]) == pytest.approx(escapes, rel=1e-5)
        assert float(scalars["cloning_visited"]) == pytest.approx(visited, rel=1e-5)
        assert float(total) == pytest.approx(float(ppo_total) + 0.5 * cloning, rel=1e-5)
    decaying = make_algorithm("student", algo.env, **{**SMALL, "bc_coef": 2.0, "bc_half_life_steps": 1000.0})
    assert float(decaying.cloning_weight(jnp.int32(0))) == pytest.approx(2.0)
    assert float(decaying.cloning_weight(jnp.int32(2000))) == pytest.approx(0.5)


def test_the_teacher_shadows_each_episode_from_its_start():
    """DAgger's labels: at the rollout's first states (fresh episodes) the label is the teacher's own
    action from a fresh memory; the memory follows the episode, and one that ends leaves a fresh memory
    for the next (episodes of T_max = 16 steps, rollouts of 8 and 16)."""
    env = MudPitEnv(scenario_ids=(EASY, HARD), config=EnvConfig(t_max=16))
    params = env.default_params
    teacher = RecoveryHeuristic()
    for steps in (8, 16):
        algo = make_algorithm("student", env, **{**SMALL, "rollout_steps": steps, "bc_epochs": 0})
        ts = algo.init(jax.random.PRNGKey(0), params)
        first, _ = jax.vmap(teacher.act, in_axes=(None, 0, 0, None, 0, None))(
            (), ts.teacher_state, ts.loop.obs, None, ts.loop.env_state, params
        )
        rolled, traj, _, _, beside = algo._rollout(ts, params, jax.random.PRNGKey(1))
        np.testing.assert_allclose(beside["teacher_action"][0], first, atol=1e-6)
        ended = np.asarray(traj.done[-1])
        timer = np.asarray(rolled.teacher_state.timer)
        if steps == 8:  # mid-episode: the memory has counted the 8 steps (no switch within 30)
            assert not ended.any() and np.all(timer == 8)
        else:  # every episode timed out at the last step: its memory is the fresh one
            assert ended.all()
            fresh = algo.fresh_teacher_states()
            for now, start in zip(jax.tree.leaves(rolled.teacher_state), jax.tree.leaves(fresh), strict=True):
                np.testing.assert_array_equal(now, start)


def test_the_student_trains_and_resumes_bit_for_bit_with_its_teacher(tmp_path):
    """Its state carries the teacher's steps and memory, and a training stopped after its first chunk
    and resumed logs the episodes (and the cloning loss) of one that ran straight through."""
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
            logs.append({k: f[k] for k in ("episode_return", "cloning_visited")})
    assert first.env_steps_per_seed < result.env_steps_per_seed
    # an evaluation loads it on other pits than it trained on (the state's template is built there)
    trained = read_trained(tmp_path / "straight").load(MudPitEnv(scenario_ids=(EASY, HARD)).default_params)
    assert trained.seeds == [0]
    assert result.resumed_from_iteration == RUN_CHUNK
    for column in ("episode_return", "cloning_visited"):
        np.testing.assert_array_equal(logs[0][column], logs[1][column], err_msg=column)
    assert np.all(np.isfinite(logs[0]["cloning_visited"]))
