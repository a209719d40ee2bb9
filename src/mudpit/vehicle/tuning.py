"""The calibration knobs as traced data, so that one compiled simulator serves every knob value.

:class:`~mudpit.vehicle.params.VehicleParams` is hashable and a static argument of every jitted
program: changing any of its fields compiles the settle and the rollout again, minutes on a small CPU.
Six of its fields are the global knobs the calibration moves (the drive's torque limits and their
split, the soil moduli, the two wetness links and the rut's reload modulus). :class:`VehicleTuning`
carries those six as scalar arrays beside the static parameters, as Brax passes its ``sys``: the step
reads them as data, and a new knob value is a new argument, not a new program.

``VehicleParams`` stays the one place the defaults and the physical ranges live (and are checked):
:func:`vehicle_tuning` reads the knobs out of a validated parameter set. The step's ``tuning`` argument
defaults to that, so ``step(state, command, terrain, params)`` is the parameter set's own machine.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from mudpit.vehicle.geometry import VehicleGeometry, static_axle_loads
from mudpit.vehicle.params import VehicleParams

#: Knobs added after runs were first recorded, each at the value that reproduces the physics from
#: before it existed (1.0: the pit bottom as soft as the rim; A_u: the literature value the soil map
#: was introduced with, ``SoilParams.unload_modulus_au``). A stored world description without one
#: of them was simulated at this value.
NEUTRAL_KNOB_VALUES: dict[str, float] = {"bottom_moduli_ratio": 1.0, "unload_modulus_au": 135.0e6}


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class VehicleTuning:
    """The knob values of one machine (scalars; a leading axis batches several for ``jax.vmap``)."""

    tractive_fraction: jax.Array  # torque-limited tractive effort of all drives / weight (-)
    drum_torque_share: jax.Array  # share of that effort on the drum drive (-)
    moduli_scale: jax.Array  # factor on both Bekker moduli (-)
    mu_softening_exponent: jax.Array  # moduli x (mu_eff / mu_reference)^this (-)
    bottom_moduli_ratio: jax.Array  # moduli at the pit bottom / on the rim (-)
    unload_modulus_au: jax.Array  # A_u of the rut's unload/reload line k_u = A_u z_u (N/m^4)


def vehicle_tuning(params: VehicleParams) -> VehicleTuning:
    """The knobs of a (validated) parameter set as data. A drum torque share left at None is the
    static-load split it stands for: each drive at ``tractive_fraction`` of its own axle load."""
    drive, soil = params.drive, params.soil
    share = drive.drum_torque_share
    if share is None:
        front, rear = static_axle_loads(params)
        share = front / (front + rear)
    return VehicleTuning(
        tractive_fraction=jnp.float32(drive.tractive_fraction),
        drum_torque_share=jnp.float32(share),
        moduli_scale=jnp.float32(soil.moduli_scale),
        mu_softening_exponent=jnp.float32(soil.mu_softening_exponent),
        bottom_moduli_ratio=jnp.float32(soil.bottom_moduli_ratio),
        unload_modulus_au=jnp.float32(soil.unload_modulus_au),
    )


def stack_tunings(tunings) -> VehicleTuning:
    """Several tunings stacked along a leading axis (one per machine or per trial, for ``jax.vmap``)."""
    return jax.tree.map(lambda *x: jnp.stack(x), *tunings)


def drive_tractive_limits(params: VehicleParams, tuning: VehicleTuning | None = None):
    """Torque-limited tractive effort at the ground (N) of the drum drive and of the rear axle (both
    wheels): ``tractive_fraction`` x weight, the drum carrying ``drum_torque_share`` of it."""
    tuning = vehicle_tuning(params) if tuning is None else tuning
    front, rear = static_axle_loads(params)
    total = tuning.tractive_fraction * (front + rear)
    return tuning.drum_torque_share * total, (1.0 - tuning.drum_torque_share) * total


def drive_loop_limits(params: VehicleParams, geometry: VehicleGeometry, tuning: VehicleTuning):
    """(torque limit, speed-loop gain) of drum, rear left, rear right, (3,) each (N m, N m s/rad).

    The gain reaches the torque limit at ``drive.speed_error_at_limit_mps`` of rolling-speed error, so a
    stiffer limit is also a stiffer loop: the flow-controlled hydrostatic circuit of these machines.
    """
    drum, rear = drive_tractive_limits(params, tuning)
    radius = jnp.asarray(geometry.wheel_radius, jnp.float32)
    torque_limit = jnp.stack([drum, 0.5 * rear, 0.5 * rear]).astype(jnp.float32) * radius
    return torque_limit, torque_limit * radius / params.drive.speed_error_at_limit_mps
