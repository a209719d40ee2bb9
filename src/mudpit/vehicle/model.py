"""The roller simulator: state pytree, ``init_state``, ``settle`` and the jittable ``step``.

``step(state, command, terrain, params, tuning)`` advances one control step (``params.control_dt_s``,
0.1 s) with ``params.substeps`` physics sub-steps inside a ``lax.scan``, and returns the new state and the
sensor record. ``params`` is static (it shapes the program); ``tuning`` (:mod:`mudpit.vehicle.tuning`,
default: the knobs of ``params``) is data, so one compiled step serves every value of the calibration
knobs. Every function is pure; ``jax.vmap`` over ``state``, ``command`` and ``terrain`` runs thousands of
machines (the adhesion bank ``terrain.field.sat`` is shared, only its ``index`` is batched).

Integration per sub-step: forces from the state; wheel spins by a linearly-implicit Euler step (the
slip law and the speed loops are stiff); line pressures linearly-implicit (hydraulics); the body
generalised speeds by semi-implicit (symplectic) Euler; positions from the new speeds.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from mudpit.terrain.adhesion import AdhesionField, patch_mean
from mudpit.terrain.pit import InclinedPlane, PitShape
from mudpit.vehicle import hydraulics
from mudpit.vehicle import soil as soil_map
from mudpit.vehicle.contact import bekker_sinkage, contact_forces, cross3
from mudpit.vehicle.geometry import VehicleGeometry, vehicle_geometry
from mudpit.vehicle.multibody import (
    BodyLoads,
    ImplicitDamping,
    JointFrames,
    SpinLoads,
    contact_damping_matrix,
    contact_spin_coupling,
    generalised_accelerations,
    quat_from_yaw_pitch_roll,
    quat_integrate,
    quat_to_matrix,
    rear_orientation,
    rear_twist_map,
    small_matmul,
)
from mudpit.vehicle.params import G, VehicleParams
from mudpit.vehicle.tuning import VehicleTuning, drive_loop_limits, vehicle_tuning

#: The version of the simulator's laws, which a trained policy's world records beside the knobs
#: (``experiments.store.world``), so that a policy is not evaluated, nor a run resumed, under other
#: physics. Bump it with any change of a law that moves a trajectory. 1: the soil before it became
#: state (compaction resistance charged against each slice's velocity, smoothed near rest); 2: the soil
#: as state in the world (``vehicle.soil``: the rut map, resistance as a reaction at rest).
PHYSICS_VERSION = 2


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Terrain:
    """What the simulator needs of one scenario: the ground surface (a pit, or a plane for validation)
    and its adhesion field."""

    surface: PitShape | InclinedPlane
    field: AdhesionField


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Command:
    """Low-level commands: steering-wheel angle (deg, +left) and drum-centre speed (m/s, +forward)."""

    steering_wheel_deg: jax.Array
    speed_mps: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class VehicleState:
    pos: jax.Array  # (3,) front-body CG, world (m)
    quat: jax.Array  # (4,) front-body orientation, body to world (w, x, y, z)
    vel: jax.Array  # (3,) front-body CG velocity, world (m/s)
    omega: jax.Array  # (3,) front-body angular velocity, world (rad/s)
    delta: jax.Array  # () articulation angle (rad, + front turned left)
    psi: jax.Array  # () oscillation (roll) joint angle (rad)
    delta_rate: jax.Array
    psi_rate: jax.Array
    spin: jax.Array  # (3,) drum, rear left, rear right spin (rad/s, forward rolling +)
    drive_ref: jax.Array  # () drive speed reference after the pump's slew limit (m/s)
    # (NY, NX, 3) the rut map (mudpit.vehicle.soil), touched once per control step; None in a stored
    # start and inside a step's sub-steps
    soil: jax.Array | None
    soil_epoch: jax.Array  # () the map's live epoch: cells written in another read as virgin soil
    soil_view: jax.Array  # (2, 5, E) each slice's view of the map, read at the last control step's end
    # (2, E) (floor, dug) each slice has pressed and dug since the map was last written (m): in this
    # control step so far, or after a reset the settled start's, which its first step presses
    rut: jax.Array
    spool: jax.Array  # () valve spool position in [-1, 1]
    p_a: jax.Array  # () line A pressure (Pa)
    p_b: jax.Array  # () line B pressure (Pa)
    time: jax.Array  # () s
    nonfinite: jax.Array  # () bool: a sub-step produced NaN/Inf; the state was held at its last finite value


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Sensors:
    """The sensor record of one control step (end-of-step values; forces of the last sub-step)."""

    drum_pos: jax.Array  # (3,) drum centre, world
    drum_velocity_body: jax.Array  # (2,) v_x1, v_y1: drum-centre velocity in the front-frame axes
    yaw: jax.Array  # front-frame heading (rad, from +x)
    yaw_rate: jax.Array  # omega_z1 (rad/s)
    pitch: jax.Array  # front frame, nose up + (rad)
    roll: jax.Array  # front frame, right side down + (rad)
    rear_pitch: jax.Array
    rear_roll: jax.Array
    articulation: jax.Array  # delta (rad)
    oscillation: jax.Array  # psi (rad)
    mu_eff: jax.Array  # area-weighted adhesion under the drum's contact patch
    slope: jax.Array  # g_c at the drum centre
    drum_depth_below_rim: jax.Array  # -z of the terrain under the drum centre (0 outside the pit)
    drum_sinkage: jax.Array  # mean soil sinkage of the loaded drum slices (m)
    wheel_slip: jax.Array  # (3,) longitudinal slip of drum, rear left, rear right (contact-weighted)
    wheel_slip_angle: jax.Array  # (3,) rad
    normal_force: jax.Array  # (3,) N per wheel
    tangential_force: jax.Array  # (3, 2) N per wheel (longitudinal, lateral)
    spin: jax.Array  # (3,) rad/s
    pressures: jax.Array  # (2,) line A, line B (Pa)
    nonfinite: jax.Array  # bool


def _joint_frames(geometry: VehicleGeometry, s: VehicleState) -> tuple[JointFrames, jax.Array]:
    """Both orientations, the joint arms and the rear CG position (world)."""
    r_f = quat_to_matrix(s.quat)
    r_r = rear_orientation(r_f, s.delta, s.psi)
    r1 = small_matmul(r_f, geometry.joint_in_front)
    r2 = -small_matmul(r_r, geometry.joint_in_rear)
    return JointFrames(r_front=r_f, r_rear=r_r, r1=r1, r2=r2), s.pos + r1 + r2


def _rotate(r, local):
    """R @ local for constant body-frame vectors ``local`` (3, E), component-first."""
    return r[:, 0, None] * local[0] + r[:, 1, None] * local[1] + r[:, 2, None] * local[2]


def _slices_world(geometry: VehicleGeometry, s: VehicleState, frames: JointFrames, pos_r, omega_r, vel_r):
    """Centres, axles, carrying-body velocities and angular velocities of every slice, (3, E) each.

    Slices are ordered drum first (front body), then the rear wheels (rear body)."""
    front = geometry.front_rows
    local = geometry.slice_in_body.T
    arm_f = _rotate(frames.r_front, local[:, front])
    arm_r = _rotate(frames.r_rear, local[:, ~front])
    centre = jnp.concatenate([s.pos[:, None] + arm_f, pos_r[:, None] + arm_r], axis=1)
    nf, nr = int(front.sum()), int((~front).sum())
    axle = jnp.concatenate(
        [
            jnp.broadcast_to(frames.r_front[:, 1, None], (3, nf)),
            jnp.broadcast_to(frames.r_rear[:, 1, None], (3, nr)),
        ],
        1,
    )
    omega = jnp.concatenate(
        [jnp.broadcast_to(s.omega[:, None], (3, nf)), jnp.broadcast_to(omega_r[:, None], (3, nr))], 1
    )
    vel = jnp.concatenate(
        [s.vel[:, None] + cross3(omega[:, :nf], arm_f), vel_r[:, None] + cross3(omega[:, nf:], arm_r)], axis=1
    )
    return centre, axle, vel, omega


def sample_adhesion(params: VehicleParams, s: VehicleState, terrain: Terrain):
    """mu_eff of each contact slice: area-weighted mean over its patch, at the slice's ground point."""
    geometry = vehicle_geometry(params)
    frames, pos_r = _joint_frames(geometry, s)
    zero = jnp.zeros(3)
    centre, _, _, _ = _slices_world(geometry, s, frames, pos_r, zero, zero)
    layout = geometry.layout
    half = 0.5 * np.sqrt(layout.slice_width * layout.patch_length)  # equal-area square
    half_xy = jnp.asarray(np.stack([half, half], -1), s.pos.dtype)
    return patch_mean(terrain.field, centre[:2].T, half_xy)


