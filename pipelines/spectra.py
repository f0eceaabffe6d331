"""The frequency domain of HRV, as NeuroKit2 computes it and faster: RR intervals resampled by
its quadratic spline on a uniform grid, then Welch's PSD (the bands by a DFT on the bins they
need, the full Welch only when Parseval's bound says a peak may lie above them)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numba import njit

BAND_NAMES = ["ulf", "vlf", "lf", "hf", "vhf"]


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
