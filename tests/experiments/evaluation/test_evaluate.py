"""The evaluation protocol: metric definitions on records with known answers, user pits from CSV, a tiny
trained run end to end through the CLI, and the reference controllers on three pits."""

import json
import shutil

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mudpit.cli import main
from mudpit.env.config import EnvConfig
from mudpit.experiments.evaluation import evaluate as evaluation
from mudpit.experiments.evaluation import statistics
from mudpit.experiments.evaluation.trained import RunDirectory
from mudpit.experiments.store import checkpoint
from mudpit.terrain.scenarios import tier_thresholds
from tests.experiments.tinyrun import PITS_CSV, RUN_T_MAX, tiny_algorithm

#: The reference controllers' MDP (3.2 s episodes): tinyrun's shallow narrow pit is escaped in it, the
#: deep one is not.
T_MAX = 32
REPS = 200


def write(path, text):
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def pits_csv(tmp_path_factory):
    return write(tmp_path_factory.mktemp("pits") / "pits.csv", PITS_CSV)


@pytest.fixture(scope="module")
def pits(pits_csv):
    return evaluation.read_scenarios_csv(pits_csv)


@pytest.fixture(scope="module")
def pit_params(pits):
    return evaluation.env_params_for(pits, EnvConfig(t_max=T_MAX))


@pytest.fixture(scope="module")
def tiny_run(tiny_run_dir):
    """Two seeds of TAMPO, listed out of order, with checkpoint and log on disk; its algorithm and MDP."""
    return (tiny_run_dir, *tiny_algorithm())


# ---- metric definitions on synthetic records -------------------------------------------------------------


def synthetic_records():
    """Three episodes of up to 5 steps (dt 0.1 s): escaped at step 3, timed out, overturned at step 2."""
    alive = np.array([[1, 1, 1, 0, 0], [1, 1, 1, 1, 1], [1, 1, 0, 0, 0]], bool)
    success = np.zeros((3, 5), bool)
    success[0, 2] = success[0, 3] = True  # a frozen episode repeats its last record: masked by alive
    failure = np.zeros((3, 5), bool)
    failure[2, 1] = True
    return {
        "alive": alive,
        "success": success,
        "failure": failure,
        "climb_height": np.array(
            [[0.1, 0.3, 0.5, 0.5, 0.5], [0.1, 0.2, 0.4, 0.3, 0.2], [0.1, 0.2, 9.0, 9, 9]]
        ),
        # Eq. (27)'s total, which A.C.R. sums; the learner's reward may be another (reward=task-climb)
        "r_total": np.array([[1.0, 2, 3, 100, 100], [-1, -1, -1, -1, -1], [0.5, -10, 100, 100, 100]]),
        "reward": np.full((3, 5), 7.0),
        "mu_point": np.array([[0.5, 0.6, 0.7, 0, 0], [0.4, 0.4, 0.4, 0.4, 0.4], [0.3, 0.5, 0, 0, 0]]),
        "adhesion_zone": np.array([[0, 1, 2, 2, 2], [0, 0, 0, 1, 2], [1, 1, 0, 0, 0]]),
    }


def test_episode_metrics_count_only_the_steps_taken():
    m = jax.tree.map(
        np.asarray, evaluation.episode_metrics(synthetic_records(), jnp.array([0.4, 0.5, 1.0]), 0.1)
    )
    np.testing.assert_array_equal(m["success"], [True, False, False])
    np.testing.assert_allclose(m["escape_time_s"], [0.3, np.nan, np.nan])
    np.testing.assert_allclose(m["return"], [6.0, -5.0, -9.5])
    # an escape counts as reaching the rim (the depth); a failure keeps its highest climb
    np.testing.assert_allclose(m["peak_climb_m"], [0.4, 0.4, 0.2])
    np.testing.assert_array_equal(m["failed"], [False, False, True])
    np.testing.assert_array_equal(m["steps"], [3, 5, 2])
    np.testing.assert_allclose(m["mean_adhesion"], [0.6, 0.4, 0.4], rtol=1e-6)
    np.testing.assert_allclose(
        m["dwell"], [[1 / 3, 1 / 3, 1 / 3], [0.6, 0.2, 0.2], [0.0, 1.0, 0.0]], rtol=1e-6
    )
    np.testing.assert_allclose(m["dwell"].sum(axis=-1), 1.0, rtol=1e-6)


