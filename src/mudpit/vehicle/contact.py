"""Wheel-terrain contact (Fig. 4) with wet-clay terramechanics (docs/design.md §3, \"Why mud\").

Each drum slice and tyre slice is a thin disc. Per slice and sub-step:

1. contact point: the point of the disc's rim deepest below the true terrain surface (Eqs. 1-2),
   searched along its lower arc (:func:`deepest_disc_point`); ground normal there;
2. local ground frame from the normal and the axle: longitudinal t = axle x n, lateral l = n x t;
3. velocity of the contact point decomposed into normal, longitudinal and lateral parts; longitudinal
   slip against the rolling speed omega R, lateral slip, both regularised below ``v_eps``;
4. the soil under the slice, from its view of the machine's rut map (:mod:`mudpit.vehicle.soil`, read
   once per control step): how deep it has been pressed and how deep it has been dug, at the contact
   point, one cell beyond the patch's leading and trailing edges and beyond its two sides; the slice
   sinks into its column of soil by its sinkage less the dug depth;
5. normal force: Bekker pressure-sinkage of a rigid wheel, on the virgin curve where the slice sinks
   into its column deeper than it was pressed and on the elastic reload line above that
   (:func:`soil_normal_force`), plus damping,
   never pulling; or, with the mud model off, an equivalent linear stiffness. The moduli under a slice
   follow the soil's wetness (:func:`soil_moduli_scale`): softer toward the pit bottom, where water
   collects, and optionally with the scenario's adhesion;
6. tangential force: mu_eff F_n (1 - exp(-s/s0)) along the combined sliding direction (friction circle).
   mu_eff is the paper's adhesion coefficient read from the scenario's adhesion map, not a shear
   strength computed from the clay's cohesion and friction angle (Janosi-Hanamoto/Mohr-Coulomb): the
   paper defines its terrains by adhesion, and the soil moduli set sinkage and resistance only;
7. motion resistance: Bekker compaction resistance, load-consistent (:func:`compaction_resistance`), paid
   only for deepening the rut ahead of the patch in its direction of travel
   (:func:`rut_compaction_resistance`; rigid ground: rolling resistance); bulldozing of the soil beside a
   sunk slice moving sideways (:func:`bulldozing_resistance`). Both are reactions up to their
   magnitude, set-valued at rest, handed to the implicit velocity update as dampings
   (:func:`stick_damping`): a stalled machine stays, it does not creep;
8. slip-sinkage: a slipping slice digs its column towards Lyasko's total sinkage z0 (1 + i)/(1 - 0.5 i)
   (:func:`slip_dig_depth`); the hole stays where it was dug.

mu_eff per slice is the area-weighted mean adhesion of the cells under its patch (a square of the slice
width times the nominal patch length), sampled once per control step by the caller.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from mudpit.terrain.pit import InclinedPlane, PitShape
from mudpit.vehicle.geometry import ContactLayout, VehicleGeometry
from mudpit.vehicle.params import G, VehicleParams
from mudpit.vehicle.soil import AHEAD, BEHIND, LEFT, RIGHT, UNDER
from mudpit.vehicle.tuning import VehicleTuning, vehicle_tuning


def static_power(z, exponent: float):
    """z ** exponent with the exponent known at trace time (z >= 0); the soil's n = 0.5 gives the
    exponents 1 and 1.5, which are done without a transcendental ``pow``."""
    if exponent == 1.0:
        return z
    if exponent == 1.5:
        return z * jnp.sqrt(z)
    if exponent == 0.5:
        return jnp.sqrt(z)
    return z**exponent


def lyasko_slip_sinkage_factor(slip):
    """Lyasko (2010): z(i)/z0 = (1 + i)/(1 - 0.5 i) for slip i in [0, 1]."""
    i = jnp.clip(slip, 0.0, 1.0)
    return (1.0 + i) / (1.0 - 0.5 * i)


def slip_dig_depth(static_sinkage, slip):
    """How deep a slice slipping at ``slip`` digs the soil under it: the part of Lyasko's total sinkage
    z0 (1 + i)/(1 - 0.5 i) that the tread has carried away, z0 ((1 + i)/(1 - 0.5 i) - 1), where z0 is the
    sinkage its load would have in its column without slip (:func:`bekker_sinkage`). Dug soil lowers
    the column without compacting it, so the slice still carries its load z0 into the column and its
    total sinkage is the dug depth plus z0: Lyasko's. 0 without slip, 3 z0 at full slip."""
    return static_sinkage * (lyasko_slip_sinkage_factor(slip) - 1.0)


