"""The paper's success-probability transform (eq. 2): P = clip((1 - sigma)(0.5 log10(Qn / R_M) + 1), 0, 1)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def check_r_max(r_max: float) -> float:
    """Return R_M as a float; ValueError unless it is a finite positive number."""
    value = float(r_max)
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"R_M (maximum reward) must be a finite positive number, got {r_max!r}")
    return value


def check_sigma(sigma: float) -> float:
    """Return sigma as a float; ValueError unless 0 <= sigma <= 1."""
    value = float(sigma)
    if not (np.isfinite(value) and 0.0 <= value <= 1.0):
        raise ValueError(f"sigma (stochastic-transition term) must lie in [0, 1], got {sigma!r}")
    return value


def success_probability(q_norm: ArrayLike, r_max: float, sigma: float = 0.0) -> np.ndarray:
    """Success probability of normalised Q-values in (0, R_M]; any shape (e.g. states x actions).

    Qn = 0 is accepted as the limit (log10 -> -inf, P = 0). Negative, NaN or infinite
    values are rejected: they mean the caller skipped the normalisation.
    """
    r_max = check_r_max(r_max)
    sigma = check_sigma(sigma)
    q = np.asarray(q_norm, dtype=float)
    if not np.all(np.isfinite(q)):
        raise ValueError("normalised Q-values must be finite (got NaN or inf)")
    if np.any(q < 0):
        raise ValueError(f"normalised Q-values must be >= 0 (normalise into (0, R_M] first), got min {q.min():g}")
    with np.errstate(divide="ignore"):
        p = (1.0 - sigma) * (0.5 * np.log10(q / r_max) + 1.0)
    return np.clip(p, 0.0, 1.0)
