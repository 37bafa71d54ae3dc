"""The kinematic grid world used for training: 1 m moves in the four directions inside the square."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightsim.world import MailboxWorld, WorldConfig
from protocol.actions import MOVES

__all__ = ["MOVES", "MoveResult", "GridWorld", "random_cell"]


def random_cell(rng: np.random.Generator, cells: int) -> tuple[int, int]:
    """A cell drawn uniformly from the square, north index first (the start-cell draw of both backends)."""
    return int(rng.integers(0, cells)), int(rng.integers(0, cells))


@dataclass(frozen=True)
class MoveResult:
    """What one move did: refused at the border or not, the range before and after, a find."""

    refused: bool
    range_before: float
    range_after: float
    """Range to the mailbox that was searched for (before any respawn)."""
    found: bool


class GridWorld:
    """Drone on the cell centres of the square, moved exactly one cell per step."""

    def __init__(self, config: WorldConfig | None = None, seed: int | None = None) -> None:
        self.config = config or WorldConfig()
        self.world = MailboxWorld(self.config, seed)
        self.rng = np.random.default_rng(seed)
        self.reset(seed)

    def reset(self, seed: int | None = None, start: tuple[int, int] | None = None) -> None:
        """New drone cell (random unless given) and a new mailbox not already found from there."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
            self.world.reset(seed + 1_000_003)
        else:
            self.world.reset()
        self.cell = start if start is not None else random_cell(self.rng, self.config.cells)
        self.world.spawn_away_from(*self.position)

    @property
    def position(self) -> tuple[float, float]:
        """(north, east) in metres of the drone."""
        return (self.config.cell_centre(self.cell[0]), self.config.cell_centre(self.cell[1]))

    @property
    def range(self) -> float:
        """Horizontal distance to the current mailbox in metres."""
        return self.world.range_to(*self.position)

    def move(self, action: int) -> MoveResult:
        """Move one cell; a move out of the square is refused and the drone stays."""
        dn, de = MOVES[action]
        before = self.range
        target = (self.cell[0] + dn, self.cell[1] + de)
        n = self.config.cells
        if not (0 <= target[0] < n and 0 <= target[1] < n):
            return MoveResult(True, before, before, False)
        self.cell = target
        after = self.range
        found = self.world.is_found(*self.position)
        if found:
            self.world.register_find()
        return MoveResult(False, before, after, found)
