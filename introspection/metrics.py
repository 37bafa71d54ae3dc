"""How true a success estimate is: scores against Monte-Carlo outcomes (numpy only).

Inputs are arrays over (state, action): `p` the estimate in [0, 1], `y` the true success rate in
[0, 1] (0 or 1 for one deterministic rollout, a fraction for repeated random ones).
"""

from __future__ import annotations

import numpy as np

ECE_BINS = 15
ORDER_GAP = 0.10
"""Ordering agreement counts only pairs whose true success differs by at least this much."""


def brier(p: np.ndarray, y: np.ndarray) -> float:
    """Mean squared error of the estimates against the outcomes."""
    p, y = np.asarray(p, float).ravel(), np.asarray(y, float).ravel()
    return float(np.mean((p - y) ** 2))


def base_rate_brier(y: np.ndarray) -> float:
    """Brier score of the constant that says the overall success rate everywhere."""
    y = np.asarray(y, float).ravel()
    return brier(np.full_like(y, y.mean()), y)


def brier_skill(p: np.ndarray, y: np.ndarray) -> float | None:
    """1 - Brier / Brier of the base rate (0 = no better than the constant; None if outcomes never vary)."""
    ref = base_rate_brier(y)
    return None if ref == 0 else 1.0 - brier(p, y) / ref


def reliability(p: np.ndarray, y: np.ndarray, bins: int = ECE_BINS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per equal-width bin of the estimate: mean estimate, mean outcome, count (NaN where empty)."""
    p, y = np.asarray(p, float).ravel(), np.asarray(y, float).ravel()
    idx = np.minimum((p * bins).astype(int), bins - 1)
    count = np.bincount(idx, minlength=bins).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_p = np.bincount(idx, weights=p, minlength=bins) / count
        mean_y = np.bincount(idx, weights=y, minlength=bins) / count
    return mean_p, mean_y, count


def ece(p: np.ndarray, y: np.ndarray, bins: int = ECE_BINS) -> float:
    """Expected calibration error: the count-weighted gap between estimate and outcome per bin."""
    mean_p, mean_y, count = reliability(p, y, bins)
    ok = count > 0
    return float(np.sum(count[ok] * np.abs(mean_p[ok] - mean_y[ok])) / count.sum())


def auroc(p: np.ndarray, y: np.ndarray) -> float | None:
    """Area under the ROC curve, outcomes weighted (y of a pair counts as y successes, 1-y failures).

    The chance that a random success got a higher estimate than a random failure (ties half);
    None when only one kind of outcome occurs.
    """
    p, y = np.asarray(p, float).ravel(), np.asarray(y, float).ravel()
    pos, neg = y, 1.0 - y
    if pos.sum() == 0 or neg.sum() == 0:
        return None
    order = np.argsort(p, kind="mergesort")
    ps, wp, wn = p[order], pos[order], neg[order]
    # Group equal estimates: failures strictly below count fully, equal ones half.
    uniq, start = np.unique(ps, return_index=True)
    gp = np.add.reduceat(wp, start)
    gn = np.add.reduceat(wn, start)
    below = np.concatenate([[0.0], np.cumsum(gn)[:-1]])
    return float(np.sum(gp * (below + 0.5 * gn)) / (pos.sum() * neg.sum()))


def _ranks(a: np.ndarray) -> np.ndarray:
    """Average ranks along the last axis (ties share their mean rank)."""
    order = np.argsort(a, axis=-1, kind="mergesort")
    ranks = np.empty_like(a, dtype=float)
    np.put_along_axis(ranks, order, np.arange(a.shape[-1], dtype=float)[None, :].repeat(len(a), 0), axis=-1)
    out = ranks.copy()
    for i in range(len(a)):  # ties: a handful of actions per state, so a loop is cheap
        vals = a[i]
        for v in np.unique(vals):
            m = vals == v
            if m.sum() > 1:
                out[i, m] = ranks[i, m].mean()
    return out


def spearman_per_state(p: np.ndarray, y: np.ndarray) -> float | None:
    """Mean over states (whose true outcomes differ between actions) of the rank correlation across actions.

    An estimate that is the same for every action at such a state ranks nothing: it counts 0.
    """
    p, y = np.asarray(p, float), np.asarray(y, float)
    vary = y.std(axis=1) > 0
    if not vary.any():
        return None
    rp, ry = _ranks(p[vary]), _ranks(y[vary])
    rp -= rp.mean(axis=1, keepdims=True)
    ry -= ry.mean(axis=1, keepdims=True)
    den = np.sqrt((rp ** 2).sum(axis=1) * (ry ** 2).sum(axis=1))
    rho = np.where(den > 0, (rp * ry).sum(axis=1) / np.where(den > 0, den, 1.0), 0.0)
    return float(rho.mean())


def ordering_agreement(p: np.ndarray, y: np.ndarray, chosen: np.ndarray, gap: float = ORDER_GAP) -> tuple[float | None, int]:
    """Share of (chosen action, other action) pairs, true gap >= `gap`, that the estimates order the same way.

    This is the explanation's claim "A rather than B" checked against what happens. An estimate
    that calls the two equal claims no order and counts as wrong. Returns (share, pairs counted).
    """
    p, y = np.asarray(p, float), np.asarray(y, float)
    chosen = np.asarray(chosen, int)
    rows = np.arange(len(p))
    dt = y[rows, chosen][:, None] - y
    de = p[rows, chosen][:, None] - p
    count = np.abs(dt) >= gap
    count[rows, chosen] = False
    n = int(count.sum())
    if n == 0:
        return None, 0
    return float(np.mean(np.sign(de[count]) == np.sign(dt[count]))), n


def steps_mae(est_steps: np.ndarray, true_steps: np.ndarray) -> float | None:
    """Mean absolute error of expected steps to the find, where both are known."""
    e, t = np.asarray(est_steps, float), np.asarray(true_steps, float)
    ok = np.isfinite(e) & np.isfinite(t)
    return float(np.mean(np.abs(e[ok] - t[ok]))) if ok.any() else None


def scores(p: np.ndarray, y: np.ndarray, chosen: np.ndarray) -> dict[str, float | int | None]:
    """Every score of one estimator on one set of states, as `fidelity.json` lists them."""
    agree, pairs = ordering_agreement(p, y, chosen)
    return {"brier": brier(p, y), "brier_skill": brier_skill(p, y), "ece": ece(p, y), "auroc": auroc(p, y),
            "spearman": spearman_per_state(p, y), "ordering_agreement": agree, "ordering_pairs": pairs,
            "mean_estimate": float(np.mean(p))}


def interval_share(low: np.ndarray, high: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """How much of each whole number of steps an interval holds: the share of [steps - 0.5, steps + 0.5] in it.

    Steps are counted in whole moves, so an 80 % interval of them (`learner.estimates.rollout_estimate.
    unit_quantiles`) is one of the counts spread over their unit bins; its coverage is the mean of this share,
    where counting a step on an end as wholly inside would hold more than 80 % whenever outcomes bunch."""
    low, high, steps = (np.asarray(v, dtype=float) for v in (low, high, steps))
    return np.clip(np.minimum(high, steps + 0.5) - np.maximum(low, steps - 0.5), 0.0, 1.0)

