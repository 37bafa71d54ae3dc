"""The search world: a square, the mailbox(es) in it, the range to the current mailbox, respawn.

One implementation serves both backends: the kinematic grid world used for training and the
JSBSim flight model's range sensor. Coordinates are local NED metres from home, home being the
square's south-west corner: north (x) and east (y) both in [0, size].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np



def centre(index, cell: float):
    """Metres of the centre of cell `index` along one axis (one index or an array of them)."""
    return (index + 0.5) * cell


def is_found(range_m, config: "WorldConfig"):
    """True where a drone at range `range_m` of its mailbox has found it (the grid's and the vehicle's rule)."""
    return range_m < config.found_radius

@dataclass
class WorldConfig:
    """Geometry of the search square and how mailboxes are placed."""

    size: float = 40.0
    """Side of the square in metres."""
    cell: float = 1.0
    """Grid cell in metres: the length of one move; mailboxes and the drone sit at cell centres."""
    found_radius: float = 0.5
    """The mailbox counts as found when the horizontal distance drops below this (metres)."""
    mailboxes: list[tuple[float, float]] = field(default_factory=list)
    """Fixed mailbox positions (north, east) used in order; empty means random cell centres."""
    respawn: bool = False
    """Non-episodic task: a found mailbox is removed and the next one spawns."""

    def __post_init__(self) -> None:
        if not (self.size > 0 and math.isfinite(self.size)):
            raise ValueError(f"size must be a positive number of metres, got {self.size!r}")
        if not (0 < self.cell <= self.size):
            raise ValueError(f"cell must be in (0, size], got {self.cell!r}")
        if not (0 < self.found_radius < self.size):
            raise ValueError(f"found_radius must be in (0, size), got {self.found_radius!r}")
        for i, (n, e) in enumerate(self.mailboxes):
            if not (0 <= n <= self.size and 0 <= e <= self.size):
                raise ValueError(f"mailboxes[{i}] = ({n}, {e}) lies outside the {self.size} m square")

    @property
    def cells(self) -> int:
        """Number of cells along one side."""
        return int(round(self.size / self.cell))

    @property
    def max_range(self) -> float:
        """The largest possible horizontal distance inside the square (its diagonal)."""
        return math.hypot(self.size, self.size)

    def cell_centre(self, index: int) -> float:
        """Coordinate in metres of the centre of cell `index` along one axis."""
        return centre(index, self.cell)

    def inside(self, north: float, east: float) -> bool:
        """True when the point lies in the square (borders included)."""
        return 0.0 <= north <= self.size and 0.0 <= east <= self.size


class MailboxWorld:
    """The current mailbox, the range to it, and the respawn after a find."""

    def __init__(self, config: WorldConfig | None = None, seed: int | None = None) -> None:
        self.config = config or WorldConfig()
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        """Start over: new random stream (when seeded), first mailbox, no finds."""
        if seed is not None or not hasattr(self, "rng"):
            self.rng = np.random.default_rng(seed)
        self.found_count = 0
        self.spawned = 0
        self.mailbox = self._next_mailbox()

    def _next_mailbox(self) -> tuple[float, float]:
        cfg = self.config
        self.spawned += 1
        if cfg.mailboxes:
            return tuple(map(float, cfg.mailboxes[(self.spawned - 1) % len(cfg.mailboxes)]))  # type: ignore[return-value]
        n, e = self.rng.integers(0, cfg.cells, size=2)
        return (cfg.cell_centre(int(n)), cfg.cell_centre(int(e)))

    def range_to(self, north: float, east: float) -> float:
        """Horizontal distance in metres from (north, east) to the current mailbox."""
        return math.hypot(north - self.mailbox[0], east - self.mailbox[1])

    def is_found(self, north: float, east: float) -> bool:
        """True when (north, east) is within the found radius of the current mailbox."""
        return self.found_at(self.range_to(north, east))

    def found_at(self, range_m: float) -> bool:
        """True when a drone at horizontal range `range_m` of the current mailbox has found it."""
        return is_found(range_m, self.config)

    def register_find(self) -> None:
        """Count a find; in the non-episodic task the mailbox is removed and a new one spawns."""
        self.found_count += 1
        if self.config.respawn:
            self.mailbox = self._next_mailbox()

    def spawn_away_from(self, north: float, east: float) -> None:
        """Redraw the mailbox until it is not already found from (north, east) (used at reset)."""
        for _ in range(1000):
            if not self.is_found(north, east):
                return
            self.spawned -= 1
            self.mailbox = self._next_mailbox()
