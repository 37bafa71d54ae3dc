"""Per-state history for one-off questions: the training Q-log when it covers the state."""

from __future__ import annotations

import csv
import json

import numpy as np

from flightsim.world import WorldConfig
from introspection.normalize import HistoryNormalizer
from learner.dqn.probes import Probe, probe_state
from protocol.actions import Q_COLUMNS
from protocol.state import Discrete


def probabilities_for(agent, state: Discrete, q: np.ndarray, r_max: float) -> tuple[np.ndarray, str]:
    """Success probabilities of `q` at `state`, and a note on which history normalised them.

    The paper normalises over every Q-value seen at the state during the run. When the state is
    one of the training probes, its logged Q-values beside the model are that history; otherwise
    only the current vector is known, so the best move reads 1 - sigma and the worst 0.
    """
    tracker = HistoryNormalizer(r_max)
    key = state.key(agent.obs_mode)
    folder = agent.path.parent
    meta, log = folder / "train.json", folder / "qlog.csv"
    used = "this state's current Q-values only (no training history for it)"
    if meta.exists() and log.exists():
        try:
            probes = [Probe(**p) for p in json.loads(meta.read_text()).get("probes", [])]
        except (json.JSONDecodeError, TypeError):
            probes = []
        cfg = WorldConfig()
        for probe in probes:
            if probe_state(probe, cfg, agent.obs_mode).key(agent.obs_mode) == key:
                n = 0
                with log.open() as f:
                    for row in csv.DictReader(f):
                        if row["probe"] == probe.name:
                            tracker.observe(key, [float(row[c]) for c in Q_COLUMNS])
                            n += 1
                used = f"the {n} Q-vectors logged at probe '{probe.name}' during training"
                break
    return tracker.observe(key, q), used
