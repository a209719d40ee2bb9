"""The mud-pit escape MDP as a functional JAX environment, gymnax interface (Section 3.1; SPEC 4-5).

:class:`MudPitEnv` subclasses gymnax 0.0.9's ``Environment``: explicit :class:`EnvState` and
:class:`EnvParams` pytrees, ``reset(key, params)`` and ``step(key, state, action, params)`` with gymnax's
auto-reset, ``observation_space`` / ``action_space`` as gymnax ``Box`` spaces. So jitted libraries (rejax,
PureJaxRL) run on it unchanged, and ``jax.vmap(env.step, in_axes=(0, 0, 0, None))`` steps thousands of
environments at once. gymnax 0.0.9 is pinned on purpose: its ``step`` returns the 5-tuple
``(obs, state, reward, done, info)`` that rejax 0.1.3 expects (gymnax 1.0 changed it).

One control step (dt = 0.1 s):

1. the action a in [-1, 1]^2 (Eqs. 8-9) is checked (finite, shape (2,)), mapped to a steering-wheel angle
   and a speed (Eq. 10) and low-pass filtered (Eq. 11);
2. the simulator advances 0.1 s with the filtered commands;
3. termination: success when the drum centre leaves the rim ellipse, x^2/a_m^2 + y^2/b_m^2 > 1 (SPEC 4;
   ``success_mode="whole_machine"`` also asks both rear-wheel centres out); failure on rollover (pitch or
   roll of either frame beyond ``EnvConfig.rollover_limit_deg``), on a non-finite simulator state, or on
   an invalid action (NaN or wrong shape: flagged, never raised, so a jitted training loop cannot
   crash); T_max is a truncation, not a termination (``info["discount"]`` stays 1);
4. the whole TICR reward, Eqs. (12)-(27), and the Eq. (7) observation.

The scenario bank, the settled start states and every coefficient live in :class:`EnvParams`, passed to
every call: the adhesion bank of the training set is ~120 MB, and as an explicit argument it is shared by
all vmapped environments instead of being baked into the compiled program as a constant. Pass
``params`` explicitly (as rejax and PureJaxRL do); gymnax's ``params=None`` fallback would capture the
bank in the executable.

Reset is an index: the settled start of every scenario (drum centre over the pit-bottom centre, heading
+y, at rest, SPEC 4) is computed once, vmapped, when the params are built. With training heading noise
(``EnvConfig.heading_noise_rad`` = sigma > 0) each scenario is settled at ``heading_samples`` headings
pi/2 + sigma z_k, z_k the normal quantiles at (k + 1/2) / K, and a reset draws one of them uniformly: a
stratified stand-in for Gaussian noise that keeps reset free. (A re-settle at reset would cost several
simulator steps, and gymnax's auto-reset evaluates the reset branch at *every* step.)
"""

from __future__ import annotations

import dataclasses
import functools
import statistics
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
from gymnax.environments import environment, spaces

from mudpit.env.actions import action_is_valid, filter_command, map_action
from mudpit.env.config import EnvConfig
from mudpit.env.observation import (
    ExtendedInputs,
    ObservationBounds,
    ObservationInputs,
    build_observation,
    observation_dim,
    observation_low,
    scenario_observation_bounds,
)
from mudpit.env.reward import RewardSignals, RewardState, reward_init, reward_step
from mudpit.terrain.adhesion import adhesion_at
from mudpit.terrain.pit import elliptic_radius_sq, polar_coordinates
from mudpit.terrain.scenarios import Scenario, ScenarioBank, build_bank, get_scenario, scenario_set
from mudpit.vehicle.model import Command, Sensors, VehicleState, bank_terrain, init_state, step
from mudpit.vehicle.multibody import quat_to_matrix, rear_orientation
from mudpit.vehicle.params import VehicleParams