def _wheel_speed_refs(params: VehicleParams, geometry: VehicleGeometry, speed, delta):
    """Speed references (rad/s) of drum, rear left, rear right for a commanded drum-centre speed.

    Articulated-vehicle kinematics: drum centre radius R_f = (L_r + L_f cos d)/sin d, rear axle centre
    R_r = (L_f + L_r cos d)/sin d; the rear wheels at R_r -+ track/2.
    """
    lf, lr, half = geometry.drum_to_joint_m, geometry.joint_to_rear_axle_m, geometry.half_track_m
    rd, rw = float(geometry.wheel_radius[0]), float(geometry.wheel_radius[1])
    if params.drive.kinematic_speed_split:
        cd = jnp.cos(delta)
        rear_ratio = (lf + lr * cd) / (lr + lf * cd)  # v_rear_axle / v_drum
        # curvature of the rear axle path, 1/R_r = sin d / (L_f + L_r cos d), signed (+ left)
        kappa = jnp.sin(delta) / (lf + lr * cd)
        v_rear = speed * rear_ratio
        left = v_rear * (1.0 - kappa * half)
        right = v_rear * (1.0 + kappa * half)
    else:
        left = right = speed
    return jnp.stack([speed / rd, left / rw, right / rw])


def _joint_torques(params: VehicleParams, s: VehicleState):
    """Generalised forces on (delta, psi): hydraulic steering, stops and pin friction."""
    sp, op = params.steering, params.oscillation
    tau_hyd = hydraulics.articulation_torque(sp, s.delta, s.p_a, s.p_b)
    over = jnp.abs(s.delta) - sp.articulation_limit_rad
    tau_stop = jnp.where(
        over > 0.0,
        -jnp.sign(s.delta) * sp.stop_stiffness_nm_per_rad * over - sp.stop_damping_nms_per_rad * s.delta_rate,
        0.0,
    )
    q_delta = tau_hyd + tau_stop - sp.joint_damping_nms_per_rad * s.delta_rate
    over_psi = jnp.abs(s.psi) - op.limit_rad
    q_psi = (
        jnp.where(
            over_psi > 0.0,
            -jnp.sign(s.psi) * op.stop_stiffness_nm_per_rad * over_psi
            - op.stop_damping_nms_per_rad * s.psi_rate,
            0.0,
        )
        - op.damping_nms_per_rad * s.psi_rate
    )
    return jnp.stack([q_delta, q_psi])


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class _StepInputs:
    """What every sub-step of one control step shares: the adhesion under each slice, the knobs and the
    drive limits they set (derived once per control step, not per sub-step)."""

    mu: jax.Array  # (E,) mu_eff per slice
    tuning: VehicleTuning
    torque_limit: jax.Array  # (3,) N m, drum, rear left, rear right
    loop_gain: jax.Array  # (3,) N m s/rad


