import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mudpit.terrain.pit import (
    PitShape,
    check_pit_parameters,
    gradient,
    height,
    long_semi_axis,
    max_climb_height,
    normal,
    polar_coordinates,
    slope_magnitude,
    slope_magnitude_polar,
)
from mudpit.terrain.scenarios import SET_NAMES, scenario_set

EXACT = PitShape(depth_m=0.7, a_m=4.0, b_m=3.3, rim_fillet=0.0)
FILLETED = PitShape(depth_m=0.7, a_m=4.0, b_m=3.3, rim_fillet=0.04)


def test_eq1_centre_rim_outside_and_inside():
    pts = jnp.array([[0.0, 0.0], [0.0, 3.3], [4.0, 0.0], [6.0, 6.0], [1.0, 1.5]])
    z = np.asarray(height(EXACT, pts))
    expected_inside = 0.7 * (1.0**2 / 16.0 + 1.5**2 / 3.3**2 - 1.0)
    np.testing.assert_allclose(z, [-0.7, 0.0, 0.0, 0.0, expected_inside], atol=1e-6)


@pytest.mark.parametrize("pit", [EXACT, FILLETED], ids=["exact", "fillet"])
def test_analytic_gradient_equals_autodiff(pit):
    rng = np.random.default_rng(0)
    pts = rng.uniform([-5.0, -4.5], [5.0, 4.5], size=(400, 2)).astype(np.float32)
    auto = jax.vmap(jax.grad(lambda p: height(pit, p)))(jnp.asarray(pts))
    np.testing.assert_allclose(np.asarray(gradient(pit, jnp.asarray(pts))), np.asarray(auto), atol=1e-5)


def test_eq2_polar_slope_matches_gradient_norm_inside():
    r = jnp.linspace(0.0, 2.9, 30)
    phi = jnp.linspace(-np.pi, np.pi, 30)
    rr, pp = jnp.meshgrid(r, phi)
    xy = jnp.stack([rr * jnp.sin(pp), rr * jnp.cos(pp)], axis=-1)
    np.testing.assert_allclose(
        np.asarray(slope_magnitude(EXACT, xy)), np.asarray(slope_magnitude_polar(EXACT, rr, pp)), rtol=1e-5
    )
    r_back, _ = polar_coordinates(xy[rr > 0])
    np.testing.assert_allclose(np.asarray(r_back), np.asarray(rr[rr > 0]), rtol=1e-5)


def test_normal_is_unit_and_perpendicular_to_the_surface():
    pts = jnp.array([[0.3, 1.2], [-2.0, 2.5], [3.9, 0.1], [8.0, 0.0]])
    n = np.asarray(normal(FILLETED, pts))
    g = np.asarray(gradient(FILLETED, pts))
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, rtol=1e-6)
    for k in range(2):  # tangent vectors e_k + (dz/dx_k) e_z lie in the surface
        t = np.zeros((4, 3))
        t[:, k] = 1.0
        t[:, 2] = g[:, k]
        np.testing.assert_allclose(np.sum(n * t, axis=-1), 0.0, atol=1e-6)
    np.testing.assert_allclose(n[3], [0.0, 0.0, 1.0])


def test_fillet_is_c1_and_only_lowers_the_crest():
    y = jnp.linspace(3.0, 3.6, 2001)
    xy = jnp.stack([jnp.zeros_like(y), y], axis=-1)
    z = np.asarray(height(FILLETED, xy))
    dz = np.asarray(gradient(FILLETED, xy))[:, 1]
    assert np.max(np.abs(np.diff(dz))) < 0.01  # no jump in slope (the exact rim jumps by 2d/b = 0.42)
    assert np.all(z <= np.asarray(height(EXACT, xy)) + 1e-7)
    assert np.max(np.abs(np.diff(np.asarray(gradient(EXACT, xy))[:, 1]))) > 0.4