def bekker_normal_force(params: VehicleParams, sinkage, slice_width, wheel_width, radius, moduli_scale=1.0):
    """Load carried by a rigid-wheel slice at soil sinkage z (Bekker):
    W = (3 - n)/3 * b (k_c/b_w + k_phi) sqrt(D) z^(n + 1/2), the moduli times ``moduli_scale``."""
    s = params.soil
    k = s.k_c / wheel_width + s.k_phi
    z = jnp.maximum(sinkage, 0.0)
    coeff = (3.0 - s.n) / 3.0 * slice_width * k * np.sqrt(2.0 * radius)
    return coeff * moduli_scale * static_power(z, s.n + 0.5)


def bekker_sinkage(params: VehicleParams, load, slice_width, wheel_width, radius, moduli_scale=1.0):
    """The sinkage at which a rigid-wheel slice on virgin soil carries ``load``: the inverse of
    :func:`bekker_normal_force`, z = (W / coeff)^(1/(n + 1/2))."""
    s = params.soil
    k = s.k_c / wheel_width + s.k_phi
    coeff = (3.0 - s.n) / 3.0 * slice_width * k * np.sqrt(2.0 * radius) * moduli_scale
    return static_power(jnp.maximum(load, 0.0) / coeff, 1.0 / (s.n + 0.5))


def reload_stiffness(rut_depth, slice_width, radius, moduli_scale, unload_modulus):
    """Stiffness (N/m) of a slice on the soil's unload/reload line under a rut pressed to z_u: Wong's
    repetitive-loading modulus k_u = k_0 + A_u z_u (k_0 = 0; A_u = ``unload_modulus``, N/m^4, a knob:
    ``VehicleTuning.unload_modulus_au``) over the contact area b sqrt(D z_u) of a rigid wheel at that
    sinkage (Bekker's contact length), the moduli scaled with the virgin curve's:
    k_e = A_u b sqrt(D) z_u^(3/2) ``moduli_scale``."""
    z = jnp.maximum(rut_depth, 0.0)
    area = slice_width * jnp.sqrt(2.0 * radius * z)
    return moduli_scale * unload_modulus * z * area


def soil_normal_force(
    params: VehicleParams, sinkage, rut_depth, slice_width, wheel_width, radius, moduli_scale, unload_modulus
):
    """Load carried by a slice sunk z into a soil column pressed to z_max before (Chrono SCM's
    elastic-plastic node law, summed over a slice). Where z >= z_max the soil yields: Bekker's virgin
    curve W(z) (:func:`bekker_normal_force`). Below it the soil unloads and reloads elastically along
    W(z_max) - k_e (z_max - z) (:func:`reload_stiffness`), which is continuous at z_max, carries a wheel
    re-travelling its rut at about the rut's depth, and never pulls (clipped at 0)."""
    z = jnp.maximum(sinkage, 0.0)
    z_max = jnp.maximum(rut_depth, 0.0)
    virgin = bekker_normal_force(params, z, slice_width, wheel_width, radius, moduli_scale)
    yielded = bekker_normal_force(params, z_max, slice_width, wheel_width, radius, moduli_scale)
    reload = yielded - reload_stiffness(z_max, slice_width, radius, moduli_scale, unload_modulus) * (
        z_max - z
    )
    return jnp.where(z >= z_max, virgin, jnp.maximum(reload, 0.0))


