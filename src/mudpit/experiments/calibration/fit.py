"""The fit: every trial's outcomes, its loss, CMA-ES over the knobs, and the confirmation at the fitted
point by the heuristic and the planner."""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from mudpit.agents.heuristic import RecoveryHeuristic
from mudpit.agents.manoeuvres import FAMILY_NAMES, ScriptedManoeuvre, family
from mudpit.env.config import START_POSES, EnvConfig
from mudpit.env.functional import EnvParams, make_params
from mudpit.env.params import retune
from mudpit.experiments.calibration.knobs import (
    apply_knobs,
    cell_ids,
    from_unit,
    knob_values,
    paper_cells,
    to_unit,
)
from mudpit.experiments.evaluation.outcomes import CEILING_PLANNER, ceiling_of, episode_outcomes, outcome_rows
from mudpit.experiments.evaluation.rollout import run_episodes
from mudpit.experiments.store.files import atomic_write_text
from mudpit.tables import DEPTHS, PAPER_BOUNDARY_B48_M, paper_boundaries
from mudpit.terrain.scenarios import get_scenario, scenario_id, scenario_set
from mudpit.vehicle.params import VehicleParams
from mudpit.vehicle.tuning import VehicleTuning, stack_tunings, vehicle_tuning

# ---- outcomes: manoeuvres and the ceiling ----------------------------------------------------------------


@jax.jit
def family_outcomes(params, members):
    """Outcomes (members, scenarios) of every member of a stacked manoeuvre family on every scenario of
    the bank, one compiled rollout (the family is a vmapped parameter pytree)."""
    idx = jnp.arange(params.n_scenarios)

    def one(member):
        traj = run_episodes(params, ScriptedManoeuvre(), member, jax.random.PRNGKey(0), idx)
        return episode_outcomes(traj, params.bank.depth, params.config.dt)

    return jax.vmap(one)(members)


@jax.jit
def generation_outcomes(params: EnvParams, tunings: VehicleTuning, members):
    """Outcomes (trials, members, scenarios) of a batch of knob points (``tunings`` stacked along a
    leading axis): each trial's starts settled under its knobs, then every member on every scenario.
    One compiled program per batch size and bank: the knobs are data, nothing recompiles between trials."""
    return jax.vmap(lambda tuning: family_outcomes(retune(params, tuning), members))(tunings)


@jax.jit
def heuristic_outcomes(params):
    """Outcomes (1, scenarios) of the recovery heuristic."""
    idx = jnp.arange(params.n_scenarios)
    traj = run_episodes(params, RecoveryHeuristic(), (), jax.random.PRNGKey(0), idx)
    return jax.tree.map(lambda x: x[None], episode_outcomes(traj, params.bank.depth, params.config.dt))


# ---- the loss --------------------------------------------------------------------------------------------


def depth_step(depth: float | None) -> int:
    """Index of a depth on the Tables 7-8 grid; -1 for 'nothing escaped'."""
    if depth is None:
        return -1
    return int(np.argmin(np.abs(np.asarray(DEPTHS) - depth)))


def fit_figures(ceiling: Mapping[str, dict]) -> dict:
    """Fit figures of a per-scenario ceiling ({id: {escaped, peak_climb_m, ...}}) against the paper."""
    cells = []
    for c in paper_cells():
        if c["id"] not in ceiling:  # a fit on part of the cells (tests) scores those it has
            continue
        ours = ceiling[c["id"]]["peak_climb_m"]
        cells.append({**c, "ours_climb_m": ours, "error_m": round(ours - c["paper_climb_m"], 4)})
    rms = float(np.sqrt(np.mean([c["error_m"] ** 2 for c in cells])))
    bounds = []
    for (b, mu), d_paper in paper_boundaries().items():
        escaped = [
            d for d in DEPTHS if ceiling.get(scenario_id("extrap", mu, b, d), {}).get("escaped", False)
        ]
        d_ours = max(escaped) if escaped else None
        steps = depth_step(d_ours) - depth_step(d_paper)
        bounds.append({"b_m": b, "mu_base": mu, "paper_m": d_paper, "ours_m": d_ours, "steps": steps})
    return {"rms_m": round(rms, 4), "cells": cells, "boundaries": bounds}


def fit_loss(figures: Mapping) -> float:
    """The scalar the optimiser minimises (see the module docstring)."""
    steps = np.abs([b["steps"] for b in figures["boundaries"]])
    return float((figures["rms_m"] / 0.06) ** 2 + np.sum(np.maximum(steps - 1, 0) ** 2) + 0.25 * steps.mean())


