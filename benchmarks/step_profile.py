"""Where one control step's time goes: each part of the simulator timed alone, vmapped over a batch.

    python benchmarks/step_profile.py [--envs 1024] [--repeats 20] [--trace DIR]

Every part runs on the states of machines driven for a second with random commands on the
interpolation set (some climbing, some stuck), one CPU device, ``--repeats`` calls chained in a
``lax.scan`` so dispatch is not timed. The parts are the ones a sub-step is made of (the contact
search, the rest of the contact law, the bodies' implicit solve, the hydraulics), the whole sub-step,
the soil map's once-per-step press and read, and the whole control step; the last column is each
part's share of a control step (sub-step parts times ``substeps``). ``--trace DIR`` also writes a
``jax.profiler`` trace of a few control steps (open it in Perfetto / TensorBoard's profile plugin).
"""

from __future__ import annotations

import argparse
import collections
import gzip
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from mudpit.terrain.scenarios import build_bank, scenario_set
from mudpit.vehicle import hydraulics
from mudpit.vehicle import model as vm
from mudpit.vehicle.contact import contact_forces, deepest_disc_point
from mudpit.vehicle.geometry import vehicle_geometry
from mudpit.vehicle.multibody import rear_twist_map
from mudpit.vehicle.presets import DEFAULT_VEHICLE
from mudpit.vehicle.soil import UNDER
from mudpit.vehicle.tuning import drive_loop_limits, vehicle_tuning


def _timed(fn, args, bank, repeats: int) -> float:
    """Seconds per call of ``fn(bank, *args)``, the call repeated in a scan. The small arguments are
    threaded through the scan's carry (nudged by zero times the outputs) so that XLA cannot hoist the
    call out of the loop; the large ones (the rut maps) are passed as they are."""

    def nudge(x, acc):
        if jnp.issubdtype(x.dtype, jnp.floating) and x.size <= 4096 * x.shape[0]:
            return x + (acc * 0.0).astype(x.dtype)
        return x

    def loop(args, bank):
        def inner(c, _):
            a, acc = c
            out = fn(bank, *a)
            leaves = jax.tree.leaves(out)
            acc = acc + sum(jnp.sum(x[..., :1].astype(jnp.float32)) for x in leaves if x.dtype != jnp.bool_)
            return (jax.tree.map(lambda x: nudge(x, acc), a), acc), None

        return jax.lax.scan(inner, (args, jnp.float32(0.0)), None, length=repeats)[0][1]

    compiled = jax.jit(loop)
    return _fastest(lambda: compiled(args, bank)) / repeats


def _timed_chain(fn, state, rest, bank, repeats: int) -> float:
    """Seconds per call of ``state = fn(bank, state, *rest)``, chained in a scan (the state, rut maps
    included, is the scan's carry and is updated in place, as in a rollout)."""

    def loop(state, rest, bank):
        return jax.lax.scan(lambda s, _: (fn(bank, s, *rest), None), state, None, repeats)[0]

    compiled = jax.jit(loop)
    return _fastest(lambda: compiled(state, rest, bank)) / repeats


def _fastest(call) -> float:
    """The fastest of three timed calls of ``call()``, after one untimed (the compile)."""
    jax.block_until_ready(call())
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        jax.block_until_ready(call())
        best = min(best, time.perf_counter() - t0)
    return best


