"""The simulated aircraft the autopilot flies (ArduPilot's SITL): the only part of autopilot/ that uses flightsim."""

from __future__ import annotations

from autopilot.sitl.aircraft import SimAircraft
from autopilot.sitl.battery import Battery
from flightsim.sensors import SensorConfig
from flightsim.wind import WindConfig
from flightsim.world import WorldConfig

__all__ = ["SimAircraft", "Battery", "SensorConfig", "WindConfig", "WorldConfig"]