def test_seed_summary_aet_over_successes_only_and_per_tier():
    success = [True, False, True, False, True, False]
    times = [10.0, np.nan, 20.0, np.nan, 30.0, np.nan]
    returns = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    tiers = ["easy", "easy", "medium", "medium", "hard", "hard"]
    s = statistics.seed_summary(success, times, returns, tiers)
    assert s["sr_pct"] == pytest.approx(50.0) and s["aet_s"] == pytest.approx(20.0)
    assert s["acr"] == pytest.approx(3.5) and s["successes"] == 3
    assert s["sr_by_tier_pct"] == {"easy": 50.0, "medium": 50.0, "hard": 50.0}
    none = statistics.seed_summary([False, False], [np.nan, np.nan], [0.0, 0.0], ["hard", "hard"])
    assert none["aet_s"] is None and list(none["sr_by_tier_pct"]) == ["hard"]


def test_mean_std_is_the_sample_std_and_skips_missing_values():
    assert statistics.mean_std([50.0, 60.0, 70.0]) == {"mean": 60.0, "std": 10.0, "n": 3}
    assert statistics.mean_std([12.0, None, 14.0]) == {
        "mean": 13.0,
        "std": pytest.approx(np.sqrt(2.0)),
        "n": 2,
    }
    assert statistics.mean_std([42.0]) == {"mean": 42.0, "std": None, "n": 1}
    assert statistics.mean_std([None]) == {"mean": None, "std": None, "n": 0}


def test_tiers_are_the_extrapolation_terciles(pits):
    lo, hi = tier_thresholds()
    assert (lo, hi) == pytest.approx((0.3455, 0.5111), abs=1e-4)
    assert [s.tier for s in pits] == ["easy", "medium", "hard"]
    for s in pits:
        assert (s.difficulty < lo) == (s.tier == "easy") and (s.difficulty >= hi) == (s.tier == "hard")


def fake_result(scores: np.ndarray) -> dict:
    """A result with (seeds, scenarios) successes = scores > 0.5 and peak climbs = scores x depth 1 m."""
    seeds = list(range(scores.shape[0]))
    ids = [f"p{j}" for j in range(scores.shape[1])]
    return {
        "seeds": seeds,
        "scenarios": [{"id": sid, "depth": 1.0} for sid in ids],
        "episodes": [
            {"seed": i, "scenario": sid, "success": bool(scores[i, j] > 0.5), "peak_climb_m": scores[i, j],
             "return": 10 * scores[i, j]}
            for i in seeds
            for j, sid in enumerate(ids)
        ],
    }  # fmt: skip


def test_probability_of_improvement_is_rliables():
    from rliable import metrics

    rng = np.random.default_rng(1)
    x, y = rng.integers(0, 3, (5, 7)).astype(float), rng.integers(0, 3, (4, 7)).astype(float)  # with ties
    y[:, 0] = x[:4, 0] = x[4, 0] = 1.0  # a task where both are equal everywhere
    assert statistics.probability_of_improvement(x, y) == pytest.approx(
        metrics.probability_of_improvement(x, y)
    )


def test_intervals_and_probability_of_improvement():
    rng = np.random.default_rng(0)
    low = fake_result(rng.uniform(0.0, 0.4, (5, 6)))
    high = fake_result(rng.uniform(0.6, 1.0, (5, 6)))
    p = statistics.compare(high, low, reps=REPS)
    assert p["success"] == [1.0, 1.0, 1.0] and p["climb_fraction"][1] == 1.0
    assert statistics.compare(low, high, reps=REPS)["return"][1] == 0.0
    assert statistics.compare(low, low, reps=REPS)["climb_fraction"][1] == pytest.approx(0.5)
    ci = statistics.intervals(high, reps=REPS)["climb_fraction"]["mean"]
    assert ci[0] <= ci[1] <= ci[2] and ci[1] == pytest.approx(
        statistics.score_matrix(high, "climb_fraction").mean()
    )
    assert statistics.intervals(high, reps=REPS) == statistics.intervals(
        high, reps=REPS
    )  # deterministic given its seed
    with pytest.raises(ValueError, match="replications"):
        statistics.intervals(high, reps=-1)
    with pytest.raises(ValueError, match="same scenarios"):
        statistics.compare(high, fake_result(np.ones((5, 4))))


# ---- pits a user describes ------------------------------------------------------------------------------


def test_scenarios_csv_good_rows(tmp_path, pits):
    assert [s.id for s in pits] == ["shallow", "mid", "deep"]
    assert pits[2].a_m == pytest.approx(2 * 0.70 / 0.37)  # Eq. (4) when a_m is not given
    f = write(
        tmp_path / "p.csv", "depth,b_m,mu_base,a_m,noise_seed,id\n0.5,2.0,0.5,2.5,7,a\n0.5,2.0,0.5,,7,b\n"
    )
    given, derived = evaluation.read_scenarios_csv(f)
    assert given.a_m == 2.5 and derived.a_m == 2.0 and given.noise_seed == 7
    assert not given.interference and given.traction_feasible  # the terrain's own flags, derived
    (auto,) = evaluation.read_scenarios_csv(write(tmp_path / "q.csv", "mu_base,b_m,depth\n0.5,2.0,0.5\n"))
    assert auto.id == "custom-mu0.50-b2.0-d0.50" and auto.noise_seed == 0 and auto.set == "custom"