#: The parts that run once per control step (the rest once per physics sub-step).
ONCE_PER_STEP = ("adhesion sample", "soil map: press and views", "whole control step")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=1024)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument(
        "--trace", default=None, help="folder for a jax.profiler trace of a few control steps"
    )
    args = parser.parse_args()

    params = DEFAULT_VEHICLE
    geometry = vehicle_geometry(params)
    tuning = vehicle_tuning(params)
    bank = build_bank(scenario_set("interp"))
    index = jnp.arange(args.envs) % len(bank)

    def on_bank(fn):
        """``fn(terrain, *rest)`` of one machine, vmapped over (index, *rest) with the bank shared."""
        return lambda bank, i, *rest: jax.vmap(lambda i, *r: fn(vm.bank_terrain(bank, i), *r))(i, *rest)

    states = jax.jit(on_bank(lambda t: vm.init_state(t, params, settle_seconds=0.5)))(bank, index)
    key = jax.random.PRNGKey(0)
    k1, k2 = jax.random.split(key)
    command = vm.Command(
        steering_wheel_deg=jax.random.uniform(k1, (args.envs,), minval=-1500.0, maxval=1500.0),
        speed_mps=jax.random.uniform(k2, (args.envs,), minval=0.5, maxval=1.7),
    )
    control = jax.jit(on_bank(lambda t, s, c: vm.step(s, c, t, params)[0]))
    for _ in range(10):
        states = control(bank, index, states, command)
    jax.block_until_ready(states)

    # One sub-step's inputs, as the control step builds them.
    def inputs_of(t, s):
        mu = vm.sample_adhesion(params, s, t)
        limit, gain = drive_loop_limits(params, geometry, tuning)
        return vm._StepInputs(mu=mu, tuning=tuning, torque_limit=limit, loop_gain=gain)

    def slice_kinematics(s):
        frames, pos_r = vm._joint_frames(geometry, s)
        u = jnp.concatenate([s.vel, s.omega, s.delta_rate[None], s.psi_rate[None]])
        twist_r = rear_twist_map(frames.r_front, frames.r_rear, frames.r1, frames.r2) @ u
        return vm._slices_world(geometry, s, frames, pos_r, twist_r[3:], twist_r[:3])

    inner = vm._replace(states, soil=None)
    step_inputs = jax.jit(on_bank(inputs_of))(bank, index, states)
    kin = jax.jit(jax.vmap(slice_kinematics))(inner)
    radius = jnp.asarray(geometry.layout.radius)
    spin_slices = inner.spin[:, jnp.asarray(geometry.layout.wheel)]

    def contact(t, k, sp, i, s):
        view = s.soil_view.at[:, UNDER].max(s.rut)
        return contact_forces(params, geometry, t.surface, *k, sp, i.mu, view, tuning)

    def hydraulics_part(s, c):
        reference = hydraulics.articulation_reference(params.steering, c.steering_wheel_deg)
        dt = params.physics_dt_s
        return hydraulics.hydraulics_step(
            params.steering, dt, s.delta, s.delta_rate, s.spool, s.p_a, s.p_b, reference
        )

    parts = {
        "slice kinematics": (lambda bank, s: jax.vmap(slice_kinematics)(s), (inner,)),
        "contact search (deepest_disc_point)": (
            on_bank(lambda t, c, a: deepest_disc_point(t.surface, c, a, radius)),
            (index, kin[0], kin[1]),
        ),
        "contact forces (search included)": (on_bank(contact), (index, kin, spin_slices, step_inputs, inner)),
        "hydraulics": (lambda bank, s, c: jax.vmap(hydraulics_part)(s, c), (inner, command)),
        "whole sub-step": (
            on_bank(lambda t, i, c, s: vm._substep(params, geometry, t.surface, i, c, s)[0]),
            (index, step_inputs, command, inner),
        ),
        "adhesion sample": (on_bank(lambda t, s: vm.sample_adhesion(params, s, t)), (index, states)),
    }
    times = {}
    for name, (fn, a) in parts.items():
        times[name] = _timed(fn, a, bank, args.repeats)
        print(f"  {name}: {1e3 * times[name]:.2f} ms", flush=True)
    c = jax.jit(on_bank(contact))(bank, index, kin, spin_slices, step_inputs, inner)

    def press(bank, s, point, frame):
        soil, view = jax.vmap(lambda s, p, f: vm._soil_after_step(params, geometry.layout, s, p, f))(
            s, point, frame
        )
        return vm._replace(s, soil=soil, soil_view=view)

    times["soil map: press and views"] = _timed_chain(press, states, (c.point, c.frame), bank, args.repeats)
    whole_step = on_bank(lambda t, s, c: vm.step(s, c, t, params)[0])
    times["whole control step"] = _timed_chain(
        lambda bank, s, c: whole_step(bank, index, s, c), states, (command,), bank, args.repeats
    )
    whole = times["whole control step"]
    per_step = {name: t * (1 if name in ONCE_PER_STEP else params.substeps) for name, t in times.items()}
    rest = times["whole sub-step"] - times["contact forces (search included)"] - times["hydraulics"]
    times["bodies, drives, integration"] = rest
    per_step["bodies, drives, integration"] = rest * params.substeps
    print(f"{args.envs} machines, one CPU device, {params.substeps} sub-steps per control step")
    print(f"{'part':40s} {'ms per call':>12s} {'ms per control step':>20s} {'share':>7s}")
    for name, t in times.items():
        print(f"{name:40s} {1e3 * t:12.2f} {1e3 * per_step[name]:20.2f} {per_step[name] / whole:7.1%}")
    print(f"control steps/s (one device): {args.envs / whole:,.0f}")

    if args.trace:
        _print_trace(lambda s: whole_step(bank, index, s, command), states, args.trace)


def _print_trace(step_fn, states, folder: str, steps: int = 3, top: int = 25) -> None:
    """A ``jax.profiler`` trace of ``steps`` control steps into ``folder``, and its ``top`` XLA
    operations (fusions, scatters, gathers, loops) by time per control step: on a CPU the trace holds
    one event per executed operation."""
    loop = jax.jit(lambda s: jax.lax.scan(lambda s, _: (step_fn(s), None), s, None, steps)[0])
    states = loop(states)
    jax.block_until_ready(states)
    with jax.profiler.trace(folder, create_perfetto_trace=True):
        jax.block_until_ready(loop(states))
    events = json.load(gzip.open(next(Path(folder).rglob("*.trace.json.gz"))))["traceEvents"]
    total, count = collections.Counter(), collections.Counter()
    for e in events:
        if e.get("ph") == "X" and not e["name"].startswith(("Thunk", "$", "PjitFunction")):
            total[e["name"]] += e["dur"] / steps
            count[e["name"]] += 1 / steps
    print(f"trace under {folder}; the top {top} XLA operations, ms per control step (runs per step):")
    for name, us in total.most_common(top):
        print(f"  {us / 1e3:8.2f}  ({count[name]:4.0f})  {name}")


if __name__ == "__main__":
    main()
