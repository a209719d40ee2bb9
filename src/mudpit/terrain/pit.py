"""Parametric mud-pit surface, Eqs. (1)-(4) of the paper (docs/design.md §2).

World frame: x along the long semi-axis ``a_m``, y along the short semi-axis ``b_m``, z up, pit-bottom
centre at the origin. The paper's polar convention is (x, y) = (r_s sin phi_s, r_s cos phi_s), so
``phi_s = atan2(x, y)`` and phi_s = 0 is the +y axis (the steepest wall).

All surface functions are pure JAX over a :class:`PitShape` pytree and broadcast over any leading shape
of query points ``xy[..., 2]``, so they jit and vmap (over points and over scenarios) unchanged.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

#: Default rim-fillet half-width, in units of rho^2 (the squared elliptic radius). The kink of Eq. (1)
#: at the rim (slope 2d/b_m inside, 0 outside) is replaced by a C1 quadratic blend over
#: |rho^2 - 1| < w. With w = 0.04 the blend spans +-2 % of the semi-axis (6 cm either side of a 3 m rim):
#: small against the drum's 1.6 m diameter, large enough that the contact solver never sees a step in
#: the normal. Set 0 for the exact Eq. (1).
DEFAULT_RIM_FILLET = 0.04


@functools.partial(
    jax.tree_util.register_dataclass, data_fields=["depth_m", "a_m", "b_m"], meta_fields=["rim_fillet"]
)
@dataclass(frozen=True)
class PitShape:
    """Geometry of one pit; the lengths may be scalars or arrays (a batch of pits).

    ``rim_fillet`` is a static modelling choice shared by every pit of a run, not a traced value.
    """

    depth_m: jax.Array | float
    a_m: jax.Array | float  # long semi-axis (x)
    b_m: jax.Array | float  # short semi-axis (y)
    rim_fillet: float = DEFAULT_RIM_FILLET

    def height_and_gradient(self, xy: jax.Array) -> tuple[jax.Array, jax.Array]:
        return height_and_gradient(self, xy)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class InclinedPlane:
    """A uniform plane z = grade_x x + grade_y y (validation check 4 of docs/design.md §3)."""

    grade_x: jax.Array | float = 0.0
    grade_y: jax.Array | float = 0.0

    def height_and_gradient(self, xy: jax.Array) -> tuple[jax.Array, jax.Array]:
        x, y = xy[..., 0], xy[..., 1]
        z = self.grade_x * x + self.grade_y * y
        g = jnp.stack([jnp.broadcast_to(self.grade_x, z.shape), jnp.broadcast_to(self.grade_y, z.shape)], -1)
        return z, g.astype(z.dtype)


def check_pit_parameters(depth_m: float, b_m: float, a_m: float | None = None, rim_fillet: float = 0.0):
    """Raise ``ValueError`` naming the parameter when a pit is physically impossible."""
    for name, value in (("depth d", depth_m), ("short semi-axis b_m", b_m)):
        if not (value == value) or value <= 0.0:  # NaN or non-positive
            raise ValueError(f"pit {name} must be a positive number of metres, got {value!r}")
    if a_m is not None and (not (a_m == a_m) or a_m < b_m):
        raise ValueError(f"long semi-axis a_m must be >= b_m = {b_m} m, got {a_m!r}")
    if not (0.0 <= rim_fillet < 0.5):
        raise ValueError(f"rim_fillet must lie in [0, 0.5) (units of rho^2), got {rim_fillet!r}")


def elliptic_radius_sq(pit: PitShape, xy: jax.Array) -> jax.Array:
    """rho^2 = x^2/a_m^2 + y^2/b_m^2 (rho = 1 on the rim ellipse)."""
    x, y = xy[..., 0], xy[..., 1]
    return (x / pit.a_m) ** 2 + (y / pit.b_m) ** 2


def _profile(pit: PitShape, s: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Height z and dz/ds as functions of s = rho^2 - 1, with the C1 rim fillet."""
    d = pit.depth_m
    w = float(pit.rim_fillet)
    w_safe = max(w, 1e-12)
    in_blend = jnp.abs(s) < w
    z_blend = -d * (s - w) ** 2 / (4.0 * w_safe)
    dz_blend = -d * (s - w) / (2.0 * w_safe)
    z = jnp.where(s <= -w, d * s, jnp.where(in_blend, z_blend, 0.0))
    dz = jnp.where(s <= -w, d, jnp.where(in_blend, dz_blend, 0.0))
    # With w = 0 the blend is empty and s = 0 (exactly on the rim) falls to the outside branch z = 0,
    # which Eq. (1) also gives there.
    return z, dz


