"""Probability calibration of a fitted detector, fitted on validation windows only.

``platt`` (default): a logistic regression of the label on the model's logit, i.e. temperature
and bias (Platt 1999; Guo et al. 2017 call the one-parameter case temperature scaling).
``isotonic``: a monotone step function (scikit-learn's ``IsotonicRegression``), stored as its
breakpoints and applied by linear interpolation. ``none``: the model's own probability.

A calibration is a small JSON-able dict, saved in the detector artefact beside the threshold
that was tuned on the *calibrated* validation probabilities, so ``drowsy detect`` emits the
same calibrated probability the reported metrics were computed on.

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> y = rng.integers(0, 2, 400)
>>> overconfident = np.clip(0.5 + (y - 0.5) * 0.9 + rng.normal(0, 0.3, 400), 0.01, 0.99)
>>> cal = fit_calibration(y, overconfident, "platt")
>>> bool(brier(y, calibrate(cal, overconfident)) <= brier(y, overconfident))
True
"""

from __future__ import annotations

import numpy as np

METHODS = ("platt", "isotonic", "none")
MIN_PER_CLASS = 5  # fewer validation windows of a class: no calibration (the identity)
_EPS = 1e-6


def _logit(p: np.ndarray) -> np.ndarray:
    p = np.clip(np.asarray(p, dtype=np.float64), _EPS, 1 - _EPS)
    return np.log(p / (1 - p))


def brier(y: np.ndarray, p: np.ndarray) -> float:
    """Mean squared error of the probabilities against the 0/1 labels."""
    return float(np.mean((np.asarray(p, dtype=np.float64) - np.asarray(y, dtype=np.float64)) ** 2))


def fit_calibration(y: np.ndarray, prob: np.ndarray, method: str) -> dict:
    """The calibration map of ``method`` fitted on (labels, probabilities) of validation windows.
    With fewer than ``MIN_PER_CLASS`` windows of either class it is the identity."""
    if method not in METHODS:
        raise ValueError(f"calibration method {method!r}: expected one of {', '.join(METHODS)}")
    y = np.asarray(y).astype(int)
    if method == "none" or len(np.unique(y)) < 2 or min(np.bincount(y)) < MIN_PER_CLASS:
        return {"method": "none"}
    if method == "platt":
        from sklearn.linear_model import LogisticRegression

        # the default L2 penalty keeps the slope finite when the validation windows happen to be
        # separable (a few dozen windows): an unpenalised fit would then output 0s and 1s
        lr = LogisticRegression(C=1.0, max_iter=1000).fit(_logit(prob)[:, None], y)
        return {"method": "platt", "slope": float(lr.coef_[0, 0]), "intercept": float(lr.intercept_[0])}
    from sklearn.isotonic import IsotonicRegression

    iso = IsotonicRegression(y_min=0.0, y_max=1.0, out_of_bounds="clip").fit(np.asarray(prob, float), y)
    return {
        "method": "isotonic",
        "x": [float(v) for v in iso.X_thresholds_],
        "y": [float(v) for v in iso.y_thresholds_],
    }


def calibrate(cal: dict | None, prob: np.ndarray) -> np.ndarray:
    """Apply a calibration map (``None``: identity, for detectors saved without one)."""
    prob = np.asarray(prob, dtype=np.float64)
    if not cal or cal["method"] == "none":
        return prob
    if cal["method"] == "platt":
        return 1.0 / (1.0 + np.exp(-(cal["slope"] * _logit(prob) + cal["intercept"])))
    if cal["method"] == "isotonic":
        return np.interp(prob, cal["x"], cal["y"])
    raise ValueError(f"unknown calibration {cal['method']!r}")


def reliability(y: np.ndarray, prob: np.ndarray, bins: int = 10) -> list[dict]:
    """Reliability-diagram rows: per equal-width probability bin, the windows, their mean
    predicted probability and the observed fraction of drowsy windows."""
    y, prob = np.asarray(y, dtype=np.float64), np.asarray(prob, dtype=np.float64)
    edges = np.linspace(0, 1, bins + 1)
    which = np.clip(np.digitize(prob, edges[1:-1]), 0, bins - 1)
    rows = []
    for b in range(bins):
        m = which == b
        if m.any():
            rows.append(
                {
                    "bin_low": float(edges[b]),
                    "bin_high": float(edges[b + 1]),
                    "windows": int(m.sum()),
                    "mean_predicted": float(prob[m].mean()),
                    "observed": float(y[m].mean()),
                }
            )
    return rows