def _substep(
    params: VehicleParams,
    geometry: VehicleGeometry,
    surface,
    inputs: _StepInputs,
    command: Command,
    s: VehicleState,
):
    dt = params.physics_dt_s
    layout = geometry.layout
    frames, pos_r = _joint_frames(geometry, s)
    u = jnp.concatenate([s.vel, s.omega, s.delta_rate[None], s.psi_rate[None]])
    twist_r = small_matmul(rear_twist_map(frames.r_front, frames.r_rear, frames.r1, frames.r2), u)
    vel_r, omega_r = twist_r[:3], twist_r[3:]

    centre, axle, vel_slices, omega_slices = _slices_world(geometry, s, frames, pos_r, omega_r, vel_r)
    spin_slices = s.spin[jnp.asarray(layout.wheel)]
    c = contact_forces(
        params,
        geometry,
        surface,
        centre,
        axle,
        vel_slices,
        omega_slices,
        spin_slices,
        inputs.mu,
        s.soil_view.at[:, soil_map.UNDER].max(s.rut),
        inputs.tuning,
    )

    # Loads on the bodies about their CGs.
    nf = geometry.drum_slices
    f_front, f_rear = c.force[:, :nf], c.force[:, nf:]
    arms_f = c.point[:, :nf] - s.pos[:, None]
    arms_r = c.point[:, nf:] - pos_r[:, None]
    gravity = jnp.array([0.0, 0.0, -G])
    loads = BodyLoads(
        force_front=geometry.front.mass_kg * gravity + f_front.sum(1),
        torque_front=cross3(arms_f, f_front).sum(1),
        force_rear=geometry.rear.mass_kg * gravity + f_rear.sum(1),
        torque_rear=cross3(arms_r, f_rear).sum(1),
        joint=_joint_torques(params, s),
    )

    # Drive speed loops (the pump's slew-limited reference, kinematic split), torque-limited.
    dp = params.drive
    slew = dp.reference_slew_mps2 * dt
    drive_ref = s.drive_ref + jnp.clip(command.speed_mps - s.drive_ref, -slew, slew)
    ref = _wheel_speed_refs(params, geometry, drive_ref, s.delta)
    t_max, gain = inputs.torque_limit, inputs.loop_gain
    t_drive_raw = gain * (ref - s.spin)
    t_drive = jnp.clip(t_drive_raw, -t_max, t_max)
    loop_gain = jnp.where(jnp.abs(t_drive_raw) < t_max, gain, 0.0)

    # Bodies and wheel spins in one linearly-implicit step; the body sees the stick dampings of the
    # resistance (along t) and the bulldozing (along l) on top of the slip law's, the spins only the
    # slip law's.
    wheel_of = jnp.asarray(np.eye(3)[layout.wheel], c.point.dtype)  # (E, 3) one-hot
    radius = jnp.asarray(layout.radius, c.point.dtype)
    body_damping = c.damping + c.resistance_damping
    t_axis, c_t = c.frame[0], c.damping[0]
    damping = ImplicitDamping(
        front=contact_damping_matrix(arms_f, c.frame[..., :nf], body_damping[:, :nf]),
        rear=contact_damping_matrix(arms_r, c.frame[..., nf:], body_damping[:, nf:]),
        spin_coupling_front=contact_spin_coupling(
            arms_f, t_axis[:, :nf], c_t[:nf], radius[:nf], wheel_of[:nf]
        ),
        spin_coupling_rear=contact_spin_coupling(
            arms_r, t_axis[:, nf:], c_t[nf:], radius[nf:], wheel_of[nf:]
        ),
    )
    spins = SpinLoads(
        inertia=jnp.asarray(geometry.spin_inertia, jnp.float32),
        torque=t_drive + per_wheel_sum(params, c.spin_torque),
        damping=loop_gain + per_wheel_sum(params, c.spin_stiffness),
    )
    u_new, spin_delta, _ = generalised_accelerations(
        geometry.front, geometry.rear, frames, u, loads, damping, spins, dt
    )
    spin = s.spin + spin_delta

    rut = _press_soil(params, layout, s, c, dt)

    spool, p_a, p_b = hydraulics.hydraulics_step(
        params.steering,
        dt,
        s.delta,
        s.delta_rate,
        s.spool,
        s.p_a,
        s.p_b,
        hydraulics.articulation_reference(params.steering, command.steering_wheel_deg),
    )

    new = VehicleState(
        pos=s.pos + dt * u_new[:3],
        quat=quat_integrate(s.quat, u_new[3:6], dt),
        vel=u_new[:3],
        omega=u_new[3:6],
        delta=s.delta + dt * u_new[6],
        psi=s.psi + dt * u_new[7],
        delta_rate=u_new[6],
        psi_rate=u_new[7],
        spin=spin,
        drive_ref=drive_ref,
        soil=s.soil,
        soil_epoch=s.soil_epoch,
        soil_view=s.soil_view,
        rut=rut,
        spool=spool,
        p_a=p_a,
        p_b=p_b,
        time=s.time + dt,
        nonfinite=s.nonfinite,
    )
    return new, c