#: Headings settled per scenario when heading noise is on (K above); one when it is off.
HEADING_SAMPLES = 8
#: Settling time of a start state (s): init_state's default, long enough for the 3-s soil damping
#: transient of a freshly placed machine to die out.
SETTLE_SECONDS = 3.0
#: Adhesion zones of SPEC 2: mu_rel = (mu - mu_base) / A_perlin; low < -1/3 <= medium <= 1/3 < high.
ZONES = ("low", "medium", "high")
ZONE_EDGE = 1.0 / 3.0


# ---- pytrees ----------------------------------------------------------------------------------------------


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=["bank", "start_state", "start_sensors"],
    meta_fields=["config", "vehicle", "bounds"],
)
@dataclass(frozen=True)
class EnvParams:
    """Everything an episode needs besides its state: the scenario bank, the settled starts and the
    (static) coefficients. Build with :func:`make_params`."""

    bank: ScenarioBank
    start_state: VehicleState  # leaves (n_scenarios, n_headings, ...)
    start_sensors: Sensors  # the sensor record of each settled start, same leading axes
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

    def index_of(self, scenario_id: str) -> int:
        """Position of a scenario id in this bank; ``ValueError`` listing a few valid ids otherwise."""
        ids = self.scenario_ids
        if scenario_id in ids:
            return ids.index(scenario_id)
        shown = ", ".join(ids[:4]) + (", ..." if len(ids) > 4 else "")
        raise ValueError(f"scenario {scenario_id!r} is not in this environment's bank ({len(ids)}: {shown})")


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class EnvState:
    """One environment's state (leading batch axes allowed on every leaf)."""

    vehicle: VehicleState
    sensors: Sensors  # sensor record of the last step (of the settled start after a reset)
    reward: RewardState  # TICR memory (Eqs. 12-25), including the step counter
    command: jax.Array  # (2,) filtered commands of Eq. (11): theta~_sw (deg), v~_x (m/s)
    scenario: jax.Array  # () int32, index into EnvParams.bank
    invalid_action: jax.Array  # () bool: the last action was NaN or out of shape (a failure)

    @property
    def time(self) -> jax.Array:
        """Control steps taken in this episode (gymnax's name for the step counter)."""
        return self.reward.step


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class MachinePoints:
    """World positions of the parts of the machine that decide success and that the renderer draws."""

    drum: jax.Array  # (3,) drum centre
    joint: jax.Array  # (3,) articulation joint
    rear_wheels: jax.Array  # (2, 3) rear-wheel centres, left then right
    front_axes: jax.Array  # (3, 3) front-frame axes as columns (x forward, y left, z up)
    rear_axes: jax.Array  # (3, 3) rear-frame axes as columns


def machine_points(vehicle: VehicleParams, vs: VehicleState) -> MachinePoints:
    """Drum, joint and rear wheels in the world frame, from the body pose and the joint angles.

    The same rigid-body kinematics as the simulator: front frame R_f from the quaternion, rear frame
    R_r = R_f Rz(-delta) Rx(psi); points are fixed in their frames, measured from the joint.
    """
    r_f = quat_to_matrix(vs.quat)
    r_r = rear_orientation(r_f, vs.delta, vs.psi)
    cg_f = np.asarray(vehicle.front_body[1])
    joint_body = np.asarray(vehicle.joint)
    joint = vs.pos + r_f @ (joint_body - cg_f)
    drum = vs.pos + r_f @ (np.asarray(vehicle.drum_centre) - cg_f)
    wheels = joint + (r_r @ (np.asarray(vehicle.rear_wheel_centres) - joint_body).T).T
    return MachinePoints(drum=drum, joint=joint, rear_wheels=wheels, front_axes=r_f, rear_axes=r_r)


# ---- building the params --------------------------------------------------------------------------------


