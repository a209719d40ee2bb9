"""The fit's targets (the cells of Tables 7-8) and its knobs: bounded physical parameters of the vehicle,
mapped to and from the unit cube the optimiser searches."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from mudpit.tables import DEPTHS, PAPER_CLIMB_M
from mudpit.terrain.scenarios import scenario_id
from mudpit.vehicle.geometry import static_axle_loads
from mudpit.vehicle.params import VehicleParams

# ---- the paper's targets ----------------------------------------------------------------------------------


def cell_ids() -> list[str]:
    """The 60 extrapolation scenarios of Tables 7-8, in the order of :func:`paper_cells`."""
    return [scenario_id("extrap", mu, b, d) for (b, mu) in PAPER_CLIMB_M for d in DEPTHS]


def paper_cells() -> list[dict]:
    return [
        {"id": scenario_id("extrap", mu, b, d), "b_m": b, "mu_base": mu, "depth": d, "paper_climb_m": h}
        for (b, mu), climbs in PAPER_CLIMB_M.items()
        for d, h in zip(DEPTHS, climbs, strict=True)
    ]


# ---- the knobs --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Knob:
    """One global physical parameter the fit may move, within its documented range."""

    path: str  # dotted field path in VehicleParams, e.g. "drive.tractive_fraction"
    low: float
    high: float
    unit: str
    reason: str  # where the range comes from


KNOBS: tuple[Knob, ...] = (
    Knob(
        "drive.tractive_fraction",
        0.30,
        0.60,
        "of the weight",
        "torque-limited tractive effort: rated gradeabilities of 20-t single-drum rollers, 30-60 %",
    ),
    Knob(
        "drive.drum_torque_share",
        0.25,
        0.75,
        "of the total",
        "share of that effort on the drum drive (motor displacements); 0.65 is the static-load split",
    ),
    Knob(
        "soil.moduli_scale",
        0.5,
        2.0,
        "x Wong's clay",
        "factor on both Bekker moduli: 4.5-18 cm static drum sinkage, firm-wet to very soft clay",
    ),
    Knob(
        "soil.mu_softening_exponent",
        0.0,
        2.0,
        "-",
        "wetter clay is softer: moduli x (mu / 0.52)^exponent; 0 is no link, 2 gives 0.51x-1.71x",
    ),
    Knob(
        "soil.bottom_moduli_ratio",
        0.25,
        1.0,
        "bottom / rim",
        "water collects at the pit bottom: moduli x ratio^(depth / pit depth); Wong's Table 2.3 soils "
        "lose 2.7x or more of k_phi for a few points more moisture; 1 is no link",
    ),
    Knob(
        "soil.unload_modulus_au",
        86.0e6,
        503.0e6,
        "N/m^4",
        "A_u of the rut's reload line k_u = A_u z_u: Wong's repetitive-loading table spans 86,000-503,000 "
        "kN/m^4 (loams to sand); how stiffly a rut carries a wheel that re-travels it",
    ),
)


def _set_path(obj, path: Sequence[str], value):
    head, *rest = path
    if not hasattr(obj, head):
        raise ValueError(f"{type(obj).__name__} has no field {head!r}")
    inner = value if not rest else _set_path(getattr(obj, head), rest, value)
    return dataclasses.replace(obj, **{head: inner})


def _get_path(obj, path: str):
    for name in path.split("."):
        obj = getattr(obj, name)
    return obj


def apply_knobs(values: Mapping[str, float], base: VehicleParams = VehicleParams()) -> VehicleParams:
    """``base`` with the named knobs set; unknown names and values outside a knob's range are refused."""
    by_path = {k.path: k for k in KNOBS}
    vehicle = base
    for path, value in values.items():
        if path not in by_path:
            raise ValueError(f"unknown knob {path!r}; valid: {', '.join(by_path)}")
        knob = by_path[path]
        if not (knob.low <= value <= knob.high) or not math.isfinite(value):
            raise ValueError(f"{path} = {value} lies outside its range [{knob.low}, {knob.high}]")
        vehicle = _set_path(vehicle, path.split("."), float(value))
    return vehicle


def knob_values(vehicle: VehicleParams) -> dict[str, float]:
    """The knobs' values in ``vehicle``; a drum torque share left at None is the static-load split it
    stands for."""
    values = {k.path: _get_path(vehicle, k.path) for k in KNOBS}
    if values.get("drive.drum_torque_share", 0.0) is None:
        front, rear = static_axle_loads(vehicle)
        values["drive.drum_torque_share"] = front / (front + rear)
    return values


def from_unit(x: Sequence[float]) -> dict[str, float]:
    """Knob values from a point of the unit cube (the optimiser's coordinates)."""
    return {
        k.path: k.low + float(np.clip(u, 0.0, 1.0)) * (k.high - k.low) for k, u in zip(KNOBS, x, strict=True)
    }


def to_unit(values: Mapping[str, float]) -> np.ndarray:
    """The unit-cube point of knob values."""
    return np.clip([(float(values[k.path]) - k.low) / (k.high - k.low) for k in KNOBS], 0.0, 1.0)