def _press_soil(params: VehicleParams, layout, s: VehicleState, c, dt):
    """What each slice has pressed and dug in this control step after one more sub-step, (2, E) (floor,
    dug): its floor deepened to its sinkage, and, where it slips, the soil under it dug towards its
    slip-sinkage depth (:func:`mudpit.vehicle.contact.slip_dig_depth`): an exact exponential approach
    from the depth dug under it so far, as fast as the tread moves soil. Only the digging slices dig,
    so a rolling wheel does not carry a hole along; the rut stays where it was made (:func:`step`
    presses it into the map), and the wheel leaves it.

    Only finite depths are kept, the floor no deeper than the slice's radius and the dug depth no
    deeper than the floor (deeper would bury the axle, outside what a disc under the original surface
    models), so the map stays finite and bounded whatever a sub-step does: step's non-finite guard can
    leave it out."""
    if not params.mud:
        return s.rut
    dug_now = jnp.maximum(s.soil_view[1, soil_map.UNDER], s.rut[1])
    reach = jnp.clip(c.sinkage, 0.0, layout.radius)
    digging = c.dig_target > dug_now
    dug = c.dig_target + (dug_now - c.dig_target) * jnp.exp(-dt * c.dig_rate)
    depths = jnp.stack([reach, jnp.where(digging, jnp.minimum(dug, reach), 0.0)])
    return jnp.maximum(s.rut, jnp.where(jnp.isfinite(depths), depths, 0.0))


