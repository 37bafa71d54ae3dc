"""`raw`: eq. 2 on the un-normalised Q-values (Cruz et al., 2021), values at or below 0 reading 0 %."""

from __future__ import annotations

import numpy as np

from introspection.estimators.base import Estimate
from introspection.transform import success_probability
from protocol.decision import Decision


class RawEstimator:
    """P = clip((1 - sigma)(0.5 log10(Q / R_M) + 1), 0, 1) on Q itself."""

    name = "raw"
    summary = "eq. 2 on the raw Q-values, no normalisation (Cruz et al. 2021)"

    def reset(self) -> None:
        """Nothing is learnt within a run."""

    def estimate(self, decision: Decision) -> Estimate:
        """Clip negative Q to 0 (log10 -> -inf, P = 0), then eq. 2."""
        q = np.clip(np.asarray(decision.q, dtype=float), 0.0, None)
        probs = success_probability(q, decision.r_max, decision.sigma)
        return Estimate(tuple(float(p) for p in probs))
