"""Named vehicle presets."""

import pytest

from mudpit.vehicle.params import VehicleParams
from mudpit.vehicle.presets import DEFAULT_PRESET, PRESETS, preset


def test_literature_preset_is_the_documented_defaults_and_the_default():
    assert preset("literature") == VehicleParams() and DEFAULT_PRESET == "literature"
    assert preset() is PRESETS[DEFAULT_PRESET]


def test_unknown_preset_names_the_valid_ones():
    with pytest.raises(ValueError, match="literature"):
        preset("fitted-to-everything")