def depth_fraction(surface: PitShape | InclinedPlane, ground_z):
    """How deep a ground point lies in its pit, as a fraction of the pit depth: 0 on the rim and
    outside, 1 at the bottom (the wetness profile of the pit: water collects at the bottom). 0 on a
    plane (the validation grounds), which has no bottom."""
    if isinstance(surface, PitShape):
        return jnp.clip(-ground_z / surface.depth_m, 0.0, 1.0)
    return jnp.zeros_like(ground_z)


def soil_moduli_scale(params: VehicleParams, tuning: VehicleTuning, mu, depth_frac=0.0):
    """Factor on the Bekker moduli under each slice: ``moduli_scale`` times two wetness links, the
    adhesion link (mu / mu_reference)^mu_softening_exponent and the pit-bottom link
    bottom_moduli_ratio^depth_frac (:func:`depth_fraction`); each is exactly 1 at its default (the
    link off). Traced arithmetic, so one compiled step serves every knob value."""
    ratio = jnp.maximum(mu, 1e-3) / params.soil.mu_reference
    bottom = jnp.exp(depth_frac * jnp.log(tuning.bottom_moduli_ratio))
    return tuning.moduli_scale * ratio**tuning.mu_softening_exponent * bottom


def compaction_resistance(params: VehicleParams, normal_force, total_sinkage, radius):
    """Load-consistent compaction resistance of a rigid wheel slice (Bekker; Wong, *Theory of Ground
    Vehicles*, Sec. 2.4): R_c = W 3/((3 - n)(n + 1)) sqrt(z/D), about 0.8 W sqrt(z/D) for n = 0.5.

    Bekker's two rigid-wheel results, W(z) = (3 - n)/3 b k sqrt(D) z^(n+1/2) and R_c(z) = b k z^(n+1)/(n+1),
    give this ratio R_c/W for a wheel in equilibrium on uniform soil. Evaluating R_c(z) alone at the
    total sinkage z (the slip-sinkage rut included) with the undisturbed moduli k would make a drum that
    has dug to 4 z0 push 8 times the resistance of the same load at z0 (1.5 W at full slip): a deeper rut
    under the same load means the soil below it is remoulded and weaker, not that it is stiffer. Keeping
    the ratio and scaling the load actually carried does both right: 0.19 W at the 9 cm static sinkage of
    the drum, 0.38 W at full slip (4 z0), and no resistance when the slice carries no load.
    """
    s = params.soil
    ratio = 3.0 / ((3.0 - s.n) * (s.n + 1.0))
    return normal_force * ratio * jnp.sqrt(jnp.maximum(total_sinkage, 0.0) / (2.0 * radius))


def rut_compaction_resistance(params: VehicleParams, resistance, sinkage, rut_depth):
    """Compaction resistance of a slice advancing into soil already pressed to z_prev: the work per unit
    travel of deepening the rut from z_prev to the slice's sinkage z (Bekker; Wong, *Theory of Ground
    Vehicles*, Sec. 2.4).

    Bekker's R_c = b int_0^z p dz' = b k z^(n+1)/(n+1) is the work per metre of pressing virgin soil
    from the surface down to z (the vertical work of the pressure on the patch's front arc). Soil pressed
    to z_prev before follows its elastic reload line up to z_prev, whose work it gives back, and yields
    along the virgin curve only beyond it: b int_{z_prev}^z p dz' = b k (z^(n+1) - z_prev^(n+1))/(n+1)
    = R_c(z) [1 - (z_prev/z)^(n+1)]. ``resistance`` is the load-consistent R_c(z)
    (:func:`compaction_resistance`), which the bracket scales: R_c on a first pass, 0 on re-travel in a
    rut at least as deep, the difference behind a wheel that sank less (a rear wheel in the drum's
    track)."""
    z = jnp.maximum(sinkage, 0.0)
    ratio = jnp.clip(rut_depth / jnp.maximum(z, 1e-9), 0.0, 1.0)
    return resistance * (1.0 - static_power(ratio, params.soil.n + 1.0))