# ---- one trial --------------------------------------------------------------------------------------------

#: The members in the fit loop: the part of the family that reaches the whole family's ceiling on the
#: Tables 7-8 cells and the b_m 4.8 m column. On the soil as state at the tables78-fit preset
#: (``python benchmarks/ceiling_cells.py --out FILE``) these five are the best member in 62 of the 68
#: (rocking at 0.7 throttle in 34, the straight climb in 21, the slow wide oscillations in 15, several
#: tied); the heuristic (5) and three other oscillations (4) take the rest, by 1-2 cm.
FIT_MEMBERS = ("straight-1.0", "rock-0.7-40/20", "rock-1.0-40/15", "osc-1.0-1/8s", "osc-0.7-1/8s")


def fit_scenarios() -> list:
    """The cells of Tables 7-8 and the b_m 4.8 m column whose boundary the text gives."""
    extra = [scenario_id("extrap", mu, b, d) for (b, mu) in PAPER_BOUNDARY_B48_M for d in DEPTHS]
    return [get_scenario(i) for i in cell_ids() + extra]


def member_outcomes(vehicle: VehicleParams, scenarios, members=FIT_MEMBERS, config: EnvConfig = EnvConfig()):
    """Per scenario, per member, the outcome at one parameter point: {id: {member: {...}}}."""
    params = make_params(scenarios, config, vehicle, heading_samples=1)
    outcomes = family_outcomes(params, family(members))
    return outcome_rows([s.id for s in scenarios], members, outcomes)


def trial_key(x: np.ndarray, start_pose: str) -> str:
    """A file name for a unit-cube point and start pose, stable across runs (the point rounded to 1e-9)."""
    text = ",".join(f"{u:.9f}" for u in np.asarray(x, float)) + f"|{start_pose}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def ceiling_table(rows: Mapping[str, Mapping[str, dict]]) -> dict[str, dict]:
    return {sid: ceiling_of(per) for sid, per in rows.items()}


@dataclass(frozen=True)
class TrialWorld:
    """What every trial of one start pose shares: the bank with its params (built once), the stacked
    fit members, the base parameters the knobs are applied to, and how many trials one call simulates."""

    params: EnvParams
    members: tuple[str, ...]
    base: VehicleParams
    batch: int  # trials per compiled call: the CMA-ES population, or 1 for one trial at a time

    @classmethod
    def build(cls, scenarios, members, config: EnvConfig, base: VehicleParams, batch: int) -> TrialWorld:
        if batch < 1:
            raise ValueError(f"batch must be at least 1 trial per call, got {batch}")
        params = make_params(scenarios, config, base, heading_samples=1)
        return cls(params=params, members=tuple(members), base=base, batch=batch)

    @property
    def start_pose(self) -> str:
        return self.params.config.start_pose

    def outcomes(self, xs: Sequence[np.ndarray]) -> tuple[list[dict], list[float], list[bool]]:
        """Per unit-cube point: its per-scenario rows, the wall seconds its call took per trial, and
        whether that call compiled. The points are padded to whole batches, so every call has the one
        compiled shape."""
        values = [from_unit(x) for x in xs]
        tunings = [vehicle_tuning(apply_knobs(v, self.base)) for v in values]  # validated ranges
        ids = list(self.params.scenario_ids)
        rows, seconds, compiled = [], [], []
        for i in range(0, len(tunings), self.batch):
            chunk = tunings[i : i + self.batch]
            padded = chunk + [chunk[-1]] * (self.batch - len(chunk))
            programs, start = generation_outcomes._cache_size(), time.perf_counter()
            out = generation_outcomes(self.params, stack_tunings(padded), family(self.members))
            out = jax.tree.map(np.asarray, out)
            took, new_program = time.perf_counter() - start, generation_outcomes._cache_size() > programs
            for k in range(len(chunk)):
                rows.append(outcome_rows(ids, self.members, jax.tree.map(lambda a, k=k: a[k], out)))
                seconds.append(took / len(chunk))
                compiled.append(new_program)
        return rows, seconds, compiled


