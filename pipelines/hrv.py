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
from functools import lru_cache

import numpy as np
import pandas as pd
from numba import njit

from .errors import ConfigError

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
BAND_NAMES = ["ulf", "vlf", "lf", "hf", "vhf"]
MAD_CONSTANT = 1.4826  # neurokit2.mad's default (consistent with the normal sd)


def _default_options() -> dict:
    """The ``hrv`` section of configs/default.yaml (NeuroKit2's defaults): one source of defaults."""
    from .config import load_config

    h = load_config(None)["hrv"]
    return {k: h[k] for k in ("interpolation_rate", "psd_method", "normalize", "bands")}


DEFAULT_OPTIONS = _default_options()


def options_from_config(cfg: dict) -> dict:
    h = cfg["hrv"]
    validate_features(h["features"])
    if h["psd_method"] != "welch":
        raise ConfigError(f"config key 'hrv.psd_method' must be 'welch' (the batched engine), got {h['psd_method']!r}")
    if h["interpolation_rate"] <= 0:
        raise ConfigError(f"config key 'hrv.interpolation_rate' must be positive, got {h['interpolation_rate']!r}")
    return {k: h[k] for k in ("interpolation_rate", "psd_method", "normalize", "bands")}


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


# --------------------------------------------------------------------------- frequency domain
def _quadratic_spline(X: np.ndarray, Y: np.ndarray):
    """Batched ``scipy.interpolate.make_interp_spline(x, y, k=2)`` as piecewise polynomials.

    The same interpolant (knots at the midpoints of the sites, minus the first and
    last, triple end knots: scipy's ``_not_a_knot`` for even k), solved for a whole
    batch of capsules with the same number of intervals at once: the collocation
    system is tridiagonal once the end coefficients (the end values) are known, so
    a vectorised Thomas sweep replaces one banded solve per capsule.

    X, Y: (G, n) strictly increasing sites and values, n >= 3.
    Returns breaks (G, n-1) and coefficients c0, c1, c2 (G, n-2) with
    p(x) = (c0*u + c1)*u + c2, u = x - breaks[:, j] on [breaks[j], breaks[j+1]).
    """
    G, n = X.shape
    mid = (X[:, 1:] + X[:, :-1]) / 2
    T = np.concatenate([np.repeat(X[:, :1], 3, axis=1), mid[:, 1:-1], np.repeat(X[:, -1:], 3, axis=1)], axis=1)

    # interval index m for each data site: x0 -> 2 (value c0), x1 -> 2, x_i (2..n-3) -> i+1, x_{n-2} -> n-1
    def basis(x, m):
        def t(o):
            return T[:, m + o] if np.ndim(m) == 0 else np.take_along_axis(T, m + o, axis=1)

        tm, tm1, tmm1, tm2 = t(0), t(1), t(-1), t(2)
        left1, right1 = x - tm, tm1 - x
        left2, right2 = x - tmm1, tm2 - x
        h = tm1 - tm
        n1a, n1b = right1 / h, left1 / h
        d1, d2 = tm1 - tmm1, tm2 - tm
        return right1 / d1 * n1a, left2 / d1 * n1a + right2 / d2 * n1b, left1 / d2 * n1b

    if n == 3:
        m = np.full((G, 3), 2)
    else:
        m = np.concatenate(
            [
                np.full((G, 2), 2),
                np.arange(2, n - 2)[None, :].repeat(G, 0) + 1,
                np.full((G, 1), n - 1),
                np.full((G, 1), n - 1),
            ],
            axis=1,
        )
    # rows 1..n-2 carry three nonzeros at columns m-2, m-1, m
    A, B, C = basis(X, m)  # each (G, n): coefficient of c[m-2], c[m-1], c[m]
    c = np.zeros((G, n))
    c[:, 0] = Y[:, 0]
    c[:, -1] = Y[:, -1]
    if n == 3:
        # row 1: A c0 + B c1 + C c2 = y1
        c[:, 1] = (Y[:, 1] - A[:, 1] * c[:, 0] - C[:, 1] * c[:, 2]) / B[:, 1]
    else:
        # unknowns c1..c_{n-2}; row i (1..n-2) -> columns (m_i-2, m_i-1, m_i)
        # row 1: cols 0,1,2 ; rows 2..n-3: cols i-1,i,i+1 ; row n-2: cols n-3,n-2,n-1
        k = n - 2
        sub = np.zeros((G, k))
        dia = np.zeros((G, k))
        sup = np.zeros((G, k))
        rhs = Y[:, 1 : n - 1].copy()
        # row 1 (index 0)
        rhs[:, 0] -= A[:, 1] * c[:, 0]
        dia[:, 0] = B[:, 1]
        sup[:, 0] = C[:, 1]
        for i in range(2, n - 2):
            r = i - 1
            sub[:, r] = A[:, i]
            dia[:, r] = B[:, i]
            sup[:, r] = C[:, i]
        r = n - 3  # row n-2
        sub[:, r] = A[:, n - 2]
        dia[:, r] = B[:, n - 2]
        rhs[:, r] -= C[:, n - 2] * c[:, -1]
        # Thomas algorithm, vectorised over the batch
        cp = np.zeros((G, k))
        dp = np.zeros((G, k))
        cp[:, 0] = sup[:, 0] / dia[:, 0]
        dp[:, 0] = rhs[:, 0] / dia[:, 0]
        for r in range(1, k):
            den = dia[:, r] - sub[:, r] * cp[:, r - 1]
            cp[:, r] = sup[:, r] / den
            dp[:, r] = (rhs[:, r] - sub[:, r] * dp[:, r - 1]) / den
        sol = np.zeros((G, k))
        sol[:, -1] = dp[:, -1]
        for r in range(k - 2, -1, -1):
            sol[:, r] = dp[:, r] - cp[:, r] * sol[:, r + 1]
        c[:, 1 : n - 1] = sol
    # piecewise polynomial on intervals [T_m, T_{m+1}), m = 2..n-1
    ms = np.arange(2, n)
    breaks = T[:, 2 : n + 1]
    h = breaks[:, 1:] - breaks[:, :-1]
    vals = []
    for frac in (0.0, 0.5, 1.0):
        x = breaks[:, :-1] + frac * h
        a, b, cc = basis(x, np.broadcast_to(ms, (G, n - 2)))
        vals.append(a * c[:, ms - 2] + b * c[:, ms - 1] + cc * c[:, ms])
    s0, s1, s2 = vals
    c2 = s0
    c1 = (4 * s1 - 3 * s0 - s2) / h
    c0 = 2 * (s0 - 2 * s1 + s2) / h**2
    return breaks, c0, c1, c2


