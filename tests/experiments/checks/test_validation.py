"""The six validation checks of docs/design.md §3, as tests (the same functions `mudpit validate` runs).

Each test asserts its own threshold on the measured values, so a check whose threshold drifts in the
code under test still fails here."""

import numpy as np
import pytest

from mudpit.experiments.checks import validation


def test_check1_static_load_split_matches_the_table_moment_balance():
    r = validation.check_static_load_split()
    measured, expected = np.asarray(r.measured), np.asarray(r.details["expected_N"])
    np.testing.assert_allclose(expected, validation.tables_moment_balance(), rtol=1e-6)
    assert np.all(np.abs(measured - expected) / expected <= 0.02), r.details
    assert r.passed


def test_check2_steady_turning_radius_is_kinematic_within_10_percent_on_the_understeer_side():
    r = validation.check_steady_turning(angles_deg=(10.0, 30.0))
    for row in r.details["rows"]:
        assert row["radius_kinematic_m"] == pytest.approx(
            validation.kinematic_radius(np.radians(row["articulation_deg"])), rel=1e-3
        )
        deviation = (row["radius_sim_m"] - row["radius_kinematic_m"]) / row["radius_kinematic_m"]
        assert 0.0 <= deviation <= 0.10, r.details
    assert r.passed


def test_check3_s_manoeuvre_yaw_follows_the_kinematic_model():
    r = validation.check_s_manoeuvre()
    dry, wet = r.measured
    assert dry >= 0.95 and wet >= 0.80, r.measured  # the paper's sim vs measurement: 0.984 / 0.839
    assert r.passed


def test_check4_traction_limited_grade_within_2_degrees_of_theory():
    r = validation.check_traction_grade(mus=(0.35, 0.70))
    for row in r.details["rows"]:
        assert abs(row["sim_deg"] - row["theory_deg"]) <= 2.0, r.details
    assert r.passed


def test_check5_rest_and_random_commands_stay_finite():
    r = validation.check_rest_and_robustness(n_envs=64, steps=40)
    m = r.measured
    assert m["rest_drift_m"] < 0.01 and m["nonfinite_flags"] == 0 and m["nan_command_caught"], m
    assert r.passed


def test_check6_rigid_pit_climbs_and_full_slip_sinkage():
    r = validation.check_rigid_climbs_and_sinkage()
    rigid = {row["id"]: row["escaped"] for row in r.measured["rigid"]}
    assert rigid == {
        "extrap-mu0.68-b3.3-d0.50": True,
        "extrap-mu0.37-b3.3-d0.70": True,
        "train-mu0.35-b1.0-d0.96": False,
    }
    spinning = r.measured["drive_at_range_top"]
    assert spinning["drum_slip_second_half"] >= 0.9 and spinning["extra_sinkage_m"] > 0.05
    # the default world's drive is torque-limited at about the adhesion the drum has on this pit's
    # bottom (0.35 x 141 kN against 47.4 kN), so it spins too; neither digs past its axle (drum radius
    # 0.8 m, 0.34 m sunk at the start)
    own = r.measured["own_drive"]
    assert own["drum_slip_second_half"] >= 0.9 and own["extra_sinkage_m"] > 0.05
    assert max(own["extra_sinkage_m"], spinning["extra_sinkage_m"]) <= 0.8 - 0.336
    assert r.passed


def test_boundary_comparison_counts_long_axis_escapes():
    """A pit escaped only along its long axis counts as escaped against the paper's boundary."""
    row = dict(b_m=3.3, mu_base=0.52)
    rows = [
        {**row, "depth": 0.5, "short_escaped": True, "long_escaped": True},
        {**row, "depth": 0.6, "short_escaped": False, "long_escaped": True},
        {**row, "depth": 0.7, "short_escaped": False, "long_escaped": False},
    ]
    (cell,) = [
        c for c in validation.compare_with_paper_boundaries(rows) if (c["b_m"], c["mu_base"]) == (3.3, 0.52)
    ]
    assert cell["straight_short_axis_deepest_escape_m"] == 0.5
    assert cell["straight_long_axis_deepest_escape_m"] == 0.6
    assert cell["straight_deepest_escape_m"] == 0.6 and cell["paper_deepest_escape_m"] == 0.60
    assert not cell["beats_paper"]


@pytest.mark.slow
def test_full_random_robustness_run_of_1e5_steps():
    r = validation.check_rest_and_robustness(n_envs=1024, steps=100)
    assert r.passed and r.measured["random_steps"] >= 100_000
