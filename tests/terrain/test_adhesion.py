import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mudpit.terrain.adhesion import (
    AdhesionConfig,
    GridSpec,
    adhesion_at,
    cells_from_sat,
    check_mu_base,
    make_field,
    patch_mean,
    perlin_noise,
    rasterise_perturbation,
)
from mudpit.terrain.scenarios import BANK_TABLE_SHAPE, SET_NAMES, build_bank, get_scenario, scenario_set

CONFIG = AdhesionConfig()
SCENARIO = get_scenario("extrap-mu0.52-b3.3-d0.60")


@pytest.fixture(scope="module")
def field_and_grid():
    grid = GridSpec.covering(SCENARIO.a_m + CONFIG.margin_m, SCENARIO.b_m + CONFIG.margin_m, CONFIG.cell_m)
    dmu = rasterise_perturbation(SCENARIO.pit, SCENARIO.noise_seed, grid, CONFIG)
    return make_field(SCENARIO.mu_base, dmu, grid), grid, dmu


@pytest.fixture(scope="module")
def interp_bank():
    return build_bank(scenario_set("interp"))


def test_perturbation_stays_within_a_perlin_for_a_whole_set(interp_bank):
    dmu = cells_from_sat(interp_bank.tables(), interp_bank.grid.cell_m)
    dmu += (np.asarray(interp_bank.mu_offset) - np.asarray(interp_bank.mu_base))[:, None, None]
    assert np.abs(dmu).max() <= CONFIG.amplitude + 1e-5
    assert CONFIG.amplitude == pytest.approx(0.03)
    # and it is not degenerate: the field uses a good part of its budget
    assert np.abs(dmu).max() > 0.02


def test_gradient_lowers_the_bottom_and_raises_the_rim():
    no_noise = AdhesionConfig(noise_amplitude=0.0)
    grid = GridSpec.covering(5.0, 5.0, 0.1)
    dmu = rasterise_perturbation(SCENARIO.pit, SCENARIO.noise_seed, grid, no_noise)
    x, y = grid.cell_centres()
    centre = dmu[np.argmin(np.abs(y)), np.argmin(np.abs(x))]
    assert centre == pytest.approx(-no_noise.gradient_amplitude, abs=2e-4)
    assert dmu[0, 0] == pytest.approx(no_noise.gradient_amplitude)  # outside the rim


def test_noise_is_spatially_correlated_at_the_lattice_scale():
    x = np.arange(0.0, 200.0, 0.1)
    n = perlin_noise(7, x, np.array([0.3]), CONFIG.noise_frequency_per_m)[0]
    n = (n - n.mean()) / n.std()

    def corr(lag_m):
        k = round(lag_m / 0.1)
        return float(np.mean(n[:-k] * n[k:]))

    assert corr(0.2) > 0.9  # neighbouring cells move together
    assert corr(0.6) > 0.5  # patches span a contact patch
    assert abs(corr(5.0)) < 0.3  # two lattice spacings (2 x 2.5 m) apart: independent


def test_seed_determines_the_noise():
    x = np.linspace(-3, 3, 40)
    a = perlin_noise(11, x, x, 0.4)
    np.testing.assert_array_equal(a, perlin_noise(11, x, x, 0.4))
    assert np.abs(a - perlin_noise(12, x, x, 0.4)).max() > 0.1


def test_patch_mean_equals_brute_force_mean(field_and_grid):
    field, grid, dmu = field_and_grid
    rng = np.random.default_rng(1)
    centres = rng.uniform(-4.0, 4.0, size=(25, 2))
    halves = rng.uniform(0.02, 1.2, size=(25, 2))
    got = np.asarray(patch_mean(field, jnp.asarray(centres), jnp.asarray(halves)))
    x0, y0 = grid.origin_xy
    for c, h, g in zip(centres, halves, got, strict=True):
        # sample the piecewise-constant cells on a fine lattice inside the rectangle
        xs = np.linspace(c[0] - h[0], c[0] + h[0], 801)[:-1] + h[0] / 800
        ys = np.linspace(c[1] - h[1], c[1] + h[1], 801)[:-1] + h[1] / 800
        j = np.floor((xs - x0) / grid.cell_m).astype(int)
        i = np.floor((ys - y0) / grid.cell_m).astype(int)
        brute = SCENARIO.mu_base + dmu[np.ix_(i, j)].mean()
        assert g == pytest.approx(brute, abs=2e-4)


def test_patch_mean_of_one_cell_is_that_cell(field_and_grid):
    field, grid, dmu = field_and_grid
    x, y = grid.cell_centres()
    got = patch_mean(field, jnp.array([x[17], y[40]]), jnp.array([0.05, 0.05]))
    assert float(got) == pytest.approx(SCENARIO.mu_base + dmu[40, 17], abs=1e-5)


