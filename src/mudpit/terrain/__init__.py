"""Terrain layer: pit geometry (Eqs. 1-5), adhesion field and the paper's scenario sets."""

from mudpit.terrain.adhesion import AdhesionConfig, AdhesionField, GridSpec, adhesion_at, patch_mean
from mudpit.terrain.pit import PitShape, gradient, height, max_climb_height, normal, slope_magnitude
from mudpit.terrain.scenarios import Scenario, ScenarioBank, build_bank, get_scenario, scenario_set

__all__ = [
    "AdhesionConfig",
    "AdhesionField",
    "GridSpec",
    "PitShape",
    "Scenario",
    "ScenarioBank",
    "adhesion_at",
    "build_bank",
    "get_scenario",
    "gradient",
    "height",
    "max_climb_height",
    "normal",
    "patch_mean",
    "scenario_set",
    "slope_magnitude",
]
