"""How well one gradient update uses the CPU: its FLOPs (XLA's cost analysis) over its wall time,
against the machine's own matrix-product rate.

    python benchmarks/update_flops.py [--seeds 5] [--repeats 20]

For PPO (one minibatch step of Table A1's 64 samples: actor and critic forward, backward and Adam)
and SAC (one update of batch 256: twin critics, actor, temperature, target critics), vmapped over
``--seeds`` seeds as ``mudpit train`` runs them, and for one seed. The reference rate is a jitted
2048 x 2048 float32 matrix product on the same device. FLOPs are those XLA counts for the compiled
program (multiply-adds as two).
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import optax

from mudpit.agents.registry import make_algorithm
from mudpit.env.functional import MudPitEnv

#: A handful of training pits: an update does not read the world, only its initial state needs one.
SCENARIOS = ("train-mu0.35-b1.0-d0.08", "train-mu0.35-b1.0-d0.16")


def _rate(fn, args, repeats: int) -> tuple[float, float]:
    """(seconds per call, XLA's FLOPs per call) of the jitted ``fn(*args)``."""
    compiled = jax.jit(fn).lower(*args).compile()
    cost = compiled.cost_analysis()
    flops = float((cost[0] if isinstance(cost, list) else cost)["flops"])
    jax.block_until_ready(compiled(*args))
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(repeats):
            out = compiled(*args)
        jax.block_until_ready(out)
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best, flops


def _ppo_step(algo):
    tx = algo._optimiser()  # PPO's own clip-and-Adam, as its iteration builds it

    def step(params, opt, mb):
        (_, aux), grads = jax.value_and_grad(algo._loss, has_aux=True)(params, mb)
        updates, opt = tx.update(grads, opt, params)
        return optax.apply_updates(params, updates), opt, aux

    return step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()

    n = 2048
    a = jax.random.normal(jax.random.PRNGKey(0), (n, n), jnp.float32)
    t, flops = _rate(lambda a, b: a @ b, (a, a), 5)
    peak = flops / t
    print(
        f"reference: {n} x {n} float32 matrix product, {flops / 1e9:.1f} GFLOP in {1e3 * t:.1f} ms: "
        f"{peak / 1e9:.1f} GFLOP/s ({jax.device_count()} device(s), {jax.default_backend()})"
    )

    env = MudPitEnv("train", scenario_ids=SCENARIOS)
    env_params = env.default_params
    rows = []
    for name in ("ppo", "sac"):
        algo = make_algorithm(name, env)
        states = [algo.init(jax.random.PRNGKey(s), env_params) for s in range(args.seeds)]
        stack = lambda *x: jnp.stack(x)  # noqa: E731
        if name == "ppo":
            obs_dim = states[0].loop.obs.shape[-1]
            size = algo.config.minibatch_size
            mb = {
                "obs": jnp.ones((size, obs_dim)),
                "action": jnp.zeros((size, 2)),
                "log_prob": jnp.zeros(size),
                "advantage": jnp.linspace(-1.0, 1.0, size),
                "return": jnp.ones(size),
            }
            step = _ppo_step(algo)
            one = (states[0].params, states[0].opt, mb)
            many = (
                jax.tree.map(stack, *[s.params for s in states]),
                jax.tree.map(stack, *[s.opt for s in states]),
                jax.tree.map(lambda x: jnp.broadcast_to(x, (args.seeds, *x.shape)), mb),
            )
            label = f"PPO minibatch step ({size} samples)"
        else:
            step = algo._gradient_step
            keys = jax.random.split(jax.random.PRNGKey(1), args.seeds)
            one = (states[0], keys[0])
            many = (jax.tree.map(stack, *states), keys)
            label = f"SAC update (batch {algo.config.batch_size})"
        for seeds, fn, inputs in ((1, step, one), (args.seeds, jax.vmap(step), many)):
            t, flops = _rate(fn, inputs, args.repeats)
            rows.append((label, seeds, t, flops))
    print(f"{'update':34s} {'seeds':>5s} {'ms':>8s} {'GFLOP':>7s} {'GFLOP/s':>8s} {'of reference':>12s}")
    for label, seeds, t, flops in rows:
        rate = flops / t
        share = rate / peak
        print(f"{label:34s} {seeds:5d} {1e3 * t:8.2f} {flops / 1e9:7.3f} {rate / 1e9:8.1f} {share:12.1%}")


if __name__ == "__main__":
    main()
