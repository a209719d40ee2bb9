"""Hydraulic articulation steering (Fig. 3, Table 2; docs/design.md §3).

Pressure source (20 MPa) -> 4/3 proportional valve (spool with first-order lag, orifice flow
Q = Cd A(x) sqrt(2 dp / rho)) -> two lines A and B -> two double-acting cylinders, cross-connected
(line A: left head side + right rod side; line B: left rod side + right head side), whose anchor
geometry maps cylinder forces to the articulation torque. Cross-port relief valves cap each line,
make-up valves keep it above tank pressure. Line pressures follow oil compressibility,
dp/dt = beta/V (Q - dV/dt), integrated linearly-implicitly so that the stiff orifice-chamber mode is
stable at the mechanical sub-step.

Articulation angle delta > 0: front frame turned left of the rear frame. Pressurising line B turns left.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from mudpit.vehicle.params import SteeringParams


def cylinder_geometry(sp: SteeringParams, delta):
    """Lengths (left, right) of the two cylinders and their arms dl/d(delta), m and m/rad.

    Anchors in the rear frame's joint coordinates: rear (-b, +-w_r), front Rz(delta) (a, +-w_f).
    """
    a, b = sp.front_anchor_m, sp.rear_anchor_m
    wf, wr = sp.front_anchor_lateral_m, sp.rear_anchor_lateral_m
    c, s = jnp.cos(delta), jnp.sin(delta)
    out = []
    for side in (1.0, -1.0):
        fx = a * c - side * wf * s
        fy = a * s + side * wf * c
        dx, dy = fx + b, fy - side * wr
        length = jnp.sqrt(dx**2 + dy**2)
        # d(front anchor)/d(delta) = (-fy, fx)
        arm = (dx * -fy + dy * fx) / length
        out.append((length, arm))
    (l_left, arm_left), (l_right, arm_right) = out
    return l_left, l_right, arm_left, arm_right


def stroke_centre_length(sp: SteeringParams) -> float:
    """Cylinder length at mid rod travel: the mean of the lengths at the two articulation stops."""
    with jax.ensure_compile_time_eval():  # a constant of the geometry, also when called under jit
        ll, lr, _, _ = cylinder_geometry(sp, sp.articulation_limit_rad)
        return 0.5 * (float(ll) + float(lr))


def _orifice(sp: SteeringParams, opening, dp):
    """Turbulent orifice with a laminar core: Q = Cd A sqrt(2/rho) dp / sqrt(|dp| + p_tr); and dQ/d(dp)."""
    c = sp.discharge_coefficient * sp.valve_area_max_m2 * np.sqrt(2.0 / sp.oil_density) * opening
    root = jnp.sqrt(jnp.abs(dp) + sp.orifice_transition_pa)
    q = c * dp / root
    dq = c / root * (1.0 - 0.5 * jnp.abs(dp) / (jnp.abs(dp) + sp.orifice_transition_pa))
    return q, dq


def line_volumes(sp: SteeringParams, l_left, l_right):
    """Oil volumes of lines A and B (lines plus the chambers they feed), m^3."""
    l0 = stroke_centre_length(sp)
    l_min, l_max = l0 - 0.5 * sp.rod_travel_m, l0 + 0.5 * sp.rod_travel_m
    ah, ar = sp.head_area_m2, sp.rod_side_area_m2
    dead = sp.dead_stroke_m * ah
    v_a = sp.line_volume_m3 + dead + ah * (l_left - l_min) + ar * (l_max - l_right)
    v_b = sp.line_volume_m3 + dead + ar * (l_max - l_left) + ah * (l_right - l_min)
    return jnp.maximum(v_a, dead), jnp.maximum(v_b, dead)


def articulation_torque(sp: SteeringParams, delta, p_a, p_b):
    """Torque of the two cylinders on the articulation (N m, positive increases delta)."""
    _, _, arm_l, arm_r = cylinder_geometry(sp, delta)
    ah, ar = sp.head_area_m2, sp.rod_side_area_m2
    f_left = p_a * ah - p_b * ar  # extension positive
    f_right = p_b * ah - p_a * ar
    return f_left * arm_l + f_right * arm_r


def articulation_reference(sp: SteeringParams, steering_wheel_deg):
    """Steering-wheel angle to articulation reference: +-SW_max maps linearly onto +-the articulation
    limit; beyond it the reference stays at the limit (the articulation stops are physical)."""
    ratio = sp.articulation_limit_rad / sp.steering_wheel_max_deg
    return jnp.clip(steering_wheel_deg * ratio, -sp.articulation_limit_rad, sp.articulation_limit_rad)


def hydraulics_step(sp: SteeringParams, dt, delta, delta_rate, spool, p_a, p_b, delta_ref):
    """Advance spool and line pressures by one sub-step; returns (spool, p_a, p_b)."""
    spool_cmd = jnp.clip(sp.servo_gain_per_rad * (delta_ref - delta), -1.0, 1.0)
    spool = spool + (spool_cmd - spool) * (1.0 - np.exp(-dt / sp.spool_time_constant_s))

    l_left, l_right, arm_l, arm_r = cylinder_geometry(sp, delta)
    v_a, v_b = line_volumes(sp, l_left, l_right)
    ah, ar = sp.head_area_m2, sp.rod_side_area_m2
    dv_a = (ah * arm_l - ar * arm_r) * delta_rate
    dv_b = (-ar * arm_l + ah * arm_r) * delta_rate

    open_b = jnp.maximum(spool, 0.0)  # spool > 0: P -> B, A -> T
    open_a = jnp.maximum(-spool, 0.0)  # spool < 0: P -> A, B -> T
    ps, pt = sp.supply_pressure_pa, sp.tank_pressure_pa

    def line_flow(p, open_supply, open_tank):
        q_in, dq_in = _orifice(sp, open_supply, ps - p)
        q_out, dq_out = _orifice(sp, open_tank, p - pt)
        relief = sp.relief_conductance * jnp.maximum(p - sp.relief_pressure_pa, 0.0)
        makeup = sp.relief_conductance * jnp.maximum(pt - p, 0.0)
        q = q_in - q_out - relief + makeup
        dq_dp = -dq_in - dq_out - sp.relief_conductance * ((p > sp.relief_pressure_pa) + (p < pt))
        return q, dq_dp

    def implicit(p, v, dv, open_supply, open_tank):
        q, dq_dp = line_flow(p, open_supply, open_tank)
        gain = dt * sp.bulk_modulus_pa / v
        return p + gain * (q - dv) / (1.0 - gain * dq_dp)

    return spool, implicit(p_a, v_a, dv_a, open_a, open_b), implicit(p_b, v_b, dv_b, open_b, open_a)
