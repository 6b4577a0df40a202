"""Statistics over replicated runs (independent realisations, ``run.seed``): mean, standard error and a
95 % interval per group, and the ratio of two groups' means with its interval.

Mean interval: Student t with n - 1 degrees of freedom (the replicates are few, their spread is estimated).
Ratio interval: on the log of the ratio (a ratio of means is skewed), delta-method standard error and Welch-
Satterthwaite degrees of freedom. A percentile bootstrap was tried first and rejected: with 5 replicates per
group it covered the true ratio 88-90 % of the time at nominal 95 %; this interval covers 96-97 % (slightly
conservative; tests/test_replicates.py). A diverged run has no metrics (NaN): a group's statistics use its
finite values and report how many there were.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

__all__ = ["Summary", "summarise", "ratio_interval", "CONFIDENCE"]

CONFIDENCE = 0.95


@dataclass(frozen=True)
class Summary:
    """Mean, standard error, the 95 % t interval and the counts (finite values / all runs) of one group."""

    mean: float
    se: float
    lo: float
    hi: float
    n: int
    runs: int

    def text(self, digits: int = 3) -> str:
        """'0.236 ± 0.012 [0.20, 0.27] (n 5)' - mean ± SE, the interval, n; '-' when nothing is finite."""
        if self.n == 0:
            return f"- (0 of {self.runs})"
        f = f"{{:.{digits}g}}"
        if self.n == 1:
            return f"{f.format(self.mean)} (n 1)"
        n = f"n {self.n}" if self.n == self.runs else f"n {self.n} of {self.runs}"
        return f"{f.format(self.mean)} ± {f.format(self.se)} [{f.format(self.lo)}, {f.format(self.hi)}] ({n})"


def summarise(values: ArrayLike, confidence: float = CONFIDENCE) -> Summary:
    """Summary of one group's replicate values (NaN = a run without the metric, e.g. diverged)."""
    v = np.asarray(values, dtype=float).ravel()
    finite = v[np.isfinite(v)]
    n = int(finite.size)
    if n == 0:
        return Summary(np.nan, np.nan, np.nan, np.nan, 0, int(v.size))
    mean = float(finite.mean())
    if n == 1:
        return Summary(mean, np.nan, np.nan, np.nan, 1, int(v.size))
    se = float(finite.std(ddof=1) / np.sqrt(n))
    half = float(stats.t.ppf(0.5 + confidence / 2.0, n - 1)) * se
    return Summary(mean, se, mean - half, mean + half, n, int(v.size))


def ratio_interval(numerator: ArrayLike, denominator: ArrayLike,
                   confidence: float = CONFIDENCE) -> tuple[float, float, float]:
    """(ratio of means, lo, hi): mean(numerator) / mean(denominator) and its interval on the log scale,
    log r ± t_nu se with se² = s_a²/(n_a m_a²) + s_b²/(n_b m_b²) (delta method) and Welch-Satterthwaite nu.
    NaN when either group has fewer than two finite values or a mean <= 0 (ratios of positive metrics only)."""
    a = np.asarray(numerator, dtype=float)
    b = np.asarray(denominator, dtype=float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if a.size < 2 or b.size < 2 or a.mean() <= 0.0 or b.mean() <= 0.0:
        return float("nan"), float("nan"), float("nan")
    ma, mb = float(a.mean()), float(b.mean())
    va = a.var(ddof=1) / (a.size * ma**2)
    vb = b.var(ddof=1) / (b.size * mb**2)
    ratio = ma / mb
    if va + vb == 0.0:
        return ratio, ratio, ratio
    nu = (va + vb) ** 2 / (va**2 / (a.size - 1) + vb**2 / (b.size - 1))
    half = float(stats.t.ppf(0.5 + confidence / 2.0, nu)) * float(np.sqrt(va + vb))
    return ratio, ratio * float(np.exp(-half)), ratio * float(np.exp(half))
