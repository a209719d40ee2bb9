"""The evaluation protocol of Section 4: every seed of a policy on every scenario of a set, and its figures.

``mudpit evaluate --run runs/NAME --set interp`` (or ``--policy {heuristic,ceiling,random}``, or
``--scenarios FILE.csv`` for pits a user describes) runs one deterministic episode per (seed, scenario)
in one jitted program: :func:`mudpit.experiments.evaluation.rollout.run_episodes` vmapped over the seeds'
parameters,
each trajectory reduced to its figures inside the same program (:func:`episode_metrics`). Test sets have
no heading noise and a trained policy acts with its mean action, so every episode is deterministic.

The result (:func:`evaluate`) is one JSON-able dict per (policy, set), the form the report reads:

* ``scenarios``: id, parameters, Eq. (44) difficulty and tier of each pit;
* ``episodes``: one row per (seed, scenario): success, escape time (s), return, peak climb height (m,
  d - h_sink, the depth where it escaped, as Tables 7-8 print it), mean adhesion along the path and the
  dwell fraction per adhesion zone (docs/design.md §6);
* ``per_seed``: S.R. (%), A.E.T. (s, successes only), A.C.R. (mean return), S.R. per difficulty tier;
* ``aggregate``: those across seeds as mean +- sample std (docs/design.md §6);
* ``intervals``: stratified-bootstrap 95 % confidence intervals of the mean and the IQM of each score
  (rliable's estimators, computed in NumPy; no bounds with one seed).

The figures across episodes and seeds live in :mod:`mudpit.experiments.evaluation.statistics`, which reads
only these dicts: its ``compare(a, b)`` gives the probability of improvement of one result over another
on the same scenarios.
"""

from __future__ import annotations

import dataclasses
import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

from mudpit.agents.heuristic import RecoveryHeuristic
from mudpit.agents.manoeuvres import FAMILY_NAMES, ScriptedManoeuvre, family
from mudpit.agents.planner import CEMPlanner
from mudpit.agents.policy import RandomPolicy
from mudpit.env.config import EnvConfig
from mudpit.env.functional import ZONES, make_params
from mudpit.env.pits import read_scenarios_csv
from mudpit.experiments.evaluation.outcomes import Outcomes, ceiling_of, episode_outcomes, outcome_rows
from mudpit.experiments.evaluation.rollout import run_episodes
from mudpit.experiments.evaluation.statistics import (
    BOOTSTRAP_REPS,
    finite_or_none,
    intervals,
    mean_std,
    seed_summary,
)
from mudpit.options import REFERENCE_POLICIES
from mudpit.terrain.scenarios import scenario_set

RESULT_FORMAT = 1


# ---- one episode's figures -------------------------------------------------------------------------------


def episode_metrics(traj: dict, depth, dt: float) -> dict[str, jax.Array]:
    """Figures of :func:`run_episodes`-style records (..., T): the (...) shaped episode summary.

    Success, escape time and peak climb come from :func:`episode_outcomes` (a failed episode has NaN
    escape time). Mean adhesion and the zone dwell fractions are over the steps the episode took, on the
    adhesion field under the drum centre, which is what the zones classify.
    """
    out = episode_outcomes(traj, depth, dt)
    alive = traj["alive"]
    steps = jnp.sum(alive, axis=-1)
    per_step = lambda x: jnp.sum(jnp.where(alive, x, 0.0), axis=-1) / steps  # noqa: E731
    dwell = jnp.stack([per_step(traj["adhesion_zone"] == k) for k in range(len(ZONES))], axis=-1)
    return {
        "success": out.escaped,
        "escape_time_s": jnp.where(out.escaped, out.escape_time_s, jnp.nan),
        # A.C.R. is the TICR's return (Eq. 27) whatever reward the policy learned from (EnvConfig.reward),
        # so runs of either reward are compared on one scale; under the default the two are one
        "return": jnp.sum(jnp.where(alive, traj["r_total"], 0.0), axis=-1),
        "peak_climb_m": out.peak_climb_m,
        "failed": out.failed,
        "steps": steps,
        "mean_adhesion": per_step(traj["mu_point"]),
        "dwell": dwell,
    }


@functools.partial(jax.jit, static_argnames=("policy", "batched_params"))
def _metrics(env_params, policy, policy_params, keys, batched_params: bool):
    """Figures (members, scenarios) of ``policy`` on every scenario of the bank, one member per key;
    ``policy_params`` carries the member axis when ``batched_params`` (seeds' weights, a manoeuvre
    family) and is shared otherwise (a reference controller's ``()``)."""
    scenarios = jnp.arange(env_params.n_scenarios)

    def member(params, key):
        traj = run_episodes(env_params, policy, params, key, scenarios)
        return episode_metrics(traj, env_params.bank.depth, env_params.config.dt)

    return jax.vmap(member, in_axes=(0 if batched_params else None, 0))(policy_params, keys)


# ---- what is evaluated -----------------------------------------------------------------------------------


def evaluation_config(config: EnvConfig) -> EnvConfig:
    """The MDP of a test: the policy's own, without heading noise (test episodes are deterministic)."""
    return dataclasses.replace(config, heading_noise_rad=0.0)


# ---- evaluation ------------------------------------------------------------------------------------------


def scenarios_of(set_name: str | None = None, csv_path=None, config: EnvConfig = EnvConfig()) -> tuple:
    if (set_name is None) == (csv_path is None):
        raise ValueError("evaluate one scenario set (--set train|interp|extrap) or one --scenarios FILE.csv")
    return scenario_set(set_name) if csv_path is None else read_scenarios_csv(csv_path, config)


