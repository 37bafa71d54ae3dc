"""What the pilot computes for the success estimators, so the decision message carries it.

The rollout simulation, the training-history Q extremes, the visit memory and the learned
success network all need the model or its training record; the station must not. One
`EstimateSource` per flown model computes them for a batch of decision states (one in flight,
thousands in the fidelity audit) and returns `protocol.decision.Estimates`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flightsim.world import WorldConfig
from learner.task.observation import distance_bins
from learner.estimates.rollout_estimate import RolloutSettings, estimate
from learner.estimates.rollouts import Drones, greedy_layers, warm_up
from learner.dqn.training_estimates import TrainingEstimates, state_keys
from protocol.decision import Estimates
from protocol.mailbox_posterior import ResidualSums


@dataclass
class EstimateSource:
    """The model's layers and training record, and the settings of the rollout simulation."""

    layers: list
    mode: str
    config: WorldConfig
    training: TrainingEstimates | None = None
    settings: RolloutSettings = field(default_factory=RolloutSettings)
    seed: int = 0
    seconds: dict[str, float] = field(default_factory=dict)
    """Time spent per method (pilot side), for seconds per decision."""

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng([self.seed, 0xE57])
        self.intervals: tuple[np.ndarray, np.ndarray] | None = None
        """(steps_low, steps_high) per state and action of the last `compute`: the 80 % interval."""
        self.orders: np.ndarray | None = None
        """(N, 4, 4) of the last `compute`: P(action a finds sooner than action b), `RolloutEstimate.steps_order`."""

    @classmethod
    def for_model(cls, model, folder: Path | None, mode: str, config: WorldConfig, seed: int = 0,
                  settings: RolloutSettings | None = None) -> EstimateSource:
        """The source of a loaded SB3 model; the training record is read from its folder if there is one."""
        training = TrainingEstimates.load(folder) if folder is not None else None
        source = cls(greedy_layers(model), mode, config, training, settings or RolloutSettings(), seed)
        source.warm_up()
        return source

    def warm_up(self) -> None:
        """The likelihood belief's compiled loops loaded before the first decision (`rollouts.warm_up`)."""
        if self.mode == "belief":
            warm_up(self.layers, self.config)

    def _tick(self, name: str, t0: float) -> float:
        now = time.perf_counter()
        self.seconds[name] = self.seconds.get(name, 0.0) + now - t0
        return now

    def compute(self, obs: np.ndarray, drones: Drones, histories: list[np.ndarray], steps_left: np.ndarray,
                sigma: float = 0.0, range_noise: float = 0.0, range_sigma: float | None = None,
                sums: Sequence[ResidualSums] | None = None) -> list[Estimates]:
        """The carried estimates of each decision state (`sums`: the rollout estimate's, kept between calls)."""
        n = len(obs)
        t0 = time.perf_counter()
        ro = estimate(self.layers, self.mode, self.config, drones, histories, np.asarray(steps_left), self.rng,
                      sigma, range_noise, range_sigma, self.settings, sums)
        # the decision message has no room for these: its companion carries them
        self.intervals = (ro.steps_low, ro.steps_high)
        self.orders = ro.steps_order
        t0 = self._tick("rollout", t0)
        bounds: list = [None] * n
        seen = [0] * n
        memory: list = [None] * n
        learned: list = [None] * n
        if self.training is not None:
            keys = state_keys(obs, self.mode, self.config.cells, distance_bins(self.config))
            for i, key in enumerate(map(tuple, keys)):
                lo, hi, seen[i] = self.training.q_bounds(key)
                bounds[i] = (lo, hi)
            t0 = self._tick("paper-training", t0)
            for i, key in enumerate(map(tuple, keys)):
                memory[i] = tuple(float(v) for v in self.training.memory(key))
            t0 = self._tick("memory", t0)
            if self.training.learned:
                p = self.training.learned_success(obs)
                learned = [tuple(float(v) for v in row) for row in p]
            t0 = self._tick("learned", t0)
        return [Estimates(rollout_success=tuple(map(float, ro.success[i])), rollout_steps=tuple(map(float, ro.steps[i])),
                          rollout_spread=tuple(map(float, ro.spread[i])), rollout_candidates=int(ro.candidates[i]),
                          q_bounds=bounds[i], training_visits=seen[i], memory=memory[i], learned=learned[i])
                for i in range(n)]