def run_trials(xs: Sequence[np.ndarray], out: Path, world: TrialWorld) -> list[dict]:
    """Evaluate unit-cube points (one batched call for those not yet on disk), or read back the ones a
    previous run wrote. Returns the records in the order of ``xs``."""
    paths = [out / "trials" / f"{trial_key(x, world.start_pose)}.json" for x in xs]
    records: list[dict | None] = []
    for path in paths:
        record = json.loads(path.read_text()) if path.exists() else None
        if record is not None:
            record["resumed"] = True
        records.append(record)
    todo = [i for i, r in enumerate(records) if r is None]
    if todo:
        rows, seconds, compiled = world.outcomes([xs[i] for i in todo])
        for i, trial_rows, trial_seconds, trial_compiled in zip(todo, rows, seconds, compiled, strict=True):
            figures = fit_figures(ceiling_table(trial_rows))
            record = {
                "x": [float(u) for u in xs[i]],
                "start_pose": world.start_pose,
                "values": from_unit(xs[i]),
                "loss": fit_loss(figures),
                "rms_m": figures["rms_m"],
                "boundary_steps": [b["steps"] for b in figures["boundaries"]],
                "seconds_per_trial": round(trial_seconds, 3),
                "compiled": trial_compiled,
                "outcomes": trial_rows,
            }
            atomic_write_text(paths[i], json.dumps(record))
            records[i] = record
    return records


# ---- the fit -----------------------------------------------------------------------------------------------


def fit(
    out,
    budget: int,
    seed: int = 0,
    popsize: int = 6,
    sigma0: float = 0.25,
    base: VehicleParams = VehicleParams(),
    scenarios=None,
    members=FIT_MEMBERS,
    config: EnvConfig = EnvConfig(),
    progress: bool = True,
    poses: Sequence[str] = START_POSES,
    batch: int = 1,
    start: Mapping[str, float] | None = None,
) -> list[dict]:
    """CMA-ES over the knobs' unit cube from ``base``'s values (or ``start``'s, for the knobs it names),
    once per start pose in ``poses``, with ``budget`` trials in all (split evenly; each written as it
    finishes; a rerun resumes). ``batch`` trials run per compiled call (see the module docstring).
    Returns the trial records in the order they were asked for."""
    import cma
    from rich.progress import Progress

    if budget < len(poses) or not poses:
        raise ValueError(f"budget must be at least 1 trial per start pose ({len(poses)}), got {budget}")
    unknown = [p for p in poses if p not in START_POSES]
    if unknown:
        raise ValueError(f"unknown start pose(s) {unknown}; valid: {', '.join(START_POSES)}")
    out = Path(out)
    scenarios = fit_scenarios() if scenarios is None else list(scenarios)
    x0 = to_unit(knob_values(apply_knobs(start or {}, base)))
    records: list[dict] = []
    with Progress(disable=not progress, transient=False) as bar:
        task = bar.add_task("calibrating", total=budget)
        for n, pose in enumerate(poses):
            share = budget // len(poses) + (n < budget % len(poses))
            world = TrialWorld.build(
                scenarios, members, dataclasses.replace(config, start_pose=pose), base, batch
            )
            es = cma.CMAEvolutionStrategy(
                x0, sigma0, {"bounds": [0.0, 1.0], "popsize": popsize, "seed": seed + 1, "verbose": -9}
            )
            # The first generation holds the starting point itself, so the fit reports where it began
            # (exactly: CMA-ES's bound handling would move a knob that sits on a bound into the cube).
            es.inject([x0], force=True)
            done = 0
            while done < share and not es.stop():
                xs = es.ask()
                if done == 0:
                    xs[0] = x0.copy()
                batch_records = run_trials([np.asarray(x) for x in xs[: share - done]], out, world)
                records += batch_records
                done += len(batch_records)
                best = min(r["loss"] for r in records)
                pace = batch_records[-1]["seconds_per_trial"]
                bar.update(
                    task,
                    advance=len(batch_records),
                    description=f"{pose}: best loss {best:.2f}, {pace:.1f} s/trial",
                )
                if len(batch_records) < len(xs):
                    break
                es.tell(xs, [r["loss"] for r in batch_records])
    return records


# ---- the report at the fitted point ---------------------------------------------------------------------


#: The planner's budget check runs the same planner with twice the sampled plans (and elites).
DOUBLED_PLANNER = dataclasses.replace(
    CEILING_PLANNER, samples=2 * CEILING_PLANNER.samples, elites=2 * CEILING_PLANNER.elites
)
PLANNERS = {"planner": CEILING_PLANNER, "planner-2x": DOUBLED_PLANNER}


def _controller_rows(vehicle: VehicleParams, config: EnvConfig, ids: Sequence[str], controller: str) -> dict:
    """{id: {name: outcome}} of ``"family"`` (every manoeuvre), ``"heuristic"``, or one of
    :data:`PLANNERS`."""
    if controller in PLANNERS:
        rows = planner_outcomes(vehicle, config, ids, PLANNERS[controller])
        return {sid: {controller: r} for sid, r in rows.items()}
    params = make_params([get_scenario(i) for i in ids], config, vehicle, heading_samples=1)
    if controller == "family":
        return outcome_rows(ids, FAMILY_NAMES, family_outcomes(params, family()))
    return outcome_rows(ids, ["heuristic"], heuristic_outcomes(params))