def bulldozing_resistance(params: VehicleParams, face_depth, face_width):
    """Force (N) to push soil aside with a face ``face_width`` wide sunk ``face_depth`` into it: Wong's
    bulldozing resistance (*Theory of Ground Vehicles*, Sec. 2.4, Bekker's simplified), per unit width
    R_b = 0.67 c z K_pc + 0.5 z^2 gamma K_pgamma with the passive-earth coefficients
    K_pc = (N_c - tan phi) cos^2 phi and K_pgamma = (2 N_gamma / tan phi + 1) cos^2 phi (Terzaghi's
    bearing-capacity factors N_c, N_gamma). Continuous from 0 at zero depth."""
    s = params.soil
    phi = np.radians(s.friction_angle_deg)
    cos2 = np.cos(phi) ** 2
    k_pc = (s.bearing_nc - np.tan(phi)) * cos2
    k_pg = (2.0 * s.bearing_ngamma / np.tan(phi) + 1.0) * cos2
    z = jnp.maximum(face_depth, 0.0)
    return face_width * (0.67 * s.cohesion_pa * z * k_pc + 0.5 * z * z * s.unit_weight_npm3 * k_pg)


def submerged_chord(sinkage, radius):
    """Length (m) of the chord a disc of ``radius`` cuts at height ``sinkage`` above its lowest point:
    2 sqrt(h (2 R - h)). Its segment below is the face a slice's side pushes against when the slice
    moves sideways into soil whose surface stands ``sinkage`` above the slice's bottom (the whole
    segment, fore and aft of the lowest point)."""
    z = jnp.clip(sinkage, 0.0, radius)
    return 2.0 * jnp.sqrt(z * (2.0 * radius - z))


def stick_damping(resistance, speed, stick_speed):
    """Damping c = R / max(|v|, v_stick) (N s/m) standing for a resistance that reacts up to R,
    set-valued at rest (Karnopp's stick-slip law, regularised): handed to the linearly-implicit velocity
    update, the force -c v_new is -R sign(v) while the slice moves faster than v_stick and a stiff
    damper R / v_stick inside that band, under which a force F < R holds the slice to a creep of at
    most v_stick F / R. Being implicit it neither chatters nor overshoots through zero at any sub-step.
    Its price is a late breakaway: c comes from the last sub-step's speed, so a body of mass m under
    F > R follows m v + dt R ln(v / v_stick) = (F - R) t instead of m v = (F - R) t, a delay of
    dt R ln(v / v_stick) / (F - R) (about 1 s at a 5 % surplus for the machine on a wall, 0.05 s at
    a surplus of R; tests/vehicle/test_soil.py)."""
    return resistance / jnp.maximum(jnp.abs(speed), stick_speed)


def soil_stiffness_at_static_load(params: VehicleParams, layout: ContactLayout) -> np.ndarray:
    """Secant stiffness W/z0 of each slice at its static load (for choosing damping), N/m."""
    s = params.soil
    k = s.k_c / layout.wheel_width + s.k_phi
    coeff = (3.0 - s.n) / 3.0 * layout.slice_width * k * np.sqrt(2.0 * layout.radius)
    z0 = (layout.static_load / coeff) ** (1.0 / (s.n + 0.5))
    return layout.static_load / z0


def dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross3(a, b):
    return jnp.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def unit3(a, floor=1e-9):
    return a / jnp.maximum(jnp.sqrt(dot3(a, a)), floor)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class ContactOutput:
    """Per-slice contact results of one sub-step (world frame, component-first: vectors are (3, E))."""

    force: jax.Array  # (3, E) total ground force on the body, at ``point``
    point: jax.Array  # (3, E) contact point
    spin_torque: jax.Array  # (E,) torque about the axle from the tangential force (forward positive)
    spin_stiffness: jax.Array  # (E,) -d(spin_torque)/d(omega) >= 0, for the implicit spin update
    normal_force: jax.Array  # (E,)
    tangential_force: jax.Array  # (2, E) longitudinal, lateral (the slip law's)
    slip: jax.Array  # (E,) longitudinal slip ratio (omega R - v_x)/v_ref, traction positive
    slip_angle_tan: jax.Array  # (E,) tan of the slip angle, v_y / max(|v_x|, v_eps)
    sinkage: jax.Array  # (E,) depth of the lowest point below the original surface (m)
    dig_target: jax.Array  # (E,) dug depth the slip-sinkage digs the soil under the slice towards (m)
    dig_rate: jax.Array  # (E,) 1/s, how fast it digs there (as fast as the tread moves soil)
    in_contact: jax.Array  # (E,) bool
    # Velocity derivative of the tangential ground force, -dF/dv = sum_k c_k e_k e_k^T over the ground
    # plane e_k = (t, l): the integrator treats these dampings implicitly (the slip law is stiff at
    # v -> 0); the normal direction is soft enough to stay explicit.
    frame: jax.Array  # (2 axes, 3 components, E): t, l
    damping: jax.Array  # (2, E): c_t, c_l >= 0 (N s/m) of the slip law (couples to the wheel spin)
    resistance: jax.Array  # (E,) compaction resistance bound in the slice's direction of travel (N)
    # (2, E) the stick dampings of the resistance along t and of the bulldozing along l (N s/m): the
    # body sees damping + these, the spin only the slip law's c_t
    resistance_damping: jax.Array


#: The contact search along each disc's lower arc: samples over +-60 deg from straight down (the steepest
#: rim of the scenario sets, b_m 1.0 m / d 0.96 m, has a 62 deg wall, whose smooth part the normal
#: candidate covers), then bracket halvings around the deepest down to 30/2^4 ~ 2 deg and a parabolic
#: step. Tested against a brute-force search over the circle at pit rims.
ARC_HALF_SPAN_RAD = float(np.radians(60.0))
ARC_SAMPLES = 5
ARC_REFINEMENTS = 4


def rotate_on_arc(cos, sin, cos_step, sin_step):
    """(cos, sin) of a disc angle turned by a step given by its own cosine and sine (angle addition)."""
    return cos * cos_step - sin * sin_step, sin * cos_step + cos * sin_step


