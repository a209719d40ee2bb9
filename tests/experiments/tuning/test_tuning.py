"""`mudpit tune`: the validation pits, the search spaces, and a study that survives kills, shares its
storage between workers and records a failing trial without stopping.

The studies here are tiny: one validation pit and tests/experiments/tinyrun.py's run (its two training
pits, T_max 16, 8 envs x 16 steps, two seeds, 4 iterations in chunks of 2), so that a trial at
critic_lambda 0.95 trains with the very program the shared tiny run compiled (JAX's disk cache)."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from mudpit.cli import main
from mudpit.terrain.scenarios import S_BM, S_D, S_MU, scenario_set
from tests.experiments.tinyrun import RUN_CHUNK, RUN_EPISODES, RUN_T_MAX, SMALL, TRAIN_SCENARIOS

optuna = pytest.importorskip("optuna")

from mudpit.experiments.tuning import spaces, study  # noqa: E402
from mudpit.experiments.tuning.validation import split_training_set  # noqa: E402

SRC = Path(__file__).resolve().parents[3] / "src"
FIT = TRAIN_SCENARIOS
VALIDATION = ("train-mu0.35-b1.0-d0.08",)  # (0 + 0 + 0) mod 8 == 0: a validation pit
FIXED = {"algo": SMALL, "env": {"t_max": RUN_T_MAX}}
#: Two values of one field: the trials of every test here compile one of two programs, cached on disk.
SPACE = {"critic_lambda": {"choices": [0.95, 0.9]}}
#: tinyrun's budget: 32 episodes of T_max 16 = 512 steps = 4 iterations of 128, in 2 chunks.
EPISODES, CHUNK, SEEDS = RUN_EPISODES, RUN_CHUNK, (100, 101)

#: One value head cannot give Eq. (35) its sigma_V: the config refuses it, so a trial at 1 fails; five is
#: TAMPO's own, and a trial at five compiles the program of the other trials here.
FAILING_SPACE = {**SPACE, "num_value_heads": {"choices": [5, 1]}}
FAILING = {"critic_lambda": 0.9, "num_value_heads": 1}

#: A worker of the tiny study, as a script: argv is (out, trials, space as JSON).
WORKER = textwrap.dedent(
    f"""
    import json, sys
    from mudpit.cli import keep_compiled_programs
    keep_compiled_programs()
    from mudpit.experiments.tuning import spaces, study
    from mudpit.terrain.scenarios import get_scenario
    out, trials = sys.argv[1], int(sys.argv[2])
    fixed = {FIXED!r}
    space = spaces.space_from_json(json.loads(sys.argv[3]), "tampo", "full", fixed["algo"])
    spec = study.StudySpec("tampo", "full", {EPISODES}, {SEEDS!r}, fixed, space, prune=False)
    pits = (tuple(map(get_scenario, {FIT!r})), tuple(map(get_scenario, {VALIDATION!r})))
    worker = study.Worker(spec, out, study.default_storage(out), trials, pits=pits, chunk_iterations={CHUNK})
    print("ran", worker.run(), flush=True)
    """
)


def _spec(space=SPACE):
    return study.StudySpec(
        "tampo",
        "full",
        EPISODES,
        SEEDS,
        FIXED,
        spaces.space_from_json(space, "tampo", "full", FIXED["algo"]),
        False,
    )


def _env():
    return dict(os.environ, PYTHONPATH=str(SRC))


def _worker(out, trials, space=SPACE):
    return subprocess.Popen(
        [sys.executable, "-c", WORKER, str(out), str(trials), json.dumps(space)],
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _trials(out):
    return optuna.load_study(study_name="tampo-full", storage=study.default_storage(out)).get_trials()


# ---- the validation pits ----------------------------------------------------------------------------------


def test_the_validation_pits_are_training_pits_apart_from_the_fitting_ones_and_the_test_sets():
    fitting, validation = split_training_set()
    assert len(validation) == 96 and len(fitting) == 768 - 96
    ids = {s.id for s in validation}
    assert not ids & {s.id for s in fitting}
    assert ids <= {s.id for s in scenario_set("train")}
    test_pits = [*scenario_set("interp"), *scenario_set("extrap")]
    assert not ids & {s.id for s in test_pits}
    params = {(s.mu_base, s.b_m, s.depth) for s in validation}
    assert not params & {(s.mu_base, s.b_m, s.depth) for s in test_pits}
    # stratified: every grid value of each parameter holds its equal share
    assert {sum(s.mu_base == mu for s in validation) for mu in S_MU} == {12}
    assert {sum(s.b_m == b for s in validation) for b in S_BM if b != 3.0} == {12}
    assert {sum(s.depth == d for s in validation) for d in S_D} == {8}


def test_the_objective_is_the_mean_over_seeds_of_sr_with_aet_as_tie_break():
    result = {
        "env_config": {"t_max": 256, "dt": 0.1},
        "per_seed": [
            {"seed": 100, "sr_pct": 50.0, "aet_s": 10.0},
            {"seed": 101, "sr_pct": 0.0, "aet_s": None},
        ],
    }
    score, per_seed = study.validation_score(result)
    # a seed without an escape counts the whole episode, 25.6 s
    assert score == pytest.approx(((50.0 - 0.1) + (0.0 - 0.256)) / 2)
    assert per_seed[1]["aet_s"] == pytest.approx(25.6)
    # one pit of 96 (1.04 %) outweighs any A.E.T. difference
    assert 100 / 96 > study.AET_WEIGHT * 25.6


# ---- the search spaces ------------------------------------------------------------------------------------


@pytest.mark.parametrize("algorithm", ["tampo", "ppo", "sac", "ddpg"])
def test_every_space_holds_the_as_printed_setting_and_only_unprinted_fields(algorithm):
    from mudpit.agents.registry import default_config

    space = spaces.space_of(algorithm)
    printed = spaces.as_printed_params(algorithm, "full", space, {})
    config = default_config(algorithm)
    assert (
        spaces.config_overrides(algorithm, "full", printed).items()
        <= {
            **vars(config),
            "alpha_0": getattr(config, "alpha_0", None),
            "alpha_min": getattr(config, "alpha_min", None),
        }.items()
    )
    table_values = {
        "gamma",
        "actor_lr",
        "critic_lr",
        "learning_rate",
        "gae_lambda",
        "tau",
        "clip_eps",
        "ent_coef",
    }
    assert not {p.name for p in space} & table_values
    assert all(p.reason for p in space)


def test_tampos_alpha_scale_moves_alpha_0_and_alpha_min_together():
    overrides = spaces.config_overrides("tampo", "full", {"alpha_scale": 0.05, "epochs": 3})
    assert overrides == {"alpha_0": pytest.approx(0.01), "alpha_min": pytest.approx(0.0005), "epochs": 3}


@pytest.mark.parametrize(
    ("space", "words"),
    [
        ({"bogus": {"low": 0, "high": 1}}, "not a field"),
        ({"critic_lambda": {"low": 1.0, "high": 0.0}}, "below high"),
        ({"critic_lambda": {"low": 0.0, "high": 0.5}}, "as-printed value 0.95"),
        ({"actor_lr": {"low": 0.0, "high": 1e-3, "log": True}}, "log range needs low > 0"),
        ({"epochs": {"choices": []}}, "non-empty choices"),
        ({"epochs": [1, 2]}, "takes an object"),
    ],
)
def test_a_bad_space_is_refused_naming_the_problem(space, words):
    with pytest.raises(ValueError, match=words):
        spaces.space_from_json(space, "tampo", "full", {})


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--set", "bogus=1"], "unknown --set key 'bogus'"),
        (["--set", "epochs=3"], "searched by the study's space"),
        # a value the config refuses: refused here, not once by each worker
        (["--set", "reward=bogus"], "EnvConfig.reward must be one of ticr, task-climb, ticr-climb"),
        (["--set", "gamma=2"], "TAMPOConfig.gamma must be in [0, 1]"),
        (["--set", "alpha_0=0.1"], "alpha_scale: searched by the study's space"),
        (["--preset", "nope"], "no such file, nor a preset of tampo so named"),
        (["--seeds", "0,100"], "seeds 0-4 are the reproduction's"),
        (["--trials", "0"], "--trials must be >= 1"),
        (["--space", "SPACE"], "not valid JSON"),
    ],
)
def test_bad_tune_input_is_one_line_and_exit_2(tmp_path, capsys, argv, words):
    (tmp_path / "space.json").write_text("{not json")
    argv = [a.replace("SPACE", str(tmp_path / "space.json")) for a in argv]
    assert main(["tune", "--algo", "tampo", "--out", str(tmp_path / "study"), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err


def test_a_preset_is_fixed_for_every_trial_and_the_study_searches_the_rest(tmp_path, monkeypatch, capsys):
    """TAMPO's tuned preset fixes every field of its space (alpha_scale through alpha_0 and alpha_min),
    so `mudpit tune --preset tuned --trials 1` scores the preset itself; --set beside it adds to it, and
    a key given by both is refused in one line."""
    opened = []

    def capture(spec, storage):
        opened.append(spec)
        raise ValueError("captured")

    monkeypatch.setattr(study, "open_study", capture)
    out = str(tmp_path / "study")
    assert (
        main(["tune", "--algo", "tampo", "--out", out, "--preset", "tuned", "--set", "reward=task-climb"])
        == 2
    )
    (spec,) = opened
    assert (
        spec.space == ()
        and spec.fixed["algo"]["epochs"] == 10
        and spec.fixed["env"] == {"reward": "task-climb"}
    )
    assert main(["tune", "--algo", "ppo", "--out", out, "--preset", "tuned"]) == 2
    assert {p.name for p in opened[-1].space} == {p.name for p in spaces.space_of("ppo")} - {
        "num_envs",
        "rollout_steps",
        "max_grad_norm",
        "sigma_init",
    }
    capsys.readouterr()
    assert main(["tune", "--algo", "tampo", "--out", out, "--preset", "tuned", "--set", "epochs=3"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "also set by the preset" in err


def test_a_study_refuses_a_command_that_differs_from_the_one_it_was_made_with(tmp_path):
    url = study.default_storage(tmp_path)
    study.open_study(_spec(), url)
    other = _spec({"critic_lambda": {"choices": [0.95, 0.5]}})
    with pytest.raises(ValueError, match="other space"):
        study.open_study(other, url)


@pytest.mark.filterwarnings("ignore:Heartbeat of storage")
def test_a_resumed_worker_and_a_second_worker_draw_other_settings(tmp_path, monkeypatch):
    """Each ask is seeded as Worker.run seeds it (the study's name and trial count, the worker's index):
    a worker that resumes a study, a second worker beside it, or another algorithm's study does not
    draw the first worker's settings again (one fixed seed made a resumed SAC study repeat its random
    start, and PPO's study TAMPO's)."""
    space = {"critic_lambda": {"low": 0.0, "high": 1.0}, "epochs": {"low": 1, "high": 10}}
    spec = _spec(space)
    s, _ = study.open_study(spec, study.default_storage(tmp_path))
    s.tell(s.ask(), 0.0)  # the queued as-printed trial

    def session(worker, asks):
        for _ in range(asks):
            s.sampler = study.sampler_for(s.study_name, len(s.get_trials()), worker)
            trial = s.ask()
            drawn = tuple(p.suggest(trial) for p in spec.space)
            s.tell(trial, 0.0)
            yield drawn

    drawn = [*session(0, 2), *session(0, 2), *session(1, 2)]  # a worker, the same resumed, a second one
    assert len(set(drawn)) == len(drawn)
    firsts = {
        optuna.create_study(sampler=study.sampler_for(name, 1, 0)).ask().suggest_float("x", 0.0, 1.0)
        for name in ("tampo-full", "ppo-full", "sac-full", "ddpg-full")
    }
    assert len(firsts) == 4
    monkeypatch.setenv("MUDPIT_TUNE_WORKER", "x")
    with pytest.raises(ValueError, match="MUDPIT_TUNE_WORKER must be an integer"):
        study.worker_index()


# ---- studies that run -------------------------------------------------------------------------------------


def test_a_study_killed_mid_trial_resumes_and_a_failing_trial_is_recorded_as_the_study_goes_on(tmp_path):
    """A worker killed (SIGKILL) after its trial's first checkpoint; the same command again runs the
    trial again in its directory, resuming its training, runs the queued trial whose config is refused
    (recorded as failed with its error) and stops at two ended trials: nothing lost, nothing run twice.
    The summary names both, and its preset is the completed trial's, as mudpit train --preset reads it."""
    s, _ = study.open_study(_spec(FAILING_SPACE), study.default_storage(tmp_path))
    s.enqueue_trial(FAILING)
    proc = _worker(tmp_path, 2, FAILING_SPACE)
    checkpoint = tmp_path / "trials" / "0000" / "checkpoint.json"
    deadline = time.monotonic() + 600
    while not checkpoint.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    assert checkpoint.exists(), proc.communicate()[0]
    os.kill(proc.pid, signal.SIGKILL)  # after the first of the trial's two chunks
    proc.wait()
    assert json.loads(checkpoint.read_text())["iterations"] == CHUNK
    running, queued = _trials(tmp_path)
    assert running.state == optuna.trial.TrialState.RUNNING and running.user_attrs["as_printed"]
    assert queued.state == optuna.trial.TrialState.WAITING

    again = _worker(tmp_path, 2, FAILING_SPACE)
    out = again.communicate(timeout=900)[0]
    assert again.returncode == 0, out
    assert "trials [0] lost their worker" in out and "trial 1: failed" in out
    killed, failed, retry = _trials(tmp_path)
    assert [t.state.name for t in (killed, failed, retry)] == ["FAIL", "FAIL", "COMPLETE"]
    assert "sigma_V needs an ensemble" in failed.user_attrs["error"] and failed.params == FAILING
    assert retry.system_attrs["failed_trial"] == 0 and retry.params == killed.params
    assert retry.user_attrs["run_dir"] == str(Path("trials") / "0000")  # it resumed the killed training
    assert retry.user_attrs["validated_on"] == list(VALIDATION)  # scored on the validation pits only

    from mudpit.experiments.training.presets import read_preset
    from mudpit.experiments.tuning.summary import write_summary

    write_summary(_spec(FAILING_SPACE), study.default_storage(tmp_path), tmp_path)
    table = (tmp_path / "summary.md").read_text()
    assert "complete (as printed)" in table and "sigma_V needs an ensemble" in table
    preset = read_preset(str(tmp_path / "preset.json"), "tampo")
    assert preset["trial"] == retry.number
    assert preset["overrides"] == {**FIXED["algo"], "critic_lambda": 0.95, "num_value_heads": 5}
    assert (tmp_path / "trials.png").stat().st_size > 0


def test_two_workers_share_one_sqlite_study_without_colliding(tmp_path):
    study.open_study(_spec(), study.default_storage(tmp_path))
    workers = [_worker(tmp_path, 2) for _ in range(2)]
    outs = [w.communicate(timeout=900)[0] for w in workers]
    assert [w.returncode for w in workers] == [0, 0], outs
    trials = _trials(tmp_path)
    complete = [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE]
    # a worker counts the other's running trial, so they stop together (a race at the very end may add one)
    assert 2 <= len(complete) <= 3 and len(complete) == len(trials)
    assert len({t.user_attrs["run_dir"] for t in complete}) == len(complete)
    assert {t.user_attrs["pid"] for t in complete} <= {w.pid for w in workers}