def _soil_after_step(params: VehicleParams, layout, s: VehicleState, point, frame):
    """(map, views) after a control step: each slice's footprint (its patch at contact point ``point``
    (3, E), axes ``frame`` (2, 3, E): t, l) pressed and dug into ``s.soil`` to ``s.rut``, and each
    slice's view of it from there: for the whole step, a gather and two scatters to press (soil.press_soil)
    and one gather to read the views."""
    if not params.mud:
        return s.soil, s.soil_view
    along, across = frame[0, :2], frame[1, :2]
    length, width = layout.patch_length, layout.slice_width
    footprint = soil_map.footprint_points(point[:2], along, across, length, width)
    soil = soil_map.press_soil(s.soil, footprint, s.rut, s.soil_epoch)
    return soil, soil_map.soil_view(soil, s.soil_epoch, point[:2], along, across, length, width)


def _replace(s: VehicleState, **kw) -> VehicleState:
    return dataclasses.replace(s, **kw)


def per_wheel_sum(params: VehicleParams, values):
    """Sum slice values (..., E) into (..., 3): drum, rear left, rear right (slices are contiguous)."""
    nd, nt = params.drum_slices, params.tyre_slices
    return jnp.stack(
        [values[..., :nd].sum(-1), values[..., nd : nd + nt].sum(-1), values[..., nd + nt :].sum(-1)], -1
    )


def _per_wheel_mean(params: VehicleParams, values, weights):
    return per_wheel_sum(params, values * weights) / jnp.maximum(per_wheel_sum(params, weights), 1e-9)


