"""Quantiles of the chi-square and Beta distributions, for the learned world's 80 % intervals.

Standard numerical recipes (the regularised incomplete gamma and beta functions by series and Lentz's continued
fractions, quantiles by bisection to neighbouring floats): the project needs four quantiles a decision and no
statistics package for them.
"""

from __future__ import annotations

import math


def _gamma_p(a: float, x: float) -> float:
    """The regularised lower incomplete gamma function P(a, x) (series, or continued fraction beyond a + 1)."""
    if x <= 0:
        return 0.0
    lead = a * math.log(x) - x - math.lgamma(a)
    if x < a + 1:
        term = total = 1.0 / a
        n = a
        while abs(term) > 1e-15 * abs(total):
            n += 1
            term *= x / n
            total += term
        return total * math.exp(lead)
    # Lentz's continued fraction for Q(a, x).
    tiny = 1e-300
    b = x + 1 - a
    c, d = 1 / tiny, 1 / b
    h = d
    for i in range(1, 1000):
        an = -i * (i - a)
        b += 2
        d = an * d + b
        d = 1 / (d if abs(d) > tiny else tiny)
        c = b + an / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        if abs(d * c - 1) < 1e-15:
            break
    return 1.0 - math.exp(lead) * h


def chi2_quantile(q: float, k: int) -> float:
    """The q-quantile of the chi-square distribution with k degrees of freedom (bisection on its CDF)."""
    lo, hi = 0.0, max(10.0 * k, 100.0)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:
            break  # the ends are neighbouring floats: further halvings change nothing
        lo, hi = (mid, hi) if _gamma_p(k / 2, mid / 2) < q else (lo, mid)
    return 0.5 * (lo + hi)


def _beta_cf(a: float, b: float, x: float) -> float:
    """The continued fraction of the incomplete beta function (modified Lentz)."""
    c, d = 1.0, 1.0 - (a + b) * x / (a + 1)
    d = 1.0 / (d if abs(d) > 1e-300 else 1e-300)
    h = d
    for m in range(1, 1000):
        for num in (m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m)),
                    -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1))):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > 1e-300 else 1e-300)
            c = 1.0 + num / c
            c = c if abs(c) > 1e-300 else 1e-300
            h *= d * c
        if abs(d * c - 1) < 1e-15:
            break
    return h


def beta_cdf(x: float, a: float, b: float) -> float:
    """The regularised incomplete beta function I_x(a, b): the Beta(a, b) distribution's CDF at x."""
    if x <= 0:
        return 0.0
    if x >= 1:
        return 1.0
    lead = math.exp(math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x))
    if x < (a + 1) / (a + b + 2):
        return lead * _beta_cf(a, b, x) / a
    return 1.0 - lead * _beta_cf(b, a, 1 - x) / b


def beta_quantile(q: float, a: float, b: float) -> float:
    """The q-quantile of Beta(a, b): Newton's steps on its CDF, kept inside a bisection bracket (a step that leaves
    the bracket halves it instead), until a step changes nothing."""
    lo, hi = 0.0, 1.0
    log_norm = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b)
    x = a / (a + b)
    for _ in range(200):
        f = beta_cdf(x, a, b) - q
        if f < 0:
            lo = x
        else:
            hi = x
        pdf = math.exp(log_norm + (a - 1) * math.log(x) + (b - 1) * math.log1p(-x)) if 0 < x < 1 else 0.0
        step = x - f / pdf if pdf > 0 else math.nan
        nxt = step if lo < step < hi else 0.5 * (lo + hi)
        if nxt == x or not lo < nxt < hi:
            break  # converged, or the bracket's ends are neighbouring floats
        x = nxt
    return x


__all__ = ["beta_cdf", "beta_quantile", "chi2_quantile"]