def _resample_batch(rr: np.ndarray, rate: float) -> list[np.ndarray]:
    """RR series (G x n, ms) on a uniform grid each, as neurokit2.intervals_process.

    Grid ``np.arange(t[0], t[-1] + 1/rate, 1/rate)`` with ``t = nancumsum(rr/1000)``,
    quadratic spline inside, ``interp1d``'s fill value (the last interval) beyond.
    The grid is evaluated compiled (``_eval_on_grid``), never materialised per piece.
    """
    t = np.nancumsum(rr / 1000, axis=1)
    breaks, c0, c1, c2 = _quadratic_spline(t, rr)
    step = 1 / rate
    # np.arange's length rule, for every capsule at once
    lengths = np.ceil((t[:, -1] + step - t[:, 0]) / step).astype(np.int64)
    offsets = np.concatenate(([0], np.cumsum(lengths)))
    y = _eval_on_grid(t, rr, breaks, c0, c1, c2, step, offsets)
    return np.split(y, offsets[1:-1])


@njit(cache=True)
def _eval_on_grid(t, rr, breaks, c0, c1, c2, step, offsets):
    """The piecewise quadratic of each row on np.arange(t0, t_last + step, step), flat.

    Grid values as np.arange computes them (``t0 + i*delta``, ``delta = (t0 + step) - t0``);
    a point on a break belongs to the right piece (the spline is C1: both agree there).
    """
    G = t.shape[0]
    n_pieces = c0.shape[1]
    out = np.empty(offsets[-1])
    for g in range(G):
        t0 = t[g, 0]
        delta = (t0 + step) - t0
        last_t, last_rr = t[g, t.shape[1] - 1], rr[g, rr.shape[1] - 1]
        j = 0
        for i in range(offsets[g + 1] - offsets[g]):
            x = t0 if i == 0 else (t0 + step if i == 1 else t0 + i * delta)
            if x > last_t:
                out[offsets[g] + i] = last_rr
                continue
            while j < n_pieces - 1 and x >= breaks[g, j + 1]:
                j += 1
            u = x - breaks[g, j]
            out[offsets[g] + i] = (c0[g, j] * u + c1[g, j]) * u + c2[g, j]
    return out


def _welch_params(n_samples: int, rate: float) -> tuple[float, int]:
    """NeuroKit2's Welch window rule: (min_frequency, nperseg) for a series of n samples."""
    min_frequency = (2 * rate) / (n_samples / 2)
    nperseg = int((2 / min_frequency) * rate)
    if nperseg > n_samples / 2:
        nperseg = int(n_samples / 2)
    return min_frequency, nperseg