def sensors(
    params: VehicleParams, geometry: VehicleGeometry, s: VehicleState, c, mu, terrain: Terrain
) -> Sensors:
    layout = geometry.layout
    frames, _ = _joint_frames(geometry, s)
    r_f, r_r = frames.r_front, frames.r_rear
    drum = s.pos + r_f @ geometry.drum_centre_in_front
    v_drum = s.vel + jnp.cross(s.omega, drum - s.pos)
    fn = c.normal_force
    loaded = jnp.maximum(fn, 1e-6)
    drum_rows = jnp.asarray(layout.wheel == 0)
    area = jnp.asarray(layout.slice_width * layout.patch_length)
    contact_area = jnp.where(c.in_contact, area, 0.0)
    drum_area = jnp.sum(jnp.where(drum_rows, contact_area, 0.0))
    mu_drum = jnp.where(
        drum_area > 0.0,
        jnp.sum(jnp.where(drum_rows, mu * contact_area, 0.0)) / jnp.maximum(drum_area, 1e-9),
        jnp.sum(jnp.where(drum_rows, mu, 0.0)) / params.drum_slices,  # airborne drum: patch under it
    )
    z_ground, grad = terrain.surface.height_and_gradient(drum[:2])
    sink_drum = jnp.sum(jnp.where(drum_rows, c.sinkage * fn, 0.0)) / jnp.maximum(
        jnp.sum(jnp.where(drum_rows, fn, 0.0)), 1e-6
    )
    return Sensors(
        drum_pos=drum,
        drum_velocity_body=jnp.stack([v_drum @ r_f[:, 0], v_drum @ r_f[:, 1]]),
        yaw=jnp.arctan2(r_f[1, 0], r_f[0, 0]),
        yaw_rate=s.omega[2],
        pitch=jnp.arcsin(jnp.clip(r_f[2, 0], -1.0, 1.0)),
        roll=jnp.arctan2(r_f[2, 1], r_f[2, 2]),
        rear_pitch=jnp.arcsin(jnp.clip(r_r[2, 0], -1.0, 1.0)),
        rear_roll=jnp.arctan2(r_r[2, 1], r_r[2, 2]),
        articulation=s.delta,
        oscillation=s.psi,
        mu_eff=mu_drum,
        slope=jnp.linalg.norm(grad),
        drum_depth_below_rim=-z_ground,
        drum_sinkage=sink_drum,
        wheel_slip=_per_wheel_mean(params, c.slip, loaded),
        wheel_slip_angle=jnp.arctan(_per_wheel_mean(params, c.slip_angle_tan, loaded)),
        normal_force=per_wheel_sum(params, fn),
        tangential_force=per_wheel_sum(params, c.tangential_force).T,
        spin=s.spin,
        pressures=jnp.stack([s.p_a, s.p_b]),
        nonfinite=s.nonfinite,
    )


