"""The kinematic grid world used for training: 1 m moves in the four directions inside the square.

The rules of a grid step are written once here, as functions of columns: each takes plain Python numbers (one
drone: `GridWorld` under the Gymnasium env, and the batched trainer's agents one by one) or numpy columns (N drones:
the rollouts, evaluation, finds and truth), with the same float64 arithmetic in the same order either way, so one
drone and a batch of them give the same bits. For plain numbers they use math and Python's round (numpy costs about
a microsecond per call on a scalar, several times the arithmetic); both round half to even and take IEEE square
roots.

- `inside`: the border rule (a move whose target leaves the square is refused, the drone stays);
- `centre_range`: the range from a cell centre to a mailbox, sqrt(dn^2 + de^2) (on the grid's cell-centre
  differences it is correctly rounded, as `math.hypot` is; numpy's `hypot` is not always);
- `is_found`: a find below the found radius;
- `searched_change`: the range change a step reports (after a find, to the mailbox that was searched for, which the
  find brought to about zero: the range reported afterwards may already be to the next one);
- `cell_index`: the cell a position in metres lies in;
- `range_bins` and `change_steps`: the range rounded to its bin and the change to whole 0.1 m steps;
- `at_limit`: the episodic task's step limit (`EPISODE_LIMIT`), also the non-episodic success horizon;
- `mailbox_seed`: the mailbox stream's seed from an episode's seed (`MAILBOX_SEED_OFFSET`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from flightsim.world import MailboxWorld, WorldConfig, centre, is_found  # noqa: F401  (centre, is_found: the rules, re-exported)
from protocol.actions import MOVES
from protocol.state import CHANGE_STEPS

__all__ = ["MOVES", "MOVE_ARRAY", "EPISODE_LIMIT", "MAILBOX_SEED_OFFSET", "mailbox_seed", "inside", "cell_index",
           "centre", "centre_range", "is_found", "searched_change", "max_bin", "range_bins", "round_bins", "change_steps",
           "at_limit",
           "Moves", "move_batch", "MoveResult", "GridWorld", "random_cell"]

EPISODE_LIMIT = 150
"""Steps of an episodic episode (the paper's limit); also the non-episodic success horizon (a find within it)."""
MAILBOX_SEED_OFFSET = 1_000_003
"""A seeded reset seeds the mailbox stream with the episode's seed plus this (the start cell draws from the seed)."""
MOVE_ARRAY = np.array(MOVES, dtype=np.int64)
"""`MOVES` as an (actions, 2) array of (north, east) cell steps."""


def mailbox_seed(seed: int) -> int:
    """The seed of the mailbox stream of an episode seeded with `seed`."""
    return seed + MAILBOX_SEED_OFFSET


def inside(north, east, cells: int):
    """The border rule: True where the cell indices lie in the square (a move to anywhere else is refused)."""
    return (0 <= north) & (north < cells) & (0 <= east) & (east < cells)


def cell_index(metres, config: WorldConfig):
    """The cell index (along one axis) of a position in metres, clipped to the square."""
    if isinstance(metres, (int, float)):
        return min(max(math.floor(metres / config.cell), 0), config.cells - 1)
    return np.minimum(np.maximum(np.floor(metres / config.cell), 0), config.cells - 1)


def centre_range(north, east, box_north, box_east, cell: float):
    """Horizontal range from the centre of cell (north, east) to the mailbox at (box_north, box_east) metres."""
    dn = (north + 0.5) * cell - box_north  # `centre`, inline: this runs several times per step and agent
    de = (east + 0.5) * cell - box_east
    # IEEE square roots, math's and numpy's alike: correctly rounded, so one drone and a batch agree.
    return math.sqrt(dn * dn + de * de) if isinstance(dn, float) else np.sqrt(dn * dn + de * de)


def searched_change(before, after, found):
    """The range change of a step: after - before, or -before after a find (see the module docstring)."""
    if isinstance(before, float):
        return -before if found else after - before
    return np.where(found, -before, after - before)


def max_bin(config: WorldConfig, distance_bin: float = 1.0) -> int:
    """Largest range bin inside the square (its diagonal, rounded)."""
    return int(round(config.max_range / distance_bin))


def range_bins(range_m, config: WorldConfig, distance_bin: float = 1.0):
    """The range rounded to its bin (half to even), clipped to 0..`max_bin`."""
    return round_bins(range_m, distance_bin, max_bin(config, distance_bin))


def round_bins(range_m, distance_bin: float, top: int):
    """`range_bins` with the largest bin given (for tables built before a config is at hand)."""
    # Python's round and numpy's rint both round half to even.
    if isinstance(range_m, (int, float)):
        return min(max(round(range_m / distance_bin), 0), top)
    return np.minimum(np.maximum(np.rint(range_m / distance_bin), 0), top)


def change_steps(change_m):
    """A range change in metres as whole 0.1 m steps (half to even), clipped to one move's worth."""
    if isinstance(change_m, (int, float)):
        return min(max(round(change_m * CHANGE_STEPS), -CHANGE_STEPS), CHANGE_STEPS)
    return np.minimum(np.maximum(np.rint(change_m * CHANGE_STEPS), -CHANGE_STEPS), CHANGE_STEPS)


def at_limit(steps, limit: int | None):
    """True where the step count has reached the limit (never without one)."""
    return False if limit is None else steps >= limit


@dataclass
class Moves:
    """What one step did to N drones: refused at the border, executed (not refused, not failed), the ranges to the
    searched mailbox before and after, and finds."""

    refused: np.ndarray
    moved: np.ndarray
    before: np.ndarray
    after: np.ndarray
    found: np.ndarray


def move_batch(cell: np.ndarray, mailbox: np.ndarray, actions: np.ndarray, config: WorldConfig,
               failed: np.ndarray | None = None) -> tuple[np.ndarray, Moves]:
    """One move of N drones: (the cells after (N, 2), what happened). `failed` marks moves that were not executed
    (the drone stays, as after a refusal, but it is not a refusal)."""
    target = cell + MOVE_ARRAY[actions]
    ok = inside(target[:, 0], target[:, 1], config.cells)
    moved = ok if failed is None else ok & ~failed
    box_n, box_e = mailbox[:, 0], mailbox[:, 1]
    before = centre_range(cell[:, 0], cell[:, 1], box_n, box_e, config.cell)
    new = np.where(moved[:, None], target, cell)
    after = centre_range(new[:, 0], new[:, 1], box_n, box_e, config.cell)
    return new, Moves(~ok, moved, before, after, moved & is_found(after, config))


def random_cell(rng: np.random.Generator, cells: int) -> tuple[int, int]:
    """A cell drawn uniformly from the square, north index first (the start-cell draw of both backends)."""
    return int(rng.integers(0, cells)), int(rng.integers(0, cells))


class MoveResult(NamedTuple):
    """What one move did: refused at the border or not, the range before and after, a find (a named tuple: one is
    made on every step of every agent)."""

    refused: bool
    range_before: float
    range_after: float
    """Range to the mailbox that was searched for (before any respawn)."""
    found: bool


class GridWorld:
    """Drone on the cell centres of the square, moved exactly one cell per step (one drone of the rules above)."""

    def __init__(self, config: WorldConfig | None = None, seed: int | None = None) -> None:
        self.config = config or WorldConfig()
        self.world = MailboxWorld(self.config, seed)
        self.rng = np.random.default_rng(seed)
        self.reset(seed)

    def reset(self, seed: int | None = None, start: tuple[int, int] | None = None) -> None:
        """New drone cell (random unless given) and a new mailbox not already found from there."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
            self.world.reset(mailbox_seed(seed))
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
        (n, e), (box_n, box_e) = self.cell, self.world.mailbox
        return centre_range(n, e, box_n, box_e, self.config.cell)

    def move(self, action: int) -> MoveResult:
        """Move one cell; a move out of the square is refused and the drone stays."""
        cfg, (i, j), (box_n, box_e) = self.config, self.cell, self.world.mailbox
        dn, de = MOVES[action]
        before = centre_range(i, j, box_n, box_e, cfg.cell)
        n, e = i + dn, j + de
        if not inside(n, e, cfg.cells):
            return MoveResult(True, before, before, False)
        self.cell = (n, e)
        after = centre_range(n, e, box_n, box_e, cfg.cell)
        found = is_found(after, cfg)
        if found:
            self.world.register_find()
        return MoveResult(False, before, after, found)
