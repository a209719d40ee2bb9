"""Named vehicle parameter sets: the literature values, and the set fitted to the paper's climbs.

* ``"literature"``: :class:`~mudpit.vehicle.params.VehicleParams` as defined, every value from the
  literature or an engineering reason given beside it (Wong's wet clay, a 45 % rated gradeability,
  drive torque in proportion to the static axle loads).

A set fitted to the paper's Tables 7-8 joins this table, named for what it is, when a fit beats the
literature point (``mudpit calibrate``; docs/calibration.md). The fit run so far did not: of its four
trials the literature point had the lowest loss, so there is no fitted preset yet.
"""

from __future__ import annotations

from mudpit.vehicle.params import VehicleParams

PRESETS: dict[str, VehicleParams] = {
    "literature": VehicleParams(),
}
DEFAULT_PRESET = "literature"


def preset(name: str = DEFAULT_PRESET) -> VehicleParams:
    """The named preset; ``ValueError`` listing the names otherwise."""
    if name not in PRESETS:
        raise ValueError(f"unknown vehicle preset {name!r}; valid: {', '.join(PRESETS)}")
    return PRESETS[name]
