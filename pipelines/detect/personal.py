"""A label-free personal drowsiness detector: multivariate statistical process control on the
driver's own baseline (in the spirit of Fujiwara et al., IEEE TBME 66(6), 2019).

Per window, fitted on the same driver's reference capsules only (``detect.baseline.reference``:
the calibration period ``[0, extract.baseline_s)``, as Fujiwara, or the drive before the window;
no label is read):

1. every feature of ``detect.personal.features`` as a robust z against the baseline
   (``pipelines.baseline``);
2. a principal component model of the baseline capsules: the components that explain
   ``variance`` of it; Hotelling's T² on them and the squared prediction error Q (SPE) off them;
3. each statistic divided by its control limit, the ``1 - alpha`` quantile of the baseline
   capsules' own values, and the two added (a combined index, Yue & Qin 2001): under the alert
   baseline it is about 2 at the limits;
4. a window's score is the mean combined index of its capsules; the alarm is a score above
   ``2 * limit_factor``. P(drowsy) reported for the tables is ``score / (score + 2 limit_factor)``
   (0.5 at the alarm line), a monotone map, so its ROC-AUC is the score's.

Because it needs no label, its leave-one-subject-out result is simply its result on every
driver; it runs on the same windows as the networks' nested LOSO (``loso.py``).

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> base = rng.normal(size=(40, 3))
>>> model = fit(base, variance=0.9, alpha=0.05)
>>> bool(score(model, np.full((1, 2, 3), 6.0))[0] > score(model, base[None, :2])[0])
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..baseline import level, relative
from ..config import require, validates
from ..settings import Settings


@validates
def validate(cfg: Settings) -> None:
    p = cfg.detect.personal
    require(isinstance(p.enabled, bool), "detect.personal.enabled", "true or false", p.enabled)
    require(0 < p.variance <= 1, "detect.personal.variance", "in (0, 1]", p.variance)
    require(0 < p.alpha < 0.5, "detect.personal.alpha", "in (0, 0.5)", p.alpha)
    require(0 < p.limit_factor < float("inf"), "detect.personal.limit_factor", "a positive number", p.limit_factor)
    require(len(p.features) >= 2, "detect.personal.features", "at least 2 HRV features", p.features)


@dataclass(frozen=True)
class Model:
    loc: np.ndarray  # robust level of each feature (baseline median)
    scale: np.ndarray  # and spread (1.4826 MAD)
    mean: np.ndarray  # of the z-scored baseline capsules
    components: np.ndarray  # F x k loadings
    eigenvalues: np.ndarray  # k variances along them
    t2_limit: float
    q_limit: float


def fit(capsules: np.ndarray, *, variance: float, alpha: float) -> Model:
    """The control model of one driver's baseline capsules (``K x F``; NaN capsules dropped)."""
    capsules = np.asarray(capsules, dtype=np.float64)
    loc, scale = level(capsules)
    Z = relative(capsules, loc, scale, "robust_z").astype(np.float64)
    Z = Z[np.isfinite(Z).all(axis=1)]
    if Z.shape[0] < 3:
        raise ValueError(f"{Z.shape[0]} usable baseline capsules: too few for a control model")
    mean = Z.mean(axis=0)
    U, S, Vt = np.linalg.svd(Z - mean, full_matrices=False)
    ev = S**2 / max(1, Z.shape[0] - 1)
    share = np.cumsum(ev) / ev.sum() if ev.sum() > 0 else np.ones_like(ev)
    k = int(min(np.searchsorted(share, variance - 1e-12) + 1, Z.shape[0] - 1, len(ev)))
    P, lam = Vt[:k].T, np.maximum(ev[:k], 1e-9)
    t2, q = _statistics(Z, mean, P, lam)
    return Model(
        loc,
        scale,
        mean,
        P,
        lam,
        float(np.quantile(t2, 1 - alpha)) + 1e-9,
        float(np.quantile(q, 1 - alpha)) + 1e-9,
    )


def _statistics(Z: np.ndarray, mean: np.ndarray, P: np.ndarray, lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    D = Z - mean
    T = D @ P
    t2 = (T**2 / lam).sum(axis=-1)
    q = ((D - T @ P.T) ** 2).sum(axis=-1)
    return t2, q


def score(model: Model, X: np.ndarray) -> np.ndarray:
    """Mean combined index (T²/limit + Q/limit) over each window's capsules (``windows x N x F``);
    NaN capsules are left out, a window with none is NaN."""
    Z = relative(np.asarray(X, dtype=np.float64), model.loc, model.scale, "robust_z").astype(np.float64)
    t2, q = _statistics(Z, model.mean, model.components, model.eigenvalues)
    combined = t2 / model.t2_limit + q / model.q_limit
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(combined, axis=1)


def probability(scores: np.ndarray, limit_factor: float) -> np.ndarray:
    """The monotone map of the module docstring: 0.5 at the alarm line."""
    line = 2.0 * limit_factor
    return np.where(np.isfinite(scores), scores / (scores + line), np.nan)