def deepest_disc_point(surface: PitShape | InclinedPlane, centre, axle, radius):
    """The point of each thin disc's rim deepest below the ground, and its vertical overlap.

    A thin disc touches the ground in its own plane, where the vertical overlap z_ground(x, y) - z over
    the rim circle is largest. A tangent plane taken at one point and extrapolated to another is wrong
    wherever the surface is not one plane: at a pit's rim lip it reads the flat ground beyond the rim
    under a disc whose lowest point hangs over the wall (5-9 cm for a true 2 cm overlap). So every
    candidate here is measured on the true surface: the point below the centre along the normal of the
    ground under the centre (exact on a plane, the usual case), ``ARC_SAMPLES`` points on the lower arc,
    and around the deepest of those ``ARC_REFINEMENTS`` bracket halvings and a parabolic step. Every
    candidate lies on the disc, so the overlap is never overestimated.

    Speed: a rim point is carried as the (cos, sin) of its angle and moved by angle addition with the
    trace-time constants of each halving, so nothing in the search calls a trigonometric function. The
    halvings run as a ``lax.scan``: unrolled, XLA fuses the dependent chain into one loop body that
    recomputes each level's inputs for every use, and the search cost 2.3-2.5 times as much. For the
    same reason the measured samples pass an ``optimization_barrier``: computed once, then read by each
    of the updates that choose among them.

    centre, axle: (3, E); radius: (E,). Returns (point (3, E), vertical overlap (E,), ground gradient
    (2, E) at the point).
    """
    dtype = centre.dtype
    up = jnp.zeros_like(axle).at[2].set(1.0)
    down = -unit3(up - dot3(up, axle) * axle)  # straight down within the disc plane
    forward = cross3(axle, -down)

    def measure(point):
        """(vertical overlap, ground gradient (2, ...)) of points (3, ...)."""
        z, g = surface.height_and_gradient(jnp.stack([point[0], point[1]], axis=-1))
        return z - point[2], jnp.moveaxis(g, -1, 0)

    def on_arc(cos, sin):
        """Rim points at the angles (K, E) from straight down (+ forward) given as cos, sin: (3, K, E)."""
        return centre[:, None] + radius * (cos * down[:, None] + sin * forward[:, None])

    _, g_centre = measure(centre)
    n_centre = jnp.stack([-g_centre[0], -g_centre[1], jnp.ones_like(radius)])
    p_normal = centre - radius * unit3(n_centre - dot3(n_centre, axle) * axle)

    angles = np.linspace(-ARC_HALF_SPAN_RAD, ARC_HALF_SPAN_RAD, ARC_SAMPLES)
    sample_cos, sample_sin = jnp.asarray(np.cos(angles), dtype), jnp.asarray(np.sin(angles), dtype)
    samples = jax.lax.optimization_barrier(measure(on_arc(sample_cos[:, None], sample_sin[:, None]))[0])
    deepest = jnp.argmax(samples, axis=0)
    half_steps = 2.0 * ARC_HALF_SPAN_RAD / (ARC_SAMPLES - 1) / 2.0 ** np.arange(1, ARC_REFINEMENTS + 1)

    def halve(carry, cos_sin_step):
        """One bracket halving: measure both neighbours at +-h and move to the deeper of the three."""
        cos, sin, best, *_ = carry
        cos_h, sin_h = cos_sin_step[0], cos_sin_step[1]
        cos_lo, sin_lo = rotate_on_arc(cos, sin, cos_h, -sin_h)
        cos_hi, sin_hi = rotate_on_arc(cos, sin, cos_h, sin_h)
        lo_hi = measure(on_arc(jnp.stack([cos_lo, cos_hi]), jnp.stack([sin_lo, sin_hi])))[0]
        lo_hi = jax.lax.optimization_barrier(lo_hi)
        lo, hi = lo_hi[0], lo_hi[1]
        to_lo = (lo > best) & (lo >= hi)
        to_hi = ~to_lo & (hi > best)
        moved = (
            jnp.where(to_lo, cos_lo, jnp.where(to_hi, cos_hi, cos)),
            jnp.where(to_lo, sin_lo, jnp.where(to_hi, sin_hi, sin)),
            jnp.maximum(best, jnp.maximum(lo, hi)),
        )
        # the last bracket (its centre and ends), for the parabolic step
        return (*moved, cos, sin, lo, hi, lo - 2.0 * best + hi), None

    steps = jnp.asarray(np.stack([np.cos(half_steps), np.sin(half_steps)], axis=1), dtype)
    zero = jnp.zeros_like(radius)
    start = (sample_cos[deepest], sample_sin[deepest], jnp.max(samples, axis=0), zero, zero, zero, zero, zero)
    (cos, sin, _, cos_c, sin_c, lo, hi, curvature), _ = jax.lax.scan(halve, start, steps)
    h = float(half_steps[-1])
    step = jnp.where(curvature < 0.0, 0.5 * h * (lo - hi) / jnp.minimum(curvature, -1e-12), 0.0)
    step = jnp.clip(step, -h, h)
    # |step| <= 2 deg: cos and sin of it by their Taylor series to 1e-10
    step_sq = step * step
    cos_v, sin_v = rotate_on_arc(
        cos_c, sin_c, 1.0 - step_sq * (0.5 - step_sq / 24.0), step * (1.0 - step_sq / 6.0)
    )
    arc = on_arc(jnp.stack([cos, cos_v]), jnp.stack([sin, sin_v]))
    candidates = jnp.concatenate([p_normal[:, None], arc], axis=1)
    overlap, grad = measure(candidates)  # (3 candidates, E), (2, 3, E)
    chosen = jnp.arange(3)[:, None] == jnp.argmax(overlap, axis=0)  # (3, E) one-hot

    def choose(x):
        return jnp.sum(jnp.where(chosen, x, 0.0), axis=-2)

    return choose(candidates), choose(overlap), choose(grad)


