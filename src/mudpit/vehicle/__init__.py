"""Vehicle layer: the articulated roller as a pure, jittable, vmappable JAX simulator (docs/design.md §3)."""

from mudpit.vehicle.model import Command, Sensors, Terrain, VehicleState, init_state, settle, step
from mudpit.vehicle.params import VehicleParams

__all__ = ["Command", "Sensors", "Terrain", "VehicleParams", "VehicleState", "init_state", "settle", "step"]
