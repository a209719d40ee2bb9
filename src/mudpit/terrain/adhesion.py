"""Spatially varying adhesion field mu(x, y) (Section 2.2.2, "Physical properties"; docs/design.md §2).

mu(x, y) = mu_base + gradient(x, y) + noise(x, y):

* the deterministic gradient follows depth: water collects at the bottom, so the perturbation is
  ``-A_grad`` at the pit bottom, ``+A_grad`` on the rim and outside, linear in depth in between;
* the stochastic part is seeded 2-D Perlin noise from FastNoise Lite (a maintained C++ library), whose
  Perlin output lies in [-1, 1], scaled by ``A_noise``;
* ``A_grad + A_noise = A_perlin = 0.03`` bounds the total perturbation (Fig. 5b and the normalisation of
  Eq. 21 both assume it).

The field is rasterised once per scenario onto square cells (piecewise constant, the "terrain cells" that
the paper's contact model aggregates). We store its summed-area table (SAT) of the perturbation, from
which both lookups are exact and O(1) in JAX:

* :func:`patch_mean` - the area-weighted mean adhesion over an axis-aligned rectangle (what the contact
  model calls mu_eff): the integral of a piecewise-constant field is the bilinear interpolation of its
  SAT at the cell corners, exactly;
* :func:`adhesion_at` - a bilinear point lookup through the cell centres.

Beyond the rasterised area both lookups take the nearest edge cells' values (the raster covers the pit
plus the whole machine's reach, so only a machine far outside the pit gets there).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
from pyfastnoiselite.pyfastnoiselite import FastNoiseLite, NoiseType

from mudpit.terrain.pit import PitShape


@dataclass(frozen=True)
class AdhesionConfig:
    """How the adhesion field is built. Defaults are docs/design.md §2's."""

    gradient_amplitude: float = 0.015  # A_grad, adhesion units
    noise_amplitude: float = 0.015  # A_noise, adhesion units
    # Perlin lattice frequency (1/m). 0.4 /m puts lattice nodes 2.5 m apart: patches about the drum's
    # 2.13 m width, several per pit (Fig. 5b shows a handful of blobs across a pit).
    noise_frequency_per_m: float = 0.4
    cell_m: float = 0.1  # raster cell edge (about 0.1 m: docs/design.md §2)
    # Raster reach beyond the rim: wheelbase 3.18 m + half the 2.575 m overall rear width, rounded up, so
    # every contact of a machine whose drum is still inside the pit lies on the raster.
    margin_m: float = 4.5

    def __post_init__(self):
        for name in ("gradient_amplitude", "noise_amplitude"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"AdhesionConfig.{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("noise_frequency_per_m", "cell_m"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"AdhesionConfig.{name} must be > 0, got {getattr(self, name)!r}")
        if not self.margin_m >= 0.0:
            raise ValueError(f"AdhesionConfig.margin_m must be >= 0, got {self.margin_m!r}")

    @property
    def amplitude(self) -> float:
        """A_perlin: the bound on |mu - mu_base|."""
        return self.gradient_amplitude + self.noise_amplitude


#: Adhesion coefficients outside this open interval are refused: no soil-steel pair is below 0 and none
#: of rubber or steel on soil above 1.5.
MU_PHYSICAL_RANGE = (0.0, 1.5)


def check_mu_base(mu_base: float, config: AdhesionConfig = AdhesionConfig()) -> None:
    lo, hi = MU_PHYSICAL_RANGE
    if not (mu_base == mu_base) or mu_base - config.amplitude <= lo or mu_base + config.amplitude >= hi:
        raise ValueError(
            f"nominal adhesion mu_base must keep mu_base +- {config.amplitude} inside ({lo}, {hi}), "
            f"got {mu_base!r}"
        )


@dataclass(frozen=True)
class GridSpec:
    """A raster: ``shape = (ny, nx)`` square cells of ``cell_m``, lower-left corner at ``origin_xy``."""

    origin_xy: tuple[float, float]
    cell_m: float
    shape: tuple[int, int]

    @staticmethod
    def covering(half_x_m: float, half_y_m: float, cell_m: float) -> GridSpec:
        """The smallest centred raster whose cells cover [-half_x, half_x] x [-half_y, half_y]."""
        nx = int(np.ceil(2.0 * half_x_m / cell_m - 1e-9))
        ny = int(np.ceil(2.0 * half_y_m / cell_m - 1e-9))
        return GridSpec((-0.5 * nx * cell_m, -0.5 * ny * cell_m), cell_m, (ny, nx))

    @staticmethod
    def for_pits(a_m, b_m, config: AdhesionConfig) -> GridSpec:
        """One raster that covers every given pit plus ``config.margin_m`` (common shape for a bank)."""
        return GridSpec.covering(
            float(np.max(a_m)) + config.margin_m, float(np.max(b_m)) + config.margin_m, config.cell_m
        )

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """x (nx,) and y (ny,) of the cell centres."""
        ny, nx = self.shape
        x = self.origin_xy[0] + (np.arange(nx) + 0.5) * self.cell_m
        y = self.origin_xy[1] + (np.arange(ny) + 0.5) * self.cell_m
        return x, y


def gradient_perturbation(pit_height_m: np.ndarray, depth_m: float, amplitude: float) -> np.ndarray:
    """Deterministic part: -A at the bottom (z = -d), +A at the rim and outside (z = 0), linear in depth."""
    return amplitude * (1.0 + 2.0 * pit_height_m / depth_m)


def perlin_noise(seed: int, x: np.ndarray, y: np.ndarray, frequency_per_m: float) -> np.ndarray:
    """Seeded 2-D Perlin noise in [-1, 1] on the grid ``x`` (nx,) by ``y`` (ny,); shape (ny, nx)."""
    gen = FastNoiseLite(seed=int(seed))
    gen.noise_type = NoiseType.NoiseType_Perlin
    gen.frequency = float(frequency_per_m)
    xx, yy = np.meshgrid(x, y)
    coords = np.stack([xx.ravel(), yy.ravel()]).astype(np.float32)
    values = np.asarray(gen.gen_from_coords(coords), dtype=np.float64).reshape(xx.shape)
    if np.abs(values).max() > 1.0 + 1e-6:  # FastNoise Lite documents Perlin output in [-1, 1]
        raise RuntimeError("FastNoise Lite returned Perlin noise outside [-1, 1]; the amplitude bound fails")
    return values


def rasterise_perturbation(
    pit: PitShape, noise_seed: int, grid: GridSpec, config: AdhesionConfig = AdhesionConfig()
) -> np.ndarray:
    """Delta mu = mu - mu_base on the cells of ``grid``, shape ``grid.shape``, float64 (NumPy)."""
    from mudpit.terrain.pit import height_at_points  # local: keeps this module's JAX use to the lookups

    x, y = grid.cell_centres()
    xx, yy = np.meshgrid(x, y)
    z = np.asarray(height_at_points(pit, np.stack([xx, yy], axis=-1)), dtype=np.float64)
    grad = gradient_perturbation(z, float(pit.depth_m), config.gradient_amplitude)
    noise = config.noise_amplitude * perlin_noise(noise_seed, x, y, config.noise_frequency_per_m)
    return grad + noise


def summed_area_table(cells: np.ndarray, cell_m: float) -> np.ndarray:
    """Integral of a piecewise-constant field from the lower-left corner to every cell corner.

    ``cells`` has shape (..., ny, nx); the result (..., ny + 1, nx + 1), in field units times m^2, with a
    zero first row and column. Accumulated in float64 so that float32 storage loses nothing that matters.
    """
    sat = np.cumsum(np.cumsum(np.asarray(cells, dtype=np.float64), axis=-1), axis=-2) * cell_m**2
    pad = [(0, 0)] * (sat.ndim - 2) + [(1, 0), (1, 0)]
    return np.pad(sat, pad)


def cells_from_sat(sat: np.ndarray, cell_m: float) -> np.ndarray:
    """Inverse of :func:`summed_area_table` (for plots and checks)."""
    s = np.asarray(sat, dtype=np.float64)
    return (s[..., 1:, 1:] - s[..., :-1, 1:] - s[..., 1:, :-1] + s[..., :-1, :-1]) / cell_m**2


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class AdhesionField:
    """A rasterised field as a JAX pytree: mu = mu_offset + (Delta mu - c), held as a SAT of the bracket.

    ``mu_offset = mu_base + c`` with c the raster mean of Delta mu: removing it keeps the float32 SAT
    small, so single cells read back to about 1e-6 instead of 1e-5.

    ``sat`` holds the tables of a whole scenario bank and ``index`` picks one, so that a vmapped
    environment shares one bank array (vmap ``in_axes=None``) and each lookup is a single gather.

    The raster (origin, cell, table shape) is data, not a compile-time constant, and ``sat`` may be
    padded beyond the table: every lookup clamps to ``table_shape``, never to the array's shape. So
    banks of one size but other pits lower to the same XLA program and share its compilation (see
    :data:`mudpit.terrain.scenarios.BANK_TABLE_SHAPE`). A padded table reads as its unpadded self, bit
    for bit op by op; a compiled program may differ in the last float32 bit, as XLA's fusion of any
    changed program may.
    """

    mu_offset: jax.Array  # ()
    sat: jax.Array  # (n_scenarios, >= ny + 1, >= nx + 1), integral of (Delta mu - c) in m^2
    index: jax.Array  # () int32, which table of ``sat``
    origin_xy: jax.Array  # (2,)
    cell_m: jax.Array  # ()
    table_shape: jax.Array  # (2,) int32: (ny + 1, nx + 1), the part of ``sat`` that holds the table


def centred_sat(perturbation: np.ndarray, cell_m: float) -> tuple[float, np.ndarray]:
    """(c, SAT of Delta mu - c) with c the mean of the raster (see :class:`AdhesionField`)."""
    c = float(np.mean(perturbation))
    return c, summed_area_table(perturbation - c, cell_m)


def make_field(mu_base: float, perturbation: np.ndarray, grid: GridSpec) -> AdhesionField:
    """The field of one scenario (a bank of one)."""
    c, sat = centred_sat(perturbation, grid.cell_m)
    return AdhesionField(
        mu_offset=jnp.float32(mu_base + c),
        sat=jnp.asarray(sat[None], dtype=jnp.float32),
        index=jnp.int32(0),
        origin_xy=jnp.asarray(grid.origin_xy, dtype=jnp.float32),
        cell_m=jnp.float32(grid.cell_m),
        table_shape=jnp.asarray(sat.shape, dtype=jnp.int32),
    )


def _cumulative_integral(field: AdhesionField, u: jax.Array, v: jax.Array) -> jax.Array:
    """Integral of Delta mu over [0, u] x [0, v] in cell units: bilinear interpolation of the SAT (exact)."""
    ny1, nx1 = field.table_shape[0], field.table_shape[1]
    u = jnp.clip(u, 0.0, nx1 - 1.0)
    v = jnp.clip(v, 0.0, ny1 - 1.0)
    j = jnp.clip(jnp.floor(u).astype(jnp.int32), 0, nx1 - 2)
    i = jnp.clip(jnp.floor(v).astype(jnp.int32), 0, ny1 - 2)
    du, dv = u - j, v - i
    s, k = field.sat, field.index
    s00, s01 = s[k, i, j], s[k, i, j + 1]
    s10, s11 = s[k, i + 1, j], s[k, i + 1, j + 1]
    return (1 - dv) * ((1 - du) * s00 + du * s01) + dv * ((1 - du) * s10 + du * s11)


def adhesion_at(field: AdhesionField, xy: jax.Array) -> jax.Array:
    """Bilinear adhesion through the cell centres at points ``xy[..., 2]`` (edge cells hold outside)."""
    ny1, nx1 = field.table_shape[0], field.table_shape[1]
    fu = jnp.clip((xy[..., 0] - field.origin_xy[0]) / field.cell_m - 0.5, 0.0, nx1 - 2.0)
    fv = jnp.clip((xy[..., 1] - field.origin_xy[1]) / field.cell_m - 0.5, 0.0, ny1 - 2.0)
    j0 = jnp.clip(jnp.floor(fu).astype(jnp.int32), 0, jnp.maximum(nx1 - 3, 0))
    i0 = jnp.clip(jnp.floor(fv).astype(jnp.int32), 0, jnp.maximum(ny1 - 3, 0))
    tu, tv = fu - j0, fv - i0
    s, k, h2 = field.sat, field.index, field.cell_m**2

    def cell(i, j):
        return (s[k, i + 1, j + 1] - s[k, i, j + 1] - s[k, i + 1, j] + s[k, i, j]) / h2

    c00, c01, c10, c11 = cell(i0, j0), cell(i0, j0 + 1), cell(i0 + 1, j0), cell(i0 + 1, j0 + 1)
    delta = (1 - tv) * ((1 - tu) * c00 + tu * c01) + tv * ((1 - tu) * c10 + tu * c11)
    return field.mu_offset + delta


def patch_mean(field: AdhesionField, centre_xy: jax.Array, half_extent_xy: jax.Array) -> jax.Array:
    """Area-weighted mean adhesion over the axis-aligned rectangle centre +- half_extent (m).

    The part of the rectangle that lies on the raster is integrated exactly; a rectangle wholly off the
    raster takes the bilinear value at its centre (nearest edge cells).
    """
    inv_h = 1.0 / field.cell_m
    lo = (centre_xy - half_extent_xy - field.origin_xy) * inv_h
    hi = (centre_xy + half_extent_xy - field.origin_xy) * inv_h
    upper = (field.table_shape[::-1] - 1).astype(lo.dtype)  # (nx, ny) in cell units
    lo_c = jnp.clip(lo, 0.0, upper)
    hi_c = jnp.clip(hi, 0.0, upper)
    integral = (
        _cumulative_integral(field, hi_c[..., 0], hi_c[..., 1])
        - _cumulative_integral(field, lo_c[..., 0], hi_c[..., 1])
        - _cumulative_integral(field, hi_c[..., 0], lo_c[..., 1])
        + _cumulative_integral(field, lo_c[..., 0], lo_c[..., 1])
    )
    area = jnp.prod(hi_c - lo_c, axis=-1) * field.cell_m**2
    on_raster = area > 1e-9
    mean_on = field.mu_offset + integral / jnp.where(on_raster, area, 1.0)
    return jnp.where(on_raster, mean_on, adhesion_at(field, centre_xy))
