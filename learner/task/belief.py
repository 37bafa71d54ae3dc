"""The belief observation's filter: which mailbox cells every reading since the start (or the last find) allows.

The range sensor says how far the mailbox is, not where. Each step's observation (the drone's cell, the range
bin, the range change since the step before) rules out every cell that would have given another reading; what is
left is where the mailbox can still be. The filter counts, per candidate cell, the readings it contradicts, and
the belief is the cells with the fewest: on the exact grid that is the cells consistent with every reading, and
under flight noise a reading that came out one bin off costs a candidate one count instead of ruling it out. The
cell the drone stands on is ruled out for good (the mailbox would have been found there).

The filter reads only what the observation itself holds (cell indices, range bin, change in decimetres), so the
grid backend, the flight backend, the numpy rollouts and a replay of logged readings all give the same belief
for the same observations. What the agent sees of it (`BELIEF_FIELDS`): the share of the possible cells in each
move's direction (moving that way brings the drone closer to exactly those), how many cells are possible, and
their mean Manhattan distance.

On a noisy sensor (a world whose range noise is known: `flightsim.grid.Noise` in training, or learnt in flight)
a reading one bin off is no contradiction, it is likely. `GaussianFilter` then weighs every candidate cell by the
Gaussian range likelihood of `protocol.mailbox_posterior.posterior` (the one the station and the rollout estimate
use), of the range bin seen from the drone's cell centre, with the noise plus the bin's rounding
(sigma^2 + bin^2 / 12); the cells whose log-likelihood lies within `POSSIBLE_NATS` of the best are the possible
ones, and the agent sees the same six fields of them. A Bayes policy that moves towards the largest share flies 1.08x the optimal path
(mission_files/models/README.md); the DQN learns its Q-values on top of it.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from flightsim.grid import cell_index, centre, centre_range, change_steps, max_bin, range_bins, round_bins
from flightsim.world import WorldConfig
from protocol.state import BELIEF_FIELDS

__all__ = ["BELIEF_FIELDS", "RULED_OUT", "start", "update", "features", "features_of_counts", "distance_table", "add_residuals", "possible_threshold", "from_readings",
           "belief_values", "encode_belief", "log_counts", "POSSIBLE_NATS", "reading_sigma", "GaussianFilter",
           "gaussian_update", "gaussian_start", "gaussian_possible", "gaussian_from_readings"]

RULED_OUT = 1 << 20
"""Contradiction count of a cell the drone has stood on: more than any run of readings can give another cell."""


@lru_cache(maxsize=4)
def _tables(cells: int, cell: float, distance_bin: float, top: int) -> tuple[np.ndarray, np.ndarray]:
    """(C, C) metres between every two cell centres (the grid's range, `flightsim.grid.centre_range`), and their range
    bins (`flightsim.grid.round_bins`): computed once (20 MB and 5 MB for the 40 x 40 square), then rows are looked up."""
    n, e = np.meshgrid(np.arange(cells), np.arange(cells), indexing="ij")
    n, e = n.ravel().astype(np.float64), e.ravel().astype(np.float64)
    dist = centre_range(n[:, None], e[:, None], centre(n, cell)[None, :], centre(e, cell)[None, :], cell)
    bins = round_bins(dist, distance_bin, top).astype(np.int16)
    return dist, bins


def distance_table(config: WorldConfig, distance_bin: float = 1.0) -> np.ndarray:
    """(C, C) metres between every two cell centres of the square (`_tables`, computed once)."""
    return _tables(config.cells, config.cell, distance_bin, max_bin(config, distance_bin))[0]


def _rows(cells: np.ndarray, config: WorldConfig, distance_bin: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(flat cell indices (N,), metres (N, C) and range bins (N, C) from each drone's cell centre to every cell)."""
    dist, bins = _tables(config.cells, config.cell, distance_bin, max_bin(config, distance_bin))
    own = _own(cells, config)
    return own, dist[own], bins[own]


def _own(cells: np.ndarray, config: WorldConfig) -> np.ndarray:
    c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    return c[:, 0] * config.cells + c[:, 1]


def start(cells: np.ndarray, d: np.ndarray, config: WorldConfig, distance_bin: float = 1.0) -> np.ndarray:
    """(N, C) contradiction counts after the first reading: the range bin `d` seen from `cells`."""
    own, _, bins = _rows(cells, config, distance_bin)
    viol = (bins != np.asarray(d).reshape(-1, 1)).astype(np.int32)
    viol[np.arange(len(viol)), own] = RULED_OUT
    return viol


def update(viol: np.ndarray, before: np.ndarray, cells: np.ndarray, d: np.ndarray, delta: np.ndarray,
           config: WorldConfig, distance_bin: float = 1.0) -> None:
    """Count, in place, the contradictions of one more reading: the range bin `d` and the change `delta`
    (decimetres) seen after moving from the cells `before` to `cells` (the same cells when the move failed)."""
    own, now, bins = _rows(cells, config, distance_bin)
    _, then, _ = _rows(before, config, distance_bin)
    change = change_steps(now - then)
    viol += bins != np.asarray(d).reshape(-1, 1)
    viol += change != np.asarray(delta).reshape(-1, 1)
    viol[np.arange(len(viol)), own] = RULED_OUT


def features(viol: np.ndarray, cells: np.ndarray, config: WorldConfig) -> np.ndarray:
    """(N, 6) integers: the BELIEF_FIELDS of each row (shares in percent of the possible cells left, right,
    forward and backward of the drone; how many are possible; their mean Manhattan distance in moves, rounded)."""
    k = config.cells
    possible = (viol == viol.min(axis=1, keepdims=True)).reshape(-1, k, k)
    # Possible cells per north index (a row of the square) and per east index (a column): the shares and the
    # Manhattan sum follow from these 2 x 40 numbers instead of four masks over the 1600 cells.
    return features_of_counts(possible.sum(axis=2), possible.sum(axis=1), cells, config)


def features_of_counts(per_north: np.ndarray, per_east: np.ndarray, cells: np.ndarray, config: WorldConfig) -> np.ndarray:
    """`features` from the possible cells counted per north index and per east index ((N, cells) each)."""
    c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    from learner.task.belief_kernels import features_of_counts_rows  # compiled: numba loads only where it is used

    out = np.zeros((len(c), len(BELIEF_FIELDS)), dtype=np.int64)
    features_of_counts_rows(np.asarray(per_north, dtype=np.int64), np.asarray(per_east, dtype=np.int64), c, out)
    return out


def belief_values(viol: np.ndarray, cell: tuple[int, int], config: WorldConfig) -> tuple[int, ...]:
    """The BELIEF_FIELDS of one drone as plain ints (for `protocol.state.Discrete.belief`)."""
    return tuple(int(v) for v in features(viol.reshape(1, -1), np.array([cell]), config)[0])


def _observed(readings: np.ndarray, config: WorldConfig, distance_bin: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(readings (T, 3), cells (T, 2) by floor, range bins (T,)): a run of readings as the observation saw them."""
    r = np.asarray(readings, dtype=np.float64).reshape(-1, 3)
    return r, cell_index(r[:, :2], config).astype(np.int64), range_bins(r[:, 2], config, distance_bin)


def from_readings(readings: np.ndarray, config: WorldConfig, distance_bin: float = 1.0) -> np.ndarray:
    """(C,) contradiction counts of a run of (north, east, range) readings since the start or the last find, as the
    observation saw them (cell by floor, range bin and change rounded as `learner.task.observation` rounds them)."""
    r, cells, d = _observed(readings, config, distance_bin)
    delta = change_steps(np.diff(r[:, 2]))
    viol = start(cells[:1], d[:1], config, distance_bin)
    for t in range(1, len(r)):
        update(viol, cells[t - 1:t], cells[t:t + 1], d[t:t + 1], delta[t - 1:t], config, distance_bin)
    return viol[0]


@lru_cache(maxsize=8)
def log_counts(cells: int) -> np.ndarray:
    """log(count) / log(cells^2) for count 0..cells^2 (0 read as 1): one table, so that the single and the
    batched encoders give the same bits."""
    top = math.log(cells * cells)
    return np.array([math.log(max(k, 1)) / top for k in range(cells * cells + 1)])


def encode_belief(values, cells: int) -> list[float]:
    """The network inputs of the belief values (plain ints, or numpy columns of a batch): shares / 100,
    log(count) / log(cells^2), mean moves / (2 (cells - 1))."""
    *shares, count, moves = values
    return [s / 100.0 for s in shares] + [log_counts(cells)[count], moves / (2.0 * max(cells - 1, 1))]



POSSIBLE_NATS = 2.0
"""A cell is possible where its log-likelihood is within this of the best cell's (a likelihood ratio of e^-2, about
0.14): on an exact sensor about the cells in the reading's bin, as the contradiction count keeps them."""


def reading_sigma(range_noise: float, distance_bin: float = 1.0) -> float:
    """The standard error of a range bin as a reading: the sensor's noise and the bin's rounding (bin^2 / 12)."""
    return math.sqrt(range_noise * range_noise + distance_bin * distance_bin / 12.0)


def gaussian_update(squares: np.ndarray, cells: np.ndarray, d: np.ndarray, config: WorldConfig,
                    distance_bin: float = 1.0) -> None:
    """Add, in place, one range bin `d` read at each row's cell to the (N, C) sums of squared range residuals (metres
    squared, seen from the cell centre), and rule out the cells within the found radius (stood on): the Gaussian
    log-likelihood of `protocol.mailbox_posterior.posterior` is -squares / (2 s^2) for any reading error s, so the
    noise enters only where the cells are weighed (`gaussian_possible`) and can be learnt while the readings come."""
    _, dist, _ = _rows(cells, config, distance_bin)
    add_residuals(squares, dist, np.asarray(d, dtype=float).reshape(-1, 1), config, distance_bin)


def add_residuals(squares: np.ndarray, dist: np.ndarray, d: np.ndarray, config: WorldConfig,
                  distance_bin: float = 1.0) -> None:
    """`gaussian_update`'s rule on (N, C) `squares`: add, in place, the squared residual of row i's range bin d[i] to
    each cell `dist` (N, C) metres away, and rule out those within the found radius (`belief_kernels.residual`)."""
    from learner.task.belief_kernels import add_residuals_rows  # compiled: numba loads only where it is used

    rows = np.asarray(d, dtype=float).reshape(-1)
    add_residuals_rows(squares, np.broadcast_to(dist, squares.shape), np.broadcast_to(rows, (squares.shape[0],)),
                       float(distance_bin), float(config.found_radius))


def gaussian_start(cells: np.ndarray, d: np.ndarray, config: WorldConfig, distance_bin: float = 1.0) -> np.ndarray:
    """(N, C) sums of squared residuals after the first reading (`gaussian_update` from nothing)."""
    c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    squares = np.zeros((len(c), config.cells * config.cells))
    gaussian_update(squares, c, d, config, distance_bin)
    return squares


def gaussian_possible(squares: np.ndarray, range_noise, distance_bin: float = 1.0) -> np.ndarray:
    """The contradiction-style mask `features` reads (0 possible, 1 not): the cells whose log-likelihood, with the
    range noise of each row (a number or (N,)) plus the bin's rounding, is within POSSIBLE_NATS of the row's best."""
    best = squares.min(axis=1, keepdims=True)
    return (squares > best + np.reshape(possible_threshold(range_noise, distance_bin), (-1, 1))).astype(np.int32)


def possible_threshold(range_noise, distance_bin: float = 1.0) -> np.ndarray:
    """How far above the best sum of squares a cell is still possible (m^2; per row where the noise is (N,)):
    2 POSSIBLE_NATS times `reading_sigma` squared."""
    noise = np.asarray(range_noise, dtype=float)
    return 2.0 * POSSIBLE_NATS * np.maximum(noise * noise + distance_bin * distance_bin / 12.0, 1e-6)


def gaussian_from_readings(readings: np.ndarray, config: WorldConfig, distance_bin: float = 1.0) -> np.ndarray:
    """(C,) sums of squared residuals of a run of (north, east, range) readings as the observation saw them (cell by
    floor, range bin): the `GaussianFilter` of that run."""
    r, cells, d = _observed(readings, config, distance_bin)
    squares = np.zeros((1, config.cells * config.cells))
    for t in range(len(r)):
        gaussian_update(squares, cells[t:t + 1], d[t:t + 1], config, distance_bin)
    return squares[0]


class GaussianFilter:
    """The belief of a noisy sensor: per cell, the Gaussian log-likelihood of the readings since the start or the
    last find (`gaussian_update`, one reading added per step; the rollouts run the same rule batch-wide). The range
    noise may change as the flight learns it: the readings are then weighed anew."""

    def __init__(self, config: WorldConfig, range_noise: float, distance_bin: float = 1.0) -> None:
        self.config = config
        self.distance_bin = distance_bin
        self.range_noise = range_noise
        self.squares = np.zeros((1, config.cells * config.cells))

    def add(self, x: int, y: int, d: int) -> np.ndarray:
        """Count the range bin `d` read at cell (x, y); the (1, C) contradiction-style mask (0 possible, 1 not)
        that `features` reads."""
        gaussian_update(self.squares, np.array([[x, y]]), np.array([d]), self.config, self.distance_bin)
        return self.possible()

    def possible(self) -> np.ndarray:
        """The (1, C) mask of the possible cells at the current range noise."""
        return gaussian_possible(self.squares, self.range_noise, self.distance_bin)