def heading_offsets(sigma_rad: float, samples: int) -> np.ndarray:
    """Stratified heading noise: sigma times the N(0, 1) quantiles at (k + 1/2) / K; [0] when sigma = 0."""
    if sigma_rad == 0.0:
        return np.zeros(1)
    if samples < 2:
        raise ValueError(f"heading_samples must be >= 2 when heading noise is on, got {samples}")
    normal = statistics.NormalDist()
    return sigma_rad * np.array([normal.inv_cdf((k + 0.5) / samples) for k in range(samples)])


@functools.partial(jax.jit, static_argnames=("vehicle",))
def _settled_starts(bank: ScenarioBank, headings: jax.Array, vehicle: VehicleParams):
    """(start state, sensors) of every scenario x heading, leaves (n, K, ...)."""

    def one(index, heading):
        terrain = bank_terrain(bank, index)
        s = init_state(terrain, vehicle, heading_rad=heading, settle_seconds=SETTLE_SECONDS)
        # One zero-command step more gives the sensor record of the settled machine, i.e. the
        # observation at reset; the clock is set back so that an episode starts at t = 0.
        s, sensors = step(s, Command(jnp.float32(0.0), jnp.float32(0.0)), terrain, vehicle)
        return dataclasses.replace(s, time=jnp.zeros_like(s.time)), sensors

    per_heading = jax.vmap(one, in_axes=(None, 0))
    return jax.vmap(per_heading, in_axes=(0, None))(jnp.arange(len(bank)), headings)


def resolve_scenarios(scenario_set_name: str = "train", scenario_ids=None) -> tuple[Scenario, ...]:
    """The scenarios of a set, or the listed ids of it (any set's ids when ``scenario_ids`` is given).

    Unknown set names and ids raise ``ValueError`` listing the valid choices.
    """
    if scenario_ids is None:
        return scenario_set(scenario_set_name)
    if isinstance(scenario_ids, str):
        scenario_ids = (scenario_ids,)
    chosen = tuple(get_scenario(sid) for sid in scenario_ids)
    if not chosen:
        raise ValueError("scenario_ids must name at least one scenario")
    return chosen


