import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mudpit.terrain.pit import InclinedPlane
from mudpit.vehicle.contact import (
    bekker_compaction_resistance,
    bekker_normal_force,
    contact_forces,
    contact_layout,
    lyasko_slip_sinkage_factor,
    static_axle_loads,
)
from mudpit.vehicle.params import VehicleParams

P = VehicleParams()


def test_layout_resolves_the_drum_into_slices_and_tyres_into_patches():
    lay = contact_layout(P)
    assert (lay.wheel == 0).sum() >= 8 and (lay.wheel == 1).sum() >= 2
    np.testing.assert_allclose(lay.slice_width[lay.wheel == 0].sum(), 2.13)
    np.testing.assert_allclose(lay.slice_width[lay.wheel == 1].sum(), 0.595)


def test_bekker_formulas_by_hand():
    # n = 0.5: W = (2.5/3) b (k_c/b_w + k_phi) sqrt(D) z; R_c = b (k_c/b_w + k_phi) z^1.5 / 1.5
    k = 13.19e3 / 2.13 + 692.15e3
    assert float(bekker_normal_force(P, 0.09, 2.13, 2.13, 0.8)) == pytest.approx(
        2.5 / 3 * 2.13 * k * np.sqrt(1.6) * 0.09
    )
    assert float(bekker_compaction_resistance(P, 0.09, 2.13, 2.13)) == pytest.approx(
        2.13 * k * 0.09**1.5 / 1.5
    )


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
        c = contact_forces(params, InclinedPlane(0.0, 0.1), centre, axle, vel, omega, spin, mu, jnp.zeros(e))
        ft = np.linalg.norm(np.asarray(c.tangential_force), axis=0)
        assert np.all(ft <= np.asarray(mu * c.normal_force) * (1 + 1e-5) + 1e-3)
        assert np.all(np.asarray(c.normal_force) >= 0.0)


def test_settled_drum_sinks_to_bekker_static_sinkage():
    from mudpit.experiments.simulate import constant_commands, rollout, settled, uniform_terrain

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
                    InclinedPlane(0.0, 0.0),
                    jnp.stack([jnp.zeros(e), jnp.zeros(e), jnp.asarray(lay.radius) - z]),
                    jnp.tile(jnp.array([[0.0], [1.0], [0.0]]), (1, e)),
                    jnp.zeros((3, e)),
                    jnp.zeros((3, e)),
                    jnp.zeros(e),
                    jnp.full(e, 0.5),
                    jnp.zeros(e),
                ).normal_force
            )
        )
    )
    fn = np.asarray(f(jnp.array([0.0, 0.05, 0.1])))
    assert np.all(fn[0] == 0.0) and np.all(fn[2] > fn[1]) and np.all(fn[1] > 0.0)
