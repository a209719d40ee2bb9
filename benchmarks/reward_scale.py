"""Where REWARD_SCALE comes from: the paper's success-over-failure return against ours, per test set.

    python benchmarks/reward_scale.py [--out FILE.json]

Table 6's A.C.R. grows nearly linearly with S.R. across the paper's four algorithms; the least-squares
slope is what a success adds over a failure on the paper's scale. Ours is the recovery heuristic's mean
return over its escapes less that over its failures, with the TICR weights in their base unit (the
defaults divided by ``REWARD_SCALE``), from each scenario's settled start (heading sample 0). Prints
both per set and their ratio; ``REWARD_SCALE`` is the mean ratio, rounded (docs/design.md, "The
reward's scale").
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from mudpit.agents.heuristic import RecoveryHeuristic
from mudpit.env.config import REWARD_SCALE, EnvConfig
from mudpit.env.params import make_params
from mudpit.experiments.evaluation.rollout import run_episodes
from mudpit.tables import PAPER_TABLE6
from mudpit.terrain.scenarios import scenario_set

WEIGHTS = ("k_p", "k_v", "k_a", "k_t_eff", "k_mu", "k_term")


def paper_spread(set_name: str) -> float:
    rows = [r for (_, s), r in PAPER_TABLE6.items() if s == set_name]
    return float(np.polyfit([r.sr_pct / 100.0 for r in rows], [r.acr for r in rows], 1)[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, help="write the figures as JSON here")
    args = ap.parse_args()
    default = EnvConfig()
    base = dataclasses.replace(default, **{w: getattr(default, w) / REWARD_SCALE for w in WEIGHTS})
    figures = {}
    for name in ("interp", "extrap"):
        scenarios = scenario_set(name)
        params = make_params(scenarios, base, heading_samples=1)
        traj = run_episodes(
            params, RecoveryHeuristic(), (), jax.random.PRNGKey(0), jnp.arange(len(scenarios))
        )
        alive = np.asarray(traj["alive"])
        returns = (np.asarray(traj["reward"]) * alive).sum(-1)
        escaped = np.asarray(traj["success"] & traj["alive"]).any(-1)
        ours = float(returns[escaped].mean() - returns[~escaped].mean())
        figures[name] = {
            "heuristic_sr_pct": round(100.0 * float(escaped.mean()), 2),
            "heuristic_mean_return": round(float(returns.mean()), 2),
            "success_return": round(float(returns[escaped].mean()), 2),
            "failure_return": round(float(returns[~escaped].mean()), 2),
            "ours_spread": round(ours, 1),
            "paper_spread": round(paper_spread(name), 1),
            "ratio": round(paper_spread(name) / ours, 3),
        }
        f = figures[name]
        print(
            f"{name}: heuristic S.R. {f['heuristic_sr_pct']} %, base-unit returns {f['success_return']} on "
            f"escape / {f['failure_return']} on failure (spread {f['ours_spread']}); paper's spread "
            f"{f['paper_spread']}: ratio {f['ratio']}",
            flush=True,
        )
    mean = float(np.mean([f["ratio"] for f in figures.values()]))
    print(f"mean ratio {mean:.2f}; REWARD_SCALE = {REWARD_SCALE}")
    if args.out:
        args.out.write_text(
            json.dumps({"sets": figures, "mean_ratio": mean, "reward_scale": REWARD_SCALE}, indent=1)
        )


if __name__ == "__main__":
    main()
