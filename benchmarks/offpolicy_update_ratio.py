"""Is the off-policy baselines' update-to-data ratio a handicap? Train at ratio r and 2r on a subset.

    python benchmarks/offpolicy_update_ratio.py --algo sac --episodes 300 --seeds 0,1 --out runs/utd

trains SAC (or DDPG) on a subset of the training set (``--subset`` scenarios drawn with a fixed seed from
those with mu_base >= 0.5 and depth <= 0.48 m, where escaping is possible but not automatic) for the
same environment-step budget, once at the config's default ``update_to_data`` r and once at 2r, and
prints per ratio: gradient updates, wall time and the success rate of the last third of the training
episodes (mean over seeds), beside the uniform random policy's success on the same scenarios.
Runs are resumable (``mudpit.experiments.training.train``); rerunning prints the table from the finished runs.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=2")

import jax
import numpy as np

from mudpit.agents.policy import RandomPolicy
from mudpit.agents.registry import make_algorithm
from mudpit.env.functional import MudPitEnv
from mudpit.experiments.evaluation.rollout import run_episodes
from mudpit.experiments.training.budget import parse_seeds
from mudpit.experiments.training.train import train
from mudpit.terrain.scenarios import scenario_set


def subset_ids(n: int, seed: int = 0) -> tuple[str, ...]:
    pool = [s.id for s in scenario_set("train") if s.mu_base >= 0.5 and s.depth <= 0.48]
    return tuple(sorted(np.random.default_rng(seed).choice(pool, size=n, replace=False)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algo", default="sac", choices=["sac", "ddpg"])
    ap.add_argument("--episodes", type=int, default=300, help="budget per seed, episodes x T_max steps")
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--subset", type=int, default=16)
    ap.add_argument("--out", default="runs/update-ratio")
    ap.add_argument("--multipliers", default="1,2", help="ratios to run, as multiples of the default r")
    args = ap.parse_args()

    ids = subset_ids(args.subset)
    env = MudPitEnv(scenario_ids=ids)
    params = env.default_params
    seeds = parse_seeds(args.seeds)

    reps = 8
    scen = np.tile(np.arange(len(ids)), reps)
    traj = run_episodes(params, RandomPolicy(), (), jax.random.key(0), scen)
    random_sr = float(np.mean(np.any(np.asarray(traj["success"]) & np.asarray(traj["alive"]), axis=1)))

    base = make_algorithm(args.algo, env).config.update_to_data
    rows = []
    for ratio in [base * float(m) for m in args.multipliers.split(",")]:
        algo = make_algorithm(args.algo, env, update_to_data=ratio)
        out = Path(args.out) / f"{args.algo}-utd{ratio:.5f}"
        result = train(algo, params, seeds, args.episodes, out, chunk_iterations=16, show_progress=False)
        with np.load(result.log_path) as f:
            seed_col, success = f["seed"], f["success"]
        late = [np.mean(success[seed_col == s][-max(1, int(np.sum(seed_col == s)) // 3) :]) for s in seeds]
        updates = result.env_steps_per_seed * ratio
        episodes = sum(result.episodes_per_seed)
        rows.append((ratio, updates, result.wall_s, np.mean(late), np.std(late), episodes))
        print(
            f"{args.algo} update_to_data {ratio:.5f}: {updates:,.0f} updates/seed, {result.wall_s:.0f} s, "
            f"late success {100 * np.mean(late):.1f} +- {100 * np.std(late):.1f} % "
            f"({episodes} episodes)",
            flush=True,
        )
    print(f"\n{len(ids)} scenarios: {', '.join(ids)}")
    print(f"uniform random policy: success {100 * random_sr:.1f} % ({reps * len(ids)} episodes)")
    print("| update_to_data | updates/seed | wall s | late-third success % | episodes |")
    print("|---|---|---|---|---|")
    for ratio, updates, wall, m, s, n in rows:
        print(f"| {ratio:.5f} | {updates:,.0f} | {wall:.0f} | {100 * m:.1f} +- {100 * s:.1f} | {n} |")


if __name__ == "__main__":
    main()
