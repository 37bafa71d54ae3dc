"""The belief's rules in compiled form (numba), one each: a reading's squared residual added to a cell's sum
(`residual`), and the six BELIEF_FIELDS of possible cells counted per north and per east index (`row_features`).
The whole square's filter (`learner.task.belief.add_residuals`, `features_of_counts`) and the rollouts' belief window
(`learner.task.belief_window`) both compute with them. Imported only where they run: numba costs about a second to
load.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def features_of_counts_rows(per_north, per_east, cells, out) -> None:
    """`learner.task.belief.features_of_counts` into `out`, row by row."""
    for i in range(len(cells)):
        row_features(per_north[i], per_east[i], cells[i, 0], cells[i, 1], out[i])


@njit(cache=True, error_model="numpy")
def row_features(per_north, per_east, x, y, out) -> None:
    """One row of `learner.task.belief.features_of_counts` into `out`: the features rule, used by the whole-square
    filter and by the rollouts' window alike."""
    count = left = right = fwd = back = manhattan = 0
    for j in range(len(per_north)):
        count += per_north[j]
        fwd += per_north[j] * (j > x)
        back += per_north[j] * (j < x)
        left += per_east[j] * (j < y)
        right += per_east[j] * (j > y)
        manhattan += per_north[j] * abs(j - x) + per_east[j] * abs(j - y)
    out[0] = np.int64(np.rint(100.0 * left / count))
    out[1] = np.int64(np.rint(100.0 * right / count))
    out[2] = np.int64(np.rint(100.0 * fwd / count))
    out[3] = np.int64(np.rint(100.0 * back / count))
    out[4] = count
    out[5] = np.int64(np.rint(manhattan / count))


@njit(cache=True)
def residual(total, m, d, distance_bin, found_radius):
    """A cell's sum of squared range residuals after one more reading: range bin `d` read `m` metres from the cell
    (inf within the found radius: the drone stood on it)."""
    if m < found_radius:
        return np.inf
    e = m - d * distance_bin
    return total + e * e


@njit(cache=True)
def add_residuals_rows(squares, dist, d, distance_bin, found_radius) -> None:
    """`residual` in place on every cell of (N, C) `squares`, `dist` metres away, with row i's range bin d[i]."""
    for i in range(squares.shape[0]):
        for j in range(squares.shape[1]):
            squares[i, j] = residual(squares[i, j], dist[i, j], d[i], distance_bin, found_radius)
