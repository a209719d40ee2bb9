"""The environment params: the scenario bank, the settled start of every scenario, the coefficients.

:func:`resolve_scenarios` turns what a front door was given (a paper set, ids of its scenarios, or the
user's own pits from :mod:`mudpit.env.pits`) into scenarios; :func:`make_params` builds an
:class:`EnvParams` once per scenario set. Everything in it is passed to every reset and step as an
explicit argument: the adhesion bank of the training set is ~120 MB, and as an argument it is shared by
all vmapped environments instead of being baked into the compiled program.

Reset is an index: the settled start of every scenario (heading +y up the steepest wall as in the paper's
field case, the joint and rear frame behind the drum on the -y side, at rest) is computed once, vmapped,
when the params are built. Where along that line the machine stands the paper never states;
``EnvConfig.start_pose`` chooses: the drum centre over the pit-bottom centre, or the whole machine's
centre of mass over it (the default, the pose the default world was fitted with), which moves the drum
1.10 m up the front wall and brings the rear wheels down off the back wall. Where the pit is too narrow
for that (b_m below 1.9 m: the training set's 1.0 and 1.5 m pits, the extrapolation set's 1.8 m ones)
the lead is shortened so that the drum centre stays one drum radius inside the rim along the heading:
every start is in its pit, the whole drum on the wall. With training heading noise
(``EnvConfig.heading_noise_rad`` = sigma > 0) each scenario is settled at ``heading_samples`` headings
pi/2 + sigma z_k, z_k the normal quantiles at (k + 1/2) / K, and a reset draws one of them uniformly: a
stratified stand-in for Gaussian noise that keeps reset free. (A re-settle at reset would cost several
simulator steps, and gymnax's auto-reset evaluates the reset branch at *every* step.) Test sets use no
heading noise, so their episodes are deterministic.

The calibration knobs are data here too: ``EnvParams.tuning`` (:class:`~mudpit.vehicle.tuning.VehicleTuning`,
built from ``vehicle`` by :func:`make_params`) is what every step uses, and :func:`retune` swaps it and
re-settles the starts with the same compiled programs, so a calibration trial compiles nothing.
"""

from __future__ import annotations

import dataclasses
import functools
import statistics
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from mudpit.env.config import EnvConfig
from mudpit.env.observation import ObservationBounds, scenario_observation_bounds
from mudpit.env.pits import user_scenarios
from mudpit.terrain.pit import PitShape
from mudpit.terrain.scenarios import Scenario, ScenarioBank, build_bank, get_scenario, scenario_set
from mudpit.vehicle.geometry import vehicle_geometry
from mudpit.vehicle.model import (
    Sensors,
    VehicleState,
    bank_terrain,
    initial_pose_state,
    settle_with_sensors,
)
from mudpit.vehicle.params import VehicleParams
from mudpit.vehicle.presets import DEFAULT_VEHICLE
from mudpit.vehicle.tuning import VehicleTuning, vehicle_tuning

#: Headings settled per scenario when heading noise is on (K above); one when it is off.
HEADING_SAMPLES = 8
#: Settling time of a start state (s): init_state's default, long enough for the 3-s soil damping
#: transient of a freshly placed machine to die out.
SETTLE_SECONDS = 3.0


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=["bank", "start_state", "start_sensors", "tuning"],
    meta_fields=["config", "vehicle", "bounds"],
)
@dataclass(frozen=True)
class EnvParams:
    """Everything an episode needs besides its state: the scenario bank, the settled starts and the
    (static) coefficients. Build with :func:`make_params`; :func:`retune` changes the knobs."""

    bank: ScenarioBank
    start_state: VehicleState  # leaves (n_scenarios, n_headings, ...); soil None (a reset puts it on a map)
    start_sensors: Sensors  # the sensor record of each settled start, same leading axes
    # The calibration knobs every step uses; they override those fields of ``vehicle``.
    tuning: VehicleTuning
    config: EnvConfig
    vehicle: VehicleParams
    bounds: ObservationBounds

    @property
    def max_steps_in_episode(self) -> int:
        """T_max (gymnax's name; rejax reads it for its evaluation loop)."""
        return self.config.t_max

    @property
    def n_scenarios(self) -> int:
        return len(self.bank)

    @property
    def n_headings(self) -> int:
        return int(self.start_state.delta.shape[1])

    @property
    def scenario_ids(self) -> tuple[str, ...]:
        return tuple(s.id for s in self.bank.scenarios)


