"""HRV features per capsule, defined by (and tested against) NeuroKit2.

``hrv_features(peaks, sampling_rate)`` computes one segment; ``hrv_capsules(peaks,
sampling_rate, starts, length)`` is the fast path over many capsules of one
window, and ``hrv_batch`` over many windows at once (what the sweep uses).

Definition
----------
A capsule ``[start, start + length)`` holds the R-peaks ``p`` with
``start <= p < start + length``; its RR intervals (ms) are the differences of
consecutive peaks inside it — exactly what NeuroKit2 computes when handed those
peaks. Each feature equals ``neurokit2.hrv_time`` / ``neurokit2.hrv_frequency``
with their default arguments on the same peaks (relative tolerance 1e-9 time
domain, 1e-6 frequency domain; ``tests/test_hrv.py``):

* time domain: NaN-aware moments of the padded ``capsules x beats`` RR matrix,
  vectorised across capsules;
* frequency domain: the RR series is resampled at ``interpolation_rate`` Hz with
  the same quadratic spline as ``interp1d(kind="quadratic")`` (scipy's
  ``make_interp_spline(k=2)``, solved here for many capsules at once), then Welch's PSD with
  NeuroKit2's window rule (``nperseg = N / 2``, ``nfft = 2 nperseg``, Hann,
  50 % overlap), normalised by its maximum, integrated per band with the
  trapezoid rule. Capsules whose resampled series have the same length are
  transformed together (one batched FFT).

A capsule with too few beats gives NaN where NeuroKit2 cannot compute the
feature: fewer than 2 peaks, every feature; 2 or 3 peaks, every frequency feature
(the quadratic spline needs 3 intervals; with a single interval NeuroKit2 reports
``HRV_TP = 0``, and so do we); SDNN needs 2 intervals, SDSD 3.
``HR_Mean`` (not a NeuroKit2 HRV index) is the mean instantaneous heart rate
``60000 / RR`` in beats per minute.
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from .errors import ConfigError
from .settings import Settings, plain
from .spectra import BAND_NAMES, _resample_batch, _welch_bands

TIME_FEATURES = [
    "HRV_MeanNN",
    "HRV_SDNN",
    "HRV_RMSSD",
    "HRV_SDSD",
    "HRV_CVNN",
    "HRV_CVSD",
    "HRV_MedianNN",
    "HRV_MadNN",
    "HRV_MCVNN",
    "HRV_IQRNN",
    "HRV_SDRMSSD",
    "HRV_Prc20NN",
    "HRV_Prc80NN",
    "HRV_pNN50",
    "HRV_pNN20",
    "HRV_MinNN",
    "HRV_MaxNN",
    "HRV_HTI",
]
FREQ_FEATURES = [
    "HRV_ULF",
    "HRV_VLF",
    "HRV_LF",
    "HRV_HF",
    "HRV_VHF",
    "HRV_TP",
    "HRV_LFHF",
    "HRV_LFn",
    "HRV_HFn",
    "HRV_LnHF",
]
OTHER_FEATURES = ["HR_Mean"]
ALL_FEATURES = TIME_FEATURES + FREQ_FEATURES + OTHER_FEATURES
MAD_CONSTANT = 1.4826  # neurokit2.mad's default (consistent with the normal sd)


def _default_options() -> dict:
    """The ``hrv`` section of configs/default.yaml (NeuroKit2's defaults): one source of defaults."""
    from .config import load_config

    h = load_config(None)["hrv"]
    return {k: plain(h[k]) for k in ("interpolation_rate", "psd_method", "normalize", "bands")}


DEFAULT_OPTIONS = _default_options()


def options_from_config(cfg: Settings) -> dict:
    h = cfg.hrv
    validate_features(h.features)
    if h.psd_method != "welch":
        raise ConfigError(f"config key 'hrv.psd_method' must be 'welch' (the batched engine), got {h.psd_method!r}")
    if h.interpolation_rate <= 0:
        raise ConfigError(f"config key 'hrv.interpolation_rate' must be positive, got {h.interpolation_rate!r}")
    return {k: plain(h[k]) for k in ("interpolation_rate", "psd_method", "normalize", "bands")}


def validate_features(features: list[str]) -> None:
    unknown = [f for f in features if f not in ALL_FEATURES]
    if unknown:
        raise ConfigError(
            f"config key 'hrv.features': unknown feature(s) {', '.join(unknown)} (known: {', '.join(ALL_FEATURES)})"
        )
    if not features:
        raise ConfigError("config key 'hrv.features' must list at least one feature")


# --------------------------------------------------------------------------- time domain
def _padded_rr(peak_lists: list[np.ndarray], sampling_rate: float) -> tuple[np.ndarray, np.ndarray]:
    """RR intervals (ms) of each capsule in a NaN-padded matrix, and their counts."""
    counts = np.array([max(len(p) - 1, 0) for p in peak_lists], dtype=np.int64)
    width = max(int(counts.max(initial=0)), 1)
    rr = np.full((len(peak_lists), width), np.nan)
    for i, p in enumerate(peak_lists):
        if counts[i]:
            rr[i, : counts[i]] = np.diff(p) / sampling_rate * 1000
    return rr, counts


def _time_domain(rr: np.ndarray, n: np.ndarray, sampling_rate: float) -> dict[str, np.ndarray]:
    with warnings.catch_warnings(), np.errstate(invalid="ignore", divide="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        d = rr[:, 1:] - rr[:, :-1]  # NaN beyond each capsule's last interval
        nd = np.maximum(n - 1, 0)
        out = {"HRV_MeanNN": np.nanmean(rr, axis=1)}
        out["HRV_SDNN"] = np.where(n >= 2, np.nanstd(rr, axis=1, ddof=1), np.nan)
        out["HRV_RMSSD"] = np.sqrt(np.nanmean(d**2, axis=1)) if d.shape[1] else np.full(len(n), np.nan)
        out["HRV_SDSD"] = (
            np.where(nd >= 2, np.nanstd(d, axis=1, ddof=1), np.nan) if d.shape[1] else np.full(len(n), np.nan)
        )
        out["HRV_CVNN"] = out["HRV_SDNN"] / out["HRV_MeanNN"]
        out["HRV_CVSD"] = out["HRV_RMSSD"] / out["HRV_MeanNN"]
        med = np.nanmedian(rr, axis=1)
        out["HRV_MedianNN"] = med
        out["HRV_MadNN"] = np.nanmedian(np.abs(rr - med[:, None]), axis=1) * MAD_CONSTANT
        out["HRV_MCVNN"] = out["HRV_MadNN"] / med
        p20, p25, p75, p80 = _row_percentiles(rr, n, [20, 25, 75, 80])
        out["HRV_IQRNN"] = p75 - p25
        out["HRV_SDRMSSD"] = out["HRV_SDNN"] / out["HRV_RMSSD"]
        out["HRV_Prc20NN"], out["HRV_Prc80NN"] = p20, p80
        absd = np.abs(d)
        out["HRV_pNN50"] = np.sum(absd > 50, axis=1) / (nd + 1) * 100
        out["HRV_pNN20"] = np.sum(absd > 20, axis=1) / (nd + 1) * 100
        out["HRV_MinNN"] = np.nanmin(rr, axis=1)
        out["HRV_MaxNN"] = np.nanmax(rr, axis=1)
        out["HRV_HTI"] = _hti(rr, n, sampling_rate)
        out["HR_Mean"] = np.nanmean(60000.0 / rr, axis=1)
    return out


def _row_percentiles(rr: np.ndarray, n: np.ndarray, qs: list[float]) -> list[np.ndarray]:
    """``np.nanpercentile(..., axis=1)`` (linear rule) for a NaN-right-padded matrix."""
    srt = np.sort(rr, axis=1)  # NaN sort last
    rows = np.arange(len(n))
    out = []
    for q in qs:
        pos = (q / 100.0) * np.maximum(n - 1, 0)
        lo = np.floor(pos).astype(np.int64)
        hi = np.minimum(lo + 1, np.maximum(n - 1, 0))
        frac = pos - lo
        a, b = srt[rows, lo], srt[rows, hi]
        diff = b - a
        val = np.where(frac >= 0.5, b - diff * (1 - frac), a + diff * frac)  # numpy's _lerp
        out.append(np.where(n >= 1, val, np.nan))
    return out


def _hti(rr: np.ndarray, n: np.ndarray, sampling_rate: float) -> np.ndarray:
    """HRV triangular index with ``np.histogram``'s bin rule (bins of 1/128 s from 0)."""
    binsize = (1 / 128) * 1000
    out = np.full(len(n), np.nan)
    for i in np.flatnonzero(n >= 1):
        x = rr[i, : n[i]]
        edges = np.arange(0, np.max(x) + binsize, binsize)
        idx = np.searchsorted(edges, x, side="right") - 1
        idx[x == edges[-1]] = len(edges) - 2  # the last bin is closed on the right
        idx = idx[(idx >= 0) & (x <= edges[-1])]
        out[i] = n[i] / np.bincount(idx).max()
    return out


_SERIES_BUDGET = 1 << 24  # resampled samples held before their spectra are computed (128 MB)


def _frequency_domain(rr: np.ndarray, n: np.ndarray, options: dict) -> dict[str, np.ndarray]:
    rate = float(options["interpolation_rate"])
    bands = np.full((len(n), len(BAND_NAMES)), np.nan)
    computed = n == 1
    pending: dict[int, list[tuple[int, np.ndarray]]] = {}  # resampled series by length
    held = 0

    def flush():
        for length, items in pending.items():
            if length >= 2:
                idx = np.array([i for i, _ in items])
                bands[idx] = _welch_bands(np.stack([y for _, y in items]), rate, options)
        pending.clear()

    eligible = np.flatnonzero(n >= 3)
    for n_rr in np.unique(n[eligible]):
        members = eligible[n[eligible] == n_rr]
        for a in range(0, members.size, 256):
            chunk = members[a : a + 256]
            for i, y in zip(chunk, _resample_batch(rr[chunk, :n_rr], rate)):
                pending.setdefault(y.size, []).append((i, y))
                held += y.size
            computed[chunk] = True
            # spectra in batches as large as the budget allows (few, large BLAS products), but
            # memory bounded: long windows x N = 200 would otherwise hold hundreds of MB per task
            if held >= _SERIES_BUDGET:
                flush()
                held = 0
    flush()
    with np.errstate(invalid="ignore", divide="ignore"):
        out = {f"HRV_{name.upper()}": bands[:, j] for j, name in enumerate(BAND_NAMES)}
        # NeuroKit2 returns TP = 0 (a sum of NaN band powers) for a single interval, and
        # raises (so NaN here) for two intervals, which the quadratic spline cannot fit
        tp = np.where(computed, np.nansum(bands, axis=1), np.nan)
        out["HRV_TP"] = tp
        out["HRV_LFHF"] = out["HRV_LF"] / out["HRV_HF"]
        out["HRV_LFn"] = out["HRV_LF"] / tp
        out["HRV_HFn"] = out["HRV_HF"] / tp
        out["HRV_LnHF"] = np.log(out["HRV_HF"])
    return out


# --------------------------------------------------------------------------- public API
def _compute(peak_lists: list[np.ndarray], sampling_rate: float, features: list[str], options: dict) -> np.ndarray:
    validate_features(features)
    rr, n = _padded_rr(peak_lists, sampling_rate)
    values: dict[str, np.ndarray] = {}
    if any(f in TIME_FEATURES or f in OTHER_FEATURES for f in features):
        values.update(_time_domain(rr, n, sampling_rate))
    if any(f in FREQ_FEATURES for f in features):
        values.update(_frequency_domain(rr, n, options))
    out = np.column_stack([values[f] for f in features]).astype(np.float64)
    out[n < 1] = np.nan  # fewer than two peaks: nothing is defined
    return out


def capsule_peaks(peaks: np.ndarray, starts: np.ndarray, length: int) -> list[np.ndarray]:
    """The R-peaks inside each capsule ``[start, start + length)`` (sorted ``peaks``)."""
    lo = np.searchsorted(peaks, starts, side="left")
    hi = np.searchsorted(peaks, np.asarray(starts) + length, side="left")
    return [peaks[a:b] for a, b in zip(lo, hi)]


def hrv_features(
    peaks, sampling_rate: float, features: list[str] | None = None, options: dict | None = None
) -> dict[str, float]:
    """HRV features of one segment from its R-peak sample indices.

    Examples
    --------
    >>> import numpy as np
    >>> peaks = np.cumsum(np.r_[0, 100 + 6 * np.sin(np.arange(80))]).astype(int)
    >>> round(hrv_features(peaks, sampling_rate=128)["HRV_MeanNN"], 1)
    781.5
    """
    features = list(features or ALL_FEATURES)
    row = _compute([np.asarray(peaks, dtype=np.int64)], sampling_rate, features, options or DEFAULT_OPTIONS)[0]
    return dict(zip(features, row.tolist()))


def hrv_capsules(
    peaks, sampling_rate: float, starts, length: int, features: list[str] | None = None, options: dict | None = None
) -> pd.DataFrame:
    """One row of HRV features per capsule ``[start, start + length)`` of one window."""
    features = list(features or ALL_FEATURES)
    lists = capsule_peaks(np.asarray(peaks, dtype=np.int64), np.asarray(starts), length)
    values = _compute(lists, sampling_rate, features, options or DEFAULT_OPTIONS)
    df = pd.DataFrame(values, columns=features)
    df.insert(0, "capsule_start", np.asarray(starts))
    return df


def hrv_batch(
    window_peaks: list[np.ndarray],
    sampling_rate: float,
    starts: np.ndarray,
    length: int,
    features: list[str],
    options: dict,
) -> np.ndarray:
    """Features of every capsule of every window: ``windows x N x F`` float32."""
    lists = []
    for p in window_peaks:
        lists.extend(capsule_peaks(np.asarray(p, dtype=np.int64), starts, length))
    values = _compute(lists, sampling_rate, features, options)
    return values.reshape(len(window_peaks), len(starts), len(features)).astype(np.float32)
