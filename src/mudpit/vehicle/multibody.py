"""Two-body equations of motion in generalised speeds (Kane's method).

Bodies: F = front frame + drum, R = rear frame + rear wheels. Generalised speeds
u = (v_F (3), omega_F (3), d(delta)/dt, d(psi)/dt): the front body's CG velocity and angular velocity in
the world frame, the articulation rate and the oscillation (roll) rate. The rear body's orientation is
R_R = R_F Rz(-delta) Rx(psi) (yaw joint on the front frame, roll joint along the rear frame's x axis),
so its twist is linear in u:

    omega_R = omega_F - z_F d(delta) + x_R d(psi)
    v_R     = v_F + omega_F x r1 + omega_R x r2      (r1 = joint - p_F, r2 = p_R - joint)

and Kane's equations sum_b B_b^T (M_b (B_b du + c_b) + gyro_b - wrench_b) = Q give the 8 x 8 system
M(q) du = f(q, u). Joint constraints hold exactly by construction (no drift to correct).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp

from mudpit.vehicle.geometry import Body


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class JointFrames:
    """Both bodies' orientations and the arms through the articulation joint, world frame."""

    r_front: jax.Array  # (3, 3) front body to world
    r_rear: jax.Array  # (3, 3) rear body to world
    r1: jax.Array  # (3,) joint - front CG
    r2: jax.Array  # (3,) rear CG - joint


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class BodyLoads:
    """Applied loads: forces at and torques about each CG (world frame), generalised joint forces."""

    force_front: jax.Array  # (3,)
    torque_front: jax.Array  # (3,)
    force_rear: jax.Array  # (3,)
    torque_rear: jax.Array  # (3,)
    joint: jax.Array  # (2,) on (delta, psi)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ImplicitDamping:
    """-d(load)/d(speed) of the velocity-dependent loads, treated implicitly: each body's 6 x 6 contact
    damping and its 6 x 3 coupling to the wheel spins through the longitudinal slip."""

    front: jax.Array  # (6, 6)
    rear: jax.Array  # (6, 6)
    spin_coupling_front: jax.Array  # (6, 3)
    spin_coupling_rear: jax.Array  # (6, 3)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class SpinLoads:
    """The wheel spins' inertias, applied torques and own (contact and speed-loop) dampings, (3,) each."""

    inertia: jax.Array
    torque: jax.Array
    damping: jax.Array


def small_matmul(a, b):
    """a @ b for the small matrices (and vectors) of one machine, as an elementwise product summed over
    the contracted axis. Vmapped over thousands of machines, XLA's CPU backend hands a batched ``dot``
    of 6 x 6 or 8 x 6 matrices to its matrix library as one small product per machine, at a fraction
    of a GFLOP/s: a fifth of a control step went there (docs/benchmarks.md, "Where a control step
    goes"). Written out, the product is a loop fusion with its neighbours (with
    :data:`mudpit.CPU_FLAGS`, which keeps the sum out of the library too)."""
    if b.ndim == 1:
        return jnp.sum(a * b, axis=-1)
    return jnp.sum(a[..., :, :, None] * b[None, :, :], axis=-2)


def skew(v):
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    o = jnp.zeros_like(x)
    return jnp.stack([jnp.stack([o, -z, y], -1), jnp.stack([z, o, -x], -1), jnp.stack([-y, x, o], -1)], -2)


def quat_to_matrix(q):
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_integrate(q, omega_world, dt):
    """q <- exp(dt omega/2) q for a world-frame angular velocity (exact rotation, then renormalised)."""
    angle = jnp.linalg.norm(omega_world) * dt
    axis = omega_world / jnp.maximum(jnp.linalg.norm(omega_world), 1e-12)
    half = 0.5 * angle
    dq = jnp.concatenate([jnp.cos(half)[None], jnp.sin(half) * axis])
    w1, v1 = dq[0], dq[1:]
    w2, v2 = q[0], q[1:]
    out = jnp.concatenate([(w1 * w2 - jnp.sum(v1 * v2))[None], w1 * v2 + w2 * v1 + jnp.cross(v1, v2)])
    return out / jnp.linalg.norm(out)


