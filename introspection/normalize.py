"""Per-state normalisation of Q-values into (0, R_M] from the history of all Q-values seen there.

The paper's eq. 3 is

    Qn(s, a) = (Q(s, a) - Qmin) * (R_M - b) / (Qmax - Qmin)

with Qmin / Qmax the minimum / maximum of ALL Q-values observed for every action at state s
over the run. As printed it maps Qmin to 0, which contradicts the paper's own target interval
(0, R_M] and would give log10(0). We add the `+ b` that the interval implies:

    Qn(s, a) = (Q(s, a) - Qmin) * (R_M - b) / (Qmax - Qmin) + b

so Qmin -> b and Qmax -> R_M. The default b is R_M / 100: the transform maps exactly that
value to P = 0 (0.5 * log10(1/100) + 1 = 0), so the history minimum reads 0 % and the
maximum 1 - sigma, and the whole [0, 1] range of the transform is used. Any smaller b also maps
the minimum to 0 (the transform clips); a larger b lifts it above 0.

Degenerate case Qmax == Qmin (every Q-value ever seen at the state is the same number, e.g. the
first visit of a state whose four Q-values are equal): the formula is 0/0. We map every value
to R_M, i.e. P = 1 - sigma for all actions, because the value observed IS the history maximum,
and the maximum maps to R_M everywhere else; equal Q-values thus get equal probabilities, and
`HistoryNormalizer.degenerate(state)` lets a caller say "no spread seen yet" instead of
presenting the 100 % as evidence.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Iterable

import numpy as np
from numpy.typing import ArrayLike

from introspection.transform import check_r_max, check_sigma
from protocol.actions import N_ACTIONS


def default_b(r_max: float) -> float:
    """The default offset b = R_M / 100: the largest b the transform still maps to P = 0."""
    return check_r_max(r_max) / 100.0


def _check_b(b: float | None, r_max: float) -> float:
    value = default_b(r_max) if b is None else float(b)
    if not (np.isfinite(value) and 0.0 < value < r_max):
        raise ValueError(f"b must lie in (0, R_M) = (0, {r_max:g}), got {b!r}")
    return value


def _finite(q: ArrayLike, what: str = "Q-values") -> np.ndarray:
    arr = np.asarray(q, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be finite, got {np.asarray(q).tolist()!r}")
    return arr


def normalize_q(q: ArrayLike, q_min: ArrayLike, q_max: ArrayLike, r_max: float, b: float | None = None) -> np.ndarray:
    """Map Q-values into [b, R_M] given the bounds of their state's history; broadcasts over arrays.

    Where q_max == q_min the result is R_M (see the module docstring). Values outside
    [q_min, q_max] are the caller's error and rejected.
    """
    r_max = check_r_max(r_max)
    b = _check_b(b, r_max)
    q = _finite(q)
    lo = _finite(q_min, "Qmin")
    hi = _finite(q_max, "Qmax")
    if np.any(hi < lo):
        raise ValueError("Qmax must not be smaller than Qmin")
    if np.any(q < lo) or np.any(q > hi):
        raise ValueError("Q-values must lie within their state's history [Qmin, Qmax]")
    span = hi - lo
    if not np.all(np.isfinite(span)):
        raise ValueError("Q-value history is too wide to normalise (Qmax - Qmin overflows)")
    degenerate = span == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        qn = (q - lo) * (r_max - b) / np.where(degenerate, 1.0, span) + b
    # Rounding can push the maximum a hair above R_M; clamp so P never exceeds 1 - sigma.
    return np.clip(np.where(degenerate, r_max, qn), b, r_max)


def normalize_history(q_history: ArrayLike, r_max: float, b: float | None = None, running: bool = False) -> np.ndarray:
    """Normalise a (T, A) log of one state's Q-vectors over time.

    running=False uses the whole run's min/max (the post-hoc view of the paper's figures);
    running=True uses, at each row, only what had been seen up to and including that row
    (what a live ground station shows at that moment).
    """
    q = _finite(q_history)
    if q.ndim != 2 or q.shape[0] == 0:
        raise ValueError(f"Q-value history must have shape (T, actions) with T >= 1, got {q.shape}")
    if running:
        lo = np.minimum.accumulate(q.min(axis=1))[:, None]
        hi = np.maximum.accumulate(q.max(axis=1))[:, None]
    else:
        lo, hi = q.min(), q.max()
    return normalize_q(q, lo, hi, r_max, b)


class HistoryNormalizer:
    """Tracks, per state, the min and max of every Q-value seen there; turns Q-vectors into P."""

    def __init__(self, r_max: float, sigma: float = 0.0, b: float | None = None, n_actions: int = N_ACTIONS) -> None:
        self.r_max = check_r_max(r_max)
        self.sigma = check_sigma(sigma)
        self.b = _check_b(b, self.r_max)
        if int(n_actions) < 1:
            raise ValueError(f"n_actions must be >= 1, got {n_actions!r}")
        self.n_actions = int(n_actions)
        self._bounds: dict[Hashable, tuple[float, float]] = {}

    @staticmethod
    def key(state: Hashable | Iterable) -> Hashable:
        """Canonical dict key for a state: lists and arrays become tuples of Python numbers."""
        if isinstance(state, tuple):
            return state
        if isinstance(state, (np.ndarray, list)):
            return tuple(np.asarray(state).tolist())
        try:
            hash(state)
        except TypeError:
            raise ValueError(f"state must be hashable (e.g. a tuple), got {type(state).__name__}") from None
        return state

    def _check_q(self, q: ArrayLike) -> tuple[float, ...]:
        # Plain Python for one 4-vector: numpy's per-call overhead would dominate a log replay.
        try:
            values = tuple(float(v) for v in q)  # type: ignore[union-attr]
        except (TypeError, ValueError):
            values = ()
        if len(values) != self.n_actions or np.ndim(q) != 1:
            raise ValueError(f"expected {self.n_actions} Q-values (one per action), got shape {np.shape(q)}")
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"Q-values must be finite, got {list(values)!r}")
        return values

    def _bounds_with(self, key: Hashable, q: tuple[float, ...]) -> tuple[float, float]:
        lo, hi = min(q), max(q)
        old = self._bounds.get(key)
        if old is not None:
            lo, hi = min(lo, old[0]), max(hi, old[1])
        return lo, hi

    def _normalized(self, q: tuple[float, ...], lo: float, hi: float) -> list[float]:
        # Same arithmetic, in the same order, as normalize_q (tests check they agree).
        r_max, b = self.r_max, self.b
        span = hi - lo
        if not math.isfinite(span):
            raise ValueError(f"Q-value history [{lo:g}, {hi:g}] is too wide to normalise")
        if span == 0:
            return [r_max] * len(q)
        k = r_max - b
        return [min(max((v - lo) * k / span + b, b), r_max) for v in q]

    def _probabilities(self, qn: list[float]) -> np.ndarray:
        # Same formula as transform.success_probability, for a handful of values.
        scale = 1.0 - self.sigma
        return np.array([min(max(scale * (0.5 * math.log10(v / self.r_max) + 1.0), 0.0), 1.0) for v in qn])

    def normalize(self, state: Hashable, q: ArrayLike) -> np.ndarray:
        """Normalised Q-values of `q` at `state` against its history plus `q` itself; no update."""
        values = self._check_q(q)
        lo, hi = self._bounds_with(self.key(state), values)
        return np.array(self._normalized(values, lo, hi))

    def probabilities(self, state: Hashable, q: ArrayLike) -> np.ndarray:
        """Success probabilities of `q` at `state` (history plus `q`), without recording `q`."""
        values = self._check_q(q)
        lo, hi = self._bounds_with(self.key(state), values)
        return self._probabilities(self._normalized(values, lo, hi))

    def observe(self, state: Hashable, q: ArrayLike) -> np.ndarray:
        """Record `q` in the history of `state` and return its success probabilities."""
        values = self._check_q(q)
        key = self.key(state)
        lo, hi = self._bounds_with(key, values)
        probs = self._probabilities(self._normalized(values, lo, hi))
        self._bounds[key] = (lo, hi)  # only once the vector was accepted
        return probs

    def bounds(self, state: Hashable) -> tuple[float, float] | None:
        """(Qmin, Qmax) seen at `state` so far, or None when it was never observed."""
        return self._bounds.get(self.key(state))

    def degenerate(self, state: Hashable) -> bool:
        """True when the state was seen but all its Q-values so far were equal (no spread)."""
        bounds = self.bounds(state)
        return bounds is not None and bounds[0] == bounds[1]

    def __contains__(self, state: Hashable) -> bool:
        return self.key(state) in self._bounds

    def __len__(self) -> int:
        return len(self._bounds)