def test_scenarios_csv_reports_every_bad_row(tmp_path):
    rows = [
        "mu_base,b_m,depth,a_m,noise_seed,id",
        "0.5,2.0,0.3,,,ok",
        "0.5,2.0,-0.3,,,negative-depth",
        "abc,2.0,0.3,,,not-a-number",
        "0.5,2.0,0.3,1.5,,short-a",
        "0.35,2.0,0.9,2.1,,steep-a",
        "0.5,2.0,nan,,,nan-depth",
        "0.5,2.0,0.3,,1.5,float-seed",
        "0.5,9.0,0.3,,,too-wide",
        "0.5,2.0,0.3,,,ok",
    ]
    with pytest.raises(ValueError) as err:
        evaluation.read_scenarios_csv(write(tmp_path / "bad.csv", "\n".join(rows) + "\n"))
    lines = str(err.value).splitlines()[1:]
    expected = [
        (3, "depth", "positive"),
        (4, "mu_base", "not a number"),
        (5, "a_m", ">= b_m"),
        (6, "a_m", "Eq. (4)"),
        (7, "depth", "not finite"),
        (8, "noise_seed", "not an integer"),
        (9, "b_m", "radial bound"),
        (10, "id", "repeats the id of line 2"),
    ]
    assert len(lines) == len(expected)
    for line, (number, column, why) in zip(lines, expected, strict=True):
        assert f"bad.csv:{number}: {column} = " in line and why in line
    with pytest.raises(ValueError, match="missing \\['depth'\\]; unknown \\['mu'\\]"):
        evaluation.read_scenarios_csv(write(tmp_path / "cols.csv", "mu_base,b_m,mu\n0.5,2,0.3\n"))
    with pytest.raises(ValueError, match="no pits"):
        evaluation.read_scenarios_csv(write(tmp_path / "empty.csv", "mu_base,b_m,depth\n"))
    with pytest.raises(ValueError, match="cannot read"):
        evaluation.read_scenarios_csv(tmp_path / "absent.csv")


# ---- a tiny trained run, end to end ---------------------------------------------------------------------


