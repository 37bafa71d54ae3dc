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

Rows are slots: a rollout's drones keep their slot while they fly, and each call names the slots still flying
(`live`), so nothing is copied when drones stop. The per-row, per-cell work runs in compiled loops (numba).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from flightsim.world import WorldConfig
from learner.task.belief import POSSIBLE_NATS, add_residuals, distance_table, possible_threshold
from learner.task.belief_kernels import residual, row_features

MARGIN_NATS = 40.0
"""A row keeps the cells within this many nats of its best (a likelihood ratio of e^-40): narrower windows are
rebuilt more often than they save (bench/estimate_speed.py, 8 to 100 nats tried)."""
WIDEN = 4.0
"""How much wider a row's margin grows where the check fails."""


class BeliefWindow:
    """Slots of the likelihood belief, each on its own cells, with the readings that make them (module docstring)."""

    def __init__(self, base: np.ndarray, origin: np.ndarray, noise: np.ndarray, config: WorldConfig,
                 distance_bin: float = 1.0, capacity: int = 8) -> None:
        self.base = base
        """(B, C) the starting sums of squared residuals; slot i starts from base[origin[i]]. Read again when a slot
        is rebuilt, so it must not change while the window is in use."""
        self.origin = np.asarray(origin, dtype=np.int64)
        self.config, self.distance_bin = config, distance_bin
        n = len(self.origin)
        noise = np.broadcast_to(np.asarray(noise, dtype=float), (n,))
        self.threshold = possible_threshold(noise, distance_bin)  # `gaussian_possible`'s, per slot
        self.margin = self.threshold * (MARGIN_NATS / POSSIBLE_NATS)
        self.dist = distance_table(config, distance_bin)
        capacity = max(int(capacity), 1)  # readings to room for (more grow it): a rollout's steps left
        self.history = np.zeros((n, capacity), dtype=np.int64)
        """(slots, capacity) flat cell index of each reading since the start, in order (the first `readings`)."""
        self.bins = np.zeros((n, capacity))
        """(slots, capacity) the readings' range bins (floats, as `gaussian_update` subtracts them)."""
        self.readings = 0
        """Readings added since the start (every live slot has them all: a slot stops for good)."""
        self.rebuilt = 0
        """Slots rebuilt because the check failed (the wider path was taken)."""
        # Slots from one start share its kept cells (the widest margin among them: keeping more is always exact).
        sources, at = np.unique(self.origin, return_inverse=True)
        widest = np.zeros(len(sources))
        np.maximum.at(widest, at, self.margin)
        per_source = [self._keep(self.base[b], float(m)) for b, m in zip(sources, widest)]
        counts = np.array([len(cols) for cols, _, _ in per_source], dtype=np.int64)[at]
        self.end = np.cumsum(counts)
        self.start = self.end - counts
        self.col = np.concatenate([per_source[a][0] for a in at]) if n else np.zeros(0, dtype=np.int64)
        self.sq = np.concatenate([per_source[a][1] for a in at]) if n else np.zeros(0)
        self.floor = np.array([per_source[a][2] for a in at], dtype=float)
        self.best = np.array([kept.min() if len(kept) else np.inf for _, kept, _ in per_source], dtype=float)[at]
        """Each slot's least kept sum (kept current by `update`)."""

    @staticmethod
    def _keep(squares: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray, float]:
        """(kept cells, their sums, the least sum left out (inf: none)) of one slot's sums."""
        near = squares <= squares.min() + margin
        cols = np.flatnonzero(near)
        rest = squares[~near]
        return cols, squares[cols], float(rest.min()) if len(rest) else np.inf

    def entries(self, slot: int) -> tuple[np.ndarray, np.ndarray]:
        """(cells, sums) the slot keeps."""
        return self.col[self.start[slot]:self.end[slot]], self.sq[self.start[slot]:self.end[slot]]

    def update(self, live: np.ndarray, own: np.ndarray, d: np.ndarray) -> None:
        """One more reading per live slot: range bin `d` at flat cell `own`, as `gaussian_update` adds it."""
        if self.readings == self.history.shape[1]:
            self.history = np.pad(self.history, ((0, 0), (0, self.readings)))
            self.bins = np.pad(self.bins, ((0, 0), (0, self.readings)))
        # (a dropped cell's sum grows too: its floor stays a bound)
        _add_readings(np.asarray(live, dtype=np.int64), self.start, self.end, self.col, self.sq, self.best,
                      self.history, self.bins, self.readings, np.asarray(own, dtype=np.int64),
                      np.asarray(d, dtype=float), self.dist, float(self.distance_bin), float(self.config.found_radius))
        self.readings += 1

    def features(self, live: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """(len(live), 6) the BELIEF_FIELDS of each live slot at its cell (N, 2) (`learner.task.belief.features` of
        the whole square's mask)."""
        live = np.asarray(live, dtype=np.int64)
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        # the features of the possible cells; what lies beyond each slot's margin dropped, its floor the least of it
        out, failed = _features_and_drop(live, self.start, self.end, self.col, self.sq, self.best, self.threshold,
                                         self.margin, self.floor, cells, self.config.cells)
        if len(failed):  # (their check failed: rebuilt, they are wide enough afterwards, and counted again)
            self._rebuild(live[failed])
            out[failed] = _features_and_drop(live[failed], self.start, self.end, self.col, self.sq, self.best,
                                             self.threshold, self.margin, self.floor, cells[failed],
                                             self.config.cells)[0]
        return out

    def _rebuild(self, slots: np.ndarray) -> None:
        """Slots whose check failed: their sums over every cell from the start and their readings, margins widened
        until the check holds."""
        full = self.base[self.origin[slots]].copy()
        for k in range(self.readings):
            add_residuals(full, self.dist[self.history[slots, k]], self.bins[slots, k].reshape(-1, 1), self.config,
                          self.distance_bin)
        self.rebuilt += len(slots)
        cols, sqs = [self.col], [self.sq]
        at = len(self.sq)
        for i, s in enumerate(slots):
            while True:
                self.margin[s] *= WIDEN
                kept_cols, kept, self.floor[s] = self._keep(full[i], float(self.margin[s]))
                self.best[s] = kept.min() if len(kept) else np.inf
                if self.best[s] + self.threshold[s] < self.floor[s] or not np.isfinite(self.floor[s]):
                    break
            self.start[s], self.end[s] = at, at + len(kept_cols)
            at += len(kept_cols)
            cols.append(kept_cols)
            sqs.append(kept)
        self.col, self.sq = np.concatenate(cols), np.concatenate(sqs)


@njit(cache=True)
def _features_and_drop(live, start, end, col, sq, best, threshold, margin, floor, cells, k):
    """`row_features` of each live slot's possible cells, counted per north and per east index; the cells beyond its
    margin dropped (its entries packed in place) into its floor. Also the positions of the slots whose check failed
    (a dropped cell may be possible: their features are not the whole square's until they are rebuilt)."""
    out = np.zeros((len(live), 6), dtype=np.int64)
    failed = np.zeros(len(live), dtype=np.bool_)
    per_north = np.zeros(k, dtype=np.int64)
    per_east = np.zeros(k, dtype=np.int64)
    for i in range(len(live)):
        s = live[i]
        limit = best[s] + threshold[s]
        # (a slot that left no cell out is the whole square's already)
        failed[i] = not (limit < floor[s]) and np.isfinite(floor[s])
        far = best[s] + margin[s]
        per_north[:] = 0
        per_east[:] = 0
        w = start[s]
        for j in range(start[s], end[s]):
            v = sq[j]
            if v <= limit:
                per_north[col[j] // k] += 1
                per_east[col[j] % k] += 1
            if v > far:
                if v < floor[s]:
                    floor[s] = v
            else:
                col[w], sq[w] = col[j], v
                w += 1
        end[s] = w
        row_features(per_north, per_east, cells[i, 0], cells[i, 1], out[i])
    return out, np.flatnonzero(failed)


@njit(cache=True)
def _add_readings(live, start, end, col, sq, best, history, bins, t, own, d, dist, distance_bin, found_radius):
    """`add_residuals` on the live slots' kept cells (slot live[i]'s reading: range bin d[i] at flat cell own[i]),
    the reading kept as the slot's t-th, and each slot's least sum after it."""
    for i in range(len(live)):
        s = live[i]
        history[s, t], bins[s, t] = own[i], d[i]
        low = np.inf
        for j in range(start[s], end[s]):
            sq[j] = residual(sq[j], dist[own[i], col[j]], d[i], distance_bin, found_radius)
            if sq[j] < low:
                low = sq[j]
        best[s] = low
