"""The paper's Tables 1-3: the roller's published masses, geometry and hydraulics.

Data only, in SI units, with no behaviour, so that every layer (the terrain's interference check as well
as the vehicle model) reads the same numbers. Longitudinal positions are measured from the central
articulation joint, positive forward for the front frame and drum, positive rearward for the rear frame
and rear wheels, exactly as the tables print them. Everything the paper does not give lives in
``mudpit.vehicle.params`` with its reason.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FrameTable:
    """One row block of Table 1 (front or rear frame)."""

    mass_kg: float
    cg_height_m: float  # above ground, machine standing on flat ground
    cg_longitudinal_m: float  # from the articulation joint (forward for front, rearward for rear)
    cg_lateral_m: float
    inertia_xx_kgm2: float  # roll
    inertia_yy_kgm2: float  # pitch
    inertia_zz_kgm2: float  # yaw


@dataclass(frozen=True)
class WheelTable:
    """One row block of Table 3 (drum or one rear wheel assembly)."""

    diameter_m: float
    width_m: float
    mass_kg: float
    cg_height_m: float
    cg_longitudinal_m: float  # from the articulation joint
    cg_lateral_m: float

    @property
    def radius_m(self) -> float:
        return 0.5 * self.diameter_m


@dataclass(frozen=True)
class SteeringHydraulicsTable:
    """Table 2: the hydraulic steering subsystem."""

    pump_displacement_cc_per_rev: tuple[float, float] = (80.0, 500.0)
    inlet_pressure_pa: float = 20e6
    cylinder_stroke_m: float = 0.455
    cylinder_bore_m: float = 0.100
    rod_travel_m: float = 0.265
    rod_diameter_m: float = 0.0573
    line_inner_diameter_m: float = 0.024


FRONT_FRAME = FrameTable(
    mass_kg=5200.0,
    cg_height_m=0.780,
    cg_longitudinal_m=1.425,
    cg_lateral_m=0.0,
    inertia_xx_kgm2=1841.0,
    inertia_yy_kgm2=2358.0,
    inertia_zz_kgm2=3695.0,
)
REAR_FRAME = FrameTable(
    mass_kg=6750.0,
    cg_height_m=0.880,
    cg_longitudinal_m=1.530,
    cg_lateral_m=0.0,
    inertia_xx_kgm2=2731.0,
    inertia_yy_kgm2=3158.0,
    inertia_zz_kgm2=5233.0,
)
DRUM = WheelTable(
    diameter_m=1.600,
    width_m=2.130,
    mass_kg=9400.0,
    cg_height_m=0.800,
    cg_longitudinal_m=1.500,
    cg_lateral_m=0.0,
)
# Table 3 gives one rear wheel assembly; the track width places the two of them at +-0.99 m.
REAR_WHEEL = WheelTable(
    diameter_m=1.500,
    width_m=0.595,
    mass_kg=650.0,
    cg_height_m=0.750,
    cg_longitudinal_m=1.680,
    cg_lateral_m=0.0,
)
REAR_TRACK_WIDTH_M = 1.980
STEERING_HYDRAULICS = SteeringHydraulicsTable()

#: Drum centre to rear axle, horizontal, on flat ground: 1.500 m + 1.680 m.
WHEELBASE_M = DRUM.cg_longitudinal_m + REAR_WHEEL.cg_longitudinal_m
