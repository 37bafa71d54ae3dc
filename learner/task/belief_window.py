"""The likelihood belief of many rollouts, kept on the cells that can still be possible: the same features, less work.

A rollout estimate simulates a few hundred drones from one decision, each adding a reading a step to the
decision's belief (`learner.task.belief.gaussian_update`: per cell, the sum of squared range residuals). Most of
the 1600 cells lie far above the best and stay there, and a cell's sum only grows, so the window keeps the cells
whose starting sum lies within `margin` of the row's best start and checks at every step, per row, that the best
kept sum plus the possible-cell threshold (`gaussian_possible`) still lies at or below the best start plus
`margin`. Then every cell left out is above the threshold and the best cell is a kept one: the possible cells,
and the features the agent sees, are exactly the whole square's. Where the check fails for a row, the window
widens (the margin four times wider, up to every cell) and replays every row's readings over the new cells in
their order, so the sums are the same numbers the whole-square filter holds.
"""

from __future__ import annotations

import numpy as np

from flightsim.world import WorldConfig
from learner.task.belief import POSSIBLE_NATS, distance_table, features_of_counts

MARGIN_NATS = 128.0
"""The first window: cells within this many nats of the row's best at the start (a likelihood ratio of e^-16)."""
WIDEN = 4.0
"""How much wider the margin grows where the check fails."""
MAX_WIDENINGS = 5
"""Past this many widenings the window takes every cell (the margin infinite): the check then holds by itself."""


class BeliefWindow:
    """Rows of the likelihood belief on a subset of the cells, with the readings that make them (`module docstring`)."""

    def __init__(self, base: np.ndarray, origin: np.ndarray, noise: np.ndarray, config: WorldConfig,
                 distance_bin: float = 1.0) -> None:
        self.base = base
        """(B, C) the starting sums of squared residuals; row i of the window starts from base[origin[i]]. Read again
        when the window widens, so it must not change while the window is in use."""
        self.origin = np.asarray(origin, dtype=np.int64)
        self.config, self.distance_bin = config, distance_bin
        noise = np.broadcast_to(np.asarray(noise, dtype=float), self.origin.shape)
        s2 = np.maximum(noise * noise + distance_bin * distance_bin / 12.0, 1e-6)  # `gaussian_possible`'s
        self.threshold = 2.0 * POSSIBLE_NATS * s2
        self.best_start = base.min(axis=1)
        self.margin = MARGIN_NATS * 2.0 * float(s2.max()) if len(s2) else 0.0
        self.cells = np.zeros((len(self.origin), 0), dtype=np.int64)
        """(R, T) flat cell index of each reading since the start, in order."""
        self.bins = np.zeros((len(self.origin), 0))
        """(R, T) the readings' range bins (as floats, as `gaussian_update` subtracts them)."""
        self.widenings = 0
        self._fit()

    def _fit(self) -> None:
        """The kept cells at the current margin (all of them once it passes every finite sum) and their sums, replayed."""
        rows = np.unique(self.origin)
        near = self.base[rows] <= (self.best_start[rows] + self.margin)[:, None]
        self.columns = np.flatnonzero(near.any(axis=0))
        self.all = len(self.columns) == self.base.shape[1]
        k = self.config.cells
        self.dist = distance_table(self.config, self.distance_bin)[:, self.columns]
        one_hot = np.zeros((len(self.columns), 2 * k), dtype=np.float32)
        one_hot[np.arange(len(self.columns)), self.columns // k] = 1.0
        one_hot[np.arange(len(self.columns)), k + self.columns % k] = 1.0
        self.one_hot = one_hot
        self.squares = self.base[:, self.columns][self.origin]
        for t in range(self.cells.shape[1]):
            self._add(self.cells[:, t], self.bins[:, t])

    def _add(self, own: np.ndarray, d: np.ndarray) -> None:
        dist = self.dist[own]
        self.squares += (dist - d.reshape(-1, 1) * self.distance_bin) ** 2
        self.squares[dist < self.config.found_radius] = np.inf

    def update(self, cells: np.ndarray, d: np.ndarray) -> None:
        """One more reading per row: range bin `d` at the row's cell (N, 2), as `gaussian_update` adds it."""
        c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        own = c[:, 0] * self.config.cells + c[:, 1]
        d = np.asarray(d, dtype=float)
        self.cells = np.column_stack([self.cells, own])
        self.bins = np.column_stack([self.bins, d])
        self._add(own, d)

    def take(self, idx: np.ndarray) -> None:
        """Keep the rows `idx` (in that order), as `Drones.take` keeps the drones."""
        self.origin, self.threshold = self.origin[idx], self.threshold[idx]
        self.cells, self.bins, self.squares = self.cells[idx], self.bins[idx], self.squares[idx]

    def features(self, cells: np.ndarray) -> np.ndarray:
        """(N, 6) the BELIEF_FIELDS of each row (`learner.task.belief.features` of the whole square's mask)."""
        while True:
            best = self.squares.min(axis=1)
            limit = best + self.threshold
            if self.all or np.all(limit <= self.best_start[self.origin] + self.margin):
                break
            self.widenings += 1
            self.margin = self.margin * WIDEN if self.widenings < MAX_WIDENINGS else np.inf
            self._fit()
        possible = (self.squares <= limit[:, None]).astype(np.float32)
        counts = (possible @ self.one_hot).astype(np.int64)
        k = self.config.cells
        return features_of_counts(counts[:, :k], counts[:, k:], cells, self.config)