def heading_offsets(sigma_rad: float, samples: int) -> np.ndarray:
    """Stratified heading noise: sigma times the N(0, 1) quantiles at (k + 1/2) / K; [0] when sigma = 0."""
    if sigma_rad == 0.0:
        return np.zeros(1)
    if samples < 2:
        raise ValueError(f"heading_samples must be >= 2 when heading noise is on, got {samples}")
    normal = statistics.NormalDist()
    return sigma_rad * np.array([normal.inv_cdf((k + 0.5) / samples) for k in range(samples)])


def drum_lead_m(config: EnvConfig, vehicle: VehicleParams) -> float:
    """How far ahead of the pit-bottom centre the start pose puts the drum centre, along the heading (m),
    before :func:`start_drum_lead_m` limits it to the pit."""
    if config.start_pose == "cg-over-centre":
        return vehicle_geometry(vehicle).drum_ahead_of_cg_m
    return 0.0


def start_drum_lead_m(pit: PitShape, heading_rad, lead_m, drum_radius_m: float):
    """The pose's drum lead, shortened where needed so the drum centre stays ``drum_radius_m`` inside the
    rim ellipse along the heading (never behind the pit centre)."""
    c, s = jnp.cos(heading_rad), jnp.sin(heading_rad)
    rim_m = 1.0 / jnp.sqrt((c / pit.a_m) ** 2 + (s / pit.b_m) ** 2)  # centre-to-rim distance along heading
    return jnp.clip(rim_m - drum_radius_m, 0.0, lead_m)


def start_drum_xy(pit: PitShape, heading_rad, lead_m, vehicle: VehicleParams) -> jax.Array:
    """Where the drum centre starts (x, y): ``lead_m`` along the heading from the pit centre, limited to
    the pit by :func:`start_drum_lead_m` with the vehicle's drum radius."""
    drum_radius_m = float(vehicle_geometry(vehicle).wheel_radius[0])
    lead = start_drum_lead_m(pit, heading_rad, lead_m, drum_radius_m)
    return lead * jnp.stack([jnp.cos(heading_rad), jnp.sin(heading_rad)])


@functools.partial(jax.jit, static_argnames=("vehicle",))
def _settled_starts(
    bank: ScenarioBank, headings: jax.Array, vehicle: VehicleParams, tuning: VehicleTuning, lead_m
):
    """(start state, sensors) of every scenario x heading, leaves (n, K, ...); the drum ``lead_m`` ahead
    of the pit-bottom centre, or less in a narrow pit (:func:`start_drum_lead_m`). Knobs and pose are
    data: one compiled program settles them all."""

    def one(index, heading):
        terrain = bank_terrain(bank, index)
        drum_xy = start_drum_xy(bank.pit(index), heading, lead_m, vehicle)
        # One zero-command step more than the settling gives the sensor record of the settled
        # machine, i.e. the observation at reset; the clock is set back so that an episode starts at
        # t = 0. The rut map is not stored (a reset puts the start on a fresh map or a new epoch of the
        # machine's own, model.start_on_soil): 158 kB a start would be 973 MB over the training set's
        # 768 x 8 starts.
        s, sensors = settle_with_sensors(
            initial_pose_state(vehicle, terrain.surface, drum_xy, heading, tuning),
            terrain,
            vehicle,
            SETTLE_SECONDS + vehicle.control_dt_s,
            tuning,
        )
        return dataclasses.replace(s, soil=None), sensors

    # One vmap over the n x K pairs, not a vmap over headings inside one over scenarios: the same
    # settling, but the nested form took 2.3 times as long to trace (24.6 s against 10.9 s).
    n, k = len(bank), headings.shape[0]
    pairs = jax.vmap(one)(jnp.repeat(jnp.arange(n), k), jnp.tile(headings, n))
    return jax.tree.map(lambda x: x.reshape(n, k, *x.shape[1:]), pairs)


