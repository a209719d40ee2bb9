"""The escape MDP of Section 3.1 as pure functions: :func:`reset_to` and :func:`step_to`.

One control step (dt = 0.1 s):

1. the action a in [-1, 1]^2 (Eqs. 8-9) is checked (finite, shape (2,)), mapped to a steering-wheel angle
   and a speed (Eq. 10) and low-pass filtered (Eq. 11);
2. the simulator advances 0.1 s with the filtered commands;
3. the outcome (:func:`outcome`, the one place that decides it): success when the drum centre leaves
   the rim ellipse, x^2/a_m^2 + y^2/b_m^2 > 1 (the drum's ground point is then at the rim level, the
   climb height has reached d; ``success_mode="whole_machine"`` also asks both rear-wheel centres out);
   early failure on rollover (pitch or roll of either frame beyond ``EnvConfig.rollover_limit_deg``), on
   a non-finite simulator state, or on an invalid action (NaN or wrong shape: flagged, never raised, so
   a jitted training loop cannot crash); timeout at T_max, which by default (``timeout="terminate"``)
   terminates the episode as a failure and with ``timeout="truncate"`` truncates it;
4. the whole TICR reward, Eqs. (12)-(27) (or the shaped task reward, ``EnvConfig.reward``), and the
   Eq. (7) observation (with ``EnvConfig.history_frames`` > 1, the last frames stacked, newest first).

``info["discount"]`` is 0 exactly on terminated steps, so a learner that multiplies by it bootstraps
where, and only where, the chosen timeout semantics say the episode was cut short.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from mudpit.env.actions import action_is_valid, filter_command, map_action
from mudpit.env.config import EnvConfig
from mudpit.env.observation import (
    ExtendedInputs,
    ObservationInputs,
    build_observation,
    push_frame,
    stacked_frames,
    start_history,
)
from mudpit.env.params import EnvParams
from mudpit.env.reward import RewardSignals, RewardState, reward_init, reward_step
from mudpit.terrain.adhesion import adhesion_at
from mudpit.terrain.pit import elliptic_radius_sq, polar_coordinates
from mudpit.vehicle.model import Command, Sensors, VehicleState, bank_terrain, start_on_soil, step
from mudpit.vehicle.multibody import quat_to_matrix, rear_orientation
from mudpit.vehicle.params import VehicleParams

#: Adhesion zones of the field, by mu_rel = (mu - mu_base) / A_perlin: low < -1/3 <= medium <= 1/3 < high
#: (thirds of the perturbation's range, so that each zone is a third of what the noise can do).
ZONES = ("low", "medium", "high")
ZONE_EDGE = 1.0 / 3.0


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
    # (history_length, frame) past observation frames, newest first; None without a history
    history: jax.Array | None = None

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


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Measurements:
    """Everything derived from one sensor record that observation, reward and termination share."""

    r_s: jax.Array  # horizontal distance drum centre -> pit-bottom centre (m)
    phi_s: jax.Array  # azimuth atan2(x, y) (rad)
    h_sink: jax.Array  # drum depth below the rim level (m): 0 outside the pit, d at the bottom
    climb_height: jax.Array  # d - h_sink (m)
    mu_point: jax.Array  # bilinear adhesion of the field at the drum centre (zone analysis)
    mu_rel_point: jax.Array  # (mu_point - mu_base) / A_perlin
    zone: jax.Array  # int32 index into ZONES: 0 low, 1 medium, 2 high
    success: jax.Array  # bool
    rollover: jax.Array  # bool
    nonfinite: jax.Array  # bool


def measure(env_params: EnvParams, scenario, vs: VehicleState, sensors: Sensors) -> Measurements:
    """What observation, reward and outcome read from one sensor record of scenario ``scenario``."""
    cfg = env_params.config
    bank = env_params.bank
    pit = bank.pit(scenario)
    xy = sensors.drum_pos[:2]
    r_s, phi_s = polar_coordinates(xy)
    h_sink = sensors.drum_depth_below_rim
    success = elliptic_radius_sq(pit, xy) > 1.0
    if cfg.success_mode == "whole_machine":
        wheels_xy = machine_points(env_params.vehicle, vs).rear_wheels[:, :2]
        success = success & jnp.all(elliptic_radius_sq(pit, wheels_xy) > 1.0)
    # The zone is a property of the ground the drum stands on (it is defined on the field mu(x, y)), so
    # it is read from the field at the drum centre, not from the patch-averaged, contact-weighted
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


def observation(env_params: EnvParams, sensors: Sensors, m: Measurements) -> tuple[jax.Array, jax.Array]:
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
    if env_params.config.observation == "extended":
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
    obs, flag = build_observation(env_params.config, raw, env_params.bounds, extra)
    return obs.astype(jnp.float32), flag


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Outcome:
    """How a step ends the episode, if it does (every flag a bool)."""

    success: jax.Array  # the machine escaped
    failure: jax.Array  # early failure: rollover, non-finite state or invalid action
    timeout: jax.Array  # T_max reached without success or failure (in either timeout mode)
    terminated: jax.Array  # success, failure, or a timeout under timeout="terminate"
    truncated: jax.Array  # a timeout under timeout="truncate"


def outcome(cfg: EnvConfig, m: Measurements, steps_taken, action_valid) -> Outcome:
    """The one rule for success, failure and timeout after ``steps_taken`` steps of an episode.

    A step that is both (a rollover on the rim) is a failure: an overturned machine has not escaped.
    """
    failure = m.rollover | m.nonfinite | ~action_valid
    success = m.success & ~failure
    timeout = (steps_taken >= cfg.t_max) & ~(success | failure)
    terminal_timeout = timeout & (cfg.timeout == "terminate")
    return Outcome(
        success=success,
        failure=failure,
        timeout=timeout,
        terminated=success | failure | terminal_timeout,
        truncated=timeout & ~terminal_timeout,
    )


def _reward_signals(env_params: EnvParams, scenario, sensors, m: Measurements, command, out: Outcome):
    bank = env_params.bank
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
        success=out.success,
        failure=out.failure,
        timeout=out.timeout & out.terminated,
    )


def check_action(action) -> tuple[jax.Array, jax.Array]:
    """(a usable (2,) float action, valid flag). A wrong shape is decided statically: the action becomes
    zeros (straight, stop) and the flag False, so a jitted step never raises."""
    action = jnp.asarray(action)
    if action.shape != (2,):
        return jnp.zeros(2, jnp.float32), jnp.bool_(False)
    action = action.astype(jnp.float32)
    return action, action_is_valid(action)


def reset_to(
    env_params: EnvParams, scenario, heading_index=0, previous: EnvState | None = None
) -> tuple[jax.Array, EnvState]:
    """The settled start of scenario ``scenario`` (heading sample ``heading_index``): (obs, state).

    Deterministic; ``MudPitEnv.reset_env`` draws both indices at random. Both may be traced. On virgin
    soil in a fresh rut map, or, given the ``previous`` state of the same machine, in a new epoch of its
    map (:func:`mudpit.vehicle.model.start_on_soil`): the same soil, without allocating or clearing a map.
    """
    scenario = jnp.asarray(scenario, jnp.int32)
    pick = lambda x: x[scenario, heading_index]  # noqa: E731
    start = jax.tree.map(pick, env_params.start_state)
    vs = start_on_soil(start, None if previous is None else previous.vehicle)
    sensors = jax.tree.map(pick, env_params.start_sensors)
    m = measure(env_params, scenario, vs, sensors)
    command = jnp.zeros(2, jnp.float32)  # at rest: straight steering, zero speed
    no = jnp.bool_(False)
    at_rest = Outcome(success=no, failure=no, timeout=no, terminated=no, truncated=no)
    signals = _reward_signals(env_params, scenario, sensors, m, command, at_rest)
    rstate = reward_init(signals, env_params.config)
    frame, _ = observation(env_params, sensors, m)
    history = start_history(frame, env_params.config)
    state = EnvState(
        vehicle=vs,
        sensors=sensors,
        reward=rstate,
        command=command,
        scenario=scenario,
        invalid_action=no,
        history=history,
    )
    return stacked_frames(history, frame, env_params.config), state


def select_state(pred, on_true: EnvState, on_false: EnvState) -> EnvState:
    """``on_true`` where ``pred``, else ``on_false``, leaf by leaf, except the rut map, which is
    ``on_false``'s either way; both are states of one machine, ``on_false`` the newer. The two uses:
    an auto-reset (``on_true`` the reset onto the machine's own map in a new epoch, :func:`reset_to`,
    so there is nothing to choose), and freezing a finished episode (``on_true`` the state it ended
    in, whose map after the end only its discarded ghost steps press and nothing reads). Choosing the
    map would copy it, 158 kB per machine, at every step."""

    def with_soil(s: EnvState, soil) -> EnvState:
        return dataclasses.replace(s, vehicle=dataclasses.replace(s.vehicle, soil=soil))

    chosen = jax.tree.map(
        lambda a, b: jnp.where(pred, a, b), with_soil(on_true, None), with_soil(on_false, None)
    )
    return with_soil(chosen, on_false.vehicle.soil)


def step_to(env_params: EnvParams, state: EnvState, action) -> tuple[jax.Array, EnvState, jax.Array, dict]:
    """One control step without auto-reset: (obs, state, reward, info). See the module docstring."""
    cfg = env_params.config
    action, valid = check_action(action)
    raw = jnp.stack(map_action(action, cfg))  # Eq. (10)
    command = filter_command(state.command, raw, cfg)  # Eq. (11)
    terrain = bank_terrain(env_params.bank, state.scenario)
    vehicle_command = Command(command[0], command[1])
    vs, sensors = step(state.vehicle, vehicle_command, terrain, env_params.vehicle, env_params.tuning)
    m = measure(env_params, state.scenario, vs, sensors)
    out = outcome(cfg, m, state.reward.step + 1, valid)
    signals = _reward_signals(env_params, state.scenario, sensors, m, command, out)
    rstate, terms = reward_step(state.reward, signals, cfg)
    frame, out_of_range = observation(env_params, sensors, m)
    history = push_frame(state.history, frame)
    obs = stacked_frames(history, frame, cfg)
    new_state = EnvState(
        vehicle=vs,
        sensors=sensors,
        reward=rstate,
        command=command,
        scenario=state.scenario,
        invalid_action=~valid,
        history=history,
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
        "r_forfeit": terms.forfeit,  # the early-failure part of r_terminal (not a separate summand)
        "r_total": terms.total,
        "r_climb_shaping": terms.climb_shaping,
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
        "success": out.success,
        "failure": out.failure,
        "timeout": out.timeout,
        "rollover": m.rollover,
        "nonfinite": m.nonfinite,
        "invalid_action": ~valid,
        "obs_out_of_range": out_of_range,
        "terminated": out.terminated,
        "truncated": out.truncated,
        # 0 where the episode terminated (a timeout too, unless timeout="truncate"): bootstrap elsewhere
        "discount": jnp.where(out.terminated, 0.0, 1.0),
        "scenario": state.scenario,
        "step": rstate.step,
        # the observation before gymnax's auto-reset replaces it, for bootstrapping truncated episodes
        "final_obs": obs,
    }
    return obs, new_state, terms.reward, info
