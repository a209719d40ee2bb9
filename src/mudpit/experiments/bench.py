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
    """Control steps per second of the bare simulator, ``n_envs`` machines in one vmapped step.

    The scenario bank is an argument of the timed function (as in training), not a compiled-in constant.
    """
    bank = build_bank(scenario_set("interp"))
    index = jnp.arange(n_envs) % len(bank)
    init = jax.jit(jax.vmap(lambda i: init_state(bank_terrain(bank, i), params, settle_seconds=0.5)))
    state0 = init(index)

    @jax.jit
    def run(carry, bank):
        state, key = carry
        batched_step = jax.vmap(lambda s, c, i: step(s, c, bank_terrain(bank, i), params)[0])

        def body(c, _):
            s, k = c
            k, k1, k2 = jax.random.split(k, 3)
            cmd = Command(
                steering_wheel_deg=jax.random.uniform(k1, (n_envs,), minval=-1500.0, maxval=1500.0),
                speed_mps=jax.random.uniform(k2, (n_envs,), minval=-1.0, maxval=1.7),
            )
            return (batched_step(s, cmd, index), k), None

        return jax.lax.scan(body, (state, key), None, length=steps)[0]

    compile_s, wall = _time(lambda c: run(c, bank), (state0, jax.random.PRNGKey(seed)), steps)
    return _result("sim", n_envs, steps, compile_s, wall, params)


def _result(kind: str, n_envs: int, steps: int, compile_s: float, wall_s: float, vehicle: VehicleParams):
    rate = n_envs * steps / wall_s
    return BenchResult(
        kind=kind,
        n_envs=n_envs,
        steps=steps,
        compile_s=round(compile_s, 2),
        control_steps_per_s=round(rate, 1),
        substeps_per_s=round(rate * vehicle.substeps, 1),
        real_time_factor=round(rate * vehicle.control_dt_s, 1),
        backend=jax.default_backend(),
    )


def format_results(results) -> list[dict]:
    return [r.as_dict() for r in results]


def environment_throughput(n_envs: int, steps: int = 50, seed: int = 0):
    """Control steps per second of the full environment, ``n_envs`` of them in one vmapped step.

    The same work as :func:`simulator_throughput` plus everything the MDP adds: uniform random actions
    through the action mapping and the Eq. (11) filter, the simulator step, the TICR reward, the Eq. (7)
    observation, termination and gymnax's auto-reset, on the interpolation set. The params (bank and
    settled starts) are an argument of the timed function, as in training, not constants baked into it.
    """
    from mudpit.env.functional import MudPitEnv  # the env layer, imported only when it is timed

    env = MudPitEnv("interp")
    params = env.default_params
    key = jax.random.PRNGKey(seed)
    _, state0 = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(key, n_envs), params)
    batched_step = jax.vmap(env.step, in_axes=(0, 0, 0, None))

    @jax.jit
    def run(carry, params):
        def body(c, _):
            s, k = c
            k, k_act, k_step = jax.random.split(k, 3)
            actions = jax.random.uniform(k_act, (n_envs, 2), minval=-1.0, maxval=1.0)
            s = batched_step(jax.random.split(k_step, n_envs), s, actions, params)[1]
            return (s, k), None

        return jax.lax.scan(body, carry, None, length=steps)[0]

    compile_s, wall = _time(lambda c: run(c, params), (state0, key), steps)
    return _result("env", n_envs, steps, compile_s, wall, params.vehicle)
