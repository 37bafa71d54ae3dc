"""Thousands of greedy rollouts of a trained agent in the grid world at once, in numpy.

This is the grid task of `learner.task.search_env` on `flightsim.grid` made batch-wide: every row is
one drone with its own mailbox, previous action, last range change and steps left, and one
Q-network call per step serves all rows. It is what the fidelity audit measures the truth with
(take an action, then follow the agent's own greedy policy) and what the `rollout` success
estimator runs at decision time over the mailbox positions the range readings still allow.
`tests/test_learner_rollouts.py` checks it step for step against the Gymnasium environment.

Move failures: with probability `sigma` a move is not executed (the drone stays where it is,
as after a refused target or a move that drifted back); the observation then shows no change
in range. Range noise: the agent sees the range plus a Gaussian error of `range_noise` metres
(the grid world itself has none; flight has some).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from flightsim.grid import centre_range, change_steps, move_batch, range_bins, searched_change
from flightsim.world import WorldConfig
from learner.task import belief as belief_filter
from learner.task.observation import N_ACTIONS, Discrete, distance_bins, encode_rows, history_steps
from protocol.mailbox_posterior import cell_centres as posterior_centres
from protocol.mailbox_posterior import posterior


def greedy_layers(model) -> list:
    """The Q-network of a loaded SB3 DQN as numpy (weight, bias) views, for batched forward passes."""
    layers = model.policy._numpy_layers()
    if layers is None:
        raise ValueError("this model's Q-network is not a plain float MLP; rollouts need one")
    return layers


def q_forward(layers: list, obs: np.ndarray) -> np.ndarray:
    """Q-values of a batch of observations (float32 numpy, the policy's own arithmetic)."""
    from learner.policy import numpy_forward

    return numpy_forward(layers, obs)


@dataclass
class Drones:
    """A batch of grid drones: cells (N, 2), mailboxes (N, 2) in metres, and what the agent last saw."""

    cell: np.ndarray
    mailbox: np.ndarray
    prev: np.ndarray
    """Previous action (-1 before the first move)."""
    delta: np.ndarray
    """Last range change in decimetres as the agent saw it."""
    seen_range: np.ndarray
    """The range the agent last read (metres, with its noise)."""
    prev_before: np.ndarray | None = None
    """history2: the action of the step before (-1 before the second move); None: all -1."""
    delta_before: np.ndarray | None = None
    """history2: the range change of the step before, decimetres; None: all 0."""
    belief: np.ndarray | None = None
    """belief: the filter's contradiction counts (N, cells^2) (`learner.task.belief`), or with `belief_noise` its
    sums of squared range residuals; None until the belief mode first observes the batch (it then starts from the range read last)."""
    belief_noise: np.ndarray | None = None
    """belief: the range noise (N,) each row's filter weighs readings with (`learner.task.belief.gaussian_update`, the
    agent's `GaussianFilter`); None: the contradiction count of an exact sensor."""

    def __post_init__(self) -> None:
        n = len(self.prev)
        if self.prev_before is None:
            self.prev_before = np.full(n, -1, dtype=np.int64)
        if self.delta_before is None:
            self.delta_before = np.zeros(n, dtype=np.int64)

    @classmethod
    def at(cls, state: Discrete, seen_range: float, belief: np.ndarray | None = None,
           belief_noise: float | None = None) -> Drones:
        """One drone in a discrete state (its cell and what it remembers), with the range it read and, in the belief
        mode, the filter behind `state.belief` (counts, or squared residuals with the noise they weigh by); no mailbox."""
        return cls(np.array([[state.x, state.y]]), np.zeros((1, 2)), np.array([state.prev_action]),
                   np.array([state.delta]), np.array([seen_range]), np.array([state.prev_action_before]),
                   np.array([state.delta_before]), None if belief is None else np.array(belief).reshape(1, -1),
                   None if belief_noise is None else np.array([float(belief_noise)]))

    @classmethod
    def start(cls, cell: np.ndarray, mailbox: np.ndarray, config: WorldConfig,
              range_noise: float = 0.0, rng: np.random.Generator | None = None) -> Drones:
        """Fresh drones: no previous action, no change seen, a first range reading."""
        cell = np.asarray(cell, dtype=np.int64).reshape(-1, 2).copy()
        mailbox = np.asarray(mailbox, dtype=float).reshape(-1, 2).copy()
        n = len(cell)
        d = cls(cell, mailbox, np.full(n, -1, dtype=np.int64), np.zeros(n, dtype=np.int64), np.zeros(n))
        d.seen_range = d.read_range(config, range_noise, rng)
        return d

    def take(self, idx: np.ndarray, belief: bool = True) -> Drones:
        """The rows `idx` as a new batch (copies); `belief=False` leaves the filter's counts out (to be rebuilt)."""
        return Drones(*(None if getattr(self, name) is None or (name == "belief" and not belief)
                        else getattr(self, name)[idx].copy() for name in FIELDS))

    def ensure_belief(self, config: WorldConfig, distance_bin: float = 1.0) -> np.ndarray:
        """The filter's counts, started from the last reading where the batch has none yet."""
        if self.belief is None:
            self.belief = self._belief_start(self.cell, self.seen_range, self.belief_noise, config, distance_bin)
        return self.belief

    @staticmethod
    def _belief_start(cell: np.ndarray, seen: np.ndarray, noise: np.ndarray | None, config: WorldConfig,
                      distance_bin: float) -> np.ndarray:
        d = range_bins(seen, config, distance_bin)
        if noise is not None:
            return belief_filter.gaussian_start(cell, d, config, distance_bin)
        return belief_filter.start(cell, d, config, distance_bin)

    def possible(self, config: WorldConfig, distance_bin: float = 1.0) -> np.ndarray:
        """The filter as `learner.task.belief.features` reads it (counts; the likelihood's mask of possible cells)."""
        b = self.ensure_belief(config, distance_bin)
        return b if self.belief_noise is None else belief_filter.gaussian_possible(b, self.belief_noise, distance_bin)

    def restart_belief(self, rows: np.ndarray, config: WorldConfig, distance_bin: float = 1.0) -> None:
        """After a respawn: the rows' belief starts over from their last reading (a no-op outside the belief mode)."""
        if self.belief is not None and len(rows):
            noise = None if self.belief_noise is None else self.belief_noise[rows]
            self.belief[rows] = self._belief_start(self.cell[rows], self.seen_range[rows], noise, config, distance_bin)

    def memory(self, mode: str) -> list[tuple[np.ndarray, np.ndarray]]:
        """The (range change, previous action) columns `mode` observes, the latest first (as `Discrete.memory`)."""
        return [(self.delta, self.prev), (self.delta_before, self.prev_before)][:history_steps(mode)]

    def true_range(self, config: WorldConfig) -> np.ndarray:
        """Horizontal distance from each drone's cell centre to its mailbox."""
        return centre_range(self.cell[:, 0], self.cell[:, 1], self.mailbox[:, 0], self.mailbox[:, 1], config.cell)

    def read_range(self, config: WorldConfig, range_noise: float, rng: np.random.Generator | None) -> np.ndarray:
        """What the range sensor reads (never below zero)."""
        return _with_noise(self.true_range(config), range_noise, rng)


FIELDS = tuple(f.name for f in fields(Drones))
"""The per-row arrays of a batch, in constructor order."""


def _with_noise(r: np.ndarray, range_noise: float, rng: np.random.Generator | None) -> np.ndarray:
    """What the range sensor reads of the true ranges `r` (never below zero)."""
    if range_noise > 0:
        r = np.maximum(r + rng.normal(0.0, range_noise, size=r.shape), 0.0)
    return r


def observe(d: Drones, mode: str, config: WorldConfig, distance_bin: float = 1.0) -> np.ndarray:
    """The network inputs of a batch (`learner.task.observation.encode_rows`, the encoding of one state too)."""
    belief = None
    if mode == "belief":
        belief = belief_filter.features(d.possible(config, distance_bin), d.cell, config)
    return encode_rows(d.cell[:, 0], d.cell[:, 1], range_bins(d.seen_range, config, distance_bin), d.memory(mode),
                       max(config.cells - 1, 1), distance_bins(config, distance_bin), belief)


def move(d: Drones, actions: np.ndarray, config: WorldConfig, mode: str, sigma: float = 0.0,
         range_noise: float = 0.0, rng: np.random.Generator | None = None) -> np.ndarray:
    """Move every drone one cell (in place, by `flightsim.grid.move_batch`); returns which rows found their mailbox."""
    actions = np.asarray(actions, dtype=np.int64)
    failed = rng.random(len(actions)) < sigma if sigma > 0 else None
    before_seen = d.seen_range
    before_cell = d.cell
    if mode == "belief":
        d.ensure_belief(config)
    d.cell, m = move_batch(d.cell, d.mailbox, actions, config, failed)
    after = _with_noise(m.after, range_noise, rng)
    # The change the agent sees is between its readings (noise included), with the grid's rule after a find.
    change = searched_change(before_seen, after, m.found)
    steps = history_steps(mode)
    if steps >= 2:
        d.delta_before, d.prev_before = d.delta, d.prev
    if steps >= 1:
        d.delta = change_steps(change).astype(np.int64)
        d.prev = actions.copy()
    d.seen_range = after
    if mode == "belief":
        # A row that found its mailbox ends its search (or respawns: `restart_belief`); the rest count this reading.
        if d.belief_noise is not None:
            belief_filter.gaussian_update(d.belief, d.cell, range_bins(after, config), config)
        else:
            belief_filter.update(d.belief, before_cell, d.cell, range_bins(after, config), d.delta, config)
    return m.found


@dataclass(frozen=True)
class Outcomes:
    """Per row: found within the steps allowed, and the steps it took (0 where not found)."""

    success: np.ndarray
    steps: np.ndarray


def rollout(layers: list, mode: str, config: WorldConfig, d: Drones, first: np.ndarray | None,
            steps_left: np.ndarray | int, sigma: float = 0.0, range_noise: float = 0.0,
            rng: np.random.Generator | None = None,
            belief: tuple[np.ndarray, np.ndarray] | None = None) -> Outcomes:
    """Take `first` (or the greedy action where None / -1), then the greedy policy, until a find or no steps left.

    `d` is consumed. A row with 0 steps left has already failed. `belief` = (base, origin): row i's belief is
    base[origin[i]] (many rollouts of few states share their rows instead of copying them; `d.belief` is then None).
    The likelihood belief runs in a `BeliefWindow` with the drones in compiled loops (`window_rollout`): the same
    outcomes, on the cells that can still be possible.
    """
    from learner.policy import greedy_actions

    n = len(d.cell)
    left = np.broadcast_to(np.asarray(steps_left, dtype=np.int64), (n,)).copy()
    forced = np.full(n, -1, dtype=np.int64) if first is None else np.asarray(first, dtype=np.int64).copy()
    if mode == "belief":
        base, origin = belief if belief is not None else (d.ensure_belief(config), np.arange(n))
        if d.belief_noise is not None:
            from learner.estimates.window_rollout import window_rollout  # compiled: numba loads only where used

            return Outcomes(*window_rollout(layers, mode, config, d, forced, left, sigma, range_noise, rng, base,
                                            origin))
        if d.belief is None:
            d.belief = base[origin]
    success = np.zeros(n, dtype=bool)
    steps = np.zeros(n, dtype=np.int64)
    rows = np.flatnonzero(left > 0)
    cur = d.take(rows)
    t = 0
    while len(rows):
        t += 1
        acts = greedy_actions(layers, forced[rows] if t == 1 else None, lambda: observe(cur, mode, config))
        found = move(cur, acts, config, mode, sigma, range_noise, rng)
        success[rows[found]] = True
        steps[rows[found]] = t
        keep = ~found & (left[rows] > t)
        rows = rows[keep]
        cur = cur.take(np.flatnonzero(keep))
    return Outcomes(success, steps)


def warm_up(layers: list, config: WorldConfig) -> None:
    """Load (or compile) the likelihood belief's compiled loops (`window_rollout`) with a two-drone rollout, so the first decision does not pay it (about
    1 s with numba's import from its on-disk cache, several seconds on a fresh checkout)."""
    d = Drones.start(np.array([[1, 1], [2, 3]]), np.array([[5.5, 5.5], [7.5, 1.5]]), config)
    d.belief_noise = np.full(2, 0.3)
    rollout(layers, "belief", config, d, np.array([0, 1]), 2, 0.1, 0.3, np.random.default_rng(0))


def action_outcomes(layers: list, mode: str, config: WorldConfig, d: Drones, steps_left: np.ndarray | int,
                    repeats: int = 1, sigma: float = 0.0, range_noise: float = 0.0,
                    rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Monte-Carlo success (N, 4) and mean steps of the successes (N, 4; NaN where none) per state and action."""
    p, mean_steps, _ = action_outcome_stats(layers, mode, config, d, steps_left, repeats, sigma, range_noise, rng)
    return p, mean_steps


def action_outcome_stats(layers: list, mode: str, config: WorldConfig, d: Drones, steps_left: np.ndarray | int,
                         repeats: int = 1, sigma: float = 0.0, range_noise: float = 0.0,
                         rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`action_outcomes` and the standard error of each mean steps (N, 4; 0 for one outcome, NaN where none found)."""
    n = len(d.cell)
    idx = np.repeat(np.arange(n), N_ACTIONS * repeats)
    first = np.tile(np.repeat(np.arange(N_ACTIONS), repeats), n)
    left = np.broadcast_to(np.asarray(steps_left, dtype=np.int64), (n,))[idx]
    out = rollout(layers, mode, config, d.take(idx), first, left, sigma, range_noise, rng)
    succ = out.success.reshape(n, N_ACTIONS, repeats)
    st = out.steps.reshape(n, N_ACTIONS, repeats).astype(float)
    p = succ.mean(axis=2)
    k = succ.sum(axis=2)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_steps = np.where(k > 0, (st * succ).sum(axis=2) / np.maximum(k, 1), np.nan)
        var = np.where(k > 1, (((st - mean_steps[..., None]) ** 2) * succ).sum(axis=2) / np.maximum(k - 1, 1), 0.0)
        se = np.where(k > 0, np.sqrt(var / np.maximum(k, 1)), np.nan)
    return p, mean_steps, se


def cell_centres(config: WorldConfig) -> np.ndarray:
    """Every cell centre of the square as (north, east) rows, north-major."""
    return posterior_centres(config.size, config.cell)


def mailbox_posterior(history: np.ndarray, config: WorldConfig, range_sigma: float) -> np.ndarray:
    """P(mailbox at each cell centre | the (north, east, range) readings since the last find), uniform prior: the one
    posterior (`protocol.mailbox_posterior.posterior`) on this square's cell centres.

    `range_sigma` is the reading's standard error in metres (range noise and position error
    together); a small floor keeps exact grid readings from dividing by zero.
    """
    return posterior(history, cell_centres(config), config.found_radius, range_sigma)


def posterior_sample(weights: np.ndarray, max_candidates: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(indices, weights) standing for the posterior: all plausible cells, or a weighted draw of them."""
    plausible = np.flatnonzero(weights > 1e-9 * weights.max())
    if len(plausible) <= max_candidates:
        w = weights[plausible]
        return plausible, w / w.sum()
    draw = rng.choice(len(weights), size=max_candidates, replace=True, p=weights)
    return draw, np.full(max_candidates, 1.0 / max_candidates)


def effective_size(w: np.ndarray) -> float:
    """Kish's effective sample size of normalised weights."""
    return float(1.0 / np.sum(np.square(w))) if len(w) else 0.0


def standard_error(p: np.ndarray, n_eff: float) -> np.ndarray:
    """Binomial standard error of estimated success probabilities from `n_eff` draws."""
    return np.sqrt(np.clip(p * (1 - p), 0, None) / max(n_eff, 1.0))


__all__ = ["FIELDS", "Drones", "Outcomes", "action_outcomes", "cell_centres", "effective_size", "greedy_layers", "mailbox_posterior",
           "move", "observe", "posterior_sample", "q_forward", "rollout", "standard_error", "warm_up"]
