"""The calibration: the paper's targets, the bounded knobs, the fit figures, and a tiny fit end to end."""

import csv
import json

import pytest

from mudpit.env.config import EnvConfig
from mudpit.experiments.calibration import calibrate, fit, knobs, results
from mudpit.tables import DEPTHS, PAPER_DATA, paper_boundaries
from mudpit.terrain.scenarios import get_scenario
from mudpit.vehicle.params import VehicleParams


def test_paper_boundaries_are_tables_7_8_and_the_text():
    assert paper_boundaries() == {
        (1.8, 0.37): 0.42,
        (1.8, 0.52): 0.50,
        (1.8, 0.68): 0.60,
        (3.3, 0.37): 0.50,
        (3.3, 0.52): 0.60,
        (3.3, 0.68): 0.70,
        (4.8, 0.37): 0.70,
        (4.8, 0.68): 0.82,
    }
    assert len(knobs.paper_cells()) == 60 and len(set(knobs.cell_ids())) == 60


def test_the_cells_are_the_shipped_climb_heights():
    """The calibration's 60 cells are the rows of the package's copy of Tables 7-8, in its order."""
    with (PAPER_DATA / "climb_heights.csv").open() as f:
        rows = {
            (float(r["b_m"]), float(r["mu_base"]), float(r["depth"])): float(r["climb_height"])
            for r in csv.DictReader(f)
        }
    ours = {(c["b_m"], c["mu_base"], c["depth"]): c["paper_climb_m"] for c in knobs.paper_cells()}
    assert ours == rows


def test_every_knob_range_is_accepted_by_the_vehicle_and_nothing_beyond():
    for k in knobs.KNOBS:
        for v in (k.low, k.high):
            assert knobs.knob_values(knobs.apply_knobs({k.path: v}))[k.path] == v
        with pytest.raises(ValueError, match="range"):
            knobs.apply_knobs({k.path: k.high + 0.1 * (k.high - k.low)})
    with pytest.raises(ValueError, match="unknown knob"):
        knobs.apply_knobs({"soil.k_c": 1.0})


def test_unit_cube_round_trip_and_one_trial_file_per_point_and_pose():
    values = knobs.from_unit([0.25] * len(knobs.KNOBS))
    assert knobs.to_unit(values) == pytest.approx([0.25] * len(knobs.KNOBS))
    pose = "drum-over-centre"
    assert fit.trial_key(knobs.to_unit(values), pose) == fit.trial_key([0.25] * len(knobs.KNOBS), pose)
    assert fit.trial_key([0.25] * 4, pose) != fit.trial_key([0.25] * 4, "cg-over-centre")


def _ceiling(shift_m=0.0, escape_deeper=0):
    """A per-cell ceiling equal to the paper's, climbs shifted and boundaries moved by whole steps."""
    out = {}
    bounds = paper_boundaries()
    for (b, mu), d_paper in bounds.items():
        limit = DEPTHS[fit.depth_step(d_paper) + escape_deeper]
        for d in DEPTHS:
            out[f"extrap-mu{mu:.2f}-b{b:.1f}-d{d:.2f}"] = {"escaped": d <= limit, "peak_climb_m": None}
    for c in knobs.paper_cells():
        out[c["id"]]["peak_climb_m"] = c["paper_climb_m"] + shift_m
    return out


def test_score_and_loss_of_the_paper_itself_and_of_a_shifted_world():
    exact = fit.fit_figures(_ceiling())
    assert exact["rms_m"] == 0.0 and all(b["steps"] == 0 for b in exact["boundaries"])
    assert fit.fit_loss(exact) == 0.0
    off = fit.fit_figures(_ceiling(shift_m=0.06, escape_deeper=2))
    assert off["rms_m"] == pytest.approx(0.06, abs=1e-4)
    # RMS at its target costs 1; each boundary two steps deep costs 1 beyond the allowed step, plus 0.5
    assert fit.fit_loss(off) == pytest.approx(1.0 + 8 * 1.0 + 0.25 * 2, rel=1e-3)


@pytest.fixture(scope="module")
def tiny_fit(tmp_path_factory):
    out = tmp_path_factory.mktemp("calibrate")
    kwargs = {
        "scenarios": [get_scenario(i) for i in ("extrap-mu0.68-b1.8-d0.70", "extrap-mu0.37-b3.3-d0.42")],
        "members": ("straight-1.0",),
        "config": EnvConfig(t_max=30),
        "progress": False,
        "poses": ("drum-over-centre",),
        "popsize": 2,
    }
    fitted = calibrate.calibrate(out, 4, confirm_sets=False, planner=False, **kwargs)
    return out, fitted, kwargs


def test_tiny_calibration_writes_its_report(tiny_fit):
    out, fitted, kwargs = tiny_fit
    assert {p.name for p in out.iterdir()} >= {
        "fit.json",
        "residuals.csv",
        "boundaries.csv",
        "outcomes.json",
        "climb_b1.8.png",
        "climb_b3.3.png",
        "trials",
    }
    assert json.loads((out / "fit.json").read_text()) == fitted
    assert fitted["trials"] == 4 and 3 <= len(list((out / "trials").glob("*.json"))) <= 4
    assert fitted["start_pose"] == "drum-over-centre"
    for k in fitted["knobs"]:
        assert k["range"][0] <= k["fitted"] <= k["range"][1]
    with open(out / "residuals.csv") as f:
        assert [r["id"] for r in csv.DictReader(f)] == [s.id for s in kwargs["scenarios"]]


