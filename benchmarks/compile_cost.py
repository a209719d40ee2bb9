"""What a fresh process pays before its first environment step: tracing and compiling, no disk cache.

    python benchmarks/compile_cost.py [--envs 4] [--pits 2]

Every process that builds an environment (a test, a ``mudpit`` command, a study's worker) settles its
starts (one program: every pit x heading settled, and one more step for the observation at reset) and
compiles its reset and step. With the persistent compilation cache off, this prints the seconds of
each: importing, building the environment's params (the settled starts), and the first vmapped reset
and step of ``--envs`` environments. Run it in a worktree of another commit to compare, alternating:
the CPU's speed swings by a third between minutes.
"""

from __future__ import annotations

import argparse
import time

T0 = time.perf_counter()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

from mudpit.env.functional import MudPitEnv  # noqa: E402
from mudpit.terrain.scenarios import scenario_set  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=4)
    parser.add_argument("--pits", type=int, default=2, help="training-set pits in the environment")
    args = parser.parse_args()
    jax.config.update("jax_enable_compilation_cache", False)
    imported = time.perf_counter()

    ids = tuple(s.id for s in scenario_set("train")[: args.pits])
    env = MudPitEnv(scenario_ids=ids)
    params = jax.block_until_ready(env.default_params)
    settled = time.perf_counter()

    keys = jax.random.split(jax.random.PRNGKey(0), args.envs)
    _, state = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(keys, params)
    step = jax.jit(jax.vmap(env.step, in_axes=(0, 0, 0, None)))
    jax.block_until_ready(step(keys, state, jnp.zeros((args.envs, 2)), params))
    stepped = time.perf_counter()

    print(
        f"import {imported - T0:.1f} s, env params (settled starts of {args.pits} pits) "
        f"{settled - imported:.1f} s, first reset and step of {args.envs} envs {stepped - settled:.1f} s"
    )


if __name__ == "__main__":
    main()
