"""Probe states and the callback that logs the agent's Q-values there during training.

The paper logs the Q-values "for a spot close to the bottom-right corner" (and, in the
non-episodic task, one close to the top-left corner) seen from above with north up:
bottom-right = south-east = small north, large east. We use the cell two cells in from both
edges. The observation also needs a distance: the probe takes the mean distance from the spot
to a mailbox spawned uniformly over the cell centres (the distance the agent would see there
on average), rounded to the distance bin. In `history` mode the probe is a first step: no
distance change yet and no previous action (and in `belief` mode the belief of that first reading).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from flightsim.world import WorldConfig
from learner.task.observation import ObservationBuilder, encode
from learner.policy import q_values
from protocol.actions import Q_COLUMNS
from protocol.state import Discrete


@dataclass(frozen=True)
class Probe:
    """A named state at which Q-values are logged."""

    name: str
    north: float
    east: float


def default_probes(config: WorldConfig) -> tuple[Probe, Probe]:
    """The bottom-right (south-east) and top-left (north-west) spots, two cells in from the edges."""
    lo, hi = config.cell_centre(2), config.cell_centre(config.cells - 3)
    return (Probe("bottom_right", lo, hi), Probe("top_left", hi, lo))


def mean_mailbox_distance(config: WorldConfig, north: float, east: float) -> float:
    """Mean distance from a point to a mailbox uniform over the cell centres."""
    c = (np.arange(config.cells) + 0.5) * config.cell
    n, e = np.meshgrid(c, c, indexing="ij")
    return float(np.hypot(n - north, e - east).mean())


def probe_state(probe: Probe, config: WorldConfig, mode: str = "paper") -> Discrete:
    """The discrete state of a probe (see the module docstring for the distance); in the belief mode with the
    belief of that first reading."""
    builder = ObservationBuilder(mode, config)
    builder.reset(probe.north, probe.east, mean_mailbox_distance(config, probe.north, probe.east))
    return builder.discrete


def probe_observations(probes: tuple[Probe, ...], mode: str, config: WorldConfig) -> np.ndarray:
    """One observation row per probe."""
    return np.stack([encode(mode, probe_state(p, config, mode), config) for p in probes])


class QProbeCallback(BaseCallback):
    """Logs Q-values at the probes: after each episode (episodic) or every `interval` steps."""

    def __init__(self, probes: tuple[Probe, ...], observations: np.ndarray, episodic: bool,
                 interval: int, start: int, csv_path: Path | None = None, progress=None) -> None:
        super().__init__()
        self.probes = probes
        self.observations = observations
        self.episodic = episodic
        self.interval = interval
        self.start = start
        self.rows: list[tuple[int, int, str, float, float, float, float]] = []
        self.csv_path = csv_path
        self.progress = progress
        self.episodes = 0

    def _on_step(self) -> bool:
        done = bool(self.locals["dones"][0])
        self.episodes += int(done)
        t = self.num_timesteps
        due = done if self.episodic else t % self.interval == 0
        if due and t >= self.start:
            q = q_values(self.model, self.observations)
            for probe, row in zip(self.probes, q):
                self.rows.append((t, self.episodes, probe.name, *map(float, row)))
        if self.progress is not None and t % 500 == 0:
            self.progress(500)
        return True

    def _on_training_end(self) -> None:
        if self.csv_path is not None:
            write_qlog(self.csv_path, self.rows)


QLOG_HEADER = ("step", "episode", "probe", *Q_COLUMNS)


def write_qlog(path: Path, rows) -> None:
    """Write the probe log as CSV."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(QLOG_HEADER)
        w.writerows(rows)
