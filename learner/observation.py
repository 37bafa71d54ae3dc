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

Each component is divided by its range so the network sees values in [0, 1] (the sign in
[-1, 1]); the discrete values themselves are kept in `ObservationBuilder.discrete` for logs and
the decision messages (the change there in decimetres, an integer).
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from flightsim.world import WorldConfig
from protocol.actions import N_ACTIONS
from protocol.state import CHANGE_STEPS, OBS_MODES, Discrete, check_mode

__all__ = ["OBS_MODES", "CHANGE_STEPS", "N_ACTIONS", "Discrete", "check_mode", "change_steps", "distance_bins", "discretise",
           "observation_space", "encode", "ObservationBuilder"]


def change_steps(change_m: float) -> int:
    """A range change in metres as whole 0.1 m steps, clipped to one move's worth."""
    return int(max(-CHANGE_STEPS, min(CHANGE_STEPS, round(change_m * CHANGE_STEPS))))


def distance_bins(config: WorldConfig, distance_bin: float = 1.0) -> int:
    """Largest distance bin index inside the square."""
    return int(round(config.max_range / distance_bin))


def discretise(config: WorldConfig, north: float, east: float, range_m: float, distance_bin: float = 1.0) -> tuple[int, int, int]:
    """Cell indices of a position and the range rounded to the distance bin, clipped to the square."""
    last = config.cells - 1
    x = min(max(math.floor(north / config.cell), 0), last)
    y = min(max(math.floor(east / config.cell), 0), last)
    d = min(max(int(round(range_m / distance_bin)), 0), distance_bins(config, distance_bin))
    return x, y, d


def observation_space(mode: str, config: WorldConfig) -> spaces.Box:
    """The Box of one observation mode."""
    if check_mode(mode) == "paper":
        return spaces.Box(0.0, 1.0, shape=(3,), dtype=np.float32)
    low = np.array([0, 0, 0, -1, 0, 0, 0, 0], dtype=np.float32)
    return spaces.Box(low, np.ones(8, dtype=np.float32), dtype=np.float32)


def encode(mode: str, s: Discrete, config: WorldConfig, distance_bin: float = 1.0) -> np.ndarray:
    """The network input for a discrete state."""
    last = max(config.cells - 1, 1)
    base = [s.x / last, s.y / last, s.d / max(distance_bins(config, distance_bin), 1)]
    if mode == "paper":
        return np.array(base, dtype=np.float32)
    onehot = [0.0] * N_ACTIONS
    if s.prev_action >= 0:
        onehot[s.prev_action] = 1.0
    return np.array(base + [s.delta / CHANGE_STEPS] + onehot, dtype=np.float32)


class ObservationBuilder:
    """Builds successive observations from (position, range) readings and the actions taken."""

    def __init__(self, mode: str, config: WorldConfig, distance_bin: float = 1.0) -> None:
        self.mode = check_mode(mode)
        self.config = config
        self.distance_bin = distance_bin
        self.space = observation_space(mode, config)
        self.discrete = Discrete(0, 0, 0)

    def reset(self, north: float, east: float, range_m: float) -> np.ndarray:
        """First observation of an episode: no distance change, no previous action."""
        self.discrete = Discrete(*discretise(self.config, north, east, range_m, self.distance_bin))
        return self.observation()

    def step(self, action: int, north: float, east: float, range_m: float, change_m: float) -> np.ndarray:
        """Observation after `action`; `change_m` is the change of the searched mailbox's range."""
        x, y, d = discretise(self.config, north, east, range_m, self.distance_bin)
        delta = 0 if self.mode == "paper" else change_steps(change_m)
        self.discrete = Discrete(x, y, d, delta, action if self.mode == "history" else -1)
        return self.observation()

    def observation(self) -> np.ndarray:
        """The current observation as the network sees it."""
        return encode(self.mode, self.discrete, self.config, self.distance_bin)
