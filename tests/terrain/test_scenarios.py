import collections
import hashlib

import numpy as np
import pytest

from mudpit.terrain.scenarios import (
    EXTRAP_SEED_OFFSET,
    S_BM,
    S_D,
    S_MU,
    custom_scenario,
    format_table,
    get_scenario,
    scenario_set,
    scene_difficulty,
    tier_thresholds,
)


def test_set_sizes_are_the_papers():
    assert (len(scenario_set("train")), len(scenario_set("interp")), len(scenario_set("extrap"))) == (
        768,
        96,
        90,
    )


def test_grids_are_exactly_the_papers():
    np.testing.assert_allclose(S_MU, np.arange(0.35, 0.701, 0.05))
    np.testing.assert_allclose(S_BM, np.arange(1.0, 5.01, 0.5))
    np.testing.assert_allclose(S_D, 0.08 * np.arange(1, 13))
    train, interp, extrap = (scenario_set(n) for n in ("train", "interp", "extrap"))
    assert {s.b_m for s in interp} == {3.0} and 3.0 not in {s.b_m for s in train}
    assert {(s.mu_base, s.b_m, s.depth) for s in train} | {(s.mu_base, s.b_m, s.depth) for s in interp} == {
        (m, b, d) for m in S_MU for b in S_BM for d in S_D
    }
    assert {s.mu_base for s in extrap} == {0.37, 0.52, 0.68}
    assert {s.b_m for s in extrap} == {1.8, 3.3, 4.8}
    assert sorted({s.depth for s in extrap}) == [0.10, 0.20, 0.30, 0.42, 0.50, 0.60, 0.70, 0.82, 0.90, 1.00]


def test_ids_are_unique_and_extrap_seeds_disjoint_from_training():
    all_s = [s for n in ("train", "interp", "extrap") for s in scenario_set(n)]
    assert len({s.id for s in all_s}) == 954
    train_seeds = {s.noise_seed for s in scenario_set("train")} | {
        s.noise_seed for s in scenario_set("interp")
    }
    extrap_seeds = {s.noise_seed for s in scenario_set("extrap")}
    assert len(train_seeds) == 864 and len(extrap_seeds) == 90 and not train_seeds & extrap_seeds
    assert min(extrap_seeds) == EXTRAP_SEED_OFFSET


def test_ids_and_parameters_are_stable_across_runs_and_machines():
    """The whole listing is pinned: a change to any id, seed, a_m or flag is a visible, deliberate change."""
    digests = {
        n: hashlib.sha256(format_table(scenario_set(n)).encode()).hexdigest()[:16]
        for n in ("train", "interp", "extrap")
    }
    assert digests == PINNED_DIGESTS
    assert get_scenario("extrap-mu0.37-b3.3-d0.70").noise_seed == EXTRAP_SEED_OFFSET + 16


PINNED_DIGESTS = {"train": "13a36f3919864576", "interp": "f80503bebbc59cb8", "extrap": "862c5029233232f0"}


def test_eq44_difficulty_by_hand():
    # mu 0.37 (hardest), d 1.0, b_m 1.8 (narrowest): 0.3 + 0.5/1.6 + 0.2
    assert float(scene_difficulty(0.37, 1.0, 1.8)) == pytest.approx(0.3 + 0.5 * 1.0 / 1.6 + 0.2)
    assert float(scene_difficulty(0.68, 0.1, 4.8)) == pytest.approx(0.5 * 0.1 / 1.6)
    assert float(scene_difficulty(0.52, 0.5, 3.3)) == pytest.approx(
        0.3 * 0.16 / 0.31 + 0.5 * 0.5 / 1.6 + 0.2 * 0.5
    )


def test_extrap_terciles_split_30_30_30_in_order_of_difficulty():
    extrap = scenario_set("extrap")
    assert collections.Counter(s.tier for s in extrap) == {"easy": 30, "medium": 30, "hard": 30}
    lo, hi = tier_thresholds()
    by = {t: [s.difficulty for s in extrap if s.tier == t] for t in ("easy", "medium", "hard")}
    tol = 1e-6  # difficulties are listed to 6 decimals; one tied pair sits exactly on the upper cut
    assert max(by["easy"]) <= lo + tol and lo <= min(by["medium"]) + tol
    assert max(by["medium"]) <= hi + tol and hi <= min(by["hard"]) + tol
    assert get_scenario("extrap-mu0.68-b3.3-d0.50").tier == "easy"
    assert get_scenario("extrap-mu0.37-b1.8-d1.00").tier == "hard"


def test_interference_flags_follow_the_geometric_boundary():
    flagged = [s.id for s in scenario_set("extrap") if s.interference]
    assert flagged == ["extrap-mu0.37-b1.8-d1.00", "extrap-mu0.52-b1.8-d1.00", "extrap-mu0.68-b1.8-d1.00"]
    assert not any(s.interference for s in scenario_set("train"))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(mu_base=0.5, b_m=2.0, depth_m=0.0), "depth"),
        (dict(mu_base=0.5, b_m=2.0, depth_m=-0.2), "depth"),
        (dict(mu_base=0.5, b_m=0.0, depth_m=0.5), "b_m"),
        (dict(mu_base=0.0, b_m=2.0, depth_m=0.5), "mu_base"),
        (dict(mu_base=1.6, b_m=2.0, depth_m=0.5), "mu_base"),
    ],
)
def test_impossible_scenarios_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        custom_scenario(**kwargs)


def test_unknown_set_and_id_name_the_choices():
    with pytest.raises(ValueError, match="train, interp, extrap"):
        scenario_set("test")
    with pytest.raises(ValueError, match="unknown scenario id"):
        get_scenario("train-mu0.35-b3.0-d0.08")  # b_m = 3 is interpolation, not training
    with pytest.raises(ValueError, match="unknown scenario id"):
        get_scenario("nonsense")


def test_banks_of_one_shape_share_a_compiled_program_and_keep_their_own_pits():
    """jit traces once for every bank of n pits (a new test set does not trace the simulator again), the
    program reads each bank's own arrays, and a trace that asks for the host records is refused."""
    import jax

    from mudpit.terrain.scenarios import build_bank, scenario_set

    traces = []

    @jax.jit
    def deepest(bank):
        traces.append(len(bank))
        return bank.depth.max() + bank.field(0).mu_offset

    interp, extrap = build_bank(scenario_set("interp")[-2:]), build_bank(scenario_set("extrap")[-2:])
    assert jax.tree.structure(interp) == jax.tree.structure(extrap)
    for bank in (interp, extrap):
        assert float(deepest(bank)) == pytest.approx(float(bank.depth.max() + bank.mu_offset[0]))
    assert traces == [2]
    assert interp.scenarios[0].id.startswith("interp") and extrap.scenarios[0].id.startswith("extrap")
    with pytest.raises(RuntimeError, match="host data"):
        jax.jit(lambda bank: bank.scenarios[0].mu_base)(interp)
