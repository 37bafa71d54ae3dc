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

`Noise` makes the world the drone flies in: a range reading with a Gaussian error (metres, 1 sigma, clipped at
0, as `learner.estimates.rollouts` reads it) and moves that fail (the drone stays; not a refusal), each level drawn
per episode from a (low, high) range (domain randomization) from a stream of its own, so the start cells and the
mailboxes of a seed are the same with or without noise. Without `Noise` every rule and stream is as before.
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
           "Moves", "move_batch", "MoveResult", "Noise", "noise_seed", "GridWorld", "random_cell"]

EPISODE_LIMIT = 150
"""Steps of an episodic episode (the paper's limit); also the non-episodic success horizon (a find within it)."""
MAILBOX_SEED_OFFSET = 1_000_003
"""A seeded reset seeds the mailbox stream with the episode's seed plus this (the start cell draws from the seed)."""
MOVE_ARRAY = np.array(MOVES, dtype=np.int64)
"""`MOVES` as an (actions, 2) array of (north, east) cell steps."""


NOISE_SEED_OFFSET = 2_000_029
"""A seeded reset seeds the noise stream (episode levels, move failures, range errors) with the seed plus this."""


def noise_seed(seed: int) -> int:
    """The seed of the noise stream of an episode seeded with `seed`."""
    return seed + NOISE_SEED_OFFSET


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
    change: float | None = None
    """The range change the agent reads (between its noisy readings; after a find, minus the reading before),
    where it differs from the true one; None on an exact sensor (then it is `searched_change` of the two ranges)."""


@dataclass(frozen=True)
class Noise:
    """Range-sensor noise (metres, 1 sigma) and move-failure rate, each drawn per episode uniformly from
    (low, high); low == high is a fixed level."""

    range_noise: tuple[float, float] = (0.0, 0.0)
    move_failure: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name, (low, high), top in (("range_noise", self.range_noise, math.inf),
                                       ("move_failure", self.move_failure, 1.0)):
            if not (math.isfinite(low) and 0.0 <= low <= high <= top and not math.isnan(high)):
                raise ValueError(f"{name} must be a range 0 <= low <= high{' <= 1' if top == 1.0 else ''}, "
                                 f"got {low}:{high}")

    def draw(self, rng: np.random.Generator) -> tuple[float, float]:
        """This episode's (range noise, move-failure rate)."""
        return tuple(float(lo if lo == hi else rng.uniform(lo, hi))  # type: ignore[return-value]
                     for lo, hi in (self.range_noise, self.move_failure))

    def as_dict(self) -> dict:
        """The record form (train.json, results)."""
        return {"range_noise": list(self.range_noise), "move_failure": list(self.move_failure)}


class GridWorld:
    """Drone on the cell centres of the square, moved exactly one cell per step (one drone of the rules above).

    With `noise` the drone reads its range with an error and some moves fail (see the module docstring); `range`
    is then the reading, drawn once per step, and `true_range` the exact one."""

    def __init__(self, config: WorldConfig | None = None, seed: int | None = None, noise: Noise | None = None) -> None:
        self.config = config or WorldConfig()
        self.world = MailboxWorld(self.config, seed)
        self.rng = np.random.default_rng(seed)
        self.noise = noise
        self.noise_rng = np.random.default_rng(None if seed is None else noise_seed(seed))
        self.range_noise = 0.0
        """This episode's range noise (metres, 1 sigma)."""
        self.move_failure = 0.0
        """This episode's move-failure rate."""
        self._reading: float | None = None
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
        if self.noise is not None:
            if seed is not None:
                self.noise_rng = np.random.default_rng(noise_seed(seed))
            self.range_noise, self.move_failure = self.noise.draw(self.noise_rng)
            self._reading = self._read()

    @property
    def position(self) -> tuple[float, float]:
        """(north, east) in metres of the drone."""
        return (self.config.cell_centre(self.cell[0]), self.config.cell_centre(self.cell[1]))

    @property
    def true_range(self) -> float:
        """Horizontal distance to the current mailbox in metres."""
        (n, e), (box_n, box_e) = self.cell, self.world.mailbox
        return centre_range(n, e, box_n, box_e, self.config.cell)

    @property
    def range(self) -> float:
        """The range the drone reads: the true one, or with noise this step's reading."""
        return self.true_range if self._reading is None else self._reading

    def _read(self) -> float:
        """A new reading of the range (noise drawn from the noise stream; none at level 0)."""
        r = self.true_range
        return max(r + float(self.noise_rng.normal(0.0, self.range_noise)), 0.0) if self.range_noise > 0 else r

    def move(self, action: int) -> MoveResult:
        """Move one cell; a move out of the square is refused and the drone stays.

        With this episode's noise: a move may fail (the drone stays), and the change the agent reads is between its
        noisy readings; the ranges stay true (the reward's)."""
        cfg, (i, j), (box_n, box_e) = self.config, self.cell, self.world.mailbox
        noisy = self.noise is not None
        read_before = self.range if noisy else 0.0
        dn, de = MOVES[action]
        before = centre_range(i, j, box_n, box_e, cfg.cell)
        n, e = i + dn, j + de
        refused = not inside(n, e, cfg.cells)
        # A refused move is refused before it is tried, so it cannot also fail: one draw per attempted move.
        failed = noisy and not refused and self.move_failure > 0 and float(self.noise_rng.random()) < self.move_failure
        after, found = before, False
        if not refused and not failed:
            self.cell = (n, e)
            after = centre_range(n, e, box_n, box_e, cfg.cell)
            found = is_found(after, cfg)
            if found:
                self.world.register_find()
        if not noisy:
            return MoveResult(refused, before, after, found)
        self._reading = self._read()  # after a find: to the next mailbox
        change = -read_before if found else self._reading - read_before
        return MoveResult(refused, before, after, found, change)