def make_params(
    scenarios,
    config: EnvConfig = EnvConfig(),
    vehicle: VehicleParams = VehicleParams(),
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
    offsets = heading_offsets(config.heading_noise_rad, heading_samples)
    headings = jnp.asarray(np.pi / 2 + offsets, jnp.float32)
    start_state, start_sensors = _settled_starts(bank, headings, vehicle)
    return EnvParams(
        bank=bank,
        start_state=start_state,
        start_sensors=start_sensors,
        config=config,
        vehicle=vehicle,
        bounds=scenario_observation_bounds(config, vehicle=vehicle),
    )


def config_from_kwargs(config: EnvConfig | None = None, **overrides) -> EnvConfig:
    """An EnvConfig from keyword overrides (of ``config`` or the defaults); unknown keys are refused
    with the valid ones listed."""
    return EnvConfig.from_dict({**(config or EnvConfig()).to_dict(), **overrides})


# ---- the MDP pieces (pure functions of params, scenario and simulator output) ------------------------------


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Measurements:
    """Everything derived from one sensor record that observation, reward and termination share."""

    r_s: jax.Array  # horizontal distance drum centre -> pit-bottom centre (m)
    phi_s: jax.Array  # azimuth atan2(x, y) (rad)
    h_sink: jax.Array  # drum depth below the rim level (m, SPEC 4)
    climb_height: jax.Array  # d - h_sink (m)
    mu_point: jax.Array  # bilinear adhesion of the field at the drum centre (zone analysis)
    mu_rel_point: jax.Array  # (mu_point - mu_base) / A_perlin
    zone: jax.Array  # int32: 0 low, 1 medium, 2 high (SPEC 2)
    success: jax.Array  # bool
    rollover: jax.Array  # bool
    nonfinite: jax.Array  # bool


def measure(params: EnvParams, scenario, vs: VehicleState, sensors: Sensors) -> Measurements:
    cfg = params.config
    bank = params.bank
    pit = bank.pit(scenario)
    xy = sensors.drum_pos[:2]
    r_s, phi_s = polar_coordinates(xy)
    h_sink = sensors.drum_depth_below_rim
    success = elliptic_radius_sq(pit, xy) > 1.0
    if cfg.success_mode == "whole_machine":
        wheels_xy = machine_points(params.vehicle, vs).rear_wheels[:, :2]
        success = success & jnp.all(elliptic_radius_sq(pit, wheels_xy) > 1.0)
    # The zone is a property of the ground the drum stands on (SPEC 2 defines it on the field mu(x, y)),
    # so it is read from the field at the drum centre, not from the patch-averaged, contact-weighted
    # mu_eff that the observation and reward use.
    mu_point = adhesion_at(bank.field(scenario), xy)
    mu_rel = (mu_point - bank.mu_base[scenario]) / cfg.a_perlin
    zone = jnp.where(mu_rel < -ZONE_EDGE, 0, jnp.where(mu_rel > ZONE_EDGE, 2, 1)).astype(jnp.int32)
    tilt = jnp.max(jnp.abs(jnp.stack([sensors.pitch, sensors.roll, sensors.rear_pitch, sensors.rear_roll])))
    return Measurements(
        r_s=r_s,
        phi_s=phi_s,
        h_sink=h_sink,
        climb_height=bank.depth[scenario] - h_sink,
        mu_point=mu_point,
        mu_rel_point=mu_rel,
        zone=zone,
        success=success,
        rollover=tilt > cfg.rollover_limit_rad,
        nonfinite=vs.nonfinite | sensors.nonfinite,
    )


def observation(params: EnvParams, sensors: Sensors, m: Measurements) -> tuple[jax.Array, jax.Array]:
    """Eq. (7) (or the extended option) from one sensor record: (obs, out_of_range flag)."""
    v_x1, v_y1 = sensors.drum_velocity_body[0], sensors.drum_velocity_body[1]
    raw = ObservationInputs(
        v_x1_mps=v_x1,
        v_y1_mps=v_y1,
        omega_z1_radps=sensors.yaw_rate,
        delta_rad=sensors.articulation,
        r_s_m=m.r_s,
        phi_s_rad=m.phi_s,
        mu_eff=sensors.mu_eff,
        g_c=sensors.slope,
        h_sink_m=m.h_sink,
    )
    extra = None
    if params.config.observation == "extended":
        # The outward radial direction at azimuth phi_s, (sin phi_s, cos phi_s), has the math-convention
        # angle pi/2 - phi_s (yaw is measured from +x).
        extra = ExtendedInputs(
            heading_rel_rad=sensors.yaw - (0.5 * jnp.pi - m.phi_s),
            pitch_rad=sensors.pitch,
            roll_rad=sensors.roll,
            drum_slip=sensors.wheel_slip[0],
            rear_slip=jnp.mean(sensors.wheel_slip[1:]),
            drum_side_slip_rad=jnp.arctan2(v_y1, v_x1),
        )
    obs, flag = build_observation(params.config, raw, params.bounds, extra)
    return obs.astype(jnp.float32), flag


def _reward_signals(params: EnvParams, scenario, sensors, m: Measurements, command, success, failure, trunc):
    bank = params.bank
    return RewardSignals(
        r_s=m.r_s,
        mu_eff=sensors.mu_eff,
        mu_base=bank.mu_base[scenario],
        g_c=sensors.slope,
        g_max=2.0 * bank.depth[scenario] / bank.b_m[scenario],  # Eq. (2) at the rim on the short axis
        v_forward_mps=sensors.drum_velocity_body[0],
        climb_height_m=m.climb_height,
        theta_sw_filtered_deg=command[0],
        v_filtered_mps=command[1],
        success=success,
        failure=failure,
        truncated=trunc,
    )


def check_action(action) -> tuple[jax.Array, jax.Array]:
    """(a usable (2,) float action, valid flag). A wrong shape is decided statically: the action becomes
    zeros (straight, stop) and the flag False, so a jitted step never raises."""
    action = jnp.asarray(action)
    if action.shape != (2,):
        return jnp.zeros(2, jnp.float32), jnp.bool_(False)
    action = action.astype(jnp.float32)
    return action, action_is_valid(action)


def reset_to(params: EnvParams, scenario, heading_index=0) -> tuple[jax.Array, EnvState]:
    """The settled start of scenario ``scenario`` (heading sample ``heading_index``): (obs, state).

    Deterministic; ``MudPitEnv.reset_env`` draws both indices at random. Both may be traced.
    """
    scenario = jnp.asarray(scenario, jnp.int32)
    pick = lambda x: x[scenario, heading_index]  # noqa: E731
    vs = jax.tree.map(pick, params.start_state)
    sensors = jax.tree.map(pick, params.start_sensors)
    m = measure(params, scenario, vs, sensors)
    command = jnp.zeros(2, jnp.float32)  # at rest: straight steering, zero speed
    no = jnp.bool_(False)
    rstate = reward_init(_reward_signals(params, scenario, sensors, m, command, no, no, no), params.config)
    obs, _ = observation(params, sensors, m)
    state = EnvState(
        vehicle=vs, sensors=sensors, reward=rstate, command=command, scenario=scenario, invalid_action=no
    )
    return obs, state


def step_to(params: EnvParams, state: EnvState, action) -> tuple[jax.Array, EnvState, jax.Array, dict]:
    """One control step without auto-reset: (obs, state, reward, info). See the module docstring."""
    cfg = params.config
    action, valid = check_action(action)
    raw = jnp.stack(map_action(action, cfg))  # Eq. (10)
    command = filter_command(state.command, raw, cfg)  # Eq. (11)
    terrain = bank_terrain(params.bank, state.scenario)
    vs, sensors = step(state.vehicle, Command(command[0], command[1]), terrain, params.vehicle)
    m = measure(params, state.scenario, vs, sensors)
    failure = m.rollover | m.nonfinite | ~valid
    # A step that is both (a rollover on the rim) is a failure: an overturned machine has not escaped.
    success = m.success & ~failure
    terminated = success | failure
    truncated = (state.reward.step + 1 >= cfg.t_max) & ~terminated
    signals = _reward_signals(params, state.scenario, sensors, m, command, success, failure, truncated)
    rstate, terms = reward_step(state.reward, signals, cfg)
    obs, out_of_range = observation(params, sensors, m)
    new_state = EnvState(
        vehicle=vs,
        sensors=sensors,
        reward=rstate,
        command=command,
        scenario=state.scenario,
        invalid_action=~valid,
    )
    info = {
        # every TICR term (Eqs. 12-27) and the context signals TAMPO reads (D_t, D*_t, r_progress)
        "r_progress": terms.progress,
        "r_speed": terms.speed,
        "r_smooth": terms.smooth,
        "r_time": terms.time,
        "r_self": terms.self_,
        "r_tae": terms.tae,
        "r_terminal": terms.terminal,
        "r_total": terms.total,
        "d_t": terms.difficulty,
        "d_star": terms.difficulty_smoothed,
        "v_max_adap": terms.v_max_adap,
        "mu_rel": terms.mu_rel,
        "m_best": terms.m_best,
        "tae_fired": terms.tae_fired,
        # terrain and progress
        "mu_eff": sensors.mu_eff,
        "slope": sensors.slope,
        "climb_height": m.climb_height,
        "h_sink": m.h_sink,
        "r_s": m.r_s,
        "phi_s": m.phi_s,
        "mu_point": m.mu_point,
        "mu_rel_point": m.mu_rel_point,
        "adhesion_zone": m.zone,
        "v_forward": sensors.drum_velocity_body[0],
        # flags
        "success": success,
        "failure": failure,
        "rollover": m.rollover,
        "nonfinite": m.nonfinite,
        "invalid_action": ~valid,
        "obs_out_of_range": out_of_range,
        "terminated": terminated,
        "truncated": truncated,
        # 0 on termination only: the T_max truncation is bootstrapped (SPEC 4)
        "discount": jnp.where(terminated, 0.0, 1.0),
        "scenario": state.scenario,
        "step": rstate.step,
        # the observation before gymnax's auto-reset replaces it, for bootstrapping truncated episodes
        "final_obs": obs,
    }
    return obs, new_state, terms.total, info


# ---- the gymnax environment -------------------------------------------------------------------------------


class MudPitEnv(environment.Environment):
    """The escape task over a scenario bank (gymnax 0.0.9 ``Environment``).

    >>> env = MudPitEnv("interp")
    >>> params = env.default_params            # builds the bank and settles every start (once)
    >>> obs, state = env.reset(key, params)
    >>> obs, state, reward, done, info = env.step(key, state, action, params)

    ``scenario_set`` is ``train``, ``interp`` or ``extrap``; ``scenario_ids`` restricts it to the listed
    scenarios; ``config`` holds every MDP coefficient. Unknown names raise ``ValueError`` with the valid
    choices.
    """

    def __init__(
        self,
        scenario_set: str = "train",
        config: EnvConfig = EnvConfig(),
        vehicle: VehicleParams = VehicleParams(),
        scenario_ids=None,
        heading_samples: int = HEADING_SAMPLES,
    ):
        super().__init__()
        self.scenarios = resolve_scenarios(scenario_set, scenario_ids)
        self.config = config
        self.vehicle = vehicle
        self.heading_samples = heading_samples
        self._params: EnvParams | None = None

    @property
    def default_params(self) -> EnvParams:
        if self._params is None:
            self._params = make_params(self.scenarios, self.config, self.vehicle, self.heading_samples)
        return self._params

    def reset_env(self, key: jax.Array, params: EnvParams) -> tuple[jax.Array, EnvState]:
        k_scenario, k_heading = jax.random.split(key)
        scenario = jax.random.randint(k_scenario, (), 0, params.n_scenarios)
        heading = jax.random.randint(k_heading, (), 0, params.n_headings)
        return reset_to(params, scenario, heading)

    def step_env(self, key: jax.Array, state: EnvState, action, params: EnvParams):
        obs, state, reward, info = step_to(params, state, action)
        return obs, state, reward, info["terminated"] | info["truncated"], info

    def get_obs(self, state: EnvState, params: EnvParams | None = None, key=None) -> jax.Array:
        params = self.default_params if params is None else params
        m = measure(params, state.scenario, state.vehicle, state.sensors)
        return observation(params, state.sensors, m)[0]

    def is_terminal(self, state: EnvState, params: EnvParams) -> jax.Array:
        """Terminated (success or failure) in ``state``; the T_max truncation is not terminal, so
        gymnax's ``discount`` is 0 exactly where the value must not be bootstrapped."""
        m = measure(params, state.scenario, state.vehicle, state.sensors)
        return (m.success | m.rollover | m.nonfinite | state.invalid_action).astype(bool)

    @property
    def name(self) -> str:
        return "MudPitEscape-v0"

    @property
    def num_actions(self) -> int:
        return 2

    def action_space(self, params: EnvParams | None = None) -> spaces.Box:
        """a = (a_sw, a_vel) in [-1, 1]^2 (Eqs. 8-9)."""
        return spaces.Box(low=-1.0, high=1.0, shape=(2,), dtype=jnp.float32)

    def observation_space(self, params: EnvParams | None = None) -> spaces.Box:
        """Eq. (7): six entries in [-1, 1], three in [0, 1] (the extended option adds six in [-1, 1])."""
        cfg = self.config if params is None else params.config
        low = jnp.asarray(observation_low(cfg), jnp.float32)
        return spaces.Box(low=low, high=1.0, shape=(observation_dim(cfg),), dtype=jnp.float32)