def resolve_scenarios(
    scenario_set_name: str | None = None,
    scenario_ids=None,
    scenarios=None,
    config: EnvConfig = EnvConfig(),
) -> tuple[Scenario, ...]:
    """The scenarios an environment runs, the one place every front door resolves them.

    * ``scenarios``: the user's own pits, a CSV path or Scenario objects
      (:func:`mudpit.env.pits.user_scenarios`), checked against the envelope ``config``'s observation is
      normalised for; exclusive with the other two;
    * ``scenario_ids``: the listed ids of any of the paper's sets;
    * ``scenario_set_name``: all of a set (``train``, ``interp``, ``extrap``; ``train`` when none is given).

    Unknown set names and ids, bad pits and a mix of ``scenarios`` with the others raise ``ValueError``.
    """
    if scenarios is not None:
        mixed = [
            name
            for name, v in (("scenario_set", scenario_set_name), ("scenario_ids", scenario_ids))
            if v is not None
        ]
        if mixed:
            raise ValueError(
                f"give either scenarios (your own pits) or {' and '.join(mixed)} (the paper's), not both"
            )
        return user_scenarios(scenarios, config)
    if scenario_ids is None:
        return scenario_set(scenario_set_name or "train")
    if isinstance(scenario_ids, str):
        scenario_ids = (scenario_ids,)
    chosen = tuple(get_scenario(sid) for sid in scenario_ids)
    if not chosen:
        raise ValueError("scenario_ids must name at least one scenario")
    return chosen


def _starts(bank, config: EnvConfig, vehicle: VehicleParams, tuning: VehicleTuning, heading_samples: int):
    """The settled (state, sensors) of every scenario at the config's headings and start pose."""
    offsets = heading_offsets(config.heading_noise_rad, heading_samples)
    headings = jnp.asarray(np.pi / 2 + offsets, jnp.float32)
    return _settled_starts(bank, headings, vehicle, tuning, jnp.float32(drum_lead_m(config, vehicle)))


def make_params(
    scenarios,
    config: EnvConfig = EnvConfig(),
    vehicle: VehicleParams = DEFAULT_VEHICLE,
    heading_samples: int = HEADING_SAMPLES,
) -> EnvParams:
    """Rasterise the scenarios into a bank, settle every start, fix the observation bounds.

    The observation bounds are those of all three paper sets, whatever ``scenarios`` holds, so that a
    policy sees one scaling in training and evaluation (see :mod:`mudpit.env.observation`).
    """
    if not isinstance(config, EnvConfig):
        raise ValueError(f"config must be an EnvConfig, got {type(config).__name__}")
    if config.sw_max_deg > vehicle.steering.steering_wheel_max_deg:
        raise ValueError(
            f"EnvConfig.sw_max_deg = {config.sw_max_deg} exceeds the simulator's steering-wheel range "
            f"{vehicle.steering.steering_wheel_max_deg} deg (the rest of the action range would be dead)"
        )
    if abs(config.dt - vehicle.control_dt_s) > 1e-9:
        raise ValueError(
            f"EnvConfig.dt = {config.dt} s must equal the simulator's control step {vehicle.control_dt_s} s"
        )
    bank = build_bank(scenarios)
    tuning = vehicle_tuning(vehicle)
    start_state, start_sensors = _starts(bank, config, vehicle, tuning, heading_samples)
    return EnvParams(
        bank=bank,
        start_state=start_state,
        start_sensors=start_sensors,
        tuning=tuning,
        config=config,
        vehicle=vehicle,
        bounds=scenario_observation_bounds(config, vehicle=vehicle),
    )


def retune(env_params: EnvParams, tuning: VehicleTuning) -> EnvParams:
    """``env_params`` with other knob values, its starts settled again under them.

    Only data changes, so the settle and every program that steps these params run without compiling
    again. Build ``tuning`` with :func:`~mudpit.vehicle.tuning.vehicle_tuning` from a validated
    :class:`~mudpit.vehicle.params.VehicleParams` so that its values are checked against their ranges.
    """
    if not isinstance(tuning, VehicleTuning):
        raise ValueError(f"tuning must be a VehicleTuning, got {type(tuning).__name__}")
    for name, value in vars(tuning).items():
        if jnp.shape(value) != ():
            raise ValueError(
                f"VehicleTuning.{name} must be a scalar for one world, got shape {jnp.shape(value)}"
            )
    start_state, start_sensors = _starts(
        env_params.bank, env_params.config, env_params.vehicle, tuning, env_params.n_headings
    )
    return dataclasses.replace(
        env_params, start_state=start_state, start_sensors=start_sensors, tuning=tuning
    )


def config_from_kwargs(config: EnvConfig | None = None, **overrides) -> EnvConfig:
    """An EnvConfig from keyword overrides (of ``config`` or the defaults); unknown keys are refused
    with the valid ones listed."""
    return EnvConfig.from_dict({**(config or EnvConfig()).to_dict(), **overrides})
