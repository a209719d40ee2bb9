"""Users' own pits: the CSV reader's leniency (byte-order mark, spaced header) and strictness (the
observation envelope, blame on the right column), Scenario objects, and the pits reaching every front
door (``MudPitEnv``, ``gymnasium.make``, ``gymnasium.make_vec``).

The CSV holds four pits, as many as the shared test bank, so its envs reuse the compiled programs."""

import gymnasium
import numpy as np
import pytest
from gymnasium.error import ResetNeeded

import mudpit  # noqa: F401  (registers MudPitEscape-v0)
import mudpit.env.pits as pits_module
from mudpit.env.config import EnvConfig
from mudpit.env.functional import MudPitEnv, resolve_scenarios
from mudpit.env.pits import read_scenarios_csv
from mudpit.terrain.scenarios import custom_scenario, get_scenario
from tests.helpers import EASY, HARD

PITS = "mu_base,b_m,depth,id\n0.70,5.0,0.16,wide\n0.55,2.0,0.32,mid\n0.37,3.3,0.70,deep\n0.60,4.0,0.20,low\n"
IDS = ("wide", "mid", "deep", "low")
FORWARD = np.array([0.0, 1.0], np.float32)


@pytest.fixture(scope="module")
def pits_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("pits") / "pits.csv"
    path.write_text(PITS)
    return path


def refusal(tmp_path, text: str) -> str:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError) as err:
        read_scenarios_csv(path)
    return str(err.value)


def test_a_byte_order_mark_and_a_spaced_header_are_read(tmp_path):
    path = tmp_path / "excel.csv"
    path.write_bytes("\ufeffmu_base, b_m ,depth, id\n0.5,2.0,0.3,mine\n".encode())
    (pit,) = read_scenarios_csv(path)
    assert (pit.id, pit.mu_base, pit.b_m, pit.depth) == ("mine", 0.5, 2.0, 0.3)


@pytest.mark.parametrize("mu", ["1.2", "0.1"])
def test_mu_base_outside_the_observation_envelope_is_refused(tmp_path, mu):
    message = refusal(tmp_path, f"mu_base,b_m,depth\n{mu},2.0,0.3\n")
    (line,) = message.splitlines()[1:]
    assert f"bad.csv:2: mu_base = '{mu}': outside [0.35, 0.7]" in line


def test_a_huge_depth_is_blamed_on_depth_in_a_short_number(tmp_path):
    message = refusal(tmp_path, "mu_base,b_m,depth\n0.5,2.0,1e308\n")
    (line,) = message.splitlines()[1:]
    assert "bad.csv:2: depth = '1e308': deeper than" in line and "(1e+308 > 1 m)" in line
    assert len(line) < 200  # not a 300-digit number


def test_an_a_m_left_to_eq_4_is_held_to_the_radial_bound(tmp_path):
    message = refusal(tmp_path, "mu_base,b_m,depth\n0.35,2.0,1.0\n")
    (line,) = message.splitlines()[1:]
    assert "a_m = '': not given, so Eq. (4) makes it 2 d / mu_base = 5.714 m" in line


def test_scenario_objects_are_checked_like_csv_rows():
    wet = custom_scenario(0.8, 2.0, 0.3)  # physical, but beyond the observation's mu range
    with pytest.raises(ValueError, match=r"scenario 'custom-mu0.80-b2.0-d0.30': mu_base = 0.8: outside"):
        resolve_scenarios(scenarios=[wet])
    ok = custom_scenario(0.5, 2.0, 0.3)
    assert resolve_scenarios(scenarios=ok) == (ok,)
    with pytest.raises(ValueError, match="the id repeats"):
        resolve_scenarios(scenarios=[ok, ok])
    with pytest.raises(ValueError, match=r"Scenario objects \(or a CSV path\), got str at \[0\]"):
        resolve_scenarios(scenarios=[EASY])
    # a config with a wider adhesion range widens the envelope
    assert resolve_scenarios(scenarios=[wet], config=EnvConfig(mu_max=0.8)) == (wet,)


def test_own_pits_are_exclusive_with_the_paper_sets(pits_csv):
    with pytest.raises(ValueError, match=r"either scenarios .* or scenario_set .*, not both"):
        MudPitEnv("interp", scenarios=pits_csv)
    with pytest.raises(ValueError, match="or scenario_ids"):
        gymnasium.make("MudPitEscape-v0", scenario_ids=[EASY], scenarios=str(pits_csv))
    with pytest.raises(ValueError, match="pass scenario_set='extrap'"):
        MudPitEnv(scenarios="extrap")


def test_the_functional_env_runs_the_csv_pits(pits_csv, jreset, jstep):
    env = MudPitEnv(scenarios=pits_csv)
    params = env.default_params
    assert params.scenario_ids == IDS
    np.testing.assert_allclose(np.asarray(params.bank.depth), [0.16, 0.32, 0.70, 0.20])
    _, state = jreset(params, IDS.index("deep"), 0)
    for _ in range(3):
        obs, state, _, info = jstep(params, state, FORWARD)
    assert int(state.scenario) == IDS.index("deep") and not bool(info["obs_out_of_range"])
    assert np.all(np.isfinite(np.asarray(obs)))


