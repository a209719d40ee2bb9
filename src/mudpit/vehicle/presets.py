"""Named vehicle parameter sets: the literature values, and the set fitted to the paper's climbs.

* ``"literature"`` (the default): :class:`~mudpit.vehicle.params.VehicleParams` as defined, every value
  from the literature or an engineering reason given beside it (Wong's wet clay, a 45 % rated
  gradeability, drive torque in proportion to the static axle loads, no wetness links).
* ``"tables78-fit"``: the five calibration knobs at the best point of the refit (CMA-ES against Tables
  7-8 and the b_m 4.8 m boundaries, 48 trials from the first fit's optimum; docs/calibration.md),
  rounded to 4 decimals. It was fitted with the machine's centre of mass over the pit centre, so use it
  with ``EnvConfig(start_pose="cg-over-centre")``. A weaker drive (31.6 % of the weight, two thirds of
  it on the drum) and a pit bottom with 0.80 of the rim's soil moduli put all eight deepest-escape
  boundaries within one depth step of the paper's (fit loss 7.35; the first fit, without the softer
  bottom, reached 20.1); the climb-height RMS is 0.161 m against a 0.06 m target (docs/calibration.md).
"""

from __future__ import annotations

import dataclasses

from mudpit.vehicle.params import VehicleParams

_LITERATURE = VehicleParams()

PRESETS: dict[str, VehicleParams] = {
    "literature": _LITERATURE,
    "tables78-fit": _LITERATURE.replace(
        drive=dataclasses.replace(_LITERATURE.drive, tractive_fraction=0.3157, drum_torque_share=0.6552),
        soil=dataclasses.replace(
            _LITERATURE.soil, moduli_scale=1.0482, mu_softening_exponent=0.0029, bottom_moduli_ratio=0.8026
        ),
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
