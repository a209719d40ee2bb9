"""Per-wheel trace of a straight full-throttle climb: what carries the machine up the wall, or stalls it.

    python benchmarks/climb_trace.py extrap-mu0.68-b3.3-d1.00 [--preset tables78-fit] [--every 3]

settles the machine at the preset's start pose, drives it straight at the forward speed limit and
prints every ``--every`` control steps, for the drum (D) and the rear axle (R, both tyres summed):
normal load, traction, the compaction resistance the rut ahead would cost (a bound: a stalled machine's
reaction is less), the horizontal (climb-direction) part of the whole ground
force, slip, sinkage, the wall slope under the contact, the drum's torque use and the adhesion under it,
with the drum's and the rear axle's position and the speed. It stops when the drum leaves the pit.
"""

from __future__ import annotations

import argparse
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from mudpit.env.config import EnvConfig
from mudpit.env.params import make_params
from mudpit.terrain.scenarios import get_scenario
from mudpit.vehicle import model
from mudpit.vehicle.contact import contact_forces
from mudpit.vehicle.geometry import vehicle_geometry
from mudpit.vehicle.presets import PRESET_START_POSE, preset
from mudpit.vehicle.tuning import drive_tractive_limits


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", help="scenario id, e.g. extrap-mu0.52-b3.3-d0.82")
    ap.add_argument("--preset", default="tables78-fit", help="vehicle preset (its start pose is used)")
    ap.add_argument("--every", type=int, default=3, help="print every N control steps (default 3)")
    ap.add_argument("--steps", type=int, default=256, help="control steps at most (default 256)")
    args = ap.parse_args()

    vehicle = preset(args.preset)
    config = dataclasses.replace(EnvConfig(), start_pose=PRESET_START_POSE[args.preset])
    params = make_params([get_scenario(args.scenario)], config, vehicle, heading_samples=1)
    geometry, tuning = vehicle_geometry(vehicle), params.tuning
    terrain = model.bank_terrain(params.bank, 0)
    drum_limit_n = float(drive_tractive_limits(vehicle, tuning)[0])
    command = model.Command(jnp.float32(0.0), jnp.float32(config.v_max_forward_mps))

    @jax.jit
    def advance(state):
        return model.step(state, command, terrain, vehicle, tuning)

    @jax.jit
    def wheels(s):
        """Per-wheel contact figures of a state, recomputed as its next sub-step would see them."""
        mu = model.sample_adhesion(vehicle, s, terrain)
        frames, pos_r = model._joint_frames(geometry, s)
        u = jnp.concatenate([s.vel, s.omega, s.delta_rate[None], s.psi_rate[None]])
        twist = model.rear_twist_map(frames.r_front, frames.r_rear, frames.r1, frames.r2) @ u
        centre, axle, vel, omega = model._slices_world(geometry, s, frames, pos_r, twist[3:], twist[:3])
        spin = s.spin[jnp.asarray(geometry.layout.wheel)]
        c = contact_forces(
            vehicle, geometry, terrain.surface, centre, axle, vel, omega, spin, mu, s.soil_view, tuning
        )
        load = jnp.maximum(c.normal_force, 1e-6)
        slope = terrain.surface.height_and_gradient(c.point[:2].T)[1][:, 1]

        def mean(x, w=load):
            return model._per_wheel_mean(vehicle, x, w)

        def total(x):
            return model.per_wheel_sum(vehicle, x)

        return {
            "N": total(c.normal_force),
            "traction": total(c.tangential_force[0]),
            "resistance": total(c.resistance),
            "forward": total(c.force[1]),
            "slip": mean(c.slip),
            "sinkage": mean(c.sinkage),
            "slope": mean(slope),
            "mu": mean(mu, jnp.ones_like(mu)),
            "rear_y": pos_r[1],
        }

    state = model.start_on_soil(jax.tree.map(lambda x: x[0, 0], params.start_state))
    print(f"{args.scenario}, preset {args.preset}, start {config.start_pose}")
    print(
        f"drum drive limit {drum_limit_n / 1e3:.1f} kN at the ground; forces in kN, D = drum, R = rear axle"
    )
    print(
        "   t  drum y  rear y   v_y | slope D/R   | N D/R     | traction  | resist.   | forward   "
        "| slip D/R  | sink D/R    | mu D  | drum use"
    )
    for n in range(args.steps):
        state, sensors = advance(state)
        if n % args.every == 0:
            w = {k: np.asarray(v) for k, v in wheels(state).items()}
            print(
                f"{float(state.time):4.1f} {float(sensors.drum_pos[1]):7.2f} {float(w['rear_y']):7.2f} "
                f"{float(state.vel[1]):5.2f} | {_pair(w, 'slope', 1, '5.2f')} | "
                f"{_pair(w, 'N', fmt='4.0f')} | "
                f"{_pair(w, 'traction')} | {_pair(w, 'resistance')} | {_pair(w, 'forward')} | "
                f"{_pair(w, 'slip', 1, '4.2f')} | {_pair(w, 'sinkage', 1, '5.3f')} | {w['mu'][0]:.3f} | "
                f"{w['traction'][0] / drum_limit_n:4.2f}"
            )
        if float(sensors.drum_pos[1]) > 0.0 and float(sensors.drum_depth_below_rim) <= 0.0:
            print(f"escaped at {float(state.time):.1f} s")
            break


_FORCES = ("N", "traction", "resistance", "forward")


def _pair(w, key, scale=1e-3, fmt="5.1f"):
    """Drum and rear-axle values of one figure: forces summed over both tyres, the rest the left tyre's."""
    v = w[key] * scale
    rear = v[1] + v[2] if key in _FORCES else v[1]
    return f"{v[0]:{fmt}} {rear:{fmt}}"


if __name__ == "__main__":
    main()
