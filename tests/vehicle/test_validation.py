"""SPEC section 3's six validation checks, as tests (the same functions `mudpit validate` runs)."""

import pytest

from mudpit.experiments import validation as v


def test_check1_static_load_split_matches_the_table_moment_balance():
    r = v.check_static_load_split()
    assert r.passed, r.details


def test_check2_steady_turning_radius_is_kinematic_within_10_percent_on_the_understeer_side():
    r = v.check_steady_turning(angles_deg=(10.0, 30.0))
    assert r.passed, r.details


def test_check3_s_manoeuvre_yaw_follows_the_kinematic_model():
    r = v.check_s_manoeuvre()
    assert r.passed, r.measured


def test_check4_traction_limited_grade_within_2_degrees_of_theory():
    r = v.check_traction_grade(mus=(0.35, 0.70))
    assert r.passed, r.details


def test_check5_rest_and_random_commands_stay_finite():
    r = v.check_rest_and_robustness(n_envs=64, steps=40)
    assert r.passed, r.measured


def test_check6_rigid_pit_climbs_and_full_slip_sinkage():
    r = v.check_rigid_climbs_and_sinkage()
    assert r.passed, r.measured


@pytest.mark.slow
def test_full_random_robustness_run_of_1e5_steps():
    r = v.check_rest_and_robustness(n_envs=1024, steps=100)
    assert r.passed and r.measured["random_steps"] >= 100_000
