"""The world a flight learns as it flies: range noise, move failures and seconds per move, into each estimate.

The pilot's rollout estimate simulates the agent in a grid world whose range noise, move failures
and mailbox-posterior error were constants; `learner.estimates.world_learning` learns them from
the flight. `FlightWorld` keeps that learner in step with the search (a reading per decision, a
closed segment per find or new episode, a move per counted move) and computes each decision's
carried estimate with the learned arguments, its spread widened by what the parameters'
uncertainty moves the success estimate (`parameter_spread`).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from flightsim.world import WorldConfig
from learner.estimates.decision_estimates import EstimateSource
from learner.estimates.rollouts import Drones
from learner.estimates.world_learning import (Learned, WorldArguments, WorldLearner, combined_spread,
                                              parameter_spread, world_arguments)
from protocol.decision import Estimates
from protocol.decision_extension import PAIRS, PAIRS_NAN, DecisionExtension
from protocol.mailbox_posterior import RANGE_SIGMA_M, ResidualSums, cell_centres

MIN_MOVES_FOR_FAILURES = 10
"""Moves counted before the failure share's interval enters the spread: before that the Jeffreys interval of a
handful of clean moves (0 to about 0.2) says more about the prior than about the vehicle."""
SPREAD_EVERY = 8
"""Decisions between two computations of the parameters' spread contribution. It costs two more rollout estimates
(with 1 m of range noise about 3.3 s per decision at the estimate's own settings, against 1.5 s for the estimate
itself: 3x slower flight), and the intervals it is computed from narrow slowly (one reading per decision among
dozens), so the last one is carried in between. The first decision of every segment computes it afresh."""
SPREAD_SHARE = 2
"""The spread's two estimates weigh this many times fewer candidates and repeats than the estimate: they only give
the difference between the kind and the harsh world, on common random numbers, which needs fewer samples."""
MAX_SEGMENT_READINGS = 400
"""Readings kept of a segment whose mailbox is unknown: its posterior costs cells x readings per decision, and a
search that never finds would grow it without bound; 400 readings already pin the noise to about 5 %."""


def _triple(v: Learned | None, digits: int = 4) -> list[float] | None:
    return None if v is None else [round(float(x), digits) for x in (v.value, v.low, v.high)]


class FlightWorld:
    """One flight's learned world and the carried estimates computed with it."""

    def __init__(self, config: WorldConfig, spread_every: int = SPREAD_EVERY) -> None:
        self.learner = WorldLearner(config, prior_sigma=RANGE_SIGMA_M)
        self.spread_every = max(1, spread_every)
        self.decisions = 0
        self.extra: np.ndarray | None = None
        """The last parameter-spread contribution (per action), carried between its computations."""
        self.fresh = True
        """The segment changed since the last spread computation (new episode or find)."""
        self.seconds = {"world": 0.0, "parameter_spread": 0.0}
        """Wall-clock seconds spent learning (the noise posterior) and on the parameters' spread."""
        self.spread_runs = 0
        self.noise: Learned | None = None
        """The range noise the last estimate was computed with (None before the first reading)."""
        self.belief_noise: float | None = None
        """The range noise the agent's belief weighs its readings with at this decision (None: no belief)."""
        self._posterior = None
        self.mailbox_sums = ResidualSums(cell_centres(config.size, config.cell), config.found_radius)
        """The rollout estimate's mailbox posterior, grown a reading a decision (`ResidualSums`)."""
        self._changes = 0
        self._posterior_at = -1

    def reading(self, north: float, east: float, range_m: float) -> None:
        """The reading taken at a decision."""
        self.learner.reading(north, east, range_m)
        del self.learner.segments[-1][:-MAX_SEGMENT_READINGS]
        self._changes += 1

    def noise_posterior(self):
        """The range noise's posterior of the readings so far (`WorldLearner.noise`), computed once per change."""
        if self._posterior_at != self._changes:
            t0 = time.perf_counter()
            self._posterior, self._posterior_at = self.learner.noise(), self._changes
            self.seconds["world"] += time.perf_counter() - t0
        return self._posterior

    def weigh_noise(self) -> float:
        """The range noise the agent's likelihood belief weighs readings with: the learnt value, the prior before."""
        noise = self.noise_posterior()
        self.belief_noise = float(noise.estimate.value) if noise else float(self.learner.prior_sigma)
        return self.belief_noise

    def found(self, north: float, east: float) -> None:
        """A find at (north, east): the segment's mailbox is known, the next readings are to a new one."""
        self.learner.found(north, east)
        self.fresh = True
        self._changes += 1

    def new_episode(self) -> None:
        """An episode reset without a find: the next readings are to another, unknown mailbox."""
        if self.learner.segments[-1]:
            self.learner.segments.append([])
            self.learner.mailboxes.append(None)
        self.fresh = True
        self._changes += 1

    def move(self, failed: bool, seconds: float) -> None:
        """A move the failure statistics count, and its duration."""
        self.learner.move(failed, seconds)

    def estimates(self, source: EstimateSource, drones: Drones, obs: np.ndarray, readings: list,
                  steps_left: int) -> Estimates:
        """The carried estimates with the learned world: its arguments, and the parameters' spread added."""
        noise = self.noise_posterior()  # once: the posterior costs cells x readings (`arguments()` would redo it)
        t0 = time.perf_counter()
        failures = self.learner.failures()
        learned_noise = self.noise = noise.estimate if noise else None
        learned_failures = failures.estimate if self.learner.moves >= MIN_MOVES_FOR_FAILURES else None
        args = self.arguments(learned_noise, failures.estimate)
        self.seconds["world"] += time.perf_counter() - t0
        history = [np.array(readings)]
        est = source.compute(obs[None], drones, history, np.array([steps_left]), sigma=args.sigma,
                             range_noise=args.range_noise, range_sigma=args.range_sigma, sums=[self.mailbox_sums])[0]
        if self.fresh or self.extra is None or self.decisions % self.spread_every == 0:
            t0 = time.perf_counter()
            st = source.settings
            cheap = dataclasses.replace(st, max_candidates=max(8, st.max_candidates // SPREAD_SHARE),
                                        random_repeats=max(1, st.random_repeats // SPREAD_SHARE))
            self.extra = parameter_spread(source.layers, source.mode, source.config, drones, history,
                                          np.array([steps_left]), learned_noise, learned_failures, seed=source.seed,
                                          settings=cheap, sums=[self.mailbox_sums])[0]
            self.seconds["parameter_spread"] += time.perf_counter() - t0
            self.spread_runs += 1
            self.fresh = False
        self.decisions += 1
        spread = combined_spread(np.array(est.rollout_spread), self.extra)
        return dataclasses.replace(est, rollout_spread=tuple(float(min(v, 1.0)) for v in spread))

    def extension(self, step: int, episode: int, source: EstimateSource) -> DecisionExtension:
        """The decision's companion: the last estimate's 80 % steps intervals and the range noise it used."""
        low = high = (math.nan,) * 4
        if source.intervals is not None:
            low, high = (tuple(float(v) if math.isfinite(v) and v >= 0 else math.nan for v in a[0])
                         for a in source.intervals)
        sigma = tuple(map(float, (self.noise.value, self.noise.low, self.noise.high))) if self.noise else (math.nan,) * 3
        order = PAIRS_NAN if source.orders is None else tuple(float(source.orders[0][a, b]) for a, b in PAIRS)
        belief = math.nan if self.belief_noise is None else self.belief_noise
        return DecisionExtension(step, episode, low, high, sigma, order, belief)  # type: ignore[arg-type]

    def as_dict(self) -> dict:
        """What was learned, for the flight log: each parameter as [value, low, high] (80 % interval)."""
        noise = self.noise_posterior()
        failures = self.learner.failures().estimate
        spm = self.learner.seconds.learned()
        return {"range_sigma": _triple(noise.estimate if noise else None),
                "range_readings": noise.estimate.count if noise else 0,
                "move_failures": _triple(failures), "moves": self.learner.moves,
                "seconds_per_move": None if spm is None else [round(spm.value, 4)] + [
                    round(v, 4) if math.isfinite(v) else None for v in (spm.low, spm.high)],
                "arguments": [round(v, 4) for v in self.arguments(noise.estimate if noise else None, failures)]}

    def arguments(self, noise: Learned | None, failures: Learned | None) -> WorldArguments:
        """The estimate's (sigma, range_noise, range_sigma) from learned values (`WorldLearner.arguments`'s rule)."""
        return world_arguments(noise, failures, self.learner.prior_sigma)

    def timing(self, source: EstimateSource | None) -> dict:
        """Seconds per decision spent on each part of the estimate (the source's methods, learning, the spread)."""
        n = max(self.decisions, 1)
        parts = dict(source.seconds) if source is not None else {}
        parts.update(self.seconds)
        return {"decisions": self.decisions, "spread_runs": self.spread_runs,
                "per_decision_s": {k: round(v / n, 5) for k, v in parts.items()}}