def quat_from_yaw_pitch_roll(yaw, pitch, roll):
    """Body-to-world quaternion for Rz(yaw) Ry(pitch) Rx(roll); pitch > 0 is nose down (right-handed y)."""
    cy, sy = jnp.cos(yaw / 2), jnp.sin(yaw / 2)
    cp, sp = jnp.cos(pitch / 2), jnp.sin(pitch / 2)
    cr, sr = jnp.cos(roll / 2), jnp.sin(roll / 2)
    return jnp.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def rot_z(a):
    c, s = jnp.cos(a), jnp.sin(a)
    o, i = jnp.zeros_like(a), jnp.ones_like(a)
    return jnp.array([[c, -s, o], [s, c, o], [o, o, i]])


def rot_x(a):
    c, s = jnp.cos(a), jnp.sin(a)
    o, i = jnp.zeros_like(a), jnp.ones_like(a)
    return jnp.array([[i, o, o], [o, c, -s], [o, s, c]])


def rear_orientation(r_front, delta, psi):
    return small_matmul(small_matmul(r_front, rot_z(-delta)), rot_x(psi))


def rear_twist_map(r_front, r_rear, r1, r2):
    """B_R (6 x 8): rear twist (v_R, omega_R) = B_R u."""
    z_f = r_front[:, 2]
    x_r = r_rear[:, 0]
    eye, zero3 = jnp.eye(3), jnp.zeros((3, 3))
    b_v = jnp.concatenate(
        [eye, -(skew(r1) + skew(r2)), jnp.cross(r2, z_f)[:, None], -jnp.cross(r2, x_r)[:, None]], axis=1
    )
    b_w = jnp.concatenate([zero3, eye, -z_f[:, None], x_r[:, None]], axis=1)
    return jnp.concatenate([b_v, b_w], axis=0)


def rear_bias(r_front, r_rear, r1, r2, omega_f, omega_r, delta_rate, psi_rate):
    """Velocity-product accelerations (c_v, c_w) of the rear body: a_R = B_R du + c."""
    z_f = r_front[:, 2]
    x_r = r_rear[:, 0]
    omega_yoke = omega_f - z_f * delta_rate
    c_w = -jnp.cross(omega_f, z_f) * delta_rate + jnp.cross(omega_yoke, x_r) * psi_rate
    c_v = (
        jnp.cross(omega_f, jnp.cross(omega_f, r1))
        + jnp.cross(omega_r, jnp.cross(omega_r, r2))
        + jnp.cross(c_w, r2)
    )
    return c_v, c_w


def contact_damping_matrix(arms, frame, damping):
    """6 x 6 body-level damping sum_i sum_k c_ik g_ik g_ik^T, g = (e_k, r_i x e_k), of a body's contacts.

    arms: (3, E) contact points relative to the body CG; frame: (3 axes, 3, E); damping: (3 axes, E).
    It is -d(wrench)/d(twist) of the contact forces, for the linearly-implicit velocity update."""
    e = frame  # (k, 3, E)
    moment = jnp.stack(
        [
            arms[1] * e[:, 2] - arms[2] * e[:, 1],
            arms[2] * e[:, 0] - arms[0] * e[:, 2],
            arms[0] * e[:, 1] - arms[1] * e[:, 0],
        ],
        axis=1,
    )  # (k, 3, E)
    g = jnp.concatenate([e, moment], axis=1).transpose(1, 0, 2).reshape(6, -1)  # (6, k E)
    return small_matmul(g * damping.reshape(-1), g.T)


