import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mudpit.terrain.pit import InclinedPlane
from mudpit.terrain.scenarios import get_scenario
from mudpit.vehicle import soil
from mudpit.vehicle.contact import (
    bekker_normal_force,
    contact_forces,
    deepest_disc_point,
    lyasko_slip_sinkage_factor,
)
from mudpit.vehicle.geometry import contact_layout, static_axle_loads, vehicle_geometry
from mudpit.vehicle.params import VehicleParams

P = VehicleParams()


def test_layout_resolves_the_drum_into_slices_and_tyres_into_patches():
    lay = contact_layout(P)
    assert (lay.wheel == 0).sum() >= 8 and (lay.wheel == 1).sum() >= 2
    np.testing.assert_allclose(lay.slice_width[lay.wheel == 0].sum(), 2.13)
    np.testing.assert_allclose(lay.slice_width[lay.wheel == 1].sum(), 0.595)


def test_bekker_normal_force_by_hand():
    # n = 0.5: W = (2.5/3) b (k_c/b_w + k_phi) sqrt(D) z
    k = 13.19e3 / 2.13 + 692.15e3
    assert float(bekker_normal_force(P, 0.09, 2.13, 2.13, 0.8)) == pytest.approx(
        2.5 / 3 * 2.13 * k * np.sqrt(1.6) * 0.09
    )


def _flat_contact(params, depth, soil_view, velocity=None, spin=None, mu=0.5):
    """Every slice of the layout at total sinkage ``depth`` over flat ground, with the view of the rut map
    ``soil_view``."""
    lay = contact_layout(params)
    e = lay.wheel.size
    centre = jnp.stack([jnp.zeros(e), jnp.zeros(e), jnp.asarray(lay.radius - depth, jnp.float32)])
    return contact_forces(
        params,
        vehicle_geometry(params),
        InclinedPlane(0.0, 0.0),
        centre,
        jnp.tile(jnp.array([[0.0], [1.0], [0.0]]), (1, e)),
        jnp.zeros((3, e)) if velocity is None else velocity,
        jnp.zeros((3, e)),
        jnp.zeros(e) if spin is None else spin,
        jnp.full(e, mu),
        soil_view,
    )


def test_no_load_and_no_resistance_above_a_deeper_rut():
    """A slice 20 cm down in a rut pressed to 40 cm stands on the soil's elastic reload line, which the
    rut's own unloading has left 20 cm below it: it carries no load and feels no motion resistance,
    even rolling."""
    lay = contact_layout(P)
    e = lay.wheel.size
    vel = jnp.tile(jnp.array([[1.0], [0.0], [0.0]]), (1, e))
    rut = soil.virgin_view(e).at[soil.FLOOR].set(0.4)  # pressed to 40 cm all around, nothing dug
    c = _flat_contact(P, 0.2, rut, velocity=vel, spin=jnp.asarray(1.0 / lay.radius, jnp.float32))
    assert np.all(np.asarray(c.normal_force) == 0.0) and np.all(np.asarray(c.resistance) == 0.0)
    np.testing.assert_array_equal(np.asarray(c.force), 0.0)


def test_lyasko_slip_sinkage_factor():
    np.testing.assert_allclose(
        np.asarray(lyasko_slip_sinkage_factor(jnp.array([0.0, 0.5, 1.0]))), [1.0, 2.0, 4.0]
    )


@pytest.mark.parametrize("mud", [True, False])
def test_tangential_force_never_leaves_the_friction_circle(mud):
    params = VehicleParams(mud=mud)
    lay = contact_layout(params)
    e = lay.wheel.size
    rng = np.random.default_rng(3)
    mu = jnp.asarray(rng.uniform(0.3, 0.75, e), jnp.float32)
    centre = jnp.asarray(
        np.stack([rng.uniform(-2, 2, e), rng.uniform(-2, 2, e), lay.radius - 0.08]), jnp.float32
    )
    axle = jnp.asarray(np.tile([[0.0], [1.0], [0.0]], (1, e)), jnp.float32)
    for _ in range(20):
        vel = jnp.asarray(rng.normal(0, 2, (3, e)), jnp.float32)
        omega = jnp.asarray(rng.normal(0, 0.5, (3, e)), jnp.float32)
        spin = jnp.asarray(rng.normal(0, 3, e), jnp.float32)
        c = contact_forces(
            params,
            vehicle_geometry(params),
            InclinedPlane(0.0, 0.1),
            centre,
            axle,
            vel,
            omega,
            spin,
            mu,
            soil.virgin_view(e),
        )
        ft = np.linalg.norm(np.asarray(c.tangential_force), axis=0)
        assert np.all(ft <= np.asarray(mu * c.normal_force) * (1 + 1e-5) + 1e-3)
        assert np.all(np.asarray(c.normal_force) >= 0.0)


