"""The belief features' rule in compiled form (numba): the six BELIEF_FIELDS of possible cells counted per north and per
east index, row by row. `learner.task.belief.features_of_counts` (the whole square's filter) and the rollouts' belief
window (`learner.task.belief_window`) both compute with `row_features`. Imported only where it runs: numba costs
about a second to load.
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
