"""The tiny trained run that the evaluation and export tests share.

It is tests/experiments/test_train.py's (same MDP, config, seed count and chunks), so the modules share
its compiled training programs: T_max 16, 4 iterations of 8 envs x 16 steps, seeds listed out of order.
"""

from mudpit.env.config import EnvConfig
from mudpit.env.functional import MudPitEnv
from mudpit.experiments.train import make_algorithm, train

RUN_T_MAX, RUN_EPISODES, RUN_CHUNK = 16, 32, 2
TRAIN_SCENARIOS = ("train-mu0.70-b5.0-d0.08", "train-mu0.65-b4.5-d0.16")
SMALL = {"num_envs": 8, "rollout_steps": 16, "minibatches": 2}
SEEDS = (3, 1)


def train_tiny_run(out):
    """Two seeds of TAMPO trained into ``out`` (checkpoint and log); returns (algorithm, env params)."""
    env = MudPitEnv(scenario_ids=TRAIN_SCENARIOS, config=EnvConfig(t_max=RUN_T_MAX))
    algo = make_algorithm("tampo", env, **SMALL)
    train(algo, env.default_params, SEEDS, RUN_EPISODES, out, RUN_CHUNK, show_progress=False)
    return algo, env.default_params
