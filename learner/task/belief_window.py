"""The likelihood belief of many rollouts, each row kept on the cells that can still be possible for it.

A rollout estimate simulates a few hundred drones from one decision, each adding a reading a step to the
decision's belief (`learner.task.belief.gaussian_update`: per cell, the sum of squared range residuals). A sum
only grows, and after a few readings each drone's own belief is a handful of cells, so each row keeps the cells
whose sum lies within `margin` of its best (its entries) and a floor: no cell it dropped has a sum below it. At
every step the row's possible threshold (`gaussian_possible`: the best sum plus 2 POSSIBLE_NATS sigma^2) is
checked against the floor: below it, every dropped cell is above the threshold, so the possible cells, and the
features the agent sees, are exactly the whole square's. Where the check fails, that row is rebuilt from its
start and its readings over every cell, in their order (the same numbers the whole-square filter holds), with a
margin four times wider.
"""

from __future__ import annotations

import numpy as np

from flightsim.world import WorldConfig
from learner.task.belief import (POSSIBLE_NATS, add_residuals, distance_table, features_of_counts,
                                 possible_threshold)

MARGIN_NATS = 40.0
"""A row keeps the cells within this many nats of its best (a likelihood ratio of e^-40): narrower windows are
rebuilt more often than they save (bench/estimate_speed.py, 8 to 100 nats tried)."""
WIDEN = 4.0
"""How much wider a row's margin grows where the check fails."""


class BeliefWindow:
    """Rows of the likelihood belief, each on its own cells, with the readings that make them (module docstring)."""

    def __init__(self, base: np.ndarray, origin: np.ndarray, noise: np.ndarray, config: WorldConfig,
                 distance_bin: float = 1.0) -> None:
        self.base = base
        """(B, C) the starting sums of squared residuals; row i starts from base[origin[i]]. Read again when a row is
        rebuilt, so it must not change while the window is in use."""
        self.origin = np.asarray(origin, dtype=np.int64)
        self.config, self.distance_bin = config, distance_bin
        n = len(self.origin)
        noise = np.broadcast_to(np.asarray(noise, dtype=float), (n,))
        self.threshold = possible_threshold(noise, distance_bin)  # `gaussian_possible`'s, per row
        self.margin = self.threshold * (MARGIN_NATS / POSSIBLE_NATS)
        self.dist = distance_table(config, distance_bin)
        self.history = np.zeros((n, 0), dtype=np.int64)
        """(R, T) flat cell index of each reading since the start, in order."""
        self.bins = np.zeros((n, 0))
        """(R, T) the readings' range bins (floats, as `gaussian_update` subtracts them)."""
        self.rebuilt = 0
        """Rows rebuilt because the check failed (the wider path was taken)."""
        # Rows from one start share its kept cells (the widest margin among them: keeping more is always exact).
        sources, at = np.unique(self.origin, return_inverse=True)
        widest = np.zeros(len(sources))
        np.maximum.at(widest, at, self.margin)
        per_source = [self._keep(self.base[b], float(m)) for b, m in zip(sources, widest)]
        counts = np.array([len(cols) for cols, _, _ in per_source], dtype=np.int64)[at]
        self.row = np.repeat(np.arange(n), counts)
        self.col = np.concatenate([per_source[a][0] for a in at]) if n else np.zeros(0, dtype=np.int64)
        self.sq = np.concatenate([per_source[a][1] for a in at]) if n else np.zeros(0)
        self.floor = np.array([per_source[a][2] for a in at], dtype=float)
        self._starts()

    @staticmethod
    def _keep(squares: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray, float]:
        """(kept cells, their sums, the least sum left out (inf: none)) of one row's sums."""
        near = squares <= squares.min() + margin
        cols = np.flatnonzero(near)
        rest = squares[~near]
        return cols, squares[cols], float(rest.min()) if len(rest) else np.inf

    def _starts(self) -> None:
        self.starts = np.r_[0, np.cumsum(np.bincount(self.row, minlength=len(self.origin)))]

    def update(self, cells: np.ndarray, d: np.ndarray) -> None:
        """One more reading per row: range bin `d` at the row's cell (N, 2), as `gaussian_update` adds it."""
        c = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        own = c[:, 0] * self.config.cells + c[:, 1]
        d = np.asarray(d, dtype=float)
        self.history = np.column_stack([self.history, own])
        self.bins = np.column_stack([self.bins, d])
        # (a dropped cell's sum grows too: its floor stays a bound)
        add_residuals(self.sq, self.dist[own[self.row], self.col], d[self.row], self.config, self.distance_bin)

    def take(self, idx: np.ndarray) -> None:
        """Keep the rows `idx` (ascending, as `learner.estimates.rollouts.rollout` keeps its drones)."""
        idx = np.asarray(idx, dtype=np.int64)
        renumber = np.full(len(self.origin), -1, dtype=np.int64)
        renumber[idx] = np.arange(len(idx))
        keep = renumber[self.row] >= 0
        self.row, self.col, self.sq = renumber[self.row[keep]], self.col[keep], self.sq[keep]
        self.origin, self.threshold, self.margin = self.origin[idx], self.threshold[idx], self.margin[idx]
        self.floor, self.history, self.bins = self.floor[idx], self.history[idx], self.bins[idx]
        self._starts()

    def _rebuild(self, rows: np.ndarray) -> None:
        """Rows whose check failed: their sums over every cell from the start and their readings, a wider margin."""
        full = self.base[self.origin[rows]].copy()
        for t in range(self.history.shape[1]):
            add_residuals(full, self.dist[self.history[rows, t]], self.bins[rows, t].reshape(-1, 1), self.config,
                          self.distance_bin)
        self.margin[rows] *= WIDEN
        self.rebuilt += len(rows)
        others = ~np.isin(self.row, rows)
        row, col, sq = [self.row[others]], [self.col[others]], [self.sq[others]]
        for i, r in enumerate(rows):
            cols, kept, self.floor[r] = self._keep(full[i], float(self.margin[r]))
            row.append(np.full(len(cols), r))
            col.append(cols)
            sq.append(kept)
        row_all = np.concatenate(row)
        order = np.argsort(row_all, kind="stable")
        self.row, self.col, self.sq = row_all[order], np.concatenate(col)[order], np.concatenate(sq)[order]
        self._starts()

    def features(self, cells: np.ndarray) -> np.ndarray:
        """(N, 6) the BELIEF_FIELDS of each row (`learner.task.belief.features` of the whole square's mask)."""
        n = len(self.origin)
        while True:
            best = np.minimum.reduceat(self.sq, self.starts[:-1]) if len(self.sq) else np.zeros(0)
            limit = best + self.threshold
            # (a row that left no cell out is the whole square's already)
            failed = np.flatnonzero(~(limit < self.floor) & np.isfinite(self.floor))
            if not len(failed):
                break
            self._rebuild(failed)
        possible = self.sq <= limit[self.row]
        row, col = self.row[possible], self.col[possible]
        k = self.config.cells
        per_north = np.bincount(row * k + col // k, minlength=n * k).reshape(n, k)
        per_east = np.bincount(row * k + col % k, minlength=n * k).reshape(n, k)
        # drop what lies beyond each row's margin: its floor is the least of what was dropped
        far = self.sq > (best + self.margin)[self.row]
        if far.any():
            np.minimum.at(self.floor, self.row[far], self.sq[far])
            near = ~far
            self.row, self.col, self.sq = self.row[near], self.col[near], self.sq[near]
            self._starts()
        return features_of_counts(per_north, per_east, cells, self.config)