def confirm(
    vehicle: VehicleParams,
    config: EnvConfig = EnvConfig(),
    planner_cells: Sequence[str] = (),
    ids: Sequence[str] | None = None,
    workers: int = 1,
) -> dict:
    """Every controller of the ceiling at one parameter point: {id: {controller: outcome}}.

    The whole manoeuvre family and the recovery heuristic run on ``ids`` (default: the interpolation
    and extrapolation sets; the straight full-throttle S.R. per set comes out of the same rollout); the
    planner, the expensive member, runs on ``planner_cells`` only, at its budget and at twice it (the
    check that the budget is enough, :func:`planner_budget_check`). With ``workers`` > 1 the programs
    run in parallel processes.
    """
    if ids is None:
        ids = [s.id for name in ("interp", "extrap") for s in scenario_set(name)]
    jobs = [(ids, "family"), (ids, "heuristic")]
    if planner_cells:
        jobs += [(list(planner_cells), name) for name in PLANNERS]
    run = functools.partial(_controller_rows, vehicle, config)
    if workers > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(
            min(workers, len(jobs)), mp_context=multiprocessing.get_context("spawn")
        ) as pool:
            parts = list(pool.map(run, *zip(*jobs, strict=True)))
    else:
        parts = [run(i, c) for i, c in jobs]
    rows: dict[str, dict] = {sid: {} for sid in ids}
    for part in parts:
        for sid, per in part.items():
            rows.setdefault(sid, {}).update(per)
    return rows


def unescaped_cells(record: Mapping) -> list[str]:
    """The fit scenarios (the Tables 7-8 cells and the b_m 4.8 m column) that no fit member of a trial
    escapes: there the planner may still raise the ceiling."""
    return [sid for sid, per in record["outcomes"].items() if not ceiling_of(per)["escaped"]]


def beats(a: Mapping, b: Mapping, climb_tol_m: float = 0.01, time_tol_s: float = 0.5) -> bool:
    """Whether outcome ``a`` beats ``b`` by more than noise: an escape where ``b`` has none, an escape
    more than ``time_tol_s`` earlier, or a peak climb more than ``climb_tol_m`` higher."""
    if a["escaped"] != b["escaped"]:
        return a["escaped"]
    if a["escaped"]:
        return a["escape_time_s"] < b["escape_time_s"] - time_tol_s
    return a["peak_climb_m"] > b["peak_climb_m"] + climb_tol_m


def planner_budget_check(rows: Mapping[str, Mapping[str, dict]]) -> dict:
    """Whether the planner's budget is enough: the cells where twice the sampled plans beat the planner
    at its budget by more than noise (:func:`beats`), and where they lose to it."""
    cells = [sid for sid, per in rows.items() if "planner" in per and "planner-2x" in per]
    gained = [sid for sid in cells if beats(rows[sid]["planner-2x"], rows[sid]["planner"])]
    lost = [sid for sid in cells if beats(rows[sid]["planner"], rows[sid]["planner-2x"])]
    return {
        "samples": [CEILING_PLANNER.samples, DOUBLED_PLANNER.samples],
        "cells": len(cells),
        "doubled_better": gained,
        "doubled_worse": lost,
    }


def planner_outcomes(
    vehicle: VehicleParams, config: EnvConfig, cells: Sequence[str], planner=CEILING_PLANNER
) -> dict:
    """{id: outcome} of the CEM planner on the listed scenarios (one vmapped episode each)."""
    params = make_params([get_scenario(i) for i in cells], config, vehicle, heading_samples=1)
    traj = run_episodes(params, planner, (), jax.random.PRNGKey(0), jnp.arange(len(cells)))
    outcomes = jax.tree.map(lambda x: x[None], episode_outcomes(traj, params.bank.depth, config.dt))
    return {sid: per["planner"] for sid, per in outcome_rows(cells, ["planner"], outcomes).items()}


def success_rates(rows: Mapping[str, Mapping[str, dict]], controller: str | None) -> dict[str, float]:
    """S.R. (%) per test set of one controller (None: the ceiling)."""
    out = {}
    for name in ("interp", "extrap"):
        ids = [sid for sid in rows if sid.startswith(name + "-")]
        hits = [
            (ceiling_of(rows[sid]) if controller is None else rows[sid][controller])["escaped"] for sid in ids
        ]
        out[name] = round(100.0 * float(np.mean(hits)), 2)
    return out
