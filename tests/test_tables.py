"""The paper's printed tables that mudpit.tables reads from the package's data (mudpit/data/paper/)
match the values the paper prints, transcribed here a second time, so they run in any clone."""

import csv

from mudpit.tables import (
    DEPTHS,
    PAPER_BOUNDARY_B48_M,
    PAPER_CLIMB_M,
    PAPER_DATA,
    PAPER_TABLE6,
    PAPER_TYPICAL,
    paper_boundaries,
)

#: Table 6: (S.R. %, its std, A.E.T. s, its std, A.C.R.) per (algorithm, test set).
TABLE6 = {
    ("TAMPO", "interp"): (70.83, 1.74, 14.92, 0.59, 428.76),
    ("SAC", "interp"): (61.46, 3.16, 16.77, 0.82, 346.53),
    ("PPO", "interp"): (54.17, 3.55, 18.46, 1.35, 269.27),
    ("DDPG", "interp"): (43.75, 4.32, 21.37, 1.70, 251.82),
    ("TAMPO", "extrap"): (60.00, 1.86, 17.56, 0.59, 389.15),
    ("SAC", "extrap"): (50.00, 2.53, 20.03, 1.74, 290.73),
    ("PPO", "extrap"): (45.55, 2.81, 22.29, 2.21, 215.48),
    ("DDPG", "extrap"): (37.78, 2.90, 23.29, 2.07, 196.92),
}
#: Section 4.5.1: (escaped, escape time s, peak climb m) per (typical pit, algorithm); None: not printed.
TYPICAL = {
    ("easy", "TAMPO"): (True, 17.03, 0.50),
    ("easy", "DDPG"): (True, 22.89, 0.50),
    ("easy", "SAC"): (True, None, 0.50),
    ("easy", "PPO"): (True, None, 0.50),
    ("medium", "TAMPO"): (True, 18.23, 0.60),
    ("medium", "SAC"): (True, None, 0.60),
    ("medium", "PPO"): (False, None, 0.537),
    ("medium", "DDPG"): (False, None, 0.486),
    ("hard", "TAMPO"): (False, None, 0.474),
    ("hard", "SAC"): (False, None, None),
    ("hard", "PPO"): (False, None, None),
    ("hard", "DDPG"): (False, None, None),
}
#: Tables 7 (b_m 1.8 m) and 8 (b_m 3.3 m): the peak climb heights (m), depths 0.10 ... 1.00 m.
CLIMBS = {
    (1.8, 0.37): (0.100, 0.200, 0.300, 0.420, 0.429, 0.336, 0.334, 0.252, 0.279, 0.258),
    (1.8, 0.52): (0.100, 0.200, 0.300, 0.420, 0.500, 0.579, 0.492, 0.478, 0.405, 0.413),
    (1.8, 0.68): (0.100, 0.200, 0.300, 0.420, 0.500, 0.600, 0.674, 0.614, 0.603, 0.558),
    (3.3, 0.37): (0.100, 0.200, 0.300, 0.420, 0.500, 0.542, 0.474, 0.443, 0.387, 0.379),
    (3.3, 0.52): (0.100, 0.200, 0.300, 0.420, 0.500, 0.600, 0.668, 0.598, 0.569, 0.518),
    (3.3, 0.68): (0.100, 0.200, 0.300, 0.420, 0.500, 0.600, 0.700, 0.778, 0.706, 0.665),
}


def test_table6_matches_the_paper():
    assert {k: (r.sr_pct, r.sr_std, r.aet_s, r.aet_std, r.acr) for k, r in PAPER_TABLE6.items()} == TABLE6


def test_typical_results_match_the_paper():
    ours = {k: (r.escaped, r.escape_time_s, r.peak_climb_m) for k, r in PAPER_TYPICAL.items()}
    assert ours == TYPICAL


def test_climb_heights_and_boundaries_match_the_paper_and_each_other():
    assert PAPER_CLIMB_M == CLIMBS and list(PAPER_CLIMB_M) == list(CLIMBS)  # the calibration's cell order
    assert PAPER_BOUNDARY_B48_M == {(4.8, 0.37): 0.70, (4.8, 0.68): 0.82}
    with (PAPER_DATA / "boundaries.csv").open() as f:
        printed = {
            (float(r["b_m"]), float(r["mu_base"])): float(r["deepest_escaped_depth"])
            for r in csv.DictReader(f)
        }
    assert paper_boundaries() == printed  # Tables 7-8's boundaries are where the climb reaches the depth
    with (PAPER_DATA / "climb_heights.csv").open() as f:
        for r in csv.DictReader(f):
            climb, depth = float(r["climb_height"]), float(r["depth"])
            assert bool(int(r["escaped"])) == (abs(climb - depth) < 1e-9) and depth in DEPTHS


def test_every_shipped_table_is_named_by_its_readme():
    readme = (PAPER_DATA / "README.md").read_text()
    csvs = sorted(p.name for p in PAPER_DATA.iterdir() if p.name.endswith(".csv"))
    assert csvs == ["boundaries.csv", "climb_heights.csv", "table6.csv", "typical_scenarios.csv"]
    assert all(f"`{name}`" in readme for name in csvs) and "Table 6" in readme and "Table 7" in readme
