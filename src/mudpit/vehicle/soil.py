"""The soil as state that lives in the world: a rut map per machine, and the laws that read it.

After Project Chrono's SCM (Soil Contact Model; ``SCMTerrain.cpp``, Krenn & Hirzinger), restricted to what
a rigid-wheel slice model needs (docs/design.md §3, "The rut is a place"):

* **Kept.** SCM's two numbers per grid node: how far the surface has gone down for good, and the
  yield pressure its soil has been loaded to (SCM's ``sigma_yield``). SCM tries sigma = K_e (z -
  z_plastic) and, where that exceeds the node's yield pressure, yields along Bekker and moves
  z_plastic down; a wheel re-travelling a rut rides the elastic reload line. Here a node keeps its
  *floor*, the deepest any slice has reached below the original surface there, and its *dug* depth,
  how deep slip has excavated it: soil the tread carried away, which lowers the column without
  compacting it (Lyasko's slip-sinkage). The column under a node starts at the dug depth and has been
  pressed floor - dug into (its yield load is Bekker's load of that sinkage,
  :func:`mudpit.vehicle.contact.soil_normal_force`); a slice at sinkage z below the original surface
  reaches z - dug into it. Pressed and dug must be apart: a hole dug by a spinning drum, recorded as
  pressed, would yield only at Bekker's load of its whole depth (8 times the drum's weight at 4 z0),
  so deepening it under the drum would push the drum up and out of it. Both numbers only deepen, so
  every write is a maximum and a write order does not matter; a dig lowers the column's top into
  its compacted part without moving the floor, and the floor never lies deeper than the radius of
  the slice that pressed it (deeper would bury its axle, outside a disc's model).
* **Left out.** SCM's ray casting against meshes and its per-node Janosi-Hanamoto shear (traction here
  is the paper's adhesion law, docs/design.md §3); its bulldozing by erosion (moving soil to the rut's
  sides and smoothing it at an angle of repose), which needs flood fills and a variable-size domain:
  the bulldozing *force* of a sunk wheel is Wong's closed form instead
  (:func:`mudpit.vehicle.contact.bulldozing_resistance`), and excavated soil vanishes.
* **Added** (SCM gets it from the pressure on an inclined mesh, a slice model must say it): Bekker's
  compaction resistance as the work of deepening the rut, paid only where a slice advances into soil
  shallower than its own sinkage (:func:`mudpit.vehicle.contact.rut_compaction_resistance`).

The map: (floor, dug) (m, >= 0) on square cells of :data:`CELL_M` over the fixed world rectangle
|x| <= :data:`HALF_X_M`, |y| <= :data:`HALF_Y_M`, which holds every scenario's pit (a_m <= 5.49 m,
b_m <= 5.0 m, centred at the origin) plus :data:`MARGIN_M`. Outside it the soil is virgin: reads give 0
and writes are dropped, so the validation planes (long manoeuvres far from the origin) run as before
on undisturbed soil. 120 x 110 cells of two float32 depths and a third number, the epoch the cell was
written in (:data:`EPOCH`; a reset starts a new one instead of clearing the map): 158,400 bytes per
machine (162 MB for 1024 machines).

The map is touched once per control step, not per physics sub-step (:func:`mudpit.vehicle.model.step`):
each slice's footprint is pressed into it at the step's end (one scatter over all slices), and each
slice's *view* of it is read back (:func:`soil_view`): the soil under its contact point and one cell
beyond its patch ahead, behind and to either side. The sub-steps read only their views and keep what
each slice presses and digs in the step beside them. In a 0.1 s step a slice moves at most 0.17 m at
the machine's top speed, under half its patch: its view describes the soil the patch covers and enters
in the step. Gathering and scattering at every 10 ms sub-step instead ran the simulator at 0.38 times
the speed it had without the map (docs/benchmarks.md).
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
#: Footprint samples along x across each slice's patch: spacing at most a cell (0.38/4, 0.27/3 m). The
#: footprint is pressed once per control step, at the slice's pose then; at the machine's top speed
#: (1.67 m/s) a slice travels 0.17 m in a 0.1 s step, under half its patch's length (0.36-0.38 m), so
#: consecutive footprints overlap and leave no cell of its swept strip unwritten.
FOOTPRINT_ALONG = 4
FOOTPRINT_ACROSS = 3


#: The map's three numbers per cell, in its last axis: the floor and dug depths (m), and the epoch they
#: were written in. Only cells of the machine's current epoch count (:func:`soil_depth_at`); older
#: ones read as virgin soil. A reset starts a new epoch instead of clearing the map, which would touch
#: every cell at every step of a batch where any machine might reset.
FLOOR, DUG, EPOCH = 0, 1, 2
#: The probes of a slice's view, in this order: under its contact point, one cell beyond its patch
#: ahead (+t), behind (-t), to its left (+l) and to its right (-l).
UNDER, AHEAD, BEHIND, LEFT, RIGHT = range(5)


def empty_soil_map(dtype=jnp.float32) -> jax.Array:
    """Virgin soil: nothing pressed or dug in epoch 0, (NY, NX, 3) (floor, dug, epoch). Epochs count in
    float32, exact up to 2^24 (16.7 million resets of one machine)."""
    return jnp.zeros((NY, NX, 3), dtype)


def virgin_view(n_slices: int, dtype=jnp.float32) -> jax.Array:
    """The view of ``n_slices`` slices on virgin soil, (2, 5, n_slices) (:func:`soil_view`)."""
    return jnp.zeros((2, 5, n_slices), dtype)


def _cell_index(ix, iy):
    """Flat index of cell (ix, iy), or NX * NY (out of range: dropped by scatters, filled by gathers)
    off the map. Negative indices are mapped out of range explicitly (JAX would wrap them)."""
    inside = (ix >= 0) & (ix < NX) & (iy >= 0) & (iy < NY)
    return jnp.where(inside, iy * NX + ix, NX * NY)


def _cells(soil, index, epoch):
    """(floor, dug) of the cells ``index`` in the last axis, 0 where they were written in an epoch other
    than ``epoch`` or lie off the map."""
    rows = jnp.take(soil.reshape(-1, 3), index, axis=0, mode="fill", fill_value=0.0)
    return jnp.where(rows[..., EPOCH:] == epoch, rows[..., :EPOCH], 0.0)


def soil_depth_at(soil: jax.Array, xy: jax.Array, epoch) -> jax.Array:
    """(floor, dug) of epoch ``epoch`` at world points ``xy`` (2, ...), as (2, ...): bilinear through the
    cell centres (continuous, so a force read from it does not jump as a point crosses a cell edge); 0
    off the map."""
    u = (xy[0] - ORIGIN_XY[0]) / CELL_M - 0.5
    v = (xy[1] - ORIGIN_XY[1]) / CELL_M - 0.5
    i0, j0 = jnp.floor(u), jnp.floor(v)
    fu, fv = (u - i0)[..., None], (v - j0)[..., None]
    i0, j0 = i0.astype(jnp.int32), j0.astype(jnp.int32)

    def corner(di, dj):
        return _cells(soil, _cell_index(i0 + di, j0 + dj), epoch)

    both = (1.0 - fv) * ((1.0 - fu) * corner(0, 0) + fu * corner(1, 0)) + fv * (
        (1.0 - fu) * corner(0, 1) + fu * corner(1, 1)
    )
    return jnp.moveaxis(both, -1, 0)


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


def press_soil(soil: jax.Array, points_xy: jax.Array, depths: jax.Array, epoch) -> jax.Array:
    """The map after pressing and digging the cells under ``points_xy`` (2, E, K) to at least
    ``depths`` (2, E), (floor, dug) of each slice, in epoch ``epoch``; points off the map dropped.
    ``depths`` must be finite.

    The cells written in an older epoch are first set to virgin soil of this one (every duplicate of a
    cell sets the same row, so the order of duplicates does not matter), then one scatter-max writes the
    depths (both numbers only deepen)."""
    ix = jnp.floor((points_xy[0] - ORIGIN_XY[0]) / CELL_M).astype(jnp.int32)
    iy = jnp.floor((points_xy[1] - ORIGIN_XY[1]) / CELL_M).astype(jnp.int32)
    index = _cell_index(ix, iy).reshape(-1)
    current = jnp.concatenate([_cells(soil, index, epoch), jnp.broadcast_to(epoch, (index.size, 1))], -1)
    rows = soil.reshape(-1, 3).at[index].set(current.astype(soil.dtype), mode="drop")
    values = jnp.broadcast_to(depths.T[:, None, :], (*ix.shape, 2)).reshape(-1, 2)
    rows = rows.at[index, :EPOCH].max(values, mode="drop")
    return rows.reshape(soil.shape)


def probe_points(point_xy, along_xy, across_xy, length, width):
    """The world points (2, 5, E) of each slice's view, in the order UNDER, AHEAD, BEHIND, LEFT, RIGHT:
    its contact point ``point_xy`` (2, E), and one cell beyond its patch (``length`` x ``width``, (E,))
    along the horizontal parts of its longitudinal and lateral axes ``along_xy``, ``across_xy`` (2, E)."""
    reach_t = (0.5 * np.asarray(length) + CELL_M) * along_xy
    reach_l = (0.5 * np.asarray(width) + CELL_M) * across_xy
    return jnp.stack(
        [point_xy, point_xy + reach_t, point_xy - reach_t, point_xy + reach_l, point_xy - reach_l], axis=1
    )


def soil_view(soil: jax.Array, epoch, point_xy, along_xy, across_xy, length, width) -> jax.Array:
    """Each slice's view of the map in epoch ``epoch``, (2, 5, E): (floor, dug) at its
    :func:`probe_points`."""
    return soil_depth_at(soil, probe_points(point_xy, along_xy, across_xy, length, width), epoch)
