"""Small statistics shared by evaluation and training reports."""

from __future__ import annotations

import numpy as np


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return centre - half, centre + half


def t_interval(values, bounds: tuple[float, float] = (-np.inf, np.inf)) -> tuple[float, float, float]:
    """Mean and 95 % Student-t interval across training seeds (nan half-width for one seed),
    clipped to ``bounds``, the values the quantity can take (a success rate's [0, 1]: with
    three seeds far apart the t interval alone runs past them)."""
    from scipy.stats import t

    x = np.asarray(values, float)
    m = float(x.mean())
    if x.size < 2:
        return m, float("nan"), float("nan")
    half = float(t.ppf(0.975, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))
    return m, max(m - half, bounds[0]), min(m + half, bounds[1])


def mcnemar(a: np.ndarray, b: np.ndarray) -> tuple[int, int, float]:
    """Exact McNemar test on paired successes: (a only, b only, two-sided p)."""
    from scipy.stats import binomtest

    a, b = np.asarray(a, bool), np.asarray(b, bool)
    n01, n10 = int(np.sum(a & ~b)), int(np.sum(~a & b))
    p = float(binomtest(n01, n01 + n10, 0.5).pvalue) if n01 + n10 else 1.0
    return n01, n10, p


def wilcoxon_p(a, b) -> float:
    """Two-sided Wilcoxon signed-rank p of paired samples (1.0 when every pair is equal).

    SciPy's own choice of method, with one change of speed, not of result: for 13 pairs or
    fewer with ties or zero differences SciPy runs an exact test over all 2**n sign flips, but
    calls the statistic once per flip in Python (1.5 s a test; a small evaluation makes 100 of
    them). Here the same exact test gets the statistic for every flip in one array operation:
    the ranks of |d| do not change under a flip, so each flip's rank sum is exact (sums of
    half-integers), and the p-value is SciPy's to the bit (``tests/test_stats.py``)."""
    from scipy.stats import wilcoxon

    a, b = np.asarray(a, float), np.asarray(b, float)
    if not np.any(a != b):
        return 1.0
    d = a - b
    if d.ndim == 1 and d.size <= 13 and np.all(np.isfinite(d)) and _has_ties_or_zeros(d):
        return _signed_rank_permutation_p(d)
    try:
        return float(wilcoxon(a, b).pvalue)
    except ValueError:
        return float("nan")


def _has_ties_or_zeros(d: np.ndarray) -> bool:
    nonzero = np.abs(d[d != 0])
    return bool(nonzero.size < d.size or np.unique(nonzero).size < nonzero.size)


def _signed_rank_permutation_p(d: np.ndarray) -> float:
    """The exact two-sided sign-flip test of the signed-rank sum (``permutation_test`` with
    ``permutation_type='samples'``: every flip enumerated, zeros dropped from the ranks)."""
    from scipy.stats import permutation_test, rankdata

    mag = np.abs(d)
    ranks = np.where(mag > 0, rankdata(np.where(mag > 0, mag, np.nan), nan_policy="omit"), 0.0)

    def rank_sum(x, axis=-1):
        return np.sum(np.where(np.moveaxis(x, axis, -1) > 0, ranks, 0.0), axis=-1)

    res = permutation_test((d,), rank_sum, permutation_type="samples", vectorized=True, alternative="two-sided")
    return float(res.pvalue)
