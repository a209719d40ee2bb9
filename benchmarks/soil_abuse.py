"""The soil state under abuse: random commands on every pit, then count what went wrong.

    python benchmarks/soil_abuse.py [--steps 1049] [--hold 5] [--seed 0]

One environment per scenario of the three sets (954), each driven for ``--steps`` control steps
(default 1049, run in whole chunks of ``--chunk``: 1.04 million steps in all) by uniform random
actions held for ``--hold`` steps (full steering and speed reversals at random), through gymnax's
auto-reset, so every machine runs several
episodes and resets onto a new epoch of its map. Prints the episodes run, the steps flagged
non-finite, and the rut map's range over the run: every cell must stay finite, its floor (the deepest
reach below the original surface) within [0, R], R the largest wheel radius (a rut deeper than a wheel
would bury its axle; ``model._press_soil`` bounds what each slice writes), and its dug depth within
[0, floor].
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from mudpit.env.functional import MudPitEnv, reset_to
from mudpit.terrain.scenarios import scenario_set
from mudpit.vehicle.geometry import contact_layout
from mudpit.vehicle.soil import DUG, FLOOR


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1049, help="control steps per environment")
    ap.add_argument("--hold", type=int, default=5, help="steps each random action is held")
    ap.add_argument("--chunk", type=int, default=64, help="steps per compiled scan")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    scenarios = [s for name in ("train", "interp", "extrap") for s in scenario_set(name)]
    env = MudPitEnv(scenarios=scenarios, heading_samples=1)
    params = env.default_params
    n = len(scenarios)
    bound = float(np.max(contact_layout(params.vehicle).radius))

    key = jax.random.PRNGKey(args.seed)
    idx = jnp.arange(n)
    _, state = jax.vmap(lambda i: reset_to(params, i, 0))(idx)
    step = jax.vmap(env.step, in_axes=(0, 0, 0, None))

    @jax.jit
    def run(state, key, t0):
        def body(carry, t):
            state, key, action, stats = carry
            key, k_act, k_step = jax.random.split(key, 3)
            fresh = jax.random.uniform(k_act, (n, 2), minval=-1.0, maxval=1.0)
            action = jnp.where((t % args.hold) == 0, fresh, action)
            _, state, _, done, _ = step(jax.random.split(k_step, n), state, action, params)
            soil = state.vehicle.soil
            floor, dug = soil[..., FLOOR], soil[..., DUG]
            stats = {
                "episodes": stats["episodes"] + jnp.sum(done),
                "nonfinite": stats["nonfinite"] + jnp.sum(state.vehicle.nonfinite),
                "map_nonfinite": stats["map_nonfinite"] + jnp.sum(~jnp.isfinite(soil)),
                "deepest": jnp.maximum(stats["deepest"], jnp.max(floor)),
                "lowest": jnp.minimum(stats["lowest"], jnp.minimum(jnp.min(floor), jnp.min(dug))),
                "dug_below_floor": stats["dug_below_floor"] + jnp.sum(dug > floor),
            }
            return (state, key, action, stats), None

        stats = {
            "episodes": jnp.int32(0),
            "nonfinite": jnp.int32(0),
            "map_nonfinite": jnp.int32(0),
            "deepest": jnp.float32(-jnp.inf),
            "lowest": jnp.float32(jnp.inf),
            "dug_below_floor": jnp.int32(0),
        }
        carry = (state, key, jnp.zeros((n, 2)), stats)
        (state, key, _, stats), _ = jax.lax.scan(body, carry, t0 + jnp.arange(args.chunk))
        return state, key, stats

    totals = {
        "episodes": 0,
        "nonfinite": 0,
        "map_nonfinite": 0,
        "dug_below_floor": 0,
        "deepest": -np.inf,
        "lowest": np.inf,
    }
    started = time.perf_counter()
    done_steps = 0
    while done_steps < args.steps:
        state, key, stats = run(state, key, done_steps)
        done_steps += args.chunk
        stats = {k: np.asarray(v).item() for k, v in stats.items()}
        for k in ("episodes", "nonfinite", "map_nonfinite", "dug_below_floor"):
            totals[k] += stats[k]
        totals["deepest"] = max(totals["deepest"], stats["deepest"])
        totals["lowest"] = min(totals["lowest"], stats["lowest"])
        print(f"{done_steps * n:>9,} steps: {totals}", flush=True)
    seconds = time.perf_counter() - started
    print(
        f"{done_steps * n:,} random-command steps on {n} pits in {seconds:.0f} s: {totals['episodes']} "
        f"episodes ended, {totals['nonfinite']} machine-steps flagged non-finite, "
        f"{totals['map_nonfinite']} non-finite map cells, {totals['dug_below_floor']} cell-steps dug below "
        f"their floor; rut depths in [{totals['lowest']:.4f}, {totals['deepest']:.4f}] m (floor bound "
        f"[0, {bound:.2f}] m)"
    )


if __name__ == "__main__":
    main()
