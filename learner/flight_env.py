"""The flight-backend environment: the grid task, flown through a MAVLink vehicle.

Determinism: a seed fixes the start cell and the moves, but every move is flown, so the drone
settles within the arrival tolerance of a cell centre, not on it, and where it settles depends on
the pilot's timing. Observations match those of the same seed again except where a range change
lies within a few centimetres of a 0.1 m rounding edge of the `history` observation; settling
finer (`ArrivalSettings.tolerance_m`) makes that rarer, it cannot rule it out.
"""

from __future__ import annotations

from flightsim.world import WorldConfig
from learner.flight_backend import FlightBackend, FlightSettings
from learner.search_env import MailboxSearchEnv
from learner.vehicle_link import VehicleLink


def make_flight_env(connect: str = "udpout:127.0.0.1:14550", task: str = "episodic", obs_mode: str = "paper",
                    settings: FlightSettings | None = None, world: WorldConfig | None = None,
                    max_episode_steps: int | None = None, wall_timeout_s: float = 30.0) -> MailboxSearchEnv:
    """The mailbox search with every move flown by the vehicle at `connect` (a pymavlink string)."""
    link = VehicleLink(connect, wall_timeout_s=wall_timeout_s)
    backend = FlightBackend(link, world or WorldConfig(respawn=True), settings)
    return MailboxSearchEnv(backend, task, obs_mode, max_episode_steps)