def _welch_full(x: np.ndarray, rate: float, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    """The reference: scipy.signal.welch exactly as NeuroKit2 calls it."""
    from scipy import signal as sps  # here, not at the top: config checks import this module

    return sps.welch(
        x,
        fs=rate,
        scaling="density",
        detrend=False,
        nfft=int(nperseg * 2),
        average="mean",
        nperseg=nperseg,
        window="hann",
        axis=-1,
    )


def clear_caches() -> None:
    """Drop the cached DFT bases (the sweep does after each task; see features._task)."""
    _dft_basis.cache_clear()


@lru_cache(maxsize=192)
def _dft_basis(nperseg: int, k_max: int) -> tuple[np.ndarray, np.ndarray]:
    """Hann window and the [cos | sin] DFT matrix (nperseg x 2 bins) for nfft = 2 nperseg.

    Built from one table of ``nfft`` angles indexed by ``m·k mod nfft`` (exact
    integer phases), and cached: capsules of one configuration share a handful of
    segment lengths.
    """
    from scipy import signal as sps

    nfft = 2 * nperseg
    win = sps.get_window("hann", nperseg)
    angles = (2 * np.pi / nfft) * np.arange(nfft)
    cos_t, sin_t = np.cos(angles), np.sin(angles)
    m, k = np.arange(nperseg), np.arange(k_max + 1)
    phase = (m[:, None] * k[None, :]) % nfft
    return win, np.ascontiguousarray(np.hstack([cos_t[phase], sin_t[phase]]))


def _welch_low(x: np.ndarray, rate: float, nperseg: int, f_max: float):
    """Welch PSD at the bins up to ``f_max`` only, by a direct DFT (one matrix product).

    Identical to ``_welch_full`` on those bins (same segments, window, scaling and
    one-sided doubling), at a fraction of the cost when ``2·nperseg`` is an awkward
    FFT size. Also returns, per series, an upper bound on the power of every bin
    above ``f_max`` (Parseval: the energy those bins can hold), so the caller knows
    whether the global maximum that NeuroKit2 normalises by lies among the low bins.
    """
    nfft = 2 * nperseg
    noverlap = nperseg // 2
    hop = nperseg - noverlap
    n_seg = (x.shape[1] - noverlap) // hop
    k_max = min(int(np.floor(f_max * nfft / rate)) + 1, nfft // 2 - 1)  # one spare bin: the filter decides
    win, basis = _dft_basis(nperseg, k_max)
    scale = 1.0 / (rate * np.sum(win**2))
    x = np.ascontiguousarray(x)
    views = np.lib.stride_tricks.as_strided(  # segments as views, no copy before the window
        x, shape=(x.shape[0], n_seg, nperseg), strides=(x.strides[0], hop * x.strides[1], x.strides[1]), writeable=False
    )
    segs = (views * win).reshape(-1, nperseg)  # (series·segments) x nperseg
    z = segs @ basis  # one BLAS call: [Re | Im] of every segment at every low bin
    n_bins = k_max + 1
    mag2 = (z[:, :n_bins] ** 2 + z[:, n_bins:] ** 2).reshape(x.shape[0], n_seg, n_bins)
    doubled = mag2.copy()
    doubled[..., 1:] *= 2
    low_energy = doubled.sum(axis=-1)
    total_energy = nfft * np.einsum("ij,ij->i", segs, segs).reshape(x.shape[0], n_seg)
    power = scale * doubled.mean(axis=1)
    high_bound = scale * np.clip(total_energy - low_energy, 0, None).mean(axis=1)
    freq = np.fft.rfftfreq(nfft, 1 / rate)[: k_max + 1]  # scipy's grid, bit for bit (band edges are ties)
    return freq, power, high_bound


def _welch_bands(batch: np.ndarray, rate: float, options: dict) -> np.ndarray:
    """Band powers (capsules x 5) of equal-length resampled RR series."""
    n_samples = batch.shape[1]
    x = batch - batch.mean(axis=1, keepdims=True)
    min_frequency, nperseg = _welch_params(n_samples, rate)
    bands = options["bands"]
    max_frequency = max(b[1] for b in bands.values())
    freq, power, high_bound = _welch_low(x, rate, nperseg, max_frequency)
    peak = power.max(axis=1)
    unsure = ~(peak >= high_bound * (1 + 1e-9))  # the global maximum may lie above f_max
    if options["normalize"]:
        if unsure.any():
            f_full, p_full = _welch_full(x[unsure], rate, nperseg)
            peak = peak.copy()
            peak[unsure] = p_full.max(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            power = power / peak[:, None]
    lowest = min(b[0] for b in bands.values())
    keep = (freq >= min_frequency) & (freq <= max_frequency) & (freq >= lowest)
    freq, power = freq[keep], power[:, keep]
    out = np.empty((batch.shape[0], len(BAND_NAMES)))
    for j, name in enumerate(BAND_NAMES):
        lo, hi = bands[name]
        where = (freq >= lo) & (freq < hi)
        p = np.trapezoid(power[:, where], x=freq[where], axis=1) if where.any() else np.zeros(batch.shape[0])
        out[:, j] = np.where(p == 0.0, np.nan, p)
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
