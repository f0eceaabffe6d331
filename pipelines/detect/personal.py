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
4. a window's score is the mean combined index of its capsules; the alarm is a score above the
   window's alarm line. With ``false_alarms_per_hour`` null the line is ``2 * limit_factor``;
   with a rate r it is set for that false-alarm rate on the reference itself: windows of the
   same shape are placed at every reference grid position (one every ``hrv.baseline_step_s``,
   the rate a live monitor would score at) and scored against the model, and the line is the
   ``1 - r * step / 3600`` quantile of their scores, so alert driving like the reference
   crosses it about r times an hour. A reference too short to resolve that rate (fewer than
   ``3600 / (r * step)`` positions) gives its highest score: no crossing in the reference.
   P(drowsy) reported for the tables is ``score / (score + line)``, 0.5 at the line.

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
import pandas as pd

from ..baseline import level, relative
from ..cache import Artifact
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
    r, step = p.false_alarms_per_hour, cfg.hrv.baseline_step_s
    if r is not None:  # the line's quantile 1 - r * step / 3600 must lie above the median
        require(
            0 < r < 1800 / step,
            "detect.personal.false_alarms_per_hour",
            f"null or a rate in (0, {1800 / step:g}) per hour (below one every 2 x hrv.baseline_step_s)",
            r,
        )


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


def probability(scores: np.ndarray, line) -> np.ndarray:
    """The map of the module docstring: 0.5 at the alarm ``line`` (one, or one per score)."""
    return np.where(np.isfinite(scores), scores / (scores + line), np.nan)


def alarm_line(
    model: Model, reference: np.ndarray, offsets: np.ndarray, *, rate: float | None, step_s: float, limit_factor: float
) -> float:
    """The alarm line of the module docstring, step 4: ``2 * limit_factor`` (``rate`` None), or the
    quantile of windows shaped by ``offsets`` (grid steps of each capsule from the window's
    start) placed at every position of the contiguous ``reference`` grid capsules (``K x F``)
    that sets ``rate`` false alarms per hour at one scored position every ``step`` seconds."""
    if rate is None:
        return 2.0 * limit_factor
    span = int(offsets.max())
    if reference.shape[0] <= span:
        return float("nan")
    at = np.arange(reference.shape[0] - span)[:, None] + offsets[None, :]
    ref = score(model, reference[at])  # one window at every position
    ref = ref[np.isfinite(ref)]
    if ref.size == 0:
        return float("nan")
    q = rate * step_s / 3600.0
    if ref.size < 1.0 / q:  # too short to resolve the rate: no crossing in the reference
        return float(ref.max())
    return float(np.quantile(ref, 1.0 - q))


def window_scores(art: Artifact, rows: pd.DataFrame, cfg: Settings) -> tuple[np.ndarray, np.ndarray]:
    """(score, alarm line) of every window of ``rows`` (``window_id``, ``subject``, ``trial``, ``start_s``)
    from the HRV artefact ``art``: each window against a control model of its own recording's
    reference capsules, the same ones the networks' baseline uses (``detect.baseline.reference``:
    the calibration period, or the drive before the window). No label is read."""
    import json

    from ..baseline import reference_mask, settings
    from ..features import load_features, load_reference

    p = cfg.detect.personal
    X, names, wrows = load_features(art)
    cols = [names.index(f) for f in p.features]
    pos = {w: i for i, w in enumerate(wrows.window_id)}
    X = X[[pos[w] for w in rows.window_id]][:, :, cols]
    grids = load_reference(art)
    info = json.loads(art.file("features.json").read_text())
    C = int(info["C"])
    fs = float(cfg.data.sampling_rate)
    base = settings(cfg)
    end = int(round(base["baseline_s"] * fs))
    history = None if base["history_s"] is None else int(round(base["history_s"] * fs))
    step = float(cfg.hrv.baseline_step_s)
    # a window's capsules in reference grid steps from its start (the nearest grid capsule each)
    offsets = np.round(np.asarray(info["capsule_starts"], dtype=float) / (step * fs)).astype(int)
    scores, lines = np.full(len(rows), np.nan), np.full(len(rows), np.nan)
    windows = zip(rows.subject.astype(str), rows.trial.to_numpy(dtype=int), rows.start_s.to_numpy(dtype=float))
    for i, (subject, trial, start_s) in enumerate(windows):
        starts, G = grids[(subject, int(trial))]
        mask = reference_mask(
            starts,
            capsule=C,
            start=int(round(start_s * fs)),
            baseline_end=end,
            reference=base["reference"],
            history=history,
        )
        model = fit(G[mask][:, cols], variance=p.variance, alpha=p.alpha)
        scores[i] = score(model, X[[i]])[0]
        lines[i] = alarm_line(
            model, G[mask][:, cols], offsets, rate=p.false_alarms_per_hour, step_s=step, limit_factor=p.limit_factor
        )
    return scores, lines


def window_probabilities(art: Artifact, rows: pd.DataFrame, cfg: Settings) -> tuple[np.ndarray, np.ndarray]:
    """(scores, P(drowsy)) of ``rows``' windows; a window with no usable capsule (or no
    reference to set its line) scores NaN and is given P 0 (no alarm)."""
    scores, lines = window_scores(art, rows, cfg)
    prob = probability(scores, lines)
    return scores, np.where(np.isfinite(prob), prob, 0.0)
