"""The personal baseline: every window's HRV judged against the driver's own level.

Across drivers, each driver's resting heart rate and HRV amplitude differ far more than
drowsiness shifts them (between-driver SD of ln HF power ~1, Nunan et al. 2010; a drowsy shift
of a fraction of that). A detector trained on other drivers then ranks a new driver's windows
well but places them all on one side of its threshold. So, as Fujiwara et al. (IEEE TBME 2019)
do, each window is expressed relative to the same driver's own level, estimated without any
label from capsules of that recording that lie before the window.

The reference capsules lie on a fixed grid over the whole recording (every
``hrv.baseline_step_s``, of the configuration's capsule length; ``features.py`` computes them
for training and every CV / LOSO fold, ``monitor.py`` as the stream arrives, so both use the
same reference). No window starts inside the first ``extract.baseline_s`` (the calibration
period: the monitor reports "calibrating" until then). ``detect.baseline``:

``method``
    ``none`` (the paper's raw features), ``center`` (``x - median``) or ``robust_z``
    (``(x - median) / (1.4826 MAD)``, clipped to +-``CLIP``; a feature without spread is
    scaled by ``1e-3 |median|`` instead, never divided by 0).
``reference``
    ``initial``: the capsules inside the calibration period ``[0, baseline_s)`` only (Fujiwara's
    alert baseline); ``running``: every capsule that ends before the window starts, at most
    ``history_s`` back (the calibration period and the drive since; causal, still label-free:
    drowsy stretches are a minority of it, and the median ignores them).

Examples
--------
>>> import numpy as np
>>> base = np.array([[60.0, 10.0], [62.0, 12.0], [61.0, 11.0]])  # capsules x features
>>> loc, scale = level(base)
>>> loc.tolist(), np.round(scale, 3).tolist()
([61.0, 11.0], [1.483, 1.483])
>>> relative(np.array([[[64.0, 11.0]]]), loc, scale, "robust_z").round(2).tolist()
[[[2.02, 0.0]]]
>>> reference_mask(np.array([0, 10, 20, 30]), capsule=10, start=35, baseline_end=15,
...                reference="running", history=None).tolist()
[True, True, True, False]
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from .config import require, validates
from .errors import DataError
from .settings import Settings

METHODS = ("none", "center", "robust_z")
REFERENCES = ("initial", "running")
CLIP = 10.0  # robust z beyond this is "far outside the driver's range" already


@validates
def validate(cfg: Settings) -> None:
    """``detect.baseline`` against ``extract.baseline_s`` and ``hrv.baseline_step_s``."""
    b = cfg.detect.baseline
    require(b.method in METHODS, "detect.baseline.method", f"one of {', '.join(METHODS)}", b.method)
    require(b.reference in REFERENCES, "detect.baseline.reference", " or ".join(REFERENCES), b.reference)
    h = b.history_s
    require(
        h is None or (isinstance(h, (int, float)) and 0 < h < float("inf")),
        "detect.baseline.history_s",
        "null (the whole drive so far) or a positive number of seconds",
        h,
    )
    step = cfg.hrv.baseline_step_s
    require(
        isinstance(step, (int, float)) and 0 < step < float("inf"),
        "hrv.baseline_step_s",
        "a positive number of seconds",
        step,
    )
    B = cfg.extract.baseline_s
    if b.method != "none":
        require(B > 0, "extract.baseline_s", f"> 0 (detect.baseline.method {b.method} needs a calibration period)", B)


def grid(duration_s: float, capsule: int, step_s: float, fs: float) -> np.ndarray:
    """Start samples of the reference capsules of a recording: every ``step_s`` from 0 while the
    capsule ``[start, start + capsule)`` ends inside the recording. Empty when none fits."""
    end = int(round(duration_s * fs))
    step = max(1, int(round(step_s * fs)))
    if end < capsule:
        return np.zeros(0, dtype=np.int64)
    return np.arange(0, end - capsule + 1, step, dtype=np.int64)


def reference_mask(
    starts: np.ndarray, *, capsule: int, start: int, baseline_end: int, reference: str, history: int | None
) -> np.ndarray:
    """Which grid capsules (``starts``, samples) are a window's reference: those that end by the
    window's ``start`` (and, ``initial``, by the calibration period's end; ``running``, that
    begin at most ``history`` samples before the window)."""
    ends = starts + capsule
    if reference == "initial":
        return ends <= min(start, baseline_end)
    mask = ends <= start
    if history is not None:
        mask &= starts >= start - history
    return mask


def level(capsules: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Robust level of every feature: (median, 1.4826 MAD) over the reference capsules
    (``capsules x F``; NaN capsules ignored; a feature NaN in every capsule gives NaN)."""
    capsules = np.asarray(capsules, dtype=np.float64)
    if capsules.shape[0] == 0:
        nan = np.full(capsules.shape[1], np.nan)
        return nan, nan.copy()
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a feature undefined in every capsule
        loc = np.nanmedian(capsules, axis=0)
        scale = 1.4826 * np.nanmedian(np.abs(capsules - loc), axis=0)
    floor = 1e-3 * np.abs(loc) + 1e-9
    scale = np.where(np.isfinite(scale) & (scale > floor), scale, floor)
    return loc, scale


def relative(X: np.ndarray, loc: np.ndarray, scale: np.ndarray, method: str) -> np.ndarray:
    """``X`` (``... x F``) relative to one driver's level (``method`` as the module says)."""
    if method == "none":
        return X
    out = np.asarray(X, dtype=np.float64) - loc
    if method == "robust_z":
        out = np.clip(out / scale, -CLIP, CLIP)
    return out.astype(np.float32)


def settings(cfg: Settings) -> dict:
    """What a detector needs to rebuild the reference (kept in ``detector.json``)."""
    b = cfg.detect.baseline
    return {
        "method": b.method,
        "reference": b.reference,
        "history_s": b.history_s,
        "baseline_s": float(cfg.extract.baseline_s),
        "step_s": float(cfg.hrv.baseline_step_s),
    }


def per_window(
    X: np.ndarray,
    rows: pd.DataFrame,
    grids: dict[tuple[str, int], tuple[np.ndarray, np.ndarray]],
    base: dict,
    capsule: int,
    fs: float,
) -> np.ndarray:
    """Every window (``rows``: subject, trial, start_s) relative to its own recording's level
    from the reference capsules ``grids[(subject, trial)] = (starts, features K x F)``."""
    if base["method"] == "none":
        return X
    out = np.empty(X.shape, dtype=np.float32)
    end = int(round(base["baseline_s"] * fs))
    history = None if base["history_s"] is None else int(round(base["history_s"] * fs))
    windows = zip(rows.subject.astype(str), rows.trial.to_numpy(dtype=int), rows.start_s.to_numpy(dtype=float))
    for i, (subject, trial, start_s) in enumerate(windows):
        key = (subject, int(trial))
        if key not in grids:
            raise DataError(f"no reference capsules for recording {key[0]} trial {key[1]}")
        starts, G = grids[key]
        start = int(round(start_s * fs))
        mask = reference_mask(
            starts, capsule=capsule, start=start, baseline_end=end, reference=base["reference"], history=history
        )
        out[i] = relative(X[i], *level(G[mask]), base["method"])
    return out