def generalised_accelerations(
    front: Body,
    rear: Body,
    frames: JointFrames,
    u,
    loads: BodyLoads,
    damping: ImplicitDamping,
    spins: SpinLoads,
    dt,
):
    """One linearly-implicit Euler step of the 8 body speeds and the 3 wheel spins together.

    Solves [[M + dt D, dt K], [dt K^T, I_s + dt C_s]] (du, dspin) = dt (f, T), with D the bodies' contact
    dampings, K their coupling to the spins and C_s the spins' own dampings (``damping``, ``spins``).
    Treating every velocity-dependent force implicitly, in one system, is what MuJoCo's implicit
    integrators do: the stiff slip law then neither chatters nor aliases at 10 ms.
    Returns (new u, spin change, rear angular velocity)."""
    r_front, r_rear, r1, r2 = frames.r_front, frames.r_rear, frames.r1, frames.r2
    omega_f = u[3:6]
    b_r = rear_twist_map(r_front, r_rear, r1, r2)
    omega_r = small_matmul(b_r[3:], u)
    c_v, c_w = rear_bias(r_front, r_rear, r1, r2, omega_f, omega_r, u[6], u[7])
    i_f = small_matmul(small_matmul(r_front, front.inertia), r_front.T)
    i_r = small_matmul(small_matmul(r_rear, rear.inertia), r_rear.T)

    v_map, w_map = b_r[:3], b_r[3:]
    front_block = jnp.block([[front.mass_kg * jnp.eye(3), jnp.zeros((3, 3))], [jnp.zeros((3, 3)), i_f]])
    front_block = front_block + dt * damping.front
    m_mat = (
        rear.mass_kg * small_matmul(v_map.T, v_map)
        + small_matmul(small_matmul(w_map.T, i_r), w_map)
        + dt * small_matmul(small_matmul(b_r.T, damping.rear), b_r)
    )
    m_mat = m_mat + jnp.pad(front_block, ((0, 2), (0, 2)))

    f_front = jnp.concatenate(
        [loads.force_front, loads.torque_front - jnp.cross(omega_f, small_matmul(i_f, omega_f))]
    )
    f_rear = jnp.concatenate(
        [
            loads.force_rear - rear.mass_kg * c_v,
            loads.torque_rear - jnp.cross(omega_r, small_matmul(i_r, omega_r)) - small_matmul(i_r, c_w),
        ]
    )
    rhs = small_matmul(b_r.T, f_rear) + jnp.concatenate([f_front, loads.joint])
    k = small_matmul(b_r.T, damping.spin_coupling_rear) + jnp.pad(
        damping.spin_coupling_front, ((0, 2), (0, 0))
    )  # (8, 3)
    n = u.shape[0]
    a = jnp.block([[m_mat, dt * k], [dt * k.T, jnp.diag(spins.inertia + dt * spins.damping)]])
    delta = spd_solve(a, dt * jnp.concatenate([rhs, spins.torque]))
    return u + delta[:n], delta[n:], omega_r


def contact_spin_coupling(arms, t_axis, c_t, radius, front_wheel_count):
    """6 x 3 coupling of a body's contacts to the wheel spins: sum_i -c_t R_i g_i e_wheel(i)^T with
    g_i = (t_i, r_i x t_i); the sliding speed of a slice is t.v - omega R."""
    g = jnp.concatenate(
        [
            t_axis,
            jnp.stack(
                [
                    arms[1] * t_axis[2] - arms[2] * t_axis[1],
                    arms[2] * t_axis[0] - arms[0] * t_axis[2],
                    arms[0] * t_axis[1] - arms[1] * t_axis[0],
                ]
            ),
        ]
    )  # (6, E)
    weighted = g * (-c_t * radius)
    return small_matmul(weighted, front_wheel_count)


def spd_solve(m, b):
    """Solve M x = b for a small symmetric positive-definite M by an unrolled Cholesky factorisation.

    Written out entry by entry so that, vmapped over thousands of machines, every operation is an
    elementwise vector operation (a batched LAPACK call on 8 x 8 matrices is several times slower)."""
    n = m.shape[-1]
    chol = [[None] * n for _ in range(n)]
    for j in range(n):
        d = m[j, j] - sum(chol[j][k] ** 2 for k in range(j))
        chol[j][j] = jnp.sqrt(d)
        inv = 1.0 / chol[j][j]
        for i in range(j + 1, n):
            chol[i][j] = (m[i, j] - sum(chol[i][k] * chol[j][k] for k in range(j))) * inv
    y = [None] * n
    for i in range(n):
        y[i] = (b[i] - sum(chol[i][k] * y[k] for k in range(i))) / chol[i][i]
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum(chol[k][i] * x[k] for k in range(i + 1, n))) / chol[i][i]
    return jnp.stack(x)