def step(
    state: VehicleState,
    command: Command,
    terrain: Terrain,
    params: VehicleParams,
    tuning: VehicleTuning | None = None,
):
    """One control step: ``params.substeps`` physics sub-steps; returns (state, Sensors).

    ``tuning`` replaces the calibration knobs of ``params`` (default: ``vehicle_tuning(params)``).

    A NaN/Inf command or a sub-step that turns the state non-finite sets ``state.nonfinite`` and holds
    the last finite state, so nothing non-finite ever propagates. The rut map is touched once, at the
    step's end: what every slice pressed and dug in the step (finite and bounded, :func:`_press_soil`)
    is pressed into it under the slice's patch, and each slice's view of it is read back for the next
    step (:mod:`mudpit.vehicle.soil`). A discarded step presses nothing.
    """
    for name in ("steering_wheel_deg", "speed_mps"):
        shape = jnp.shape(getattr(command, name))
        if shape != ():
            raise ValueError(
                f"Command.{name} must be a scalar for one machine (jax.vmap for a batch), got shape {shape}"
            )
    if state.pos.shape != (3,):
        raise ValueError(f"VehicleState.pos must have shape (3,) for one machine, got {state.pos.shape}")
    bad_command = ~(jnp.isfinite(command.steering_wheel_deg) & jnp.isfinite(command.speed_mps))
    safe = Command(
        steering_wheel_deg=jnp.where(bad_command, 0.0, command.steering_wheel_deg),
        speed_mps=jnp.where(bad_command, 0.0, command.speed_mps),
    )
    start = _replace(state, nonfinite=state.nonfinite | bad_command)
    geometry = vehicle_geometry(params)
    tuning = vehicle_tuning(params) if tuning is None else tuning
    mu = sample_adhesion(params, start, terrain)
    torque_limit, loop_gain = drive_loop_limits(params, geometry, tuning)
    inputs = _StepInputs(mu=mu, tuning=tuning, torque_limit=torque_limit, loop_gain=loop_gain)

    def body(carry, _):
        return _substep(params, geometry, terrain.surface, inputs, safe, carry[0]), None

    # The sub-steps read the slices' views, not the map (carrying it through them would cost a copy a
    # sub-step). Every sub-step, the last included, is the scan's one body, so the program holds the
    # sub-step once: compiling it cost twice as much with the last one written after the scan. The
    # carry holds the last sub-step's contact output, which the sensors and the soil read (carried,
    # not stacked: 10 sub-steps' outputs would be 16 kB a machine); its first value is zeros of its
    # shape, for which the sub-step is traced (not compiled) once more.
    soil = state.soil
    start = _replace(start, soil=None)
    no_contact = jax.tree.map(
        lambda x: jnp.zeros(x.shape, x.dtype),
        jax.eval_shape(lambda s: _substep(params, geometry, terrain.surface, inputs, safe, s)[1], start),
    )
    (state, c), _ = jax.lax.scan(body, (start, no_contact), None, length=params.substeps)
    # Checked once per control step: a step that went non-finite anywhere is discarded whole and
    # presses nothing (what was pending before it stays pending).
    finite = jnp.all(
        jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(state) if x.dtype != jnp.bool_])
    )
    state = jax.tree.map(lambda new, old: jnp.where(finite, new, old), state, start)
    c = jax.tree.map(lambda x: jnp.where(finite, x, jnp.zeros_like(x)), c)
    state = _replace(state, soil=soil, rut=jnp.where(finite, state.rut, 0.0))
    soil, view = _soil_after_step(params, geometry.layout, state, c.point, c.frame)
    state = _replace(
        state,
        soil=soil,
        soil_view=jnp.where(finite, view, start.soil_view),
        rut=jnp.where(finite, 0.0, start.rut),
        nonfinite=start.nonfinite | ~finite,
    )
    return state, sensors(params, geometry, state, c, mu, terrain)


def initial_pose_state(
    params: VehicleParams, surface, drum_xy, heading_rad, tuning: VehicleTuning | None = None
) -> VehicleState:
    """The machine placed (not yet settled) with its drum centre over ``drum_xy``, heading ``heading_rad``
    (front-frame x axis, from +x), pitched to the chord between the drum and rear-axle ground heights,
    each wheel sunk to its nominal static sinkage, on virgin soil.

    With mud that is each wheel's Bekker sinkage under its static load at the knobs' moduli scale
    (``tuning``, default those of ``params``): soil keeps the deepest sinkage it is pressed to, so a
    machine dropped from higher would settle as deep as its bounce went."""
    geometry = vehicle_geometry(params)
    drum_xy = jnp.asarray(drum_xy, jnp.float32)
    fwd = jnp.array([jnp.cos(heading_rad), jnp.sin(heading_rad)])
    wheelbase = geometry.drum_to_joint_m + geometry.joint_to_rear_axle_m
    rear_xy = drum_xy - wheelbase * fwd
    z_drum, _ = surface.height_and_gradient(drum_xy)
    z_rear, _ = surface.height_and_gradient(rear_xy)
    if params.mud:
        layout = geometry.layout
        moduli_scale = (vehicle_tuning(params) if tuning is None else tuning).moduli_scale
        drum, tyre = 0, int(np.argmax(layout.wheel == 1))
        sink, sink_rear = (
            bekker_sinkage(
                params,
                layout.static_load[k],
                layout.slice_width[k],
                layout.wheel_width[k],
                layout.radius[k],
                moduli_scale,
            )
            for k in (drum, tyre)
        )
    else:
        sink = sink_rear = 0.005  # a first guess under the elastic static deflection; settle() finds it
    # pitched to the chord between the wheels' sunk bottoms (nose up is negative about +y)
    pitch = -jnp.arctan2((z_drum - sink) - (z_rear - sink_rear), wheelbase)
    quat = quat_from_yaw_pitch_roll(jnp.asarray(heading_rad, jnp.float32), pitch, 0.0)
    r_f = quat_to_matrix(quat)
    drum_world = jnp.concatenate([drum_xy, (z_drum + float(geometry.wheel_radius[0]) - sink)[None]])
    pos = drum_world - r_f @ jnp.asarray(geometry.drum_centre_in_front, jnp.float32)
    zero = jnp.float32(0.0)
    return VehicleState(
        pos=pos,
        quat=quat,
        vel=jnp.zeros(3),
        omega=jnp.zeros(3),
        delta=zero,
        psi=zero,
        delta_rate=zero,
        psi_rate=zero,
        spin=jnp.zeros(3),
        drive_ref=zero,
        soil=soil_map.empty_soil_map(),
        soil_epoch=zero,
        soil_view=soil_map.virgin_view(geometry.layout.wheel.size),
        rut=jnp.zeros((2, geometry.layout.wheel.size)),
        spool=zero,
        # Both lines pre-charged to half the supply pressure: the locked, balanced state at rest.
        p_a=jnp.float32(0.5 * params.steering.supply_pressure_pa),
        p_b=jnp.float32(0.5 * params.steering.supply_pressure_pa),
        time=zero,
        nonfinite=jnp.bool_(False),
    )


