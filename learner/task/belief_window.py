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
from numba import njit

from flightsim.world import WorldConfig
from learner.task.belief import POSSIBLE_NATS, add_residuals, distance_table, possible_threshold, row_features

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
        _add_readings(self.row, self.col, self.sq, own, d, self.dist, float(self.distance_bin),
                      float(self.config.found_radius))

    def take(self, idx: np.ndarray) -> None:
        """Keep the rows `idx` (ascending, as `learner.estimates.rollouts.rollout` keeps its drones)."""
        idx = np.asarray(idx, dtype=np.int64)
        renumber = np.full(len(self.origin), -1, dtype=np.int64)
        renumber[idx] = np.arange(len(idx))
        self.row, self.col, self.sq, self.starts = _compact(renumber[self.row], self.col, self.sq, len(idx))
        self.origin, self.threshold, self.margin = self.origin[idx], self.threshold[idx], self.margin[idx]
        self.floor, self.history, self.bins = self.floor[idx], self.history[idx], self.bins[idx]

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
            best = _best(self.starts, self.sq)
            # (a row that left no cell out is the whole square's already)
            failed = np.flatnonzero(~(best + self.threshold < self.floor) & np.isfinite(self.floor))
            if not len(failed):
                break
            self._rebuild(failed)
        # the features of the possible cells; what lies beyond each row's margin dropped, its floor the least of it
        out, keep = _features_and_drop(self.starts, self.col, self.sq, best, self.threshold, self.margin, self.floor,
                                       np.asarray(cells, dtype=np.int64).reshape(-1, 2), self.config.cells)
        if not keep.all():
            self.row, self.col, self.sq, self.starts = _compact(np.where(keep, self.row, -1), self.col, self.sq, n)
        return out


@njit(cache=True)
def _best(starts: np.ndarray, sq: np.ndarray) -> np.ndarray:
    """Each row's least sum (inf for a row with no cell kept)."""
    n = len(starts) - 1
    best = np.full(n, np.inf)
    for i in range(n):
        for j in range(starts[i], starts[i + 1]):
            if sq[j] < best[i]:
                best[i] = sq[j]
    return best


@njit(cache=True)
def _features_and_drop(starts, col, sq, best, threshold, margin, floor, cells, k):
    """(features (N, 6), the kept entries' mask): `row_features` of each row's possible cells, counted per north and
    per east index, and the cells beyond its margin dropped into its floor (in place)."""
    n = len(starts) - 1
    out = np.zeros((n, 6), dtype=np.int64)
    keep = np.ones(len(sq), dtype=np.bool_)
    per_north = np.zeros(k, dtype=np.int64)
    per_east = np.zeros(k, dtype=np.int64)
    for i in range(n):
        limit = best[i] + threshold[i]
        far = best[i] + margin[i]
        per_north[:] = 0
        per_east[:] = 0
        for j in range(starts[i], starts[i + 1]):
            s = sq[j]
            if s <= limit:
                per_north[col[j] // k] += 1
                per_east[col[j] % k] += 1
            if s > far:
                keep[j] = False
                if s < floor[i]:
                    floor[i] = s
        row_features(per_north, per_east, cells[i, 0], cells[i, 1], out[i])
    return out, keep


@njit(cache=True)
def _add_readings(row, col, sq, own, d, dist, distance_bin, found_radius):
    """`add_residuals` on the kept entries: row r's reading, range bin d[r] at flat cell own[r]."""
    for j in range(len(sq)):
        r = row[j]
        m = dist[own[r], col[j]]
        e = m - d[r] * distance_bin
        sq[j] += e * e
        if m < found_radius:
            sq[j] = np.inf


@njit(cache=True)
def _compact(row, col, sq, n):
    """(row, col, sq, starts) of the entries whose row is not -1 (rows renumbered below n, order kept)."""
    m = 0
    for j in range(len(row)):
        m += row[j] >= 0
    new_row = np.empty(m, dtype=np.int64)
    new_col = np.empty(m, dtype=col.dtype)
    new_sq = np.empty(m, dtype=sq.dtype)
    starts = np.zeros(n + 1, dtype=np.int64)
    at = 0
    for j in range(len(row)):
        if row[j] >= 0:
            new_row[at], new_col[at], new_sq[at] = row[j], col[j], sq[j]
            starts[row[j] + 1] += 1
            at += 1
    for i in range(n):
        starts[i + 1] += starts[i]
    return new_row, new_col, new_sq, starts
