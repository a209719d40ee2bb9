"""Calibrating the world to the paper's: a few bounded physical knobs fitted to Tables 7-8.

The targets are what the paper's best policy reached in the paper's world (Section 4.5.2): the peak
climb height in each of the 60 cells of Tables 7-8 (b_m 1.8 and 3.3 m, mu_base 0.37 / 0.52 / 0.68, ten
depths; the depth itself where it escaped) and the deepest escaped depth per (b_m, mu_base), including
the two b_m 4.8 m values of the text. A faithful world lets a skilled controller reach about the same,
so what is compared with them is our *ceiling*: the best of a family of scripted manoeuvres
(:mod:`mudpit.agents.manoeuvres`), and at the fitted point also the recovery heuristic and the planner.

The knobs (:data:`KNOBS`) are global physical parameters of :class:`~mudpit.vehicle.params.VehicleParams`,
each bounded to the physical range documented beside it; nothing is per scenario. The optimiser is
CMA-ES (the maintained ``cma`` package) in the unit cube of the knob ranges, so no trial can leave them.

The start pose is the fifth, discrete, parameter: the paper never says where in its pit the machine
starts, so the fit runs CMA-ES once per :data:`~mudpit.env.config.START_POSES` entry
(``EnvConfig.start_pose``) and keeps the best point of either.

The loss (:func:`fit_loss`) is ``(rms / 0.06 m)^2 + sum_b max(0, |steps_b| - 1)^2 + 0.25 mean_b |steps_b|``:
the climb-height RMS error over the 60 cells in units of its acceptance target, plus, per boundary b,
the miss of the deepest escaped depth in depth-grid steps beyond the one step that acceptance allows,
plus a small pull toward an exact boundary.

Cost. The knobs enter the simulator as data (:class:`~mudpit.vehicle.tuning.VehicleTuning`), so one
compiled program serves every trial of a start pose: :func:`generation_outcomes` settles the starts again
under each trial's knobs and runs every fit member, vmapped over a batch of trials. The first call
compiles (minutes); every later one only simulates (``benchmarks/calibrate_trials.py`` prints both).
A call simulates the whole CMA-ES population (``batch``, default the population size) as one vmapped
batch: one compiled shape for the whole fit.

``mudpit calibrate --out DIR [--budget N]`` writes, atomically:

* ``trials/<key>.json``: every trial (start pose, knob values, loss, per-scenario outcomes, seconds);
  a rerun with the same seed asks CMA-ES for the same candidates and reads these instead of simulating
  again (resume);
* ``fit.json``: the best knob values beside their ranges, the loss history and the acceptance figures;
* ``residuals.csv``: paper, ours and error per cell; ``boundaries.csv``: per (b_m, mu_base);
* ``climb_b1.8.png``, ``climb_b3.3.png``: paper vs ours per b_m (Figs. 33 / 35 style);
* ``straight_climb_map.png``: the straight full-throttle climb over both test sets at the fitted point.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

from mudpit.env.config import START_POSES, EnvConfig
from mudpit.experiments.calibration.fit import (
    FIT_MEMBERS,
    ceiling_table,
    confirm,
    fit,
    fit_scenarios,
    member_outcomes,
    unescaped_cells,
)
from mudpit.experiments.calibration.knobs import apply_knobs, cell_ids
from mudpit.experiments.calibration.results import write_results
from mudpit.terrain.scenarios import get_scenario, scenario_set
from mudpit.vehicle.params import VehicleParams


def calibrate(
    out,
    budget: int,
    seed: int = 0,
    base: VehicleParams = VehicleParams(),
    config: EnvConfig = EnvConfig(),
    scenarios=None,
    members=FIT_MEMBERS,
    confirm_sets: bool = True,
    planner: bool = True,
    progress: bool = True,
    poses: Sequence[str] = START_POSES,
    popsize: int = 6,
    batch: int | None = None,
    workers: int = 1,
    start: Mapping[str, float] | None = None,
) -> dict:
    """The whole ``mudpit calibrate``: fit, then every ceiling controller at the best point, the report.

    ``planner``: the planner runs, at its budget and at twice it, on every fit scenario that no fit
    member escapes at the best point (it can only raise the ceiling there; fit.json reports where the
    doubled budget did better). ``confirm_sets=False`` (tests) keeps the confirmation to the fit
    scenarios. ``batch``: trials per compiled call, default the whole CMA-ES population. ``workers``:
    processes for the confirmation's programs (the fit itself is one process). ``start``: knob values
    the search starts from instead of ``base``'s (a refit from an earlier optimum); the report's
    reference values stay ``base``'s.
    """
    records = fit(
        out,
        budget,
        seed=seed,
        base=base,
        scenarios=scenarios,
        members=members,
        config=config,
        progress=progress,
        poses=poses,
        popsize=popsize,
        batch=popsize if batch is None else batch,
        start=start,
    )
    best = min(records, key=lambda r: r["loss"])
    vehicle = apply_knobs(best["values"], base)
    best_config = dataclasses.replace(config, start_pose=best["start_pose"])
    cells = unescaped_cells(best) if planner else []
    ids = None if confirm_sets else [sc.id for sc in (fit_scenarios() if scenarios is None else scenarios)]
    rows = confirm(vehicle, best_config, cells, ids=ids, workers=workers)
    return write_results(out, records, rows, base)


# ---- convergence in the physics sub-step ----------------------------------------------------------------


def straight_and_ceiling(vehicle: VehicleParams, config: EnvConfig = EnvConfig()) -> tuple[dict, dict]:
    """The physics' fingerprint: the straight full-throttle outcomes on all 954 scenarios (by id), and
    the fit members' ceiling on the Tables 7-8 cells (by id)."""
    every = [s for name in ("train", "interp", "extrap") for s in scenario_set(name)]
    cells = [get_scenario(i) for i in cell_ids()]
    straight = member_outcomes(vehicle, every, ("straight-1.0",), config)
    return straight, ceiling_table(member_outcomes(vehicle, cells, FIT_MEMBERS, config))


def convergence(vehicle: VehicleParams, config: EnvConfig = EnvConfig()) -> dict:
    """Halve the physics sub-step at one parameter point: how many straight full-throttle outcomes of
    all 954 scenarios flip, and how far the fit members' ceiling on the Tables 7-8 cells moves (RMS)."""
    result = {}
    for label, dt in (("dt", vehicle.physics_dt_s), ("dt/2", vehicle.physics_dt_s / 2)):
        result[label] = straight_and_ceiling(vehicle.replace(physics_dt_s=dt), config)
    (s1, c1), (s2, c2) = result["dt"], result["dt/2"]
    flips = sum(s1[i]["straight-1.0"]["escaped"] != s2[i]["straight-1.0"]["escaped"] for i in s1)
    rms = float(np.sqrt(np.mean([(c1[i]["peak_climb_m"] - c2[i]["peak_climb_m"]) ** 2 for i in c1])))
    return {
        "physics_dt_s": [vehicle.physics_dt_s, vehicle.physics_dt_s / 2],
        "straight_outcome_flips": int(flips),
        "scenarios": len(s1),
        "flip_pct": round(100.0 * flips / len(s1), 2),
        "ceiling_climb_change_rms_m": round(rms, 4),
    }
