"""The world a policy was trained in: the version of the simulator's laws and the vehicle's calibration
knobs, as a run or an export records them.

A checkpoint is not resumed, nor a policy evaluated, in a world with other physics; the start pose and
the rest of the MDP are in the env config, which the run description carries beside this.
"""

from __future__ import annotations

from mudpit.vehicle.model import PHYSICS_VERSION
from mudpit.vehicle.presets import DEFAULT_VEHICLE
from mudpit.vehicle.tuning import NEUTRAL_KNOB_VALUES, VehicleTuning, vehicle_tuning

#: The physics version of a stored world description that names none: every run recorded before the
#: version was, which is every run of the soil before it became state.
UNVERSIONED_PHYSICS = 1


def world_description(tuning: VehicleTuning) -> dict[str, float]:
    """The physics version and the knobs of ``tuning`` (an ``EnvParams.tuning``) as JSON, rounded so that
    a stored world compares equal to the one it was read from."""
    return {"physics": PHYSICS_VERSION, **{k: round(float(v), 6) for k, v in vars(tuning).items()}}


def default_world() -> dict[str, float]:
    """The world of the default vehicle, the one ``mudpit train`` trains in."""
    return world_description(vehicle_tuning(DEFAULT_VEHICLE))


def same_world(stored: dict[str, float], here: dict[str, float]) -> bool:
    """Whether a stored world description names the world ``here``: the same physics version (one the
    description does not name is :data:`UNVERSIONED_PHYSICS`), and the same knobs, a knob the
    description predates counting at its neutral value
    (:data:`~mudpit.vehicle.tuning.NEUTRAL_KNOB_VALUES`)."""
    return {"physics": UNVERSIONED_PHYSICS, **NEUTRAL_KNOB_VALUES, **stored} == here