def start_on_soil(start: VehicleState, previous: VehicleState | None = None) -> VehicleState:
    """A stored settled start (one without its map) ready to step: on virgin soil in a fresh map, or,
    given the machine's ``previous`` state, on its map in a new epoch, so a reset neither allocates
    nor clears a map (:mod:`mudpit.vehicle.soil`). What the settling pressed under each slice (its
    view's ``UNDER`` probe) is pending: the first step presses it into the map."""
    if previous is None:
        soil, epoch = soil_map.empty_soil_map(), jnp.zeros((), jnp.float32)
    else:
        soil, epoch = previous.soil, previous.soil_epoch + 1.0
    return _replace(start, soil=soil, soil_epoch=epoch, rut=start.soil_view[:, soil_map.UNDER])


def settle(
    state: VehicleState,
    terrain: Terrain,
    params: VehicleParams,
    seconds: float = 3.0,
    tuning: VehicleTuning | None = None,
):
    """Let the machine come to rest under zero commands (the MDP's "settled, at rest" start)."""
    return settle_with_sensors(state, terrain, params, seconds, tuning)[0]


def settle_with_sensors(
    state: VehicleState,
    terrain: Terrain,
    params: VehicleParams,
    seconds: float = 3.0,
    tuning: VehicleTuning | None = None,
) -> tuple[VehicleState, Sensors]:
    """:func:`settle`, and the sensor record of its last step (a settled machine's observation): the
    steps' scan stacks their records (small) and the last is kept, so a program that needs it holds
    the step once."""
    zero = Command(jnp.float32(0.0), jnp.float32(0.0))
    n = round(seconds / params.control_dt_s)
    state, records = jax.lax.scan(lambda s, _: step(s, zero, terrain, params, tuning), state, None, length=n)
    return _replace(state, time=jnp.float32(0.0)), jax.tree.map(lambda x: x[-1], records)


@functools.partial(jax.jit, static_argnames=("params", "settle_seconds"))
def init_state(
    terrain: Terrain,
    params: VehicleParams,
    drum_xy=(0.0, 0.0),
    heading_rad=np.pi / 2,
    settle_seconds: float = 3.0,
    tuning: VehicleTuning | None = None,
) -> VehicleState:
    """A settled machine at rest: drum over ``drum_xy`` (default: the pit-bottom centre), heading +y."""
    return settle(
        initial_pose_state(params, terrain.surface, drum_xy, heading_rad, tuning),
        terrain,
        params,
        settle_seconds,
        tuning,
    )


def bank_terrain(bank, index) -> Terrain:
    """Scenario ``index`` of a :class:`~mudpit.terrain.scenarios.ScenarioBank` as simulator terrain;
    ``index`` may be traced, so ``jax.vmap`` over indices shares the bank's arrays."""
    return Terrain(surface=bank.pit(index), field=bank.field(index))
