"""The flight backend of the mailbox task: each move is flown by a MAVLink vehicle.

It plugs into `learner.task.search_env.MailboxSearchEnv` exactly where the grid world does, so the
task, the observation and the reward are the same code for both backends.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flightsim.grid import MoveResult, random_cell
from flightsim.world import WorldConfig
from learner.task.observation import discretise
from mavclient.vehicle_link import ArrivalSettings, LinkError, VehicleLink
from protocol.actions import MOVES


@dataclass
class FlightSettings:
    """How the search is flown."""

    altitude_m: float = 5.0
    arrival: ArrivalSettings = field(default_factory=ArrivalSettings)
    start_cell: tuple[int, int] | None = None
    """Cell each episode starts from; None = a random cell drawn from the episode's seed."""


class FlightBackend:
    """Flies the grid moves as 1 m LOCAL_NED position targets in GUIDED."""

    def __init__(self, link: VehicleLink, config: WorldConfig | None = None, settings: FlightSettings | None = None) -> None:
        self.link = link
        self.config = config or WorldConfig()
        self.settings = settings or FlightSettings()
        self.airborne = False
        self.refusals: list[str] = []

    def _ensure_airborne(self) -> None:
        if self.airborne:
            return
        link = self.link
        link.wait_heartbeat()
        link.set_mode("GUIDED")
        if not link.state.armed:
            link.arm()
        if -link.state.down < 0.9 * self.settings.altitude_m:
            link.takeoff(self.settings.altitude_m)
        self.airborne = True

    def reset(self, seed: int | None = None) -> None:
        """Take off if needed and fly to the episode's start cell."""
        self._ensure_airborne()
        if self.settings.start_cell is not None:
            cell = self.settings.start_cell
        else:
            cell = random_cell(np.random.default_rng(seed), self.config.cells)
        ok, reason = self._fly_to_cell(cell)
        if not ok:
            raise LinkError(f"the vehicle refused the start cell {cell}: {reason}")

    def _fly_to_cell(self, cell: tuple[int, int]) -> tuple[bool, str]:
        c = self.config
        return self.link.goto(c.cell_centre(cell[0]), c.cell_centre(cell[1]), -self.settings.altitude_m,
                              self.settings.arrival)

    @property
    def cell(self) -> tuple[int, int]:
        """The cell the drone is in (from its reported position)."""
        x, y, _ = discretise(self.config, *self.position, 0.0)
        return x, y

    @property
    def position(self) -> tuple[float, float]:
        """(north, east) from LOCAL_POSITION_NED."""
        return (self.link.state.north, self.link.state.east)

    @property
    def range(self) -> float:
        """The mailbox range from DISTANCE_SENSOR."""
        return self.link.state.range_m

    def close(self) -> None:
        """Give the vehicle's clock back and close the link (the vehicle runs free, hovering where it is)."""
        self.link.close()

    def move(self, action: int) -> MoveResult:
        """Fly one cell; a fence refusal is the paper's attempt to leave the square."""
        before, finds = self.range, self.link.state.finds
        dn, de = MOVES[action]
        x, y = self.cell
        ok, reason = self._fly_to_cell((x + dn, y + de))
        if not ok:
            self.refusals.append(reason)
            return MoveResult(True, before, before, False)
        return MoveResult(False, before, self.range, self.link.state.finds > finds)
