"""The flight-backend environment: the grid task, flown through a MAVLink vehicle.

Determinism: a seed fixes the start cell and the moves; every move is flown, so the drone settles
within the arrival tolerance of a cell centre, not on it. With `lockstep` (the default) the pilot
holds the vehicle's clock while it decides and the settle check runs in simulated time, so where
the drone settles no longer depends on wall-clock timing: against a vehicle started with
`xdrone vehicle --lockstep` the same seeds and actions give the same observations and rewards in
every run. (Two episodes of one run start from different flown states, so a range change near a
0.1 m rounding edge of the `history` observation can still differ between them.)
"""

from __future__ import annotations

from flightsim.world import WorldConfig
from learner.flight.backend import FlightBackend, FlightSettings
from learner.task.search_env import MailboxSearchEnv
from mavclient.vehicle_link import VehicleLink


def make_flight_env(connect: str = "udpout:127.0.0.1:14540", task: str = "episodic", obs_mode: str = "paper",
                    settings: FlightSettings | None = None, world: WorldConfig | None = None,
                    max_episode_steps: int | None = None, wall_timeout_s: float = 30.0,
                    lockstep: bool = True, signing_key: bytes | None = None) -> MailboxSearchEnv:
    """The mailbox search with every move flown by the vehicle at `connect` (a pymavlink string)."""
    link = VehicleLink(connect, wall_timeout_s=wall_timeout_s, lockstep=lockstep, signing_key=signing_key)
    backend = FlightBackend(link, world or WorldConfig(respawn=True), settings)
    return MailboxSearchEnv(backend, task, obs_mode, max_episode_steps)
