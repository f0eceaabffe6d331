"""Causal drowsiness monitoring over a live or replayed ECG stream.

The same engine computes ``drowsy detect``'s offline timeline (the whole recording pushed at
once) and ``drowsy monitor``'s live one (samples pushed as they arrive, in chunks of any
size), so the two agree by construction at the same update times; what the live path adds is
only *when* each number becomes available.

Incremental work only:

* **R-peaks on a sliding buffer.** The stream is cut into segments of ``monitor.segment_s``;
  segment *k* is detected (NeuroKit2 clean + peaks + artefact correction, as ``extract``) on
  ``[k S - P, (k + 1) S + P)`` with a pad ``P = monitor.pad_s`` each side, and only the beats
  inside its core ``[k S, (k + 1) S)`` are kept. A beat is final ``P`` seconds after its
  segment ends; beats already found are never recomputed. On the synthetic cohort the
  segmented beats are the whole-recording beats at 99.3 % of samples (the rest within 13
  samples, where artefact correction sees a different neighbourhood; README).
* **Each capsule's HRV once.** Consecutive windows share all but their newest capsules (the
  CNM structure); a capsule's features are computed when it is first needed and reused by
  every later window.
* **The detector when a window completes**: windows start on a grid of ``stride`` samples
  (default: the capsule spacing, so each update brings exactly one new capsule).

Signal quality is judged per segment: NaN samples (lost samples, a gap), a flat line or leads
off (no deflection for ``monitor.flat_s``), a stream whose arrival rate does not match its
declared rate (``RateWatch``). A window touching a bad segment, or with a capsule without
enough beats for HRV (``monitor.min_beats``), gets θ unknown (probability NaN) and the flag; never a crash.

Examples
--------
>>> from pipelines.monitor import DrowsinessMonitor  # doctest: +SKIP
>>> mon = DrowsinessMonitor(detector, cfg)  # doctest: +SKIP
>>> for chunk in stream:  # doctest: +SKIP
...     for update in mon.push(chunk):
...         print(update.time_s, update.theta, update.probability)
>>> mon.close()  # doctest: +SKIP
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from .config import require, validates
from .errors import ConfigError
from .settings import Settings

QUALITY_ORDER = ("ok", "few_beats", "flat", "nan")  # worse to the right
# a window that starts inside the personal baseline period is not scored (pipelines.baseline)
CALIBRATING = "calibrating"


@validates
def validate(cfg: Settings) -> None:
    """The ``monitor`` section (checked before any work)."""
    m = cfg.monitor
    require(m.segment_s >= 2, "monitor.segment_s", "at least 2 s", m.segment_s)
    require(m.pad_s >= 1, "monitor.pad_s", "at least 1 s", m.pad_s)
    require(m.flat_s > 0, "monitor.flat_s", "> 0", m.flat_s)
    require(m.flat_mv >= 0, "monitor.flat_mv", ">= 0", m.flat_mv)
    require(m.min_beats >= 3, "monitor.min_beats", "at least 3", m.min_beats)
    require(0 < m.rate_tolerance < 1, "monitor.rate_tolerance", "in (0, 1)", m.rate_tolerance)
    require(m.stall_s > 0, "monitor.stall_s", "> 0", m.stall_s)
    require(
        m.publish is None or (isinstance(m.publish, str) and m.publish.strip() != ""),
        "monitor.publish / --publish",
        "null or an LSL stream name",
        m.publish,
    )
    require(m.lsl_timeout_s > 0, "monitor.lsl_timeout_s", "> 0", m.lsl_timeout_s)
    require(m.lsl_buffer_s >= 1, "monitor.lsl_buffer_s", "at least 1 s", m.lsl_buffer_s)
    require(m.lsl_gap_s >= 0, "monitor.lsl_gap_s", ">= 0", m.lsl_gap_s)
    require(m.lsl_linger_s >= 0, "monitor.lsl_linger_s", ">= 0", m.lsl_linger_s)


@dataclass
class Update:
    """One detector update: the window ``[start, end)`` just completed."""

    time_s: float  # sample time of the window's end
    window_start_s: float
    probability: float  # calibrated P(drowsy); NaN when θ is unknown
    theta: int | None  # 1 drowsy, 0 alert, None unknown
    hr_bpm: float  # heart rate over the newest capsule (NaN without beats)
    quality: str  # ok | few_beats | flat | nan | calibrating
    latency_s: float = 0.0  # compute time of this update (features + network)
    calibrating_s: float = 0.0  # seconds of stream until the first window after the baseline period
    wall_time: float = field(default_factory=time.time)


def _worst(flags) -> str:
    return max(flags, key=QUALITY_ORDER.index, default="ok")


def _segment_quality(x: np.ndarray, fs: float, flat_s: float, flat_mv: float) -> str:
    """NaN samples, or a run of ``flat_s`` without deflection (flat line, leads off)."""
    if np.isnan(x).any():
        return "nan"
    n = int(round(flat_s * fs))
    if x.size >= n:
        # peak-to-peak over sliding blocks of n samples: any block below flat_mv is flat
        blocks = np.lib.stride_tricks.sliding_window_view(x, n)[:: max(1, n // 4)]
        if (np.ptp(blocks, axis=1) <= flat_mv).any():
            return "flat"
    return "ok"


class StreamingRPeaks:
    """R-peaks of a stream, segment by segment (see the module docstring)."""

    def __init__(self, fs: float, cfg: Settings):
        e, m = cfg.extract, cfg.monitor
        self.fs = fs
        self.seg = int(round(m.segment_s * fs))
        self.pad = int(round(m.pad_s * fs))
        self.methods = (e.clean_method, e.peak_method, e.correct_peaks)
        self.flat = (float(m.flat_s), float(m.flat_mv))
        self.buffer = np.zeros(0)  # samples from self.offset on
        self.offset = 0
        self.n = 0  # samples received
        self.next_segment = 0
        self.peaks: list[np.ndarray] = []
        self.quality: list[str] = []  # per finished segment
        self.final_until = 0  # every beat before this sample is final

    def push(self, x: np.ndarray) -> bool:
        """Add samples; returns whether new segments were finished."""
        self.buffer = np.concatenate([self.buffer, np.asarray(x, dtype=float)])
        self.n += len(x)
        done = False
        while (self.next_segment + 1) * self.seg + self.pad <= self.n:
            self._finish_segment(self.next_segment)
            done = True
        return done

    def close(self) -> None:
        """End of stream: the remaining segments with the pad the stream still has."""
        while self.next_segment * self.seg < self.n:
            self._finish_segment(self.next_segment)

    def _finish_segment(self, k: int) -> None:
        from .extract import detect_rpeaks

        a, b = k * self.seg, min((k + 1) * self.seg, self.n)
        lo, hi = max(0, a - self.pad), min(self.n, b + self.pad)
        x = self.buffer[lo - self.offset : hi - self.offset]
        quality = _segment_quality(x[a - lo : b - lo], self.fs, *self.flat)
        beats = np.zeros(0, dtype=np.int64)
        if quality != "nan" and x.size >= 4 * self.fs:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    _, found = detect_rpeaks(x, self.fs, *self.methods)
                except Exception:  # noqa: BLE001 - NeuroKit2 fails on degenerate signal: no beats
                    found = np.zeros(0, dtype=np.int64)
            found = found + lo
            beats = found[(found >= a) & (found < b)]
        if quality == "flat":
            beats = np.zeros(0, dtype=np.int64)
        self.peaks.append(beats)
        self.quality.append(quality)
        self.next_segment = k + 1
        self.final_until = b
        # keep what the next segment's pad reaches back to
        keep_from = max(0, (k + 1) * self.seg - self.pad)
        if keep_from > self.offset:
            self.buffer = self.buffer[keep_from - self.offset :]
            self.offset = keep_from

    def all_peaks(self) -> np.ndarray:
        return np.concatenate(self.peaks) if self.peaks else np.zeros(0, dtype=np.int64)

    def quality_between(self, start: int, end: int) -> str:
        k0, k1 = start // self.seg, (end - 1) // self.seg
        return _worst(self.quality[k0 : k1 + 1])


def segmented_rpeaks(ecg: np.ndarray, fs: float, cfg: Settings) -> np.ndarray:
    """The beats the monitor finds in a whole recording (for comparison with ``extract``'s)."""
    s = StreamingRPeaks(fs, cfg)
    s.push(ecg)
    s.close()
    return s.all_peaks()


class DrowsinessMonitor:
    """The final detector run causally over a stream of ECG samples at the detector's rate.

    Parameters
    ----------
    detector : Detector
        A loaded final (or outer-fold) detector.
    cfg : dict
        The config (``extract`` peak methods, ``monitor`` segmentation and quality settings).
    stride : int, optional
        Samples between window starts; default the CNM capsule spacing (one new capsule per
        update). ``drowsy detect --overlap`` gives ``round(L (1 - overlap))``.
    """

    def __init__(self, detector, cfg: Settings, *, stride: int | None = None):
        validate(cfg)
        meta = detector.meta
        self.detector = detector
        self.fs = float(meta["sampling_rate"])
        self.L = int(round(meta["window_s"] * self.fs))
        self.C = int(meta["cnm"]["C"])
        self.offsets = np.asarray(meta["cnm"]["capsule_starts"], dtype=np.int64)
        spacing = int(np.diff(self.offsets).min()) if self.offsets.size > 1 else self.L
        self.stride = int(stride) if stride is not None else spacing
        if self.stride < 1:
            raise ConfigError(f"monitor stride {self.stride}: expected at least 1 sample")
        self.features = list(meta["features"])
        self.options = meta["hrv_options"]
        self.threshold = float(meta["threshold"])
        self.min_beats = int(cfg.monitor.min_beats)
        self.rpeaks = StreamingRPeaks(self.fs, cfg)
        # the personal baseline (pipelines.baseline): reference capsules on a grid from the
        # stream's start; no window starting inside the calibration period is scored
        base = meta.get("baseline") or {"method": "none"}
        self.baseline = base
        on = base["method"] != "none"
        self.baseline_end = int(round(float(base["baseline_s"]) * self.fs)) if on else 0
        self.ref_step = max(1, int(round(float(base.get("step_s", 10.0)) * self.fs)))
        history = base.get("history_s")
        self.ref_history = None if history is None else int(round(float(history) * self.fs))
        self.ref_starts = np.zeros(0, dtype=np.int64)
        self.ref_next = 0  # the next grid capsule to compute
        self.ref_values = np.zeros((0, len(self.features)))
        # the first window start on the stride grid after the calibration period
        self.first_scored = -(-self.baseline_end // self.stride) * self.stride
        self.capsules: dict[int, np.ndarray] = {}
        self.next_start = 0
        self.updates = 0
        self.capsules_computed = 0
        self.reference_computed = 0  # the personal baseline's grid capsules

    def push(self, samples: np.ndarray) -> list[Update]:
        """Feed samples (any chunk size); returns the updates they completed."""
        if self.rpeaks.push(samples):
            return self._updates()
        return []

    def close(self) -> list[Update]:
        """End of stream: the last windows (with the pad the stream has)."""
        self.rpeaks.close()
        return self._updates()

    def _updates(self) -> list[Update]:
        """Every window the final beats now cover, computed together: the capsules none of them
        has seen yet in one HRV call, the networks' inputs in one batch (a live stream completes
        one window at a time; a recording pushed whole, as ``drowsy detect`` does, all of them)."""
        from . import hrv

        ready = []
        while self.next_start + self.L <= self.rpeaks.final_until:
            ready.append(self.next_start)
            self.next_start += self.stride
        if not ready:
            return []
        t0 = time.perf_counter()
        peaks = self.rpeaks.all_peaks()
        starts = np.asarray(ready, dtype=np.int64)[:, None] + self.offsets[None, :]
        missing = sorted({int(s) for s in starts.ravel()} - set(self.capsules))
        if missing:
            table = hrv.hrv_capsules(peaks, self.fs, np.asarray(missing), self.C, self.features, self.options)
            for s, row in zip(missing, table[self.features].to_numpy(dtype=float)):
                self.capsules[s] = row
            self.capsules_computed += len(missing)
        X = np.stack([np.stack([self.capsules[int(s)] for s in row]) for row in starts]).astype(np.float32)
        counts = np.array([[len(p) for p in hrv.capsule_peaks(peaks, row, self.C)] for row in starts])
        quality = []
        for k, start in enumerate(ready):
            q = self.rpeaks.quality_between(start, start + self.L)
            # too few beats for HRV at all; a feature that is NaN for a capsule with beats (as in
            # training) is the detector's to impute with its training median, not a bad signal
            if q == "ok" and counts[k].min() < self.min_beats:
                q = "few_beats"
            quality.append(q)
        if self.baseline["method"] != "none":
            X = self._relative(X, ready, quality, peaks)
        ok = np.array([q == "ok" for q in quality])
        prob = np.full(len(ready), np.nan)
        if ok.any():
            prob[ok] = self.detector.predict(X[ok])
        latency = (time.perf_counter() - t0) / len(ready)
        out = []
        for k, start in enumerate(ready):
            newest = hrv.capsule_peaks(peaks, starts[k, -1:], self.C)[0]
            hr = float(60 * self.fs / np.median(np.diff(newest))) if newest.size >= 2 else float("nan")
            theta = int(prob[k] >= self.threshold) if ok[k] else None
            out.append(
                Update(
                    time_s=round((start + self.L) / self.fs, 3),
                    window_start_s=round(start / self.fs, 3),
                    probability=float(prob[k]),
                    theta=theta,
                    hr_bpm=hr,
                    quality=quality[k],
                    latency_s=latency,
                    calibrating_s=max(0.0, (self.first_scored - start) / self.fs),
                )
            )
        self.updates += len(ready)
        oldest = self.next_start  # no later window starts before this one
        for s in [s for s in self.capsules if s < oldest]:
            del self.capsules[s]
        return out

    def _relative(self, X: np.ndarray, ready: list[int], quality: list[str], peaks: np.ndarray) -> np.ndarray:
        """The windows against the driver's own reference capsules (the ones final so far)."""
        from . import baseline, hrv

        new = np.arange(self.ref_next, self.rpeaks.final_until - self.C + 1, self.ref_step, dtype=np.int64)
        if self.ref_history is not None:  # what no later window reaches back to
            keep = self.ref_starts >= ready[0] - self.ref_history
            self.ref_starts, self.ref_values = self.ref_starts[keep], self.ref_values[keep]
        if new.size:
            self.ref_next = int(new[-1]) + self.ref_step
            table = hrv.hrv_capsules(peaks, self.fs, new, self.C, self.features, self.options)
            self.ref_starts = np.concatenate([self.ref_starts, new])
            self.ref_values = np.vstack([self.ref_values, table[self.features].to_numpy(dtype=float)])
            self.reference_computed += len(new)
        out = X.copy()
        for k, start in enumerate(ready):
            if start < self.baseline_end:
                if quality[k] == "ok":  # a bad signal keeps its own flag (leads off, lost samples)
                    quality[k] = CALIBRATING
                continue
            mask = baseline.reference_mask(
                self.ref_starts,
                capsule=self.C,
                start=start,
                baseline_end=self.baseline_end,
                reference=self.baseline["reference"],
                history=self.ref_history,
            )
            out[k] = baseline.relative(X[k], *baseline.level(self.ref_values[mask]), self.baseline["method"])
        return out