@pytest.mark.parametrize("phi", [np.pi / 2, -np.pi / 2, 0.0, 0.7])
def test_traction_limited_climb_reaches_eq3(phi):
    """March out along the ray until the slope exceeds the traction limit; the height gained is Eq. (3)."""
    pit = PitShape(depth_m=0.9, a_m=3.0, b_m=2.0, rim_fillet=0.0)  # h_max < d on every azimuth
    mu = 0.4
    r_rim = 1.0 / np.sqrt(np.sin(phi) ** 2 / pit.a_m**2 + np.cos(phi) ** 2 / pit.b_m**2)
    r = np.linspace(0.0, 0.999 * r_rim, 200_001)
    xy = jnp.asarray(np.stack([r * np.sin(phi), r * np.cos(phi)], axis=-1), dtype=jnp.float32)
    climbable = np.asarray(slope_magnitude(pit, xy)) <= mu
    assert not climbable.all()
    stop = np.argmin(climbable)
    climbed = float(height(pit, xy[stop - 1])) + pit.depth_m
    np.testing.assert_allclose(climbed, float(max_climb_height(pit, mu, phi)), rtol=1e-3)


def test_long_axis_is_the_gentlest_ascent():
    phis = jnp.linspace(-np.pi / 2, np.pi / 2, 181)
    h = np.asarray(max_climb_height(EXACT, 0.5, phis))
    assert np.argmax(h) in (0, 180) and abs(np.argmin(h) - 90) <= 0


@pytest.mark.parametrize("set_name", SET_NAMES)
def test_every_scenario_satisfies_eq4(set_name):
    for s in scenario_set(set_name):
        h_long = s.mu_base**2 * s.a_m**2 / (4.0 * s.depth)
        assert h_long >= s.depth * (1 - 1e-12), s.id
        assert s.a_m >= s.b_m and s.traction_feasible
        assert s.a_m == pytest.approx(max(s.b_m, 2.0 * s.depth / s.mu_base))


def test_kappa_a_widens_the_pit_and_must_not_undercut_eq4():
    assert float(long_semi_axis(0.96, 0.35, 1.0, kappa_a=1.5)) == pytest.approx(1.5 * 2 * 0.96 / 0.35)
    with pytest.raises(ValueError, match="kappa_a"):
        long_semi_axis(0.5, 0.5, 1.0, kappa_a=0.9)


@pytest.mark.parametrize(
    "args, match",
    [
        ((0.0, 2.0), "depth"),
        ((-0.1, 2.0), "depth"),
        ((float("nan"), 2.0), "depth"),
        ((0.5, 0.0), "b_m"),
        ((0.5, -1.0), "b_m"),
    ],
)
def test_impossible_pits_are_refused(args, match):
    with pytest.raises(ValueError, match=match):
        check_pit_parameters(*args)


def test_surface_functions_jit_and_vmap_over_pits():
    pits = PitShape(jnp.array([0.3, 0.6]), jnp.array([3.0, 4.0]), jnp.array([2.0, 3.0]), 0.04)
    f = jax.jit(jax.vmap(lambda p: height(p, jnp.zeros((5, 2)))))
    np.testing.assert_allclose(np.asarray(f(pits))[:, 0], [-0.3, -0.6], rtol=1e-6)


def test_height_at_points_is_height_bit_for_bit_at_any_count_of_points():
    """The host evaluation pads the points to whole blocks; every value is still height's own."""
    import jax.numpy as jnp
    import numpy as np

    from mudpit.terrain.pit import HOST_POINTS_BLOCK, PitShape, height, height_at_points

    pit = PitShape(depth_m=0.7, a_m=4.1, b_m=3.3)
    rng = np.random.default_rng(0)
    for shape in [(1, 2), (37, 2), (61, 83, 2), (HOST_POINTS_BLOCK + 5, 2)]:
        xy = rng.uniform(-6.0, 6.0, shape)
        got = height_at_points(pit, xy)
        assert got.shape == shape[:-1] and got.dtype == np.float32
        np.testing.assert_array_equal(got, np.asarray(height(pit, jnp.asarray(xy, jnp.float32))))
