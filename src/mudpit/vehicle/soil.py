"""The soil as state that lives in the world: a rut map per machine, and the laws that read it.

After Project Chrono's SCM (Soil Contact Model; ``SCMTerrain.cpp``, Krenn & Hirzinger), restricted to what
a rigid-wheel slice model needs (docs/design.md §3, "The rut is a place"):

* **Kept.** Plastic sinkage kept per grid node after the wheel has passed, and SCM's per-node elastic
  unload/reload: SCM tries sigma = K_e (z - z_plastic) and, where that exceeds the node's yield pressure
  (the Bekker pressure at its deepest sinkage so far), yields along Bekker and moves z_plastic down.
  Here a node keeps the deepest sinkage it has been pressed or dug to, z_max; a slice above it rides
  on the reload line from Bekker's load at z_max (:func:`soil_normal_force`), below it on the virgin
  Bekker curve. Re-travel in a rut is therefore carried at about the rut's depth.
* **Left out.** SCM's ray casting against meshes and its per-node Janosi-Hanamoto shear (traction here
  is the paper's adhesion law, docs/design.md §3); its bulldozing by erosion (moving soil to the rut's
  sides and smoothing it at an angle of repose), which needs per-node heights, flood fills and a
  variable-size domain: the bulldozing *force* of a sunk wheel is Wong's closed form instead
  (:func:`bulldozing_resistance`); and a second map for dug (removed) soil apart from pressed soil: a
  slip-sinkage hole's floor is treated as pressed to its depth (it carries the reload line from
  Bekker's load there, somewhat stiffer than remoulded soil), which keeps one number per node.
* **Added** (SCM gets it from the pressure on an inclined mesh, a slice model must say it): Bekker's
  compaction resistance as the work of deepening the rut, paid only where a slice advances into soil
  shallower than its own sinkage (:func:`rut_compaction_resistance`).

The map: z_max (m, >= 0, below the original surface) on square cells of :data:`CELL_M` over the fixed
world rectangle |x| <= :data:`HALF_X_M`, |y| <= :data:`HALF_Y_M`, which holds every scenario's pit
(a_m <= 5.49 m, b_m <= 5.0 m, centred at the origin) plus :data:`MARGIN_M`. Outside it the soil is
virgin: reads give 0 and writes are dropped, so the validation planes (long manoeuvres far from the
origin) run as before on undisturbed soil. 120 x 110 float32 cells: 52,800 bytes per machine (54 MB
for 1024 machines). Per sub-step the map is only gathered at a few points per slice and scattered
once (a scatter-max of every slice's footprint), so XLA updates it in place; nothing operates on the
whole map.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

#: Cell edge (m). The patches the map must resolve are 0.36-0.38 m long (sqrt(D z0)) and 0.20-0.27 m
#: wide (a tyre or drum slice): 0.1 m gives about four cells along a patch and two to three across, so
#: a rut's edge is placed to a quarter patch; halving it would quadruple the memory for detail below
#: the contact model's own resolution (one force per slice).
CELL_M = 0.1
#: Reach beyond the largest pit (m): the drum's half patch plus one cell of read-ahead (0.29 m), rounded
#: up, so the drum's reads stay on the map until it has left the pit. A machine that has left it (or
#: rear wheels backing out over the rim) meets virgin soil.
MARGIN_M = 0.5
#: Largest semi-axes over the three scenario sets (m); tests check every scenario fits.
LARGEST_PIT_A_M = 5.49
LARGEST_PIT_B_M = 5.0
HALF_X_M = LARGEST_PIT_A_M + MARGIN_M
HALF_Y_M = LARGEST_PIT_B_M + MARGIN_M
NX = int(np.ceil(2.0 * HALF_X_M / CELL_M))
NY = int(np.ceil(2.0 * HALF_Y_M / CELL_M))
#: Lower-left corner of the map (m).
ORIGIN_XY = (-0.5 * NX * CELL_M, -0.5 * NY * CELL_M)
#: Footprint samples along x across each slice's patch: spacing at most a cell (0.38/4, 0.27/3 m), so a
#: patch sliding at most a cell per sub-step leaves no cell of its swept strip unwritten.
FOOTPRINT_ALONG = 4
FOOTPRINT_ACROSS = 3


def empty_soil_map(dtype=jnp.float32) -> jax.Array:
    """Virgin soil: z_max = 0 everywhere, (NY, NX)."""
    return jnp.zeros((NY, NX), dtype)


def _cell_index(ix, iy):
    """Flat index of cell (ix, iy), or NX * NY (out of range: dropped by scatters, filled by gathers)
    off the map. Negative indices are mapped out of range explicitly (JAX would wrap them)."""
    inside = (ix >= 0) & (ix < NX) & (iy >= 0) & (iy < NY)
    return jnp.where(inside, iy * NX + ix, NX * NY)


def soil_depth_at(soil: jax.Array, xy: jax.Array) -> jax.Array:
    """z_max at world points ``xy`` (2, ...): bilinear through the cell centres (continuous, so a force
    read from it does not jump as a point crosses a cell edge); 0 off the map."""
    u = (xy[0] - ORIGIN_XY[0]) / CELL_M - 0.5
    v = (xy[1] - ORIGIN_XY[1]) / CELL_M - 0.5
    i0, j0 = jnp.floor(u), jnp.floor(v)
    fu, fv = u - i0, v - j0
    i0, j0 = i0.astype(jnp.int32), j0.astype(jnp.int32)
    flat = soil.reshape(-1)

    def corner(di, dj):
        return jnp.take(flat, _cell_index(i0 + di, j0 + dj), mode="fill", fill_value=0.0)

    return (1.0 - fv) * ((1.0 - fu) * corner(0, 0) + fu * corner(1, 0)) + fv * (
        (1.0 - fu) * corner(0, 1) + fu * corner(1, 1)
    )


def footprint_points(centre_xy, along_xy, across_xy, length, width):
    """World sample points (2, E, FOOTPRINT_ALONG * FOOTPRINT_ACROSS) covering each slice's patch: a
    ``length`` x ``width`` rectangle centred on ``centre_xy`` (2, E), spanned by the horizontal parts of
    its longitudinal and lateral axes ``along_xy``, ``across_xy`` (2, E); ``length``, ``width``: (E,)."""
    a = (np.arange(FOOTPRINT_ALONG) + 0.5) / FOOTPRINT_ALONG - 0.5
    b = (np.arange(FOOTPRINT_ACROSS) + 0.5) / FOOTPRINT_ACROSS - 0.5
    a, b = np.meshgrid(a, b, indexing="ij")
    along = np.asarray(length)[:, None] * a.reshape(-1)  # (E, K)
    across = np.asarray(width)[:, None] * b.reshape(-1)
    return centre_xy[:, :, None] + along_xy[:, :, None] * along + across_xy[:, :, None] * across


def press_soil(soil: jax.Array, points_xy: jax.Array, depth: jax.Array) -> jax.Array:
    """The map after pressing the cells under ``points_xy`` (2, E, K) to at least ``depth`` (E,): one
    scatter-max (z_max only deepens), points off the map dropped. ``depth`` must be finite."""
    ix = jnp.floor((points_xy[0] - ORIGIN_XY[0]) / CELL_M).astype(jnp.int32)
    iy = jnp.floor((points_xy[1] - ORIGIN_XY[1]) / CELL_M).astype(jnp.int32)
    values = jnp.broadcast_to(depth[:, None], ix.shape)
    flat = soil.reshape(-1).at[_cell_index(ix, iy).reshape(-1)].max(values.reshape(-1), mode="drop")
    return flat.reshape(soil.shape)