def test_bilinear_lookup_hits_cell_centres_and_interpolates(field_and_grid):
    field, grid, dmu = field_and_grid
    x, y = grid.cell_centres()
    at_centre = adhesion_at(field, jnp.array([[x[30], y[50]], [x[31], y[50]]]))
    np.testing.assert_allclose(np.asarray(at_centre), SCENARIO.mu_base + dmu[50, 30:32], atol=1e-5)
    mid = adhesion_at(field, jnp.array([0.5 * (x[30] + x[31]), y[50]]))
    assert float(mid) == pytest.approx(SCENARIO.mu_base + dmu[50, 30:32].mean(), abs=1e-5)
    far = adhesion_at(field, jnp.array([1e3, 1e3]))  # off the raster: the nearest edge cell
    assert float(far) == pytest.approx(SCENARIO.mu_base + dmu[-1, -1], abs=1e-5)
    off = patch_mean(field, jnp.array([1e3, 1e3]), jnp.array([0.1, 0.1]))
    assert float(off) == pytest.approx(float(far), abs=1e-6)


def test_lookups_jit_and_vmap_over_a_bank(interp_bank):
    idx = jnp.arange(len(interp_bank))
    centre = jnp.zeros((len(interp_bank), 2))
    f = jax.jit(jax.vmap(lambda i, c: patch_mean(interp_bank.field(i), c, jnp.array([0.3, 0.3]))))
    got = np.asarray(f(idx, centre))
    for k in (0, 40, 95):
        single = patch_mean(interp_bank.field(k), jnp.zeros(2), jnp.array([0.3, 0.3]))
        assert got[k] == pytest.approx(float(single), abs=1e-6)
    assert np.all(np.abs(got - np.asarray(interp_bank.mu_base)) <= 0.03 + 1e-6)


def test_bank_table_shape_is_the_raster_of_the_papers_largest_pits():
    every = [s for name in SET_NAMES for s in scenario_set(name)]
    grid = GridSpec.for_pits([s.a_m for s in every], [s.b_m for s in every], CONFIG)
    assert BANK_TABLE_SHAPE == (grid.shape[0] + 1, grid.shape[1] + 1)


def test_a_padded_bank_reads_as_its_own_raster_and_one_size_is_one_program():
    """A bank's tables are padded to BANK_TABLE_SHAPE and its raster is data: lookups read the table
    alone, bit for bit, off-raster points included, and one-pit banks of other pits (other rasters)
    lower to the same program, so that the compilation cache serves them both."""
    bank = build_bank([SCENARIO])
    assert bank.sat.shape[1:] == BANK_TABLE_SHAPE and bank.grid.shape[0] + 1 < BANK_TABLE_SHAPE[0]
    own = make_field(
        SCENARIO.mu_base, rasterise_perturbation(SCENARIO.pit, SCENARIO.noise_seed, bank.grid), bank.grid
    )
    pts = jnp.concatenate(
        [
            jax.random.uniform(jax.random.PRNGKey(0), (300, 2), minval=-9.0, maxval=9.0),
            jnp.array([[1e3, 1e3], [-1e3, 2.0]]),
        ]
    )
    half = jnp.array([0.6, 0.3])
    np.testing.assert_array_equal(adhesion_at(bank.field(0), pts), adhesion_at(own, pts))
    np.testing.assert_array_equal(patch_mean(bank.field(0), pts, half), patch_mean(own, pts, half))
    other = build_bank([get_scenario("train-mu0.35-b1.0-d0.96")])  # the largest raster
    assert other.grid != bank.grid
    program = jax.jit(lambda b, xy: patch_mean(b.field(0), xy, half))
    assert program.lower(bank, pts).as_text() == program.lower(other, pts).as_text()


@pytest.mark.parametrize("mu", [0.0, 0.02, -0.3, 1.49, 2.0, float("nan")])
def test_impossible_adhesion_is_refused(mu):
    with pytest.raises(ValueError, match="mu_base"):
        check_mu_base(mu)


def test_bad_adhesion_config_is_refused():
    with pytest.raises(ValueError, match="cell_m"):
        AdhesionConfig(cell_m=0.0)
    with pytest.raises(ValueError, match="noise_amplitude"):
        AdhesionConfig(noise_amplitude=-0.01)


def test_rasters_are_identical_across_runs_and_machines():
    """Pinned cells of one raster: the noise library, its seeding and our scaling must not drift."""
    s = get_scenario("train-mu0.35-b1.0-d0.08")
    dmu = rasterise_perturbation(s.pit, s.noise_seed, GridSpec.covering(3, 3, 0.1))
    np.testing.assert_allclose(
        dmu[[0, 10, 30, 59], [0, 25, 30, 44]], [0.01994957, 0.01186538, -0.01437212, 0.01936049], atol=1e-7
    )
