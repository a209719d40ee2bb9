"""Has a Gaussian actor collapsed onto a corner of the action box? (docs/design.md, "The collapse of
Eq. (42) as printed")

    python benchmarks/actor_saturation.py --run runs/tampo [--run runs/ppo ...]
    python benchmarks/actor_saturation.py --trace 120 [--seed 0] [key=value ...]

``--run``: for every seed of a ``mudpit train`` run of a Gaussian actor (TAMPO or PPO), over the
observations met by the environments of a short rollout of that seed's own mean-action policy on the
training set, the mean action, the share of observations whose |mean| exceeds 0.99 per action axis,
and sigma. An actor whose share is 1.00 on both axes plays one constant command whatever it sees.

``--trace N``: trains TAMPO (default config, ``TAMPOConfig`` overrides as key=value) for N iterations
from scratch and prints the same figures every 10 iterations, over the current observations of its
environments, with the training success rate of the last 10 iterations and the iteration's temperature and
losses: when a collapse begins.
"""

from __future__ import annotations

import argparse
import ast
import time

import jax
import jax.numpy as jnp
import numpy as np

from mudpit.agents.registry import make_algorithm
from mudpit.env.functional import MudPitEnv
from mudpit.experiments.evaluation.rollout import run_episodes
from mudpit.experiments.evaluation.trained import RunDirectory

SATURATED = 0.99


def describe(actor, actor_params, obs) -> str:
    """Mean action, share of saturated means per axis and mean sigma over ``obs`` (n, obs_dim)."""
    mean, log_std = actor.apply(actor_params, obs)
    mean, sigma = np.asarray(mean), np.exp(np.asarray(log_std))
    share = np.mean(np.abs(mean) > SATURATED, axis=0)
    mean_action, mean_sigma = mean.mean(0).round(2), sigma.mean(0).round(2)
    return f"mean {mean_action}  |mean| > {SATURATED}: {share.round(2)}  sigma {mean_sigma}"


def run_report(run_dir: str) -> None:
    env = MudPitEnv()
    env_params = env.default_params
    run = RunDirectory.read(run_dir).load(env_params)
    if run.meta.get("algorithm") not in ("tampo", "ppo"):
        raise SystemExit(
            f"{run_dir}: a {run.meta.get('algorithm')} run; only Gaussian actors (tampo, ppo) have a mean"
        )
    n = len(env_params.bank)
    scenarios = jnp.arange(0, n, max(1, n // 32))  # 32 pits spread over the training set
    for i, seed in enumerate(run.seeds):
        params = jax.tree.map(lambda x, i=i: x[i], run.params)
        out = run_episodes(env_params, run.policy, params, jax.random.PRNGKey(seed), scenarios)
        obs = np.asarray(out["obs"])[np.asarray(out["alive"])]
        print(f"{run_dir} seed {seed}: {describe(run.policy.actor, params, obs)}")


def trace(iterations: int, seed: int, overrides: dict) -> None:
    env = MudPitEnv()
    env_params = env.default_params
    algo = make_algorithm("tampo", env, "full", **overrides)
    ts = algo.init(jax.random.PRNGKey(seed), env_params)
    step = jax.jit(algo.iteration)
    t0 = time.perf_counter()
    finished = successes = 0
    for i in range(1, iterations + 1):
        ts, log = step(ts, env_params)
        done = np.asarray(log.episodes.finished)
        finished, successes = finished + done.sum(), successes + np.asarray(log.episodes.success)[done].sum()
        if i % 10 == 0:
            success, finished, successes = successes / max(finished, 1), 0, 0
            scalars = " ".join(
                f"{k} {float(v):.3g}" for k, v in sorted(log.scalars.items()) if np.ndim(v) == 0
            )
            actor = describe(algo.actor, ts.actor_params, ts.loop.obs)
            elapsed = time.perf_counter() - t0
            print(
                f"iteration {i:4d} ({elapsed:5.0f} s): success {success:.2f}  {actor}  {scalars}", flush=True
            )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--run", action="append", default=[], help="a mudpit train run directory")
    parser.add_argument("--trace", type=int, help="train TAMPO for this many iterations and trace it")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("overrides", nargs="*", help="TAMPOConfig key=value pairs (with --trace)")
    args = parser.parse_args()
    if not args.run and not args.trace:
        parser.error("give --run DIR or --trace N")
    for run_dir in args.run:
        run_report(run_dir)
    if args.trace:
        overrides = {k: ast.literal_eval(v) for k, v in (o.split("=", 1) for o in args.overrides)}
        trace(args.trace, args.seed, overrides)


if __name__ == "__main__":
    main()