def evaluate(env_params, policy, policy_params, seeds, *, batched_params=True, label="", reps=BOOTSTRAP_REPS):
    """Every seed of ``policy`` on every scenario of ``env_params``: the result dict of the module
    docstring. ``policy_params`` has a leading seed axis when ``batched_params`` (a trained run);
    otherwise it is shared and the seeds only key the policy's randomness (reference controllers)."""
    t0 = time.perf_counter()
    keys = jnp.stack([jax.random.PRNGKey(s) for s in seeds])
    metrics = jax.tree.map(np.asarray, _metrics(env_params, policy, policy_params, keys, batched_params))
    return result(env_params, metrics, list(seeds), label, time.perf_counter() - t0, reps)


def evaluate_ceiling(env_params, planner: CEMPlanner | None = None, reps=BOOTSTRAP_REPS) -> dict:
    """The ceiling per scenario: the best of the manoeuvre family, the recovery heuristic (and the CEM
    planner, expensive, when given) by :func:`~mudpit.experiments.evaluation.outcomes.ceiling_of`'s rule; each
    row is the chosen controller's episode, named in ``by``."""
    t0 = time.perf_counter()
    key = jax.random.PRNGKey(0)
    family_keys = jnp.stack([key] * len(FAMILY_NAMES))
    parts = [
        (FAMILY_NAMES, _metrics(env_params, ScriptedManoeuvre(), family(), family_keys, True)),
        (("heuristic",), _metrics(env_params, RecoveryHeuristic(), (), key[None], False)),
    ]
    if planner is not None:
        parts.append((("planner",), _metrics(env_params, planner, (), key[None], False)))
    names = [n for part_names, _ in parts for n in part_names]
    every = {k: np.concatenate([np.asarray(m[k]) for _, m in parts]) for k in parts[0][1]}
    outcomes = Outcomes(every["success"], every["escape_time_s"], every["peak_climb_m"], every["failed"])
    rows = outcome_rows(range(env_params.n_scenarios), names, outcomes, exact=True)
    chosen = [names.index(ceiling_of(per)["by"]) for per in rows.values()]
    best = {k: v[chosen, np.arange(env_params.n_scenarios)][None] for k, v in every.items()}
    out = result(env_params, best, [0], "ceiling", time.perf_counter() - t0, reps)
    for row, m in zip(out["episodes"], chosen, strict=True):
        row["by"] = names[m]
    return out


def reference_policy(name: str):
    """The policy of ``--policy heuristic|random`` (the ceiling is :func:`evaluate_ceiling`)."""
    policies = {"heuristic": RecoveryHeuristic, "random": RandomPolicy}
    if name not in policies:
        raise ValueError(f"unknown reference policy {name!r}; valid: {', '.join(REFERENCE_POLICIES)}")
    return policies[name]()


def result(env_params, metrics: dict, seeds: list, label: str, wall_s: float, reps: int) -> dict:
    """The result dict from (seeds, scenarios) figures."""
    scenarios = env_params.bank.scenarios
    tiers = [s.tier for s in scenarios]
    episodes = [
        {
            "seed": seed,
            "scenario": sc.id,
            "success": bool(metrics["success"][i, j]),
            "escape_time_s": finite_or_none(metrics["escape_time_s"][i, j]),
            "return": finite_or_none(metrics["return"][i, j]),
            "peak_climb_m": finite_or_none(metrics["peak_climb_m"][i, j]),
            "failed": bool(metrics["failed"][i, j]),
            "steps": int(metrics["steps"][i, j]),
            "mean_adhesion": finite_or_none(metrics["mean_adhesion"][i, j]),
            "dwell": {z: finite_or_none(metrics["dwell"][i, j, k]) for k, z in enumerate(ZONES)},
        }
        for i, seed in enumerate(seeds)
        for j, sc in enumerate(scenarios)
    ]
    per_seed = [
        {
            "seed": seed,
            **seed_summary(metrics["success"][i], metrics["escape_time_s"][i], metrics["return"][i], tiers),
        }
        for i, seed in enumerate(seeds)
    ]
    aggregate = {k: mean_std([p[k] for p in per_seed]) for k in ("sr_pct", "aet_s", "acr")}
    aggregate["sr_by_tier_pct"] = {
        t: mean_std([p["sr_by_tier_pct"][t] for p in per_seed]) for t in per_seed[0]["sr_by_tier_pct"]
    }
    out = {
        "format": RESULT_FORMAT,
        "policy": label,
        "set": ",".join(sorted({s.set for s in scenarios})),
        "seeds": seeds,
        "env_config": env_params.config.to_dict(),
        "scenarios": [
            {
                k: getattr(s, k)
                for k in ("id", "mu_base", "b_m", "a_m", "depth", "noise_seed", "difficulty", "tier")
            }
            for s in scenarios
        ],
        "episodes": episodes,
        "per_seed": per_seed,
        "aggregate": aggregate,
        "wall_s": round(wall_s, 2),
    }
    out["intervals"] = intervals(out, reps) if reps != 0 else None
    return out


def env_params_for(scenarios, config: EnvConfig):
    """The bank of ``scenarios`` under a test MDP: no heading noise, one settled start per scenario."""
    return make_params(scenarios, evaluation_config(config), heading_samples=1)
