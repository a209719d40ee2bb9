"""The paper's Tables 1-3 (the roller's published masses, geometry and hydraulics) and Tables 6-8 with
Section 4.5 (the climb heights its TAMPO reached, which the calibration targets, and the scores the
report compares against). Tables 6-8 and Section 4.5 are read from the package's copy of them,
``mudpit/data/paper/*.csv`` (its README names the table or section of each file).

Data only, in SI units, with no behaviour, so that every layer (the terrain's interference check as well
as the vehicle model) reads the same numbers. Longitudinal positions are measured from the central
articulation joint, positive forward for the front frame and drum, positive rearward for the rear frame
and rear wheels, exactly as the tables print them. Everything the paper does not give lives in
``mudpit.vehicle.params`` with its reason.
"""

from __future__ import annotations

import csv
import importlib.resources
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

# ---- Tables 7-8 and Section 4.5.2: what the paper's TAMPO reached (the calibration's targets) ----------

#: The depth grid of Tables 7-8 (m), shallow to deep.
DEPTHS = (0.10, 0.20, 0.30, 0.42, 0.50, 0.60, 0.70, 0.82, 0.90, 1.00)
#: The paper's printed tables of results, shipped as package data (``mudpit/data/paper/``, whose
#: README names the table or section of each file): the one source of the constants below.
PAPER_DATA = importlib.resources.files("mudpit") / "data" / "paper"


def _paper_rows(name: str) -> list[dict[str, str]]:
    with (PAPER_DATA / name).open(newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _climbs() -> dict[tuple[float, float], tuple[float, ...]]:
    rows = _paper_rows("climb_heights.csv")
    climbs: dict[tuple[float, float], dict[float, float]] = {}
    for r in rows:
        climbs.setdefault((float(r["b_m"]), float(r["mu_base"])), {})[float(r["depth"])] = float(
            r["climb_height"]
        )
    return {key: tuple(by_depth[d] for d in DEPTHS) for key, by_depth in climbs.items()}


#: Tables 7 (b_m 1.8 m) and 8 (b_m 3.3 m): TAMPO's peak climb height (m) per (b_m, mu_base), in the
#: order of DEPTHS. Where it equals the depth the pit was escaped.
PAPER_CLIMB_M: dict[tuple[float, float], tuple[float, ...]] = _climbs()
#: Deepest escaped depth (m) of b_m 4.8 m, from the text of Section 4.5.2 (mu 0.52 is not given).
PAPER_BOUNDARY_B48_M = {
    (float(r["b_m"]), float(r["mu_base"])): float(r["deepest_escaped_depth"])
    for r in _paper_rows("boundaries.csv")
    if float(r["b_m"]) == 4.8
}


def paper_boundaries() -> dict[tuple[float, float], float]:
    """Deepest escaped depth per (b_m, mu_base): Tables 7-8 (climb = depth) and the b_m 4.8 m text."""
    out = {}
    for key, climbs in PAPER_CLIMB_M.items():
        out[key] = max(d for d, h in zip(DEPTHS, climbs, strict=True) if abs(h - d) < 1e-9)
    return {**out, **PAPER_BOUNDARY_B48_M}


# ---- Table 6 and Section 4.5.1: what the paper's algorithms scored (the report's comparison) ----------


@dataclass(frozen=True)
class Table6Row:
    """One row of Table 6: mean and standard deviation over the paper's runs."""

    sr_pct: float  # success rate (%)
    sr_std: float
    aet_s: float  # average escape time over successful episodes (s)
    aet_std: float
    acr: float  # average cumulative reward (no std printed)


#: Table 6 per (algorithm, test set).
PAPER_TABLE6: dict[tuple[str, str], Table6Row] = {
    (r["algorithm"], r["set"]): Table6Row(
        *(float(r[c]) for c in ("sr_pct", "sr_std", "aet_s", "aet_std", "acr"))
    )
    for r in _paper_rows("table6.csv")
}


@dataclass(frozen=True)
class TypicalResult:
    """What one algorithm did in one typical pit of Section 4.5.1 (None: not printed)."""

    escaped: bool
    escape_time_s: float | None
    peak_climb_m: float | None


#: Section 4.5.1's typical pits (all b_m 3.3 m) per (pit, algorithm). The pits themselves are
#: ``terrain.scenarios.TYPICAL_SCENARIOS``.
PAPER_TYPICAL: dict[tuple[str, str], TypicalResult] = {
    (r["scenario"], r["algorithm"]): TypicalResult(
        bool(int(r["escaped"])),
        float(r["escape_time_s"]) if r["escape_time_s"] else None,
        float(r["peak_climb_height_m"]) if r["peak_climb_height_m"] else None,
    )
    for r in _paper_rows("typical_scenarios.csv")
}

#: Section 4.3 (Fig. 17): S.R. (%) in the hard tercile of the extrapolation set, as the text prints
#: it (DDPG's is not given).
PAPER_HARD_TIER_SR_PCT = {"TAMPO": 16.67, "SAC": 10.00, "PPO": 10.00}
#: Section 4.2 (Fig. 14's inset): TAMPO's late-phase (episodes 8k-10k) mean R_TAE per episode, "≈5.18",
#: the highest of the four algorithms.
PAPER_LATE_R_TAE_TAMPO = 5.18
