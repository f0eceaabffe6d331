"""Results of reinforcement-learning runs aggregated the way Agarwal et al. (NeurIPS 2021, "Deep
RL at the edge of the statistical precipice") ask: a point estimate over all runs and tasks with
a **stratified bootstrap** interval, the **probability of improvement** of one algorithm over
another, and **performance profiles**.

Scores are matrices of shape ``(runs, tasks)`` (here: training seeds x (family, condition) cells
of a suite, each entry a success rate). The estimators follow the definitions of the authors'
library ``rliable`` (1.2.0, ``rliable/metrics.py`` and ``rliable/library.py``):

* ``iqm``: the 25 % trimmed mean of all ``runs x tasks`` scores (``scipy.stats.trim_mean``);
  ``mean`` / ``median``: the mean / median over tasks of the per-task mean over runs;
  ``optimality_gap``: ``gamma - mean(min(score, gamma))``.
* ``probability_of_improvement(x, y)``: per task the Mann-Whitney U statistic of x's runs
  against y's divided by ``runs_x * runs_y`` (ties count one half), averaged over tasks.
* ``score_distribution(scores, taus)``: the share of all ``runs x tasks`` scores above each τ.
* Intervals: the bootstrap resamples runs **within each task** (tasks are fixed strata, as
  rliable's ``StratifiedBootstrap`` with ``task_bootstrap=False``); for two algorithms each is
  resampled independently (``StratifiedIndependentBootstrap``). Percentile intervals.

We do not import rliable: 1.2.0 requires ``arch < 8``, and arch 7.2 fails to import with the
pandas 3 we use (``TypeError: deprecate_kwarg() missing ... 'new_arg_name'``). The estimators are
a few lines of numpy each; ``tests/test_rlstats.py`` checks them against those definitions.

>>> import numpy as np
>>> scores = np.array([[0.90, 1.0, 0.80], [0.95, 1.0, 0.70]])
>>> round(float(iqm(scores)), 4)
0.9125
>>> round(float(probability_of_improvement(scores, scores - 0.01)), 4)
0.8333
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def _matrix(scores: np.ndarray) -> np.ndarray:
    a = np.asarray(scores, dtype=float)
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"scores: expected a (runs, tasks) matrix, got shape {a.shape}")
    return a


def iqm(scores: np.ndarray) -> np.ndarray:
    """Interquartile mean over all runs and tasks (along the last two axes)."""
    a = np.asarray(scores, dtype=float)
    from scipy.stats import trim_mean  # here: scipy.stats costs a second to import

    return trim_mean(a.reshape(*a.shape[:-2], -1), 0.25, axis=-1)


def mean(scores: np.ndarray) -> np.ndarray:
    """Mean over tasks of the per-task mean over runs."""
    return np.asarray(scores, dtype=float).mean(axis=-2).mean(axis=-1)


def median(scores: np.ndarray) -> np.ndarray:
    """Median over tasks of the per-task mean over runs."""
    return np.median(np.asarray(scores, dtype=float).mean(axis=-2), axis=-1)


def optimality_gap(scores: np.ndarray, gamma: float = 1.0) -> np.ndarray:
    """How far below ``gamma`` the scores fall on average (scores above it count as ``gamma``)."""
    a = np.minimum(np.asarray(scores, dtype=float), gamma)
    return gamma - a.reshape(*a.shape[:-2], -1).mean(axis=-1)


AGGREGATES: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "iqm": iqm,
    "mean": mean,
    "median": median,
    "optimality_gap": optimality_gap,
}


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y): per task, the share of (run of x, run of y) pairs where x scores higher (ties
    count one half), averaged over tasks. ``x`` ``(..., runs_x, tasks)``, ``y`` ``(..., runs_y, tasks)``."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.shape[-1] != y.shape[-1]:
        raise ValueError(f"probability_of_improvement: {x.shape[-1]} tasks against {y.shape[-1]}")
    xs, ys = x[..., :, None, :], y[..., None, :, :]
    per_task = ((xs > ys) + 0.5 * (xs == ys)).mean(axis=(-3, -2))
    return per_task.mean(axis=-1)


def score_distribution(scores: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """The share of all runs x tasks scores above each τ (a performance profile), shape ``(..., len(taus))``."""
    a = np.asarray(scores, dtype=float)
    flat = a.reshape(*a.shape[:-2], -1)
    return (flat[..., None, :] > np.asarray(taus, dtype=float)[:, None]).mean(axis=-1)


def stratified_resamples(scores: np.ndarray, reps: int, rng: np.random.Generator) -> np.ndarray:
    """``reps`` bootstrap copies of ``scores`` ``(runs, tasks)``: runs drawn with replacement
    within each task, tasks kept. Shape ``(reps, runs, tasks)``."""
    a = _matrix(scores)
    runs, tasks = a.shape
    idx = rng.integers(0, runs, size=(reps, runs, tasks))
    return a[idx, np.arange(tasks)]


def _percentile(values: np.ndarray, confidence: float) -> tuple[np.ndarray, np.ndarray]:
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.percentile(values, [100 * alpha, 100 * (1 - alpha)], axis=0)
    return lo, hi


def interval(
    scores: np.ndarray,
    statistic: Callable[[np.ndarray], np.ndarray],
    reps: int,
    confidence: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``statistic`` of ``scores`` with its stratified-bootstrap percentile interval: (point, low, high).
    ``statistic`` maps ``(..., runs, tasks)`` to ``(...)`` or ``(..., k)``."""
    a = _matrix(scores)
    point = statistic(a)
    lo, hi = _percentile(statistic(stratified_resamples(a, reps, rng)), confidence)
    return np.asarray(point), lo, hi


def improvement_interval(
    x: np.ndarray, y: np.ndarray, reps: int, confidence: float, rng: np.random.Generator
) -> tuple[float, float, float]:
    """P(X > Y) with its interval, x and y each resampled within tasks, independently."""
    a, b = _matrix(x), _matrix(y)
    point = float(probability_of_improvement(a, b))
    boot = probability_of_improvement(stratified_resamples(a, reps, rng), stratified_resamples(b, reps, rng))
    lo, hi = _percentile(boot, confidence)
    return point, float(lo), float(hi)
