"""Geometric no-interference boundary, Eq. (5) and Fig. 6 (docs/design.md §2).

The paper prints Eq. (5) garbled; read literally it is d_max = b_m^2 / (4.066 b_m - 3.42), which is not
even monotone in b_m. We compute the boundary from the machine itself instead: the roller climbs the
steepest wall (short axis, phi_s = 0) in its pitch plane, drum and rear wheels resting on the pit profile
of Eq. (1), and the bottom of the articulation joint must stay above the ground while the joint passes
the convex rim crest (inside the bowl the ground is concave and always clears). ``d_max(b_m)`` is the
deepest pit for which it does, found by bisection on d.

Only Table 1/3 geometry enters, plus one value the paper does not give, the joint's ground clearance.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from mudpit.tables import DRUM, REAR_WHEEL

#: Ground clearance under the articulation joint on flat ground (m). Not in the paper. 20-t-class
#: single-drum rollers list 0.43-0.52 m under the articulation in their spec sheets; we take 0.45 m.
ARTICULATION_GROUND_CLEARANCE_M = 0.45


@dataclass(frozen=True)
class PitchPlaneGeometry:
    """The side view of the roller that the check needs (m), defaults from Tables 1 and 3."""

    drum_radius_m: float = DRUM.radius_m
    rear_radius_m: float = REAR_WHEEL.radius_m
    joint_to_drum_m: float = DRUM.cg_longitudinal_m
    joint_to_rear_axle_m: float = REAR_WHEEL.cg_longitudinal_m
    joint_clearance_m: float = ARTICULATION_GROUND_CLEARANCE_M


def printed_formula_d_max(b_m):
    """The garbled Eq. (5) as printed, d_max = b_m^2 / (4.066 b_m - 3.42), for comparison only."""
    b = np.asarray(b_m, dtype=np.float64)
    return b**2 / (4.066 * b - 3.42)


def _profile_z(y: np.ndarray, depth_m, b_m) -> np.ndarray:
    """Eq. (1) along the short axis (x = 0), exact (no fillet: the constraint is about the sharp rim);
    ``depth_m`` and ``b_m`` broadcast against ``y``."""
    return np.where(np.abs(y) < b_m, depth_m * (y**2 / b_m**2 - 1.0), 0.0)


def _resting_centre_height(yc: np.ndarray, radius: float, depth_m, b_m) -> np.ndarray:
    """Height of a wheel centre at horizontal positions ``yc`` (pits, positions) resting on the profile
    (highest touch); ``depth_m`` and ``b_m`` are (pits, 1)."""
    t = np.linspace(-radius, radius, 41)
    y = yc[..., None] + t
    z = _profile_z(y, depth_m[..., None], b_m[..., None])
    return np.max(z + np.sqrt(np.maximum(radius**2 - t**2, 0.0)), axis=-1)


def _joint_clearances(depth_m: np.ndarray, b_m: np.ndarray, geom: PitchPlaneGeometry) -> np.ndarray:
    """:func:`min_joint_clearance` of every pit of the 1-D arrays ``depth_m`` and ``b_m`` at once."""
    rf, rr = geom.drum_radius_m, geom.rear_radius_m
    lf, lr = geom.joint_to_drum_m, geom.joint_to_rear_axle_m
    d, b = depth_m[:, None], b_m[:, None]  # (pits, 1) against (pits, positions)
    # Body-frame offsets (forward, up) from the rear axle centre, machine level on flat ground.
    to_drum = np.array([lf + lr, rf - rr])
    to_joint = np.array([lr, geom.joint_clearance_m - rr])
    # Drum positions from "joint just inside the rim" to "rear wheel on the crest": the joint sweeps it.
    y_drum = b + np.linspace(lf - lr - 0.5, lf + lr + 0.5, 161)
    z_drum = _resting_centre_height(y_drum, rf, d, b)
    # Pitch theta (nose up > 0) such that the rear wheel rests too: bisection, vectorised over positions.
    lo = np.full_like(y_drum, -0.8)
    hi = np.full_like(y_drum, 0.8)

    def rear_gap(theta):
        c, s = np.cos(theta), np.sin(theta)
        yr = y_drum - (c * to_drum[0] - s * to_drum[1])
        zr = z_drum - (s * to_drum[0] + c * to_drum[1])
        return zr - _resting_centre_height(yr, rr, d, b), yr, zr

    for _ in range(30):  # gap decreases as the nose pitches up (rear sinks): monotone in theta
        mid = 0.5 * (lo + hi)
        gap, _, _ = rear_gap(mid)
        lo = np.where(gap > 0, mid, lo)
        hi = np.where(gap > 0, hi, mid)
    theta = 0.5 * (lo + hi)
    _, yr, zr = rear_gap(theta)
    c, s = np.cos(theta), np.sin(theta)
    yj = yr + c * to_joint[0] - s * to_joint[1]
    zj = zr + s * to_joint[0] + c * to_joint[1]
    return np.min(zj - _profile_z(yj, d, b), axis=-1)


def min_joint_clearance(depth_m: float, b_m: float, geom: PitchPlaneGeometry = PitchPlaneGeometry()) -> float:
    """Smallest height of the joint's bottom above the ground while the roller climbs out along +y (m)."""
    return float(_joint_clearances(np.array([depth_m], np.float64), np.array([b_m], np.float64), geom)[0])


#: Pits per vectorised block of :func:`joint_clearances` (~14 MB per intermediate array).
CLEARANCE_BLOCK = 256


def joint_clearances(
    depth_m, b_m, geom: PitchPlaneGeometry = PitchPlaneGeometry(), on_block=None
) -> np.ndarray:
    """:func:`min_joint_clearance` of many pits (arrays that broadcast), computed in vectorised blocks
    of :data:`CLEARANCE_BLOCK` pits: ~1 ms a pit, where one call per pit costs 50-100 ms of NumPy
    overhead. ``on_block(done, total)`` is called after each block (a progress bar)."""
    depth, b = (np.ravel(a).astype(np.float64) for a in np.broadcast_arrays(depth_m, b_m))
    out = np.empty(len(depth))
    for start in range(0, len(depth), CLEARANCE_BLOCK):
        end = min(start + CLEARANCE_BLOCK, len(depth))
        out[start:end] = _joint_clearances(depth[start:end], b[start:end], geom)
        if on_block is not None:
            on_block(end, len(depth))
    return out


def interferes(depth_m, b_m, geom: PitchPlaneGeometry = PitchPlaneGeometry(), on_block=None) -> np.ndarray:
    """Whether each pit breaks the geometric no-interference boundary: the joint touches the ground at
    the pit's own depth (the same as ``depth > geometric_d_max(b_m)`` but for the bisection's 0.3 um,
    at one clearance per pit instead of 24)."""
    return joint_clearances(depth_m, b_m, geom, on_block) < 0.0


@functools.lru_cache(maxsize=256)
def geometric_d_max(
    b_m: float, geom: PitchPlaneGeometry = PitchPlaneGeometry(), d_limit: float = 5.0
) -> float:
    """Deepest pit of short semi-axis ``b_m`` whose rim the articulation joint clears (m), Eq. (5)/Fig. 6."""
    if min_joint_clearance(d_limit, b_m, geom) >= 0.0:
        return float("inf")
    lo, hi = 0.0, d_limit
    for _ in range(24):  # 5 m / 2^24: far below a millimetre
        mid = 0.5 * (lo + hi)
        if min_joint_clearance(mid, b_m, geom) >= 0.0:
            lo = mid
        else:
            hi = mid
    return lo
