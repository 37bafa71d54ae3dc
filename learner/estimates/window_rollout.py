"""The rollouts of the likelihood belief in compiled loops: `learner.estimates.rollouts.rollout`'s loop, each drone a
slot of a `BeliefWindow` and of flat state arrays that `_move_rows` moves in place by the grid's own rules
(`flightsim.grid`'s functions compiled by numba), so nothing is copied as drones stop. The same outcomes, draw for
draw, as the whole square's numpy loop (`tests/test_learner_belief_window.py`). Imported only where it runs: numba
costs about a second to load.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from flightsim import grid
from flightsim.grid import MOVE_ARRAY, max_bin, range_bins
from flightsim.world import WorldConfig
from learner.policy import greedy_actions
from learner.task.belief_window import BeliefWindow
from learner.task.observation import codec_table, distance_bins, history_steps


def window_rollout(layers: list, mode: str, config: WorldConfig, d, forced: np.ndarray, left: np.ndarray,
                   sigma: float, range_noise: float, rng: np.random.Generator | None, base: np.ndarray,
                   origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`rollout` of the likelihood belief: `rollouts.observe` and `rollouts.move` step for step (the same draws),
    each drone a slot of a `BeliefWindow` and of flat state arrays that the compiled `_move_rows` moves in place. `d`
    is the rollouts' `Drones` (read, not changed); returns (success, steps) per row."""
    n = len(d.cell)
    success = np.zeros(n, dtype=bool)
    steps = np.zeros(n, dtype=np.int64)
    live = np.flatnonzero(left > 0)
    window = BeliefWindow(base, origin, d.belief_noise, config, capacity=int(left.max()) if n else 1)
    cell = d.cell.astype(np.int64)  # (copies: `d` is consumed)
    box = d.mailbox.astype(float)
    seen = d.seen_range.astype(float)
    seen_bin = range_bins(seen, config)  # what the agent reads of `seen` (written by `_move_rows` as it moves)
    memory = [a.astype(np.int64) for a in (d.delta, d.prev, d.delta_before, d.prev_before)]
    history = history_steps(mode)
    bins, top = distance_bins(config), max_bin(config)
    codec = codec_table(mode, config.cells, bins)
    t = 0
    while len(live):
        t += 1

        def observe() -> np.ndarray:
            features = window.features(live, cell[live])
            return _encode_slots(live, cell, seen_bin, *memory, history, features, codec.table, codec.source,
                                 codec.low)

        acts = greedy_actions(layers, forced[live] if t == 1 else None, observe)
        m = len(live)
        failed = rng.random(m) < sigma if sigma > 0 else np.zeros(0, dtype=bool)
        noise = rng.normal(0.0, range_noise, size=m) if range_noise > 0 else np.zeros(0)
        own, d_bin, still = _move_rows(live, np.asarray(acts, dtype=np.int64), failed, noise, cell, box, seen,
                                       seen_bin, *memory, history, config.cells, float(config.cell),
                                       float(config.found_radius), 1.0, top, success, steps, left, t)
        window.update(live, own, d_bin)
        live = still
    return success, steps


_inside = njit(grid.inside)
_centre_range = njit(grid.centre_range)
_searched_change = njit(grid.searched_change)
_change_steps = njit(grid.change_steps)
_round_bins = njit(grid.round_bins)


@njit(cache=True)
def _move_rows(live, acts, failed, noise, cell, box, seen, seen_bin, delta, prev, delta_before, prev_before, history,
               cells, cell_m, found_radius, distance_bin, top, success, steps, left, t):
    """`move` of the live slots, in place, by the grid's own rules (`flightsim.grid`, compiled): the step, the
    reading (`noise` added, never below zero) and its range bin, the change the agent sees and its memory; a find
    marked in `success` and `steps` (at step `t`). Returns (the flat cells after, the readings' range bins) per live
    slot, and the slots still flying (no find, steps left after `t`)."""
    own = np.zeros(len(live), dtype=np.int64)
    d_bin = np.zeros(len(live))
    still = np.zeros(len(live), dtype=np.int64)
    kept = 0
    for i in range(len(live)):
        s = live[i]
        a = acts[i]
        north, east = cell[s, 0] + MOVE_ARRAY[a, 0], cell[s, 1] + MOVE_ARRAY[a, 1]
        moved = _inside(north, east, cells)
        if len(failed) > 0 and failed[i]:
            moved = False
        if moved:
            cell[s, 0], cell[s, 1] = north, east
        after = _centre_range(float(cell[s, 0]), float(cell[s, 1]), box[s, 0], box[s, 1], cell_m)
        found = moved and after < found_radius  # `flightsim.world.is_found`
        if len(noise):
            after = max(after + noise[i], 0.0)
        change = _searched_change(seen[s], after, found)
        if history >= 2:
            delta_before[s], prev_before[s] = delta[s], prev[s]
        if history >= 1:
            delta[s] = _change_steps(change)
            prev[s] = a
        seen[s] = after
        own[i] = cell[s, 0] * cells + cell[s, 1]
        d_bin[i] = _round_bins(after, distance_bin, top)
        seen_bin[s] = d_bin[i]
        if found:
            success[s] = True
            steps[s] = t
        elif left[s] > t:
            still[kept] = s
            kept += 1
    return own, d_bin, still[:kept]


@njit(cache=True)
def _encode_slots(live, cell, seen_bin, delta, prev, delta_before, prev_before, history, features, table, source,
                  low):
    """The network inputs of the live slots: each slot's state key (cell, range bin, `history` remembered steps, its
    belief `features`), encoded by the codec's table (`learner.task.observation.CodecTable`, `encode_rows`' bits)."""
    out = np.empty((len(live), table.shape[0]), dtype=np.float32)
    key = np.zeros(3 + 2 * history + features.shape[1], dtype=np.int64)
    for i in range(len(live)):
        s = live[i]
        key[0], key[1], key[2] = cell[s, 0], cell[s, 1], np.int64(seen_bin[s])
        if history >= 1:
            key[3], key[4] = delta[s], prev[s]
        if history >= 2:
            key[5], key[6] = delta_before[s], prev_before[s]
        for j in range(features.shape[1]):
            key[3 + 2 * history + j] = features[i, j]
        for c in range(table.shape[0]):
            k = source[c]
            v = key[k] - low[k]
            if v < 0 or v >= table.shape[1]:  # (compiled loops read past an array's end unchecked)
                raise ValueError("a rollout's state lies outside the observation codec's ranges")
            out[i, c] = table[c, v]
    return out
