"""Drowsy-event windows (DEW) and normal sinus rhythm windows (NSRW).

Times are in seconds, windows are half-open ``[start, start + L)``.

* DEW: one window per drowsiness event, aligned to it as configured (default: the
  window ends at the button press), keeping an event only if it comes at least
  ``dew_min_gap_s`` after the previous *kept* event.
* NSRW: same length, from stretches with no event: each keeps ``nsrw_guard_s``
  from every DEW and from the drowsy lead-up of every event (``[e - L - guard,
  e + guard]``, whether the event was kept or not), so DEW ∩ NSRW = ∅ and no NSRW
  holds an unannotated drowsy stretch right before a press. Positions are drawn
  reproducibly from the seed (see ``nsrw_slots``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import require, validates
from .settings import Settings
from .settings.sections import ExtractRejectSettings


@dataclass(frozen=True)
class Window:
    start_s: float
    label: int  # 1 = DEW (drowsy), 0 = NSRW
    event_s: float  # the event a DEW belongs to; NaN for an NSRW

    def end_s(self, length_s: float) -> float:
        return self.start_s + length_s


@validates
def validate(cfg: Settings) -> None:
    e = cfg.extract
    require(e.window_s > 0, "extract.window_s", "positive", e.window_s)
    require(e.dew_align in ("end", "start", "center"), "extract.dew_align", "one of end, start, center", e.dew_align)
    require(e.dew_min_gap_s >= 0, "extract.dew_min_gap_s", "non-negative", e.dew_min_gap_s)
    require(e.nsrw_guard_s >= 0, "extract.nsrw_guard_s", "non-negative", e.nsrw_guard_s)
    require(
        isinstance(e.baseline_s, (int, float)) and 0 <= e.baseline_s < float("inf"),
        "extract.baseline_s",
        "a finite number of seconds >= 0 (0: no baseline period)",
        e.baseline_s,
    )
    require(e.nsrw_per_dew >= 1, "extract.nsrw_per_dew", "at least 1", e.nsrw_per_dew)
    require(isinstance(e.nsrw_time_matched, bool), "extract.nsrw_time_matched", "true or false", e.nsrw_time_matched)
    r = e.reject
    require(0 < r.min_rr_s < r.max_rr_s, "extract.reject.min_rr_s", "positive and below max_rr_s", r.min_rr_s)
    require(0 <= r.max_bad_rr_fraction <= 1, "extract.reject.max_bad_rr_fraction", "in [0, 1]", r.max_bad_rr_fraction)


def dew_start(event_s: float, length_s: float, align: str) -> float:
    return {"end": event_s - length_s, "start": event_s, "center": event_s - length_s / 2}[align]


def select_dews(
    events_s: np.ndarray, duration_s: float, length_s: float, align: str, min_gap_s: float
) -> tuple[list[Window], int]:
    """Return the DEWs and how many kept events fell partly outside the recording."""
    windows, outside, last_kept = [], 0, -np.inf
    for e in np.sort(events_s):
        if e - last_kept < min_gap_s:
            continue
        last_kept = e
        start = dew_start(float(e), length_s, align)
        if start < 0 or start + length_s > duration_s:
            outside += 1
            continue
        windows.append(Window(round(start, 6), 1, float(e)))
    return windows, outside


def forbidden_intervals(events_s: np.ndarray, dews: list[Window], length_s: float, guard_s: float) -> np.ndarray:
    spans = [(e - length_s - guard_s, e + guard_s) for e in events_s]
    spans += [(w.start_s - guard_s, w.start_s + length_s + guard_s) for w in dews]
    return np.array(spans, dtype=float).reshape(-1, 2)


def free_stretches(duration_s: float, forbidden: np.ndarray) -> list[tuple[float, float]]:
    """The parts of ``[0, duration_s]`` that no forbidden interval touches."""
    spans = sorted((max(0.0, lo), min(duration_s, hi)) for lo, hi in forbidden if hi > 0 and lo < duration_s)
    free, cursor = [], 0.0
    for lo, hi in spans:
        if lo > cursor:
            free.append((cursor, lo))
        cursor = max(cursor, hi)
    if cursor < duration_s:
        free.append((cursor, duration_s))
    return free


def nsrw_slots(duration_s: float, length_s: float, forbidden: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Non-overlapping candidate NSRW starts, as many as the free stretches hold, in random order.

    Each free stretch of length ``F`` holds ``floor(F / L)`` windows; the slack is
    spread between them at random, so positions vary with the seed while no room is
    wasted (a recording yields as many NSRWs as it can, which keeps the balance).
    """
    starts: list[float] = []
    for a, b in free_stretches(duration_s, forbidden):
        k = int((b - a) // length_s)
        if k == 0:
            continue
        slack = (b - a) - k * length_s
        gaps = rng.dirichlet(np.ones(k + 1)) * slack
        placed = a + np.cumsum(gaps[:k]) + length_s * np.arange(k)
        starts.extend(np.clip(np.round(placed, 3), a, b - length_s))  # millisecond grid, inside the stretch
    return rng.permutation(np.asarray(starts, dtype=np.float64))


def overlaps(a_start: float, b_start: float, length_s: float) -> bool:
    return a_start < b_start + length_s and b_start < a_start + length_s


def window_quality(
    ecg: np.ndarray, peaks: np.ndarray, sampling_rate: float, reject: ExtractRejectSettings
) -> str | None:
    """``None`` for a usable window, else the rejection reason."""
    if ecg.size == 0 or np.nanstd(ecg) < reject.flat_mv:
        return "flat_line"
    if peaks.size < reject.min_beats:
        return "too_few_beats"
    rr = np.diff(peaks) / sampling_rate
    bad = (rr < reject.min_rr_s) | (rr > reject.max_rr_s)
    if bad.mean() > reject.max_bad_rr_fraction:
        return "impossible_rr"
    return None
