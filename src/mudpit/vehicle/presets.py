"""Named vehicle parameter sets: the literature values, and the set fitted to the paper's climbs.

* ``"literature"`` (the default): :class:`~mudpit.vehicle.params.VehicleParams` as defined, every value
  from the literature or an engineering reason given beside it (Wong's wet clay, a 45 % rated
  gradeability, drive torque in proportion to the static axle loads).
* ``"tables78-fit"``: the four calibration knobs at the best point of ``mudpit calibrate --budget 48``
  (CMA-ES against Tables 7-8 and the b_m 4.8 m boundaries; docs/calibration.md), rounded to 4
  decimals. It was fitted with the machine's centre of mass over the pit centre, so use it with
  ``EnvConfig(start_pose="cg-over-centre")``. It lowers the fit loss from 27.2 (the literature point,
  drum over the centre) and 26.0 (the literature point, centre of mass over it) to 20.1 but leaves the b_m 3.3 m boundaries at mu 0.52 / 0.68 four and three depth
  steps too deep and the straight full-throttle climb at 92.7 % / 74.4 % S.R. (interp / extrap): the
  knobs cannot make this world the paper's, so it is not the default.
"""

from __future__ import annotations

import dataclasses

from mudpit.vehicle.params import VehicleParams

_LITERATURE = VehicleParams()

PRESETS: dict[str, VehicleParams] = {
    "literature": _LITERATURE,
    "tables78-fit": _LITERATURE.replace(
        drive=dataclasses.replace(_LITERATURE.drive, tractive_fraction=0.4147, drum_torque_share=0.5027),
        soil=dataclasses.replace(_LITERATURE.soil, moduli_scale=0.8693, mu_softening_exponent=0.0190),
    ),
}
DEFAULT_PRESET = "literature"
#: The start pose each preset was fitted with (``EnvConfig.start_pose``).
PRESET_START_POSE = {"literature": "drum-over-centre", "tables78-fit": "cg-over-centre"}


def preset(name: str = DEFAULT_PRESET) -> VehicleParams:
    """The named preset; ``ValueError`` listing the names otherwise."""
    if name not in PRESETS:
        raise ValueError(f"unknown vehicle preset {name!r}; valid: {', '.join(PRESETS)}")
    return PRESETS[name]
