"""The student: its returns and cloning loss against hand values, demonstrations that are the teacher's
own escapes, a start nearer the teacher than PPO's, and a policy that runs without the pit. Its PPO
iterations are PPO's own (tests/agents/test_ppo.py); `mudpit train --algo student` trains, resumes and
exports through the machinery every algorithm shares (tests/experiments/training/)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mudpit.agents.heuristic import RecoveryHeuristic
from mudpit.agents.registry import make_algorithm
from mudpit.agents.student import StudentConfig, behaviour_cloning_loss, discounted_returns
from mudpit.env.functional import MudPitEnv
from mudpit.experiments.evaluation.rollout import run_episodes
from tests.helpers import EASY, HARD

SMALL = dict(num_envs=4, rollout_steps=16, minibatch_size=32, epochs=2, bc_epochs=4, bc_minibatch_size=64)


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
