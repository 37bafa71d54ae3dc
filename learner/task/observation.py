"""The observation: one implementation for the grid backend, the flight backend and the pilot.

Modes:
- `paper`: (x, y, distance), discretised, as in the paper: the drone's cell indices north and
  east and the range to the mailbox rounded to `distance_bin` metres.
- `history`: the paper's three plus the last distance change (metres, rounded to 0.1 m, in
  [-1, 1]: a 1 m move changes the range by at most 1 m) and the previous action (one-hot, all
  zeros before the first move). The size of the change tells the angle between the move and
  the direction to the mailbox, not only its sign. The paper's observation does
  not say in which direction the mailbox lies, so an agent on it cannot do much better than a
  random walk; one step of history lets it follow the range gradient.
- `history2`: `history` plus the range change and the previous action of the step before
  (13 floats: x, y, d, change, one-hot(previous action), change before, one-hot(action before);
  0 and all zeros before the second move). A memoryless policy over `history` can be caught
  in a short loop on some mailbox layouts; the second step lets it tell more of them apart
  (mission_files/models/README.md, "More memory, measured").
- `belief`: `history` plus what a filter over every reading since the start (or the last find) makes of
  them (`learner.task.belief`): the share of the mailbox cells still possible in each move's direction, how
  many are possible and their mean Manhattan distance (14 floats). `history2` remembers two steps; the
  belief summarises all of them, which is what the shortest search needs.

Each component is divided by its range so the network sees values in [0, 1] (the sign in
[-1, 1]); the discrete values themselves are kept in `ObservationBuilder.discrete` for logs and
the decision messages (the change there in decimetres, an integer).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
from gymnasium import spaces

from flightsim.grid import cell_index, change_steps, range_bins
from flightsim.grid import max_bin as distance_bins
from flightsim.world import WorldConfig
from protocol.actions import N_ACTIONS
from learner.task.belief import BELIEF_FIELDS, GaussianFilter, belief_values, encode_belief
from learner.task.belief import start as belief_start
from learner.task.belief import update as belief_update
from protocol.state import CHANGE_STEPS, OBS_MODES, Discrete, check_mode, history_steps

__all__ = ["OBS_MODES", "CHANGE_STEPS", "N_ACTIONS", "Discrete", "check_mode", "history_steps", "change_steps",
           "distance_bins", "discretise", "observation_space", "encode", "encode_columns", "encode_rows",
           "state_keys", "state_key", "ObservationBuilder", "CodecTable", "codec_table", "key_ranges"]


_ONE_HOT = [[0.0] * N_ACTIONS] + [[float(a == b) for b in range(N_ACTIONS)] for a in range(N_ACTIONS)]
"""The one-hot of no action (-1) and of each action, by action + 1."""


def discretise(config: WorldConfig, north: float, east: float, range_m: float, distance_bin: float = 1.0) -> tuple[int, int, int]:
    """Cell indices of a position and the range rounded to the distance bin, clipped to the square."""
    return (int(cell_index(north, config)), int(cell_index(east, config)),
            int(range_bins(range_m, config, distance_bin)))


def observation_space(mode: str, config: WorldConfig) -> spaces.Box:
    """The Box of one observation mode: 3 floats in [0, 1], then per remembered step a change in [-1, 1] and a one-hot."""
    low = [0.0, 0.0, 0.0] + [-1.0, *[0.0] * N_ACTIONS] * history_steps(mode)
    low += [0.0] * (len(BELIEF_FIELDS) if mode == "belief" else 0)
    return spaces.Box(np.array(low, dtype=np.float32), np.ones(len(low), dtype=np.float32), dtype=np.float32)


def encode_columns(x, y, d, memory, last: int, bins: int, belief=None) -> list:
    """The network input, column by column: the cell and range bin scaled to [0, 1], then for each (change in
    decimetres, previous action) of `memory` (the latest first) the change / CHANGE_STEPS and the action's one-hot
    (all zeros for -1), then the belief's values if any (`learner.task.belief.encode_belief`). `last` is the largest
    cell index, `bins` the largest range bin. The values are plain numbers for one state or numpy columns for a
    batch, with the same float64 arithmetic: the one encoding of every observation (`encode`, `encode_rows`)."""
    cols = [x / last, y / last, d / max(bins, 1)]
    for delta, prev in memory:
        cols.append(delta / CHANGE_STEPS)
        # The action's one-hot: a row of the table for one state (the cheapest in Python), compared for a batch.
        cols += _ONE_HOT[prev + 1] if isinstance(prev, int) else [(prev == a) * 1.0 for a in range(N_ACTIONS)]
    if belief is not None:
        cols += encode_belief(belief, last + 1)
    return cols


def encode(mode: str, s: Discrete, config: WorldConfig, distance_bin: float = 1.0) -> np.ndarray:
    """The network input for a discrete state."""
    belief = s.belief_in(mode) or None
    return np.array(encode_columns(s.x, s.y, s.d, s.memory(mode), max(config.cells - 1, 1),
                                   distance_bins(config, distance_bin), belief), dtype=np.float32)


def encode_rows(x: np.ndarray, y: np.ndarray, d: np.ndarray, memory, last: int, bins: int, belief=None) -> np.ndarray:
    """`encode_columns` of a batch as (N, width) float32 rows; `belief` is the (N, 6) filter features or None."""
    cols = encode_columns(x, y, d, memory, last, bins, None if belief is None else list(np.asarray(belief).T))
    out = np.empty((len(x), len(cols)), dtype=np.float32)
    for i, col in enumerate(cols):  # each float64 column rounded to float32 as it is written (as astype rounds)
        out[:, i] = col
    return out


def key_ranges(mode: str, cells: int, bins: int) -> list[tuple[int, int]]:
    """The (lowest, highest) value of each column of a state key (`state_keys`' order): x, y, d, then per remembered
    step (change in decimetres, previous action), then the belief's fields (shares in percent, count, mean moves)."""
    last = max(cells - 1, 1)
    ranges = [(0, last), (0, last), (0, max(bins, 0))]
    ranges += [(-CHANGE_STEPS, CHANGE_STEPS), (-1, N_ACTIONS - 1)] * history_steps(mode)
    if mode == "belief":
        ranges += [(0, 100)] * 4 + [(0, cells * cells), (0, 2 * last)]
    return ranges


@dataclasses.dataclass(frozen=True)
class CodecTable:
    """`encode_rows` tabulated: every encoded column depends on one column of the state key, so its float32 value
    for each value that column can take is looked up instead of computed (`table[c, key[source[c]] - low[source[c]]]`).
    Built by running `encode_rows` itself over every value (`codec_table`): the same bits, one codec."""

    table: np.ndarray
    """(width, values) float32: encoded column c for each value of its source key column, from that column's low."""
    source: np.ndarray
    """(width,) the state key column each encoded column is computed from."""
    low: np.ndarray
    """(key columns,) each key column's lowest value (`key_ranges`)."""


@functools.lru_cache(maxsize=8)
def codec_table(mode: str, cells: int, bins: int) -> CodecTable:
    """The `CodecTable` of a mode and square (`cells` per side, `bins` the largest range bin)."""
    ranges = key_ranges(mode, cells, bins)
    size = max(hi - lo + 1 for lo, hi in ranges)
    span = np.arange(size)
    lows = np.array([lo for lo, _ in ranges], dtype=np.int64)

    def encoded(varied: int | None) -> np.ndarray:
        # every key column at its lowest, except `varied`, which takes each of its values (repeating its highest)
        cols = [np.full(size, lo, dtype=np.int64) for lo, _ in ranges]
        if varied is not None:
            lo, hi = ranges[varied]
            cols[varied] = lo + np.minimum(span, hi - lo)
        return _encode_keys(cols, mode, cells, bins)

    base = encoded(None)
    width = base.shape[1]
    source = np.full(width, -1, dtype=np.int64)
    for k in range(len(ranges)):
        moved = np.flatnonzero(np.any(encoded(k) != base, axis=0))
        if np.any(source[moved] >= 0):
            raise ValueError(f"{mode}: an encoded column depends on two key columns; the codec cannot be tabulated")
        source[moved] = k
    source[source < 0] = 0  # constant columns: any source gives their one value
    table = np.zeros((width, size), dtype=np.float32)
    for k in range(len(ranges)):
        cols = np.flatnonzero(source == k)
        table[cols] = encoded(k)[:, cols].T
    table.flags.writeable = False
    return CodecTable(table, source, lows)


def _encode_keys(cols: list[np.ndarray], mode: str, cells: int, bins: int) -> np.ndarray:
    """`encode_rows` of state key columns (`key_ranges`' order)."""
    steps = history_steps(mode)
    memory = [(cols[3 + 2 * k], cols[4 + 2 * k]) for k in range(steps)]
    belief = np.stack(cols[3 + 2 * steps:], axis=1) if mode == "belief" else None
    return encode_rows(cols[0], cols[1], cols[2], memory, max(cells - 1, 1), bins, belief)


def _memory_columns(mode: str) -> range:
    """Where each remembered (change, one-hot of the action) block starts in an encoded observation."""
    return range(3, 3 + (1 + N_ACTIONS) * history_steps(mode), 1 + N_ACTIONS)


def _decode_columns(v, mode: str, cells: int, bins: int, rint, exp) -> list:
    """`encode_columns` inverted: the state key's values from the encoded columns `v` (plain numbers or numpy
    columns; `rint` and `exp` the matching rounding, half to even, and exponential)."""
    last = max(cells - 1, 1)
    key = [rint(v[0] * last), rint(v[1] * last), rint(v[2] * max(bins, 1))]
    for c in _memory_columns(mode):
        # The action's one-hot back to its index (-1 for all zeros).
        key += [rint(v[c] * CHANGE_STEPS), sum((a + 1) * (v[c + 1 + a] > 0.5) for a in range(N_ACTIONS)) - 1]
    if mode == "belief":  # learner.task.belief.encode_belief, inverted
        b = 3 + (1 + N_ACTIONS) * history_steps(mode)
        key += [rint(v[b + k] * 100.0) for k in range(4)]
        key += [rint(exp(v[b + 4] * math.log(cells * cells))), rint(v[b + 5] * 2.0 * last)]
    return key


def state_keys(obs: np.ndarray, mode: str, cells: int, bins: int) -> np.ndarray:
    """The discrete state keys (x, y, d[, delta, prev[, delta before, prev before]][, belief]) of encoded observations."""
    obs = np.asarray(obs, dtype=np.float64).reshape(len(obs), -1)
    return np.stack(_decode_columns(list(obs.T), mode, cells, bins, np.rint, np.exp), axis=1).astype(np.int64)


def state_key(obs: np.ndarray, mode: str, cells: int, bins: int) -> tuple[int, ...]:
    """`state_keys` of one observation in plain Python (called on every training step, where numpy's per-call cost
    would be most of the recorder's time); the same decoding."""
    return tuple(_decode_columns(obs.reshape(-1).tolist(), mode, cells, bins, round, math.exp))


class ObservationBuilder:
    """Builds successive observations from (position, range) readings and the actions taken."""

    def __init__(self, mode: str, config: WorldConfig, distance_bin: float = 1.0) -> None:
        self.mode = check_mode(mode)
        self.config = config
        self.distance_bin = distance_bin
        self.space = observation_space(mode, config)
        self.discrete = Discrete(0, 0, 0)
        self.belief: np.ndarray | None = None
        """belief: the filter's contradiction counts per cell (`learner.task.belief`), (1, cells^2); None otherwise."""
        self.range_sigma: float | None = None
        """belief: the range noise (metres) the readings are weighed with (`learner.task.belief.GaussianFilter`);
        None: an exact sensor, the contradiction count (set before a reset; the env sets its episode's noise)."""
        self._gauss: GaussianFilter | None = None

    def reset(self, north: float, east: float, range_m: float) -> np.ndarray:
        """First observation of an episode (or of the search after a find): no distance change, no previous action."""
        x, y, d = discretise(self.config, north, east, range_m, self.distance_bin)
        self.discrete = Discrete(x, y, d, belief=self._start_belief(x, y, d) if self.mode == "belief" else ())
        return self.observation()

    def _start_belief(self, x: int, y: int, d: int) -> tuple[int, ...]:
        """The belief of a first reading (the start, or the next mailbox after a find): its values."""
        if self.range_sigma is not None:
            self._gauss = GaussianFilter(self.config, self.range_sigma, self.distance_bin)
            self.belief = self._gauss.add(x, y, d)
            return belief_values(self.belief, (x, y), self.config)
        self._gauss = None
        self.belief = belief_start(np.array([[x, y]]), np.array([d]), self.config, self.distance_bin)
        return belief_values(self.belief, (x, y), self.config)

    def step(self, action: int, north: float, east: float, range_m: float, change_m: float,
             found: bool = False) -> np.ndarray:
        """Observation after `action`; `change_m` is the change of the searched mailbox's range, `found` whether
        the move found it (the belief then starts over on the next mailbox, from this reading).

        The builder remembers what the mode observes of the steps before (history2: the previous step's change
        and action; belief: what every reading since the start or the last find allows)."""
        x, y, d = discretise(self.config, north, east, range_m, self.distance_bin)
        delta = int(change_steps(change_m))
        belief = ()
        if self.mode == "belief" and found:
            belief = self._start_belief(x, y, d)
        elif self.mode == "belief" and self._gauss is not None:
            self.belief = self._gauss.add(x, y, d)
            belief = belief_values(self.belief, (x, y), self.config)
        elif self.mode == "belief":
            before = self.discrete
            belief_update(self.belief, np.array([[before.x, before.y]]), np.array([[x, y]]), np.array([d]),
                          np.array([delta]), self.config, self.distance_bin)
            belief = belief_values(self.belief, (x, y), self.config)
        self.discrete = self.discrete.after(self.mode, x, y, d, delta, action, belief)
        return self.observation()

    def weigh_with(self, range_noise: float) -> np.ndarray:
        """Weigh the readings with this range noise (learnt in flight) from now on, those so far included; the current
        observation with it. Where the count filter runs, the likelihood belief takes over at the next start."""
        self.range_sigma = range_noise
        if self._gauss is not None and self._gauss.range_noise != range_noise:
            self._gauss.range_noise = range_noise
            self.belief = self._gauss.possible()
            s = self.discrete
            self.discrete = dataclasses.replace(s, belief=belief_values(self.belief, (s.x, s.y), self.config))
        return self.observation()

    def belief_filter(self) -> tuple[np.ndarray | None, float | None]:
        """The filter behind the belief values, as the rollouts continue it (`learner.estimates.rollouts.Drones`):
        (contradiction counts, None), or (sums of squared residuals, the range noise they weigh readings with)."""
        if self._gauss is not None:
            return self._gauss.squares, self._gauss.range_noise
        return self.belief, None

    def observation(self) -> np.ndarray:
        """The current observation as the network sees it."""
        return encode(self.mode, self.discrete, self.config, self.distance_bin)
