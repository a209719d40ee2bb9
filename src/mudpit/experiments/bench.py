"""Speed of the simulator (and, with ``--env``, of the environment): figures, never timed tests.

One control step = 0.1 s of simulated time = ``params.substeps`` physics sub-steps. Each batch size is
compiled once (the compile time is reported), warmed up, then timed over ``steps`` control steps of
random commands on the interpolation set.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import jax
import jax.numpy as jnp

from mudpit.terrain.scenarios import build_bank, scenario_set
from mudpit.vehicle.model import Command, bank_terrain, init_state, step
from mudpit.vehicle.params import VehicleParams


@dataclass(frozen=True)
class BenchResult:
    kind: str  # "sim" or "env"
    n_envs: int
    steps: int
    compile_s: float
    control_steps_per_s: float
    substeps_per_s: float
    real_time_factor: float  # simulated seconds per wall second, all environments together
    backend: str

    def as_dict(self) -> dict:
        return asdict(self)


def _time(fn, carry, steps: int):
    t0 = time.perf_counter()
    carry = fn(carry)
    jax.block_until_ready(carry)
    compile_s = time.perf_counter() - t0
    carry = fn(carry)  # warm (second call, cached executable)
    jax.block_until_ready(carry)
    t0 = time.perf_counter()
    carry = fn(carry)
    jax.block_until_ready(carry)
    return compile_s, time.perf_counter() - t0


def simulator_throughput(
    n_envs: int, steps: int = 50, params: VehicleParams = VehicleParams(), seed: int = 0
):
    """Control steps per second of the bare simulator, ``n_envs`` machines in one vmapped step."""
    bank = build_bank(scenario_set("interp"))
    index = jnp.arange(n_envs) % len(bank)
    init = jax.jit(jax.vmap(lambda i: init_state(bank_terrain(bank, i), params, settle_seconds=0.5)))
    state0 = init(index)
    batched_step = jax.vmap(lambda s, c, i: step(s, c, bank_terrain(bank, i), params)[0])

    @jax.jit
    def run(carry):
        state, key = carry

        def body(c, _):
            s, k = c
            k, k1, k2 = jax.random.split(k, 3)
            cmd = Command(
                steering_wheel_deg=jax.random.uniform(k1, (n_envs,), minval=-1500.0, maxval=1500.0),
                speed_mps=jax.random.uniform(k2, (n_envs,), minval=-1.0, maxval=1.7),
            )
            return (batched_step(s, cmd, index), k), None

        return jax.lax.scan(body, (state, key), None, length=steps)[0]

    compile_s, wall = _time(run, (state0, jax.random.PRNGKey(seed)), steps)
    rate = n_envs * steps / wall
    return BenchResult(
        kind="sim",
        n_envs=n_envs,
        steps=steps,
        compile_s=round(compile_s, 2),
        control_steps_per_s=round(rate, 1),
        substeps_per_s=round(rate * params.substeps, 1),
        real_time_factor=round(rate * params.control_dt_s, 1),
        backend=jax.default_backend(),
    )


def format_results(results) -> list[dict]:
    return [r.as_dict() for r in results]
