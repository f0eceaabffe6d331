"""The shared statistics against SciPy's own: the fast exact signed-rank test must give SciPy's
p-value to the bit, on the small samples with ties and zeros where it takes over."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import wilcoxon

from pipelines.stats import wilcoxon_p


def scipy_p(a, b) -> float:
    try:
        return float(wilcoxon(a, b).pvalue)
    except ValueError:
        return float("nan")


@pytest.mark.parametrize(
    "a, b",
    [
        ([1.0, 2.0, 2.0, 0.0, 5.0], [0.0, 0.0, 0.0, 0.0, 1.0]),  # a zero difference and tied ranks
        ([0.5] * 6 + [1.5] * 7, [0.0] * 13),  # 13 pairs, two tie groups: 8192 flips enumerated
        ([3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0], [2.0, 7.0, 1.0, 8.0, 2.0, 8.0, 1.0, 8.0]),  # ties only
        ([1.0, 0.0], [0.0, 0.0]),  # one non-zero pair
    ],
)
def test_small_tied_samples_give_scipys_exact_p(a, b):
    assert wilcoxon_p(a, b) == scipy_p(a, b)


def test_random_small_samples_with_ties_and_zeros_match_scipy_bit_for_bit():
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(80):  # SciPy's own path takes up to 1.5 s a test at 13 pairs: 9 at most here
        n = int(rng.integers(2, 10))
        a = rng.integers(0, 4, n) * 0.5
        b = rng.integers(0, 4, n) * rng.choice([0.5, 0.1, 1.0])
        if np.any(a != b):
            assert wilcoxon_p(a, b) == scipy_p(a, b), (a, b)
            checked += 1
    assert checked > 50


def test_what_scipy_decides_alone_is_left_to_it():
    rng = np.random.default_rng(3)
    x, y = rng.integers(0, 5, 40) * 0.5, rng.integers(0, 5, 40) * 0.5  # 40 pairs with ties: asymptotic
    assert wilcoxon_p(x, y) == scipy_p(x, y)
    no_ties = np.array([1.1, 2.3, -0.4, 3.9, -5.2, 0.7])
    assert wilcoxon_p(no_ties, np.zeros(6)) == scipy_p(no_ties, np.zeros(6))  # exact, no ties: SciPy's path
    assert wilcoxon_p([1.0, 2.0], [1.0, 2.0]) == 1.0
    assert np.isnan(wilcoxon_p([1.0, np.nan, 2.0], [0.0, 0.0, 0.0]))