def contact_forces(
    params: VehicleParams,
    geometry: VehicleGeometry,
    surface: PitShape | InclinedPlane,
    centre: jax.Array,
    axle: jax.Array,
    velocity: jax.Array,
    omega: jax.Array,
    spin: jax.Array,
    mu: jax.Array,
    soil_view: jax.Array,
    tuning: VehicleTuning | None = None,
) -> ContactOutput:
    """Forces of every slice.

    Vectors are component-first, shape (3, E) (x, y, z rows): vmapped over machines every operation is
    then a contiguous elementwise one, about three times faster than (E, 3) rows of 3-vectors.

    centre: disc centres; axle: unit axle directions (left); velocity, omega: velocity at the disc centre
    and angular velocity of the carrying body; spin: spin of each slice's wheel (rad/s, forward rolling
    positive); mu: mu_eff per slice; soil_view: (2, 5, E) each slice's view of the machine's rut map
    (:func:`mudpit.vehicle.soil.soil_view`; not read with the mud model off). ``geometry`` is
    ``vehicle_geometry(params)``; ``tuning`` the soil knobs (default: those of ``params``).
    """
    layout = geometry.layout
    radius = jnp.asarray(layout.radius, centre.dtype)
    p, overlap, grad = deepest_disc_point(surface, centre, axle, radius)
    n = jnp.stack([-grad[0], -grad[1], jnp.ones_like(overlap)])
    n = n / jnp.sqrt(dot3(n, n))
    depth = overlap * n[2]  # penetration along the normal (the local surface as its tangent plane)
    in_contact = depth > 0.0
    sinkage = jnp.maximum(depth, 0.0)

    t = unit3(cross3(axle, n))
    lat = cross3(n, t)
    v = velocity + cross3(omega, p - centre)
    v_n, v_x, v_y = dot3(v, n), dot3(v, t), dot3(v, lat)

    # The slice's view of the rut map (under it, and one cell beyond its patch ahead, behind, left and
    # right), each as (floor, dug): the column there starts at the dug depth and has been pressed
    # floor - dug into it. Normal force: on the virgin curve or the reload line of the column under
    # the slice, into which it reaches by its sinkage less the dug depth.
    static = layout.static_load
    if params.mud:
        floor, dug = soil_view[0], soil_view[1]  # (5, E) each
        pressed = jnp.maximum(floor - dug, 0.0)
        into = jnp.maximum(sinkage - dug, 0.0)  # (5, E): how deep the slice reaches into each column
        tuning = vehicle_tuning(params) if tuning is None else tuning
        scale = soil_moduli_scale(params, tuning, mu, depth_fraction(surface, p[2] + overlap))
        f_elastic = soil_normal_force(
            params,
            into[UNDER],
            pressed[UNDER],
            layout.slice_width,
            layout.wheel_width,
            layout.radius,
            scale,
            tuning.unload_modulus_au,
        )
        # Secant stiffness at the static load scales as moduli_scale^(1/(n + 1/2)); damping as its root.
        k_eff = soil_stiffness_at_static_load(params, layout) * scale ** (1.0 / (params.soil.n + 0.5))
        zeta = params.soil.damping_ratio
    else:
        k_eff = np.where(
            layout.wheel == 0,
            params.rigid.drum_stiffness_npm / params.drum_slices,
            params.rigid.tyre_stiffness_npm / params.tyre_slices,
        )
        f_elastic = k_eff * sinkage
        zeta = params.rigid.damping_ratio
    c_n = (2.0 * zeta * jnp.sqrt(k_eff * static / G)).astype(centre.dtype)
    f_n = jnp.where(f_elastic > 0.0, jnp.maximum(f_elastic - c_n * v_n, 0.0), 0.0)

    # Tangential force: saturating in the combined slip, inside the friction circle mu F_n.
    tr = params.traction
    roll = spin * radius
    v_ref = jnp.maximum(jnp.maximum(jnp.abs(v_x), jnp.abs(roll)), tr.v_eps_mps)
    s_x = (v_x - roll) / v_ref
    s_y = v_y / v_ref
    s = jnp.sqrt(s_x**2 + s_y**2 + 1e-12)
    e_s = jnp.exp(-s / tr.slip_scale)
    g_s = 1.0 - e_s
    limit = mu * f_n
    f_x = -limit * g_s * s_x / s
    f_y = -limit * g_s * s_y / s
    cos2 = s_x**2 / s**2
    dfx_dsx = -limit * (e_s / tr.slip_scale * cos2 + g_s / s * (1.0 - cos2))
    dfy_dsy = -limit * (e_s / tr.slip_scale * (1.0 - cos2) + g_s / s * cos2)
    spin_torque = -f_x * radius
    spin_stiffness = -(radius**2) * dfx_dsx / v_ref

    # Motion resistance, only under load, for the rut ahead of the patch in its direction of travel: the
    # work of pressing the column there from its state down to the slice's reach into it (a slice in
    # its own dug hole faces the hole's undug wall); bulldozing of the soil beside it, for the part of
    # the slice's sinkage standing above the soil's surface there (the drum's inner slices move sideways
    # inside the drum's own rut: only its end faces push). Both are reactions up to their bounds
    # (stick_damping), implicit in the velocity update.
    if params.mud:
        r_ahead, r_behind = (
            rut_compaction_resistance(
                params, compaction_resistance(params, f_n, into[k], radius), into[k], pressed[k]
            )
            for k in (AHEAD, BEHIND)
        )
        face_left, face_right = (sinkage - floor[k] for k in (LEFT, RIGHT))
        b_left = bulldozing_resistance(params, face_left, submerged_chord(face_left, radius))
        b_right = bulldozing_resistance(params, face_right, submerged_chord(face_right, radius))
    else:
        r_ahead = r_behind = params.rigid.rolling_resistance * f_n
        b_left = b_right = jnp.zeros_like(f_n)
    resistance = jnp.where(v_x >= 0.0, r_ahead, r_behind)
    bulldozing = jnp.where(v_y >= 0.0, b_left, b_right)
    c_res = stick_damping(resistance, v_x, tr.stick_speed_mps)
    c_bull = stick_damping(bulldozing, v_y, tr.stick_speed_mps)

    force = f_n * n + (f_x - c_res * v_x) * t + (f_y - c_bull * v_y) * lat
    slip = -s_x
    if params.mud:
        z_load = bekker_sinkage(
            params, f_elastic, layout.slice_width, layout.wheel_width, layout.radius, scale
        )
        dig_target = slip_dig_depth(z_load, jnp.abs(slip))
        dig_rate = jnp.maximum(jnp.abs(roll), jnp.abs(v_x)) / params.soil.dig_length_m
    else:
        dig_target = dig_rate = jnp.zeros_like(depth)
    return ContactOutput(
        force=force,
        point=p,
        spin_torque=spin_torque,
        spin_stiffness=spin_stiffness,
        normal_force=f_n,
        tangential_force=jnp.stack([f_x, f_y]),
        slip=slip,
        slip_angle_tan=v_y / jnp.maximum(jnp.abs(v_x), tr.v_eps_mps),
        sinkage=sinkage,
        dig_target=dig_target,
        dig_rate=dig_rate,
        in_contact=in_contact,
        frame=jnp.stack([t, lat]),
        damping=jnp.stack([-dfx_dsx / v_ref, -dfy_dsy / v_ref]),
        resistance=resistance,
        resistance_damping=jnp.stack([c_res, c_bull]),
    )