def test_gymnasium_make_and_make_vec_run_the_csv_pits(pits_csv):
    env = gymnasium.make("MudPitEscape-v0", scenarios=str(pits_csv))
    with pytest.raises(ResetNeeded, match="no episode has begun"):
        env.unwrapped.step(FORWARD)  # the env itself, past gymnasium.make's OrderEnforcing wrapper
    assert env.unwrapped.env_params.scenario_ids == IDS
    _, info = env.reset(seed=0, options={"scenario": "mid"})
    obs, _, terminated, truncated, _ = env.step(FORWARD)
    assert info["scenario_id"] == "mid" and env.observation_space.contains(obs)
    assert not (terminated or truncated)
    env.close()

    venv = gymnasium.make_vec("MudPitEscape-v0", num_envs=2, scenarios=pits_csv)
    assert venv.env_params.scenario_ids == IDS
    _, infos = venv.reset(seed=0, options={"scenario": ["deep", "low"]})
    assert [IDS[i] for i in infos["scenario"]] == ["deep", "low"]
    obs, *_ = venv.step(np.tile(FORWARD, (2, 1)))
    assert venv.observation_space.contains(obs)
    venv.close()


def test_the_paper_pits_lie_inside_their_own_envelope():
    """The envelope is the paper's sets' extrema: the most extreme paper pits pass as Scenario objects."""
    extremes = [get_scenario(s) for s in (EASY, HARD, "extrap-mu0.68-b4.8-d1.00")]
    assert resolve_scenarios(scenarios=extremes) == tuple(extremes)


def test_a_long_csv_is_checked_without_a_bisection_per_row_and_shows_a_bar(tmp_path, monkeypatch, capsys):
    """Issue 36, 5: the interference flag of every row is one vectorised computation (the per-row
    d_max bisection cost 0.05-0.1 s a row), with a progress bar on a terminal."""
    import mudpit.env.pits as pits
    import mudpit.terrain.scenarios as scenarios

    def per_row(b_m):
        raise AssertionError("a bisection per row")

    monkeypatch.setattr(scenarios, "geometric_d_max", per_row)
    monkeypatch.setattr(pits, "_BAR_FROM_PITS", 3)
    monkeypatch.setattr(pits, "_stderr_is_terminal", lambda: True)
    rows = "".join(f"0.5,{2.0 + 0.01 * k},0.3\n" for k in range(5))
    path = tmp_path / "many.csv"
    path.write_text("mu_base,b_m,depth\n" + rows)
    read = read_scenarios_csv(path)
    assert len(read) == 5 and not any(s.interference for s in read)
    assert "checking pit geometry" in capsys.readouterr().err


def test_distinct_pits_without_ids_get_distinct_ids_and_a_repeat_is_named_as_one(tmp_path):
    """Issue 36, 6: automatic ids rounded to 2 decimals made mu 0.4512 and 0.4538 collide, and the
    refusal asked for ids the user never typed."""
    path = tmp_path / "pits.csv"
    path.write_text("mu_base,b_m,depth,noise_seed\n0.4512,2.0,0.3,0\n0.4538,2.0,0.3,0\n0.45,2.0,0.3,0\n")
    ids = [s.id for s in read_scenarios_csv(path)]
    assert ids == ["custom-mu0.4512-b2.0-d0.30", "custom-mu0.4538-b2.0-d0.30", "custom-mu0.45-b2.0-d0.30"]
    path.write_text("mu_base,b_m,depth,noise_seed\n0.45,2.0,0.3,0\n0.45,2.0,0.3,7\n")  # only the seed differs
    assert len({s.id for s in read_scenarios_csv(path)}) == 2
    message = refusal(tmp_path, "mu_base,b_m,depth\n0.45,2.0,0.3\n0.45,2.0,0.3\n")
    assert "bad.csv:3: id = 'custom-mu0.45-b2.0-d0.30': the same pit as line 2" in message
    assert "give each pit its own id" not in message
    assert "repeats the id of line 2" in refusal(
        tmp_path, "mu_base,b_m,depth,id\n0.45,2,0.3,a\n0.5,2,0.3,a\n"
    )


def test_a_csv_of_many_bad_rows_names_the_first_few_and_counts_the_rest(tmp_path):
    """Issue 36, 9: 10,000 bad rows printed 10,001 lines."""
    message = refusal(tmp_path, "mu_base,b_m,depth\n" + "9.0,2.0,0.3\n" * 500)
    lines = message.splitlines()
    assert lines[0].startswith("500 bad value(s) in") and len(lines) == 2 + pits_module.SHOWN_PROBLEMS
    assert lines[-1].startswith(f"... and {500 - pits_module.SHOWN_PROBLEMS} more")


def test_the_radial_bound_is_the_one_the_docs_state(tmp_path):
    """Issue 36, 9: b_m 5.49 was refused as "5.49 > 5.486" while the docs say a_m, b_m <= 5.49 m."""
    path = tmp_path / "wide.csv"
    path.write_text("mu_base,b_m,depth,a_m\n0.7,5.49,0.1,5.49\n")
    assert read_scenarios_csv(path)[0].b_m == 5.49
    assert "(5.5 > 5.49 m)" in refusal(tmp_path, "mu_base,b_m,depth,a_m\n0.7,5.5,0.1,5.5\n")
