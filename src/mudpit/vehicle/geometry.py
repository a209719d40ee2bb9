"""The machine's static geometry, derived once from :class:`VehicleParams` (like Brax's ``sys``).

Everything here is NumPy, fixed for a parameter set and computed at trace time: body masses and inertias,
where the joint, the drum and every contact slice sit relative to the body CGs, static axle loads and
wheel radii. :func:`vehicle_geometry` caches it per (hashable) parameter set; the step derives it once and
hands it to the contact model, the drives and the sensors. The drive limits are not here: they follow the
calibration knobs, which the step takes as data (:mod:`mudpit.vehicle.tuning`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from mudpit.tables import DRUM, REAR_WHEEL
from mudpit.vehicle.params import G, VehicleParams


@dataclass(frozen=True)
class ContactLayout:
    """Static description of the contact slices (one row per slice, drum slices first)."""

    body: np.ndarray  # (E,) 0 front body, 1 rear body
    wheel: np.ndarray  # (E,) 0 drum, 1 rear left, 2 rear right
    centre_joint: np.ndarray  # (E, 3) slice centre in the joint frame (m)
    radius: np.ndarray  # (E,) m
    slice_width: np.ndarray  # (E,) m
    wheel_width: np.ndarray  # (E,) m, the whole drum or tyre (Bekker's k_c / b)
    patch_length: np.ndarray  # (E,) m
    static_load: np.ndarray  # (E,) N, share of the static axle load (for damping)


@dataclass(frozen=True)
class Body:
    """Mass (kg), CG in the joint frame (m) and inertia about the CG in body axes (kg m^2)."""

    mass_kg: float
    cg: np.ndarray  # (3,)
    inertia: np.ndarray  # (3, 3)


@dataclass(frozen=True)
class VehicleGeometry:
    front: Body  # front frame + drum
    rear: Body  # rear frame + both rear wheels
    layout: ContactLayout
    joint_in_front: np.ndarray  # (3,) articulation joint relative to the front CG, body axes
    joint_in_rear: np.ndarray  # (3,) ... relative to the rear CG
    drum_centre_in_front: np.ndarray  # (3,)
    slice_in_body: np.ndarray  # (E, 3) each slice centre relative to its own body's CG
    front_rows: np.ndarray  # (E,) bool, slices on the front body
    wheel_radius: np.ndarray  # (3,) drum, rear left, rear right (m)
    drum_to_joint_m: float  # L_f
    joint_to_rear_axle_m: float  # L_r
    half_track_m: float
    static_axle_loads_n: tuple[float, float]  # drum, rear axle
    drum_ahead_of_cg_m: float  # drum centre ahead of the whole machine's CG, straight (m)
    spin_inertia: np.ndarray  # (3,) kg m^2

    @property
    def drum_slices(self) -> int:
        return int(self.front_rows.sum())


def static_axle_loads(params: VehicleParams) -> tuple[float, float]:
    """Moment balance of both bodies about the rear axle on flat ground: (drum load, rear-axle load), N."""
    mf, cf, _ = params.front_body
    mr, cr, _ = params.rear_body
    x_rear = params.rear_wheel_centres[0, 0]
    wheelbase = params.drum_centre[0] - x_rear
    front = G * (mf * (cf[0] - x_rear) + mr * (cr[0] - x_rear)) / wheelbase
    return float(front), float(G * (mf + mr) - front)


def contact_layout(params: VehicleParams) -> ContactLayout:
    nd, nt = params.drum_slices, params.tyre_slices
    drum_y = (np.arange(nd) + 0.5) / nd * DRUM.width_m - 0.5 * DRUM.width_m
    tyre_y = (np.arange(nt) + 0.5) / nt * REAR_WHEEL.width_m - 0.5 * REAR_WHEEL.width_m
    dc = params.drum_centre
    rc = params.rear_wheel_centres
    lateral = lambda y: np.array([0.0, y, 0.0])  # noqa: E731
    centres = [dc + lateral(y) for y in drum_y]
    centres += [rc[0] + lateral(y) for y in tyre_y] + [rc[1] + lateral(y) for y in tyre_y]
    front_load, rear_load = static_axle_loads(params)
    return ContactLayout(
        body=np.array([0] * nd + [1] * (2 * nt)),
        wheel=np.array([0] * nd + [1] * nt + [2] * nt),
        centre_joint=np.array(centres),
        radius=np.array([DRUM.radius_m] * nd + [REAR_WHEEL.radius_m] * (2 * nt)),
        slice_width=np.array([DRUM.width_m / nd] * nd + [REAR_WHEEL.width_m / nt] * (2 * nt)),
        wheel_width=np.array([DRUM.width_m] * nd + [REAR_WHEEL.width_m] * (2 * nt)),
        patch_length=np.array([params.drum_patch_length_m] * nd + [params.tyre_patch_length_m] * (2 * nt)),
        static_load=np.array([front_load / nd] * nd + [0.5 * rear_load / nt] * (2 * nt)),
    )


@functools.cache
def vehicle_geometry(params: VehicleParams) -> VehicleGeometry:
    front, rear = Body(*params.front_body), Body(*params.rear_body)
    layout = contact_layout(params)
    front_rows = layout.body == 0
    slice_in_body = np.where(
        front_rows[:, None], layout.centre_joint - front.cg, layout.centre_joint - rear.cg
    )
    wheel_radius = np.array([DRUM.radius_m, REAR_WHEEL.radius_m, REAR_WHEEL.radius_m])
    dp = params.drive
    machine_cg_x = (front.mass_kg * front.cg[0] + rear.mass_kg * rear.cg[0]) / (front.mass_kg + rear.mass_kg)
    return VehicleGeometry(
        front=front,
        rear=rear,
        layout=layout,
        joint_in_front=params.joint - front.cg,
        joint_in_rear=params.joint - rear.cg,
        drum_centre_in_front=params.drum_centre - front.cg,
        slice_in_body=slice_in_body,
        front_rows=front_rows,
        wheel_radius=wheel_radius,
        drum_to_joint_m=float(params.drum_centre[0]),
        joint_to_rear_axle_m=float(-params.rear_wheel_centres[0, 0]),
        half_track_m=float(params.rear_wheel_centres[0, 1]),
        static_axle_loads_n=static_axle_loads(params),
        drum_ahead_of_cg_m=float(params.drum_centre[0] - machine_cg_x),
        spin_inertia=np.array([dp.drum_spin_inertia, dp.wheel_spin_inertia, dp.wheel_spin_inertia]),
    )