def height_and_gradient(pit: PitShape, xy: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Height and gradient together (one evaluation of the profile, for the contact hot path)."""
    z, dz_ds = _profile(pit, elliptic_radius_sq(pit, xy) - 1.0)
    x, y = xy[..., 0], xy[..., 1]
    return z, jnp.stack([dz_ds * 2.0 * x / pit.a_m**2, dz_ds * 2.0 * y / pit.b_m**2], axis=-1)


def height(pit: PitShape, xy: jax.Array) -> jax.Array:
    """Surface height, Eq. (1): z = d (rho^2 - 1) inside the rim, 0 outside (m)."""
    z, _ = _profile(pit, elliptic_radius_sq(pit, xy) - 1.0)
    return z


#: Points per block of :func:`height_at_points`.
HOST_POINTS_BLOCK = 1 << 16


def height_at_points(pit: PitShape, xy: np.ndarray) -> np.ndarray:
    """:func:`height` at host points ``xy[..., 2]`` (a raster, a path), as NumPy float32.

    Evaluated eagerly on the points padded to a whole number of blocks: eager JAX compiles each of
    the profile's dozen operations once per array shape, and every bank, figure and path has a shape
    of its own (measured, 13 shapes and 15 s of compiling in one ``mudpit run``). Padded, the shapes
    repeat, and each element is computed by the same operations as without the padding, so the values
    are bit for bit those of ``height`` on the points alone (tested)."""
    flat = np.asarray(xy, dtype=np.float32).reshape(-1, 2)
    n = flat.shape[0]
    padded = np.zeros((max(1, -(-n // HOST_POINTS_BLOCK)) * HOST_POINTS_BLOCK, 2), dtype=np.float32)
    padded[:n] = flat
    return np.asarray(height(pit, jnp.asarray(padded)))[:n].reshape(np.shape(xy)[:-1])


def gradient(pit: PitShape, xy: jax.Array) -> jax.Array:
    """Analytic surface gradient (dz/dx, dz/dy), shape ``xy.shape``; its norm is Eq. (2)."""
    return height_and_gradient(pit, xy)[1]


def normal(pit: PitShape, xy: jax.Array) -> jax.Array:
    """Upward unit surface normal (-dz/dx, -dz/dy, 1)/norm, shape ``xy.shape[:-1] + (3,)``."""
    g = gradient(pit, xy)
    n = jnp.concatenate([-g, jnp.ones_like(g[..., :1])], axis=-1)
    return n / jnp.linalg.norm(n, axis=-1, keepdims=True)


def slope_magnitude(pit: PitShape, xy: jax.Array) -> jax.Array:
    """g_c = |grad z| at the query points (dimensionless, tan of the slope angle)."""
    return jnp.linalg.norm(gradient(pit, xy), axis=-1)


def polar_coordinates(xy: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(r_s, phi_s) with (x, y) = (r_s sin phi_s, r_s cos phi_s); phi_s in (-pi, pi]."""
    x, y = xy[..., 0], xy[..., 1]
    return jnp.hypot(x, y), jnp.arctan2(x, y)


def slope_magnitude_polar(pit: PitShape, r_s: jax.Array, phi_s: jax.Array) -> jax.Array:
    """Eq. (2): g_c = 2 d r_s sqrt(sin^2(phi_s)/a_m^4 + cos^2(phi_s)/b_m^4), inside the rim (no fillet)."""
    return (
        2.0
        * pit.depth_m
        * r_s
        * jnp.sqrt(jnp.sin(phi_s) ** 2 / pit.a_m**4 + jnp.cos(phi_s) ** 2 / pit.b_m**4)
    )


def max_climb_height(pit: PitShape, mu_x: jax.Array | float, phi_s: jax.Array | float) -> jax.Array:
    """Eq. (3): highest elevation above the bottom reachable along azimuth phi_s with traction limit mu_x.

    A point contact climbing a ray of the paraboloid can hold the slope while g_c <= mu_x; the slope grows
    linearly with r_s (Eq. 2), so the climb stops where g_c = mu_x:
    h_max = mu_x^2 (sin^2/a^2 + cos^2/b^2) / (4 d (sin^2/a^4 + cos^2/b^4)).
    """
    s2, c2 = jnp.sin(phi_s) ** 2, jnp.cos(phi_s) ** 2
    num = mu_x**2 * (s2 / pit.a_m**2 + c2 / pit.b_m**2)
    den = 4.0 * pit.depth_m * (s2 / pit.a_m**4 + c2 / pit.b_m**4)
    return num / den


def long_semi_axis(depth_m, mu_base, b_m, kappa_a: float = 1.0):
    """a_m from the traction-feasibility boundary, Eq. (4).

    Along the long axis h_max(+-pi/2) = mu^2 a_m^2 / (4 d) (Eq. 4); requiring h_max >= d gives
    a_m >= 2 d / mu. The paper never prints a_m, so (docs/design.md §2) a_m = max(b_m, kappa_a 2 d / mu_base),
    with kappa_a >= 1 the margin over the boundary. NumPy float64 (scenario construction, not traced).
    """
    if not kappa_a >= 1.0:
        raise ValueError(f"kappa_a must be >= 1 so that Eq. (4) holds, got {kappa_a!r}")
    return np.maximum(
        np.asarray(b_m, float), kappa_a * 2.0 * np.asarray(depth_m, float) / np.asarray(mu_base)
    )