def test_only_the_first_generation_compiles(tiny_fit):
    """Two generations of two trials, each generation one vmapped call: only the first call compiles."""
    out, _, _ = tiny_fit
    records = [json.loads(p.read_text()) for p in (out / "trials").glob("*.json")]
    compiled = [r for r in records if r["compiled"]]
    assert 1 <= len(compiled) <= 2 and len(compiled) < len(records)  # a generation shares its call
    assert len(records) >= 3 and all(r["seconds_per_trial"] > 0.0 for r in records)


def _outcome(escaped, climb, time=None):
    return {"escaped": escaped, "peak_climb_m": climb, "escape_time_s": time}


def test_the_planner_runs_where_no_fit_member_escapes():
    record = {
        "outcomes": {
            "a": {"straight-1.0": _outcome(True, 0.5, 9.0), "osc-1.0-1/8s": _outcome(False, 0.3)},
            "b": {"straight-1.0": _outcome(False, 0.2), "osc-1.0-1/8s": _outcome(False, 0.3)},
        }
    }
    assert fit.unescaped_cells(record) == ["b"]


def test_the_budget_check_counts_only_gains_beyond_noise():
    rows = {
        "escape": {"planner": _outcome(False, 0.40), "planner-2x": _outcome(True, 0.50, 20.0)},
        "higher": {"planner": _outcome(False, 0.40), "planner-2x": _outcome(False, 0.42)},
        "noise": {"planner": _outcome(False, 0.40), "planner-2x": _outcome(False, 0.405)},
        "earlier": {"planner": _outcome(True, 0.5, 12.0), "planner-2x": _outcome(True, 0.5, 11.8)},
        "worse": {"planner": _outcome(True, 0.5, 12.0), "planner-2x": _outcome(False, 0.45)},
        "no planner": {"straight-1.0": _outcome(False, 0.3)},
    }
    check = fit.planner_budget_check(rows)
    assert check["cells"] == 5 and check["samples"] == [16, 32]
    assert check["doubled_better"] == ["escape", "higher"] and check["doubled_worse"] == ["worse"]


def test_a_rerun_resumes_from_the_written_trials(tiny_fit):
    out, _, kwargs = tiny_fit
    records = fit.fit(out, 4, **kwargs)
    assert [r.get("resumed") for r in records] == [True] * 4
    # a point CMA-ES asks for again (its two-point step-size test re-asks the best) is read back too
    keys = {fit.trial_key(r["x"], r["start_pose"]) for r in records}
    assert keys == {p.stem for p in (out / "trials").glob("*.json")}
    assert records[0]["x"] == pytest.approx(list(knobs.to_unit(knobs.knob_values(VehicleParams()))))


def test_a_refit_starts_where_it_is_told_and_refuses_a_start_outside_the_ranges(tiny_fit, tmp_path):
    _, _, kwargs = tiny_fit
    start = {"soil.bottom_moduli_ratio": 0.5, "drive.tractive_fraction": 0.4}
    records = fit.fit(tmp_path, 2, start=start, **kwargs)
    assert records[0]["values"] == pytest.approx({**knobs.knob_values(VehicleParams()), **start})
    with pytest.raises(ValueError, match="bottom_moduli_ratio"):
        fit.fit(tmp_path, 2, start={"soil.bottom_moduli_ratio": 1.5}, **kwargs)


def test_bad_budget_and_pose_are_refused(tmp_path):
    with pytest.raises(ValueError, match="budget"):
        fit.fit(tmp_path, 0, base=VehicleParams())
    with pytest.raises(ValueError, match="start pose"):
        fit.fit(tmp_path, 2, poses=("rear-over-centre",))


def test_report_of_synthetic_outcomes_counts_success_rates_and_writes_every_file(tmp_path):
    """The report alone (no simulation): straight climbs escape exactly the pits no deeper than 0.3 m,
    the heuristic none, so the ceiling's S.R. is the straight climb's."""
    from mudpit.terrain.scenarios import scenario_set

    rows = {}
    for name in ("interp", "extrap"):
        for s in scenario_set(name):
            ok = s.depth <= 0.3 + 1e-9
            rows[s.id] = {
                "straight-1.0": {
                    "escaped": ok,
                    "escape_time_s": 5.0 if ok else None,
                    "peak_climb_m": s.depth if ok else 0.1,
                },
                "heuristic": {"escaped": False, "escape_time_s": None, "peak_climb_m": 0.05},
            }
    record = {
        "values": knobs.knob_values(VehicleParams()),
        "loss": 1.0,
        "outcomes": {},
        "start_pose": "cg-over-centre",
    }
    fitted = results.write_results(tmp_path, [record], rows, VehicleParams())
    expect = {
        n: round(100 * sum(s.depth <= 0.3 + 1e-9 for s in scenario_set(n)) / len(scenario_set(n)), 2)
        for n in ("interp", "extrap")
    }
    assert fitted["success_rate_pct"]["straight-1.0"] == expect == fitted["success_rate_pct"]["ceiling"]
    assert fitted["success_rate_pct"]["heuristic"] == {"interp": 0.0, "extrap": 0.0}
    assert fitted["start_pose"] == "cg-over-centre"
    assert fitted["best_loss_per_start_pose"] == {"cg-over-centre": 1.0}
    assert [b["ours_m"] for b in fitted["boundaries"]] == [0.30] * 8
    assert (tmp_path / "straight_climb_map.png").stat().st_size > 1000
    assert (
        "| extrap-mu0.37-b1.8-d0.50 | 0.429 | 0.100 | -0.329 | straight-1.0 |"
        in (tmp_path / "report.md").read_text()
    )


def test_cli_refuses_an_empty_budget(tmp_path, capsys):
    from mudpit.cli import main

    assert main(["calibrate", "--out", str(tmp_path), "--budget", "0"]) == 2
    assert "budget" in capsys.readouterr().err