def test_trained_run_through_the_cli(tiny_run, pits_csv, tmp_path, capsys):
    run_dir, algo, train_params = tiny_run
    out_file = tmp_path / "tiny.json"
    argv = ["evaluate", "--run", str(run_dir), "--scenarios", str(pits_csv), "--reps", str(REPS)]
    assert main([*argv, "--json", "--out", str(out_file)]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res == json.loads(out_file.read_text())
    assert res["seeds"] == [3, 1] and res["set"] == "custom" and res["run"]["description"] == "stored"
    assert res["env_config"]["t_max"] == RUN_T_MAX and res["env_config"]["heading_noise_rad"] == 0.0
    assert [(e["seed"], e["scenario"]) for e in res["episodes"]] == [
        (s, p) for s in (3, 1) for p in ("shallow", "mid", "deep")
    ]
    for e in res["episodes"]:
        assert 1 <= e["steps"] <= RUN_T_MAX and sum(e["dwell"].values()) == pytest.approx(1.0, abs=1e-5)
        assert (e["escape_time_s"] is not None) == e["success"]
    assert [p["seed"] for p in res["per_seed"]] == [3, 1] and res["aggregate"]["sr_pct"]["n"] == 2
    assert set(res["intervals"]) == set(statistics.SCORES)

    # the loaded weights are each seed's actor in the checkpoint, in the run's seed order
    env_params = evaluation.env_params_for(
        evaluation.read_scenarios_csv(pits_csv), EnvConfig(t_max=RUN_T_MAX)
    )
    loaded = RunDirectory.read(run_dir).load(env_params)
    params, seeds = loaded.params, loaded.seeds
    shapes = jax.eval_shape(algo.init, jax.random.PRNGKey(0), train_params)
    template = jax.tree.map(lambda x: np.zeros((2, *x.shape), x.dtype), shapes)
    meta = json.loads((run_dir / checkpoint.METADATA).read_text())
    identity = checkpoint.Identity(
        **{k: meta[k] for k in ("algorithm", "variant", "config_hash", "package_version")}
    )
    saved = checkpoint.load(run_dir, template, identity)[0].actor_params
    assert seeds == [3, 1]
    for a, b in zip(jax.tree.leaves(params), jax.tree.leaves(saved), strict=True):
        np.testing.assert_array_equal(a, b)

    # the table on the terminal
    assert main([*argv[:-2], "--reps", "0"]) == 0
    table = capsys.readouterr().out
    assert "mean +- std" in table and "S.R. hard %" in table


def test_corrupt_or_foreign_runs_are_refused(tiny_run, pits_csv, tmp_path, capsys):
    argv = ["evaluate", "--scenarios", str(pits_csv), "--reps", "0", "--run"]
    corrupt = tmp_path / "corrupt"
    shutil.copytree(tiny_run[0], corrupt)
    state = next(corrupt.glob("state-*.msgpack"))
    state.write_bytes(state.read_bytes()[:500])
    assert main([*argv, str(corrupt)]) == 2
    assert "truncated or corrupt" in capsys.readouterr().err

    edited = tmp_path / "edited"
    shutil.copytree(tiny_run[0], edited)
    meta = json.loads((edited / checkpoint.METADATA).read_text())
    meta["run"]["config"]["num_envs"] = 16
    checkpoint.write_metadata(edited, meta)  # re-sealed: the config hash must catch it
    assert main([*argv, str(edited)]) == 2
    assert "does not match its config hash" in capsys.readouterr().err

    # a run trained with other vehicle knobs (its hash made to match, as train would have written it)
    other_world = tmp_path / "other-world"
    shutil.copytree(tiny_run[0], other_world)
    world_meta = json.loads((other_world / checkpoint.METADATA).read_text())
    world_meta["run"]["world"]["moduli_scale"] = 0.8
    world_meta["config_hash"] = checkpoint.config_hash(world_meta["run"])
    checkpoint.write_metadata(other_world, world_meta)
    assert main([*argv, str(other_world)]) == 2
    assert "world with other vehicle knobs" in capsys.readouterr().err

    # a checkpoint without its description is read as `mudpit train` writes it: default config, whose
    # shapes this run (8 envs, not 128) does not have
    old = tmp_path / "old"
    shutil.copytree(tiny_run[0], old)
    del meta["run"]
    checkpoint.write_metadata(old, meta)
    assert main([*argv, str(old)]) == 2
    assert "this run expects" in capsys.readouterr().err

    assert main([*argv, str(tmp_path / "nothing")]) == 2
    assert "not a `mudpit train` run directory" in capsys.readouterr().err


def test_run_and_policy_together_are_refused(capsys):
    assert main(["evaluate", "--set", "interp", "--policy", "heuristic", "--run", "x"]) == 2
    assert "not both" in capsys.readouterr().err


# ---- reference controllers ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def heuristic_result(pit_params):
    return evaluation.evaluate(
        pit_params, evaluation.reference_policy("heuristic"), (), [0], batched_params=False, reps=REPS
    )


def test_heuristic_escapes_the_shallow_pit_only(heuristic_result):
    rows = {e["scenario"]: e for e in heuristic_result["episodes"]}
    assert rows["shallow"]["success"] and not rows["deep"]["success"]
    assert rows["shallow"]["peak_climb_m"] == pytest.approx(0.08)
    assert 0.0 < rows["deep"]["peak_climb_m"] < 0.70
    s = heuristic_result["per_seed"][0]
    assert s["sr_by_tier_pct"]["easy"] == 100.0 and s["sr_by_tier_pct"]["hard"] == 0.0


def test_ceiling_is_at_least_every_controller_in_it(pit_params, heuristic_result):
    ceiling = evaluation.evaluate_ceiling(pit_params, reps=REPS)
    for c, h in zip(ceiling["episodes"], heuristic_result["episodes"], strict=True):
        assert c["success"] >= h["success"] and c["peak_climb_m"] >= h["peak_climb_m"] - 1e-6
        assert c["by"] in (*evaluation.FAMILY_NAMES, "heuristic")
        if c["success"] and h["success"]:
            assert c["escape_time_s"] <= h["escape_time_s"]
    assert statistics.compare(ceiling, heuristic_result, reps=REPS)["climb_fraction"][1] >= 0.5


def test_random_policy_seeds_differ(pit_params):
    res = evaluation.evaluate(
        pit_params, evaluation.reference_policy("random"), (), [0, 1], batched_params=False, reps=0
    )
    returns = np.array([e["return"] for e in res["episodes"]]).reshape(2, 3)
    assert not np.allclose(returns[0], returns[1]) and res["intervals"] is None