def test_settled_drum_sinks_to_bekker_static_sinkage():
    from mudpit.experiments.checks.simulate import constant_commands, rollout, settled, uniform_terrain

    terrain = uniform_terrain(0.5)
    _, s = rollout(settled(terrain, P, 0.0), constant_commands(5), terrain, P)
    front, _ = static_axle_loads(P)
    k = 13.19e3 / 2.13 + 692.15e3
    z0 = front / (2.5 / 3 * 2.13 * k * np.sqrt(1.6))  # n = 0.5: W linear in z
    assert float(s.drum_sinkage[-1]) == pytest.approx(z0, rel=0.03)


def test_contact_forces_jit_and_vmap():
    lay = contact_layout(P)
    e = lay.wheel.size
    f = jax.jit(
        jax.vmap(
            lambda z: (
                contact_forces(
                    P,
                    vehicle_geometry(P),
                    InclinedPlane(0.0, 0.0),
                    jnp.stack([jnp.zeros(e), jnp.zeros(e), jnp.asarray(lay.radius) - z]),
                    jnp.tile(jnp.array([[0.0], [1.0], [0.0]]), (1, e)),
                    jnp.zeros((3, e)),
                    jnp.zeros((3, e)),
                    jnp.zeros(e),
                    jnp.full(e, 0.5),
                    soil.virgin_view(e),
                ).normal_force
            )
        )
    )
    fn = np.asarray(f(jnp.array([0.0, 0.05, 0.1])))
    assert np.all(fn[0] == 0.0) and np.all(fn[2] > fn[1]) and np.all(fn[1] > 0.0)


def _rim_sweep(scenario_id, true_overlap=0.02, n=61):
    """Drum slices (R 0.8 m, heading +y) swept across the rim of a pit along its short axis, each held at
    ``true_overlap`` of vertical overlap found by brute force over its circle (20,001 rim points)."""
    sc = get_scenario(scenario_id)
    radius = contact_layout(P).radius[0]
    y = np.linspace(sc.b_m - 1.2, sc.b_m + 0.8, n)
    theta = np.linspace(-np.pi / 2, np.pi / 2, 20001)
    rim_y = y[:, None] + radius * np.sin(theta)
    z, _ = sc.pit.height_and_gradient(jnp.asarray(np.stack([np.zeros_like(rim_y), rim_y], -1), jnp.float32))
    centre_z = np.max(np.asarray(z, np.float64) + radius * np.cos(theta), axis=1) - true_overlap
    centre = jnp.asarray(np.stack([np.zeros(n), y, centre_z]), jnp.float32)
    axle = jnp.tile(jnp.array([[-1.0], [0.0], [0.0]]), (1, n))  # heading +y: the axle (left) is -x
    return sc, centre, axle, jnp.full(n, radius, jnp.float32)


@pytest.mark.parametrize(
    "scenario_id, tolerance", [("extrap-mu0.52-b3.3-d1.00", 0.0002), ("train-mu0.35-b1.0-d0.96", 0.0015)]
)
def test_disc_contact_finds_the_true_overlap_across_a_pit_rim(scenario_id, tolerance):
    """At the rim lip a tangent plane extrapolated from one point to another read 5-9 cm for a true 2 cm
    overlap (and 5x the normal force); the arc search reports the true overlap everywhere, from inside
    the pit over the rim to the flat beyond it, and never more. The b_m 1.0 m pit has the sharpest rim
    of the scenario sets (a 62 deg wall)."""
    sc, centre, axle, radius = _rim_sweep(scenario_id)
    _, overlap, _ = deepest_disc_point(sc.pit, centre, axle, radius)
    overlap = np.asarray(overlap)
    assert overlap.max() <= 0.02 + 1e-5
    assert overlap.min() >= 0.02 - tolerance


def test_rim_sweep_reports_about_2cm_and_the_flat_ground_force():
    """Through contact_forces, the drum slices of the sweep over extrap-mu0.52-b3.3-d1.00 report a
    sinkage of about 2 cm (the normal projection of the 2 cm vertical overlap on the wall's slope of at
    most 0.61, so >= 1.7 cm) and never more normal force than 2 cm on flat ground."""
    sc, centre, axle, _ = _rim_sweep("extrap-mu0.52-b3.3-d1.00")
    lay = contact_layout(P)
    e, n = lay.wheel.size, centre.shape[1]
    drum = lay.wheel == 0

    def one(c, a):
        return contact_forces(
            P,
            vehicle_geometry(P),
            sc.pit,
            jnp.broadcast_to(c[:, None], (3, e)),
            jnp.broadcast_to(a[:, None], (3, e)),
            jnp.zeros((3, e)),
            jnp.zeros((3, e)),
            jnp.zeros(e),
            jnp.full(e, 0.52),
            soil.virgin_view(e),
        )

    out = jax.vmap(one, in_axes=(1, 1))(centre, axle)
    sinkage = np.asarray(out.sinkage)[:, drum]
    fn = np.asarray(out.normal_force)[:, drum].sum(1)
    flat = _flat_contact(P, 0.02, soil.virgin_view(e))
    fn_flat = float(np.asarray(flat.normal_force)[drum].sum())
    assert sinkage.shape == (n, drum.sum())
    assert sinkage.min() >= 0.017 and sinkage.max() <= 0.02 + 1e-5
    assert fn.max() <= 1.001 * fn_flat
