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
from fractions import Fraction

import numpy as np

from .config import require
from .errors import ConfigError

QUALITY_ORDER = ("ok", "few_beats", "flat", "nan")  # worse to the right
# a window that starts inside the personal baseline period is not scored (pipelines.baseline)
CALIBRATING = "calibrating"


def validate(cfg: dict) -> None:
    """The ``monitor`` section (checked before any work)."""
    m = cfg["monitor"]
    require(m["segment_s"] >= 2, "monitor.segment_s", "at least 2 s", m["segment_s"])
    require(m["pad_s"] >= 1, "monitor.pad_s", "at least 1 s", m["pad_s"])
    require(m["flat_s"] > 0, "monitor.flat_s", "> 0", m["flat_s"])
    require(m["flat_mv"] >= 0, "monitor.flat_mv", ">= 0", m["flat_mv"])
    require(m["min_beats"] >= 3, "monitor.min_beats", "at least 3", m["min_beats"])
    require(0 < m["rate_tolerance"] < 1, "monitor.rate_tolerance", "in (0, 1)", m["rate_tolerance"])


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

    def __init__(self, fs: float, cfg: dict):
        e, m = cfg["extract"], cfg["monitor"]
        self.fs = fs
        self.seg = int(round(m["segment_s"] * fs))
        self.pad = int(round(m["pad_s"] * fs))
        self.methods = (e["clean_method"], e["peak_method"], e["correct_peaks"])
        self.flat = (float(m["flat_s"]), float(m["flat_mv"]))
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


def segmented_rpeaks(ecg: np.ndarray, fs: float, cfg: dict) -> np.ndarray:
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

    def __init__(self, detector, cfg: dict, *, stride: int | None = None):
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
        self.min_beats = int(cfg["monitor"]["min_beats"])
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


class RateWatch:
    """Compares a live stream's arrival rate with its declared rate (``--rate``): a sender at
    the wrong rate shifts every HRV feature, so a mismatch beyond ``tolerance`` is a flag."""

    def __init__(self, declared_hz: float, tolerance: float, min_wall_s: float = 10.0):
        self.declared = declared_hz
        self.tolerance = tolerance
        self.min_wall_s = min_wall_s
        self.t0: float | None = None
        self.n = 0

    def add(self, n: int, now: float | None = None) -> None:
        now = time.monotonic() if now is None else now
        if self.t0 is None:
            self.t0 = now
        self.n += n

    def mismatch(self, now: float | None = None) -> float | None:
        """The observed rate when it differs from the declared one by more than the tolerance."""
        now = time.monotonic() if now is None else now
        if self.t0 is None or now - self.t0 < self.min_wall_s:
            return None
        observed = self.n / (now - self.t0)
        return observed if abs(observed / self.declared - 1) > self.tolerance else None


def resample_ratio(rate_in: float, rate_out: float) -> Fraction:
    """The exact up/down ratio of a stream resampled from ``rate_in`` to ``rate_out``."""
    return Fraction(rate_out / rate_in).limit_denominator(1000)


class StreamResampler:
    """Polyphase resampling of a stream in one-second blocks with a one-second pad each side
    (causal up to one second of delay); for ``-`` sources whose ``--rate`` is not the
    detector's. Files are resampled whole by the reader instead."""

    def __init__(self, rate_in: float, rate_out: float):
        self.ratio = resample_ratio(rate_in, rate_out)
        self.block_in = int(round(rate_in))
        if abs(self.block_in * self.ratio - round(self.block_in * self.ratio)) > 1e-9:
            raise ConfigError(f"--rate {rate_in:g}: one second of it is not a whole number of {rate_out:g} Hz samples")
        self.block_out = int(self.block_in * self.ratio)
        self.buffer = np.zeros(0)
        self.offset = 0  # input index of buffer[0]
        self.k = 0  # next block

    def push(self, x: np.ndarray, final: bool = False) -> np.ndarray:
        from scipy import signal

        self.buffer = np.concatenate([self.buffer, np.asarray(x, dtype=float)])
        end = self.offset + self.buffer.size
        out = []
        B = self.block_in
        while (self.k + 2) * B <= end or (final and self.k * B < end):
            a, b = self.k * B, min((self.k + 1) * B, end)
            lo, hi = max(0, a - B), min(end, b + B)
            y = signal.resample_poly(
                self.buffer[lo - self.offset : hi - self.offset], self.ratio.numerator, self.ratio.denominator
            )
            skip = int(round((a - lo) * self.ratio))
            n = int(round((b - a) * self.ratio))
            out.append(y[skip : skip + n])
            self.k += 1
            keep = max(0, self.k * B - B)
            if keep > self.offset:
                self.buffer = self.buffer[keep - self.offset :]
                self.offset = keep
        return np.concatenate(out) if out else np.zeros(0)


# ----------------------------------------------------------------------------- sources


@dataclass
class Chunk:
    """Samples as they arrived (``stalled``: no sample for ``monitor.stall_s``)."""

    samples: np.ndarray
    stalled: bool = False


def replay(ecg: np.ndarray, fs: float, speed: float, chunk_s: float = 0.25):
    """A recording replayed at ``speed`` x real time (0: as fast as possible)."""
    n = max(1, int(round(chunk_s * fs)))
    t0 = time.monotonic()
    for i in range(0, ecg.size, n):
        if speed > 0:
            due = t0 + (i / fs) / speed
            wait = due - time.monotonic()
            if wait > 0:
                time.sleep(wait)
        yield Chunk(ecg[i : i + n])


def read_stdin(stream, fmt: str, stall_s: float, chunk: int = 256):
    """Raw samples from a binary stream: ``text`` (one value per line; ``nan`` marks a lost
    sample) or ``f32`` (little-endian float32). A reader thread feeds a queue so that a stalled
    sender is noticed (a ``Chunk(stalled=True)`` every ``stall_s``) instead of blocking.

    Raises ``DataError`` for a line that is not a number or a stream that ends mid-sample."""
    import queue
    import threading

    from .errors import DataError

    q: queue.Queue = queue.Queue(maxsize=64)
    END = object()

    def reader() -> None:
        try:
            if fmt == "f32":
                rest = b""
                while True:
                    block = stream.read1(4 * chunk) if hasattr(stream, "read1") else stream.read(4 * chunk)
                    if not block:
                        if rest:
                            q.put(DataError(f"standard input ended mid-sample ({len(rest)} of 4 bytes of a float32)"))
                        break
                    data = rest + block
                    cut = len(data) - len(data) % 4
                    rest = data[cut:]
                    if cut:
                        q.put(np.frombuffer(data[:cut], dtype="<f4").astype(float))
            else:
                values: list[float] = []
                for number, line in enumerate(stream, start=1):
                    text = line.strip()
                    if not text:
                        continue
                    try:
                        values.append(float(text))
                    except ValueError:
                        shown = text[:40].decode(errors="replace") if isinstance(text, bytes) else text[:40]
                        q.put(DataError(f"standard input line {number}: '{shown}' is not a number (one per line)"))
                        return
                    if len(values) >= chunk:
                        q.put(np.asarray(values))
                        values = []
                if values:
                    q.put(np.asarray(values))
        finally:
            q.put(END)

    threading.Thread(target=reader, daemon=True).start()
    while True:
        try:
            item = q.get(timeout=stall_s)
        except queue.Empty:
            yield Chunk(np.zeros(0), stalled=True)
            continue
        if item is END:
            return
        if isinstance(item, Exception):
            raise item
        yield Chunk(item)


CSV_COLUMNS = ("sample_time_s", "wall_time", "theta", "probability", "hr_bpm", "quality", "latency_ms")


def csv_row(u: Update) -> str:
    theta = "" if u.theta is None else str(u.theta)
    prob = "" if np.isnan(u.probability) else f"{u.probability:.6f}"
    hr = "" if np.isnan(u.hr_bpm) else f"{u.hr_bpm:.2f}"
    return f"{u.time_s:.3f},{u.wall_time:.3f},{theta},{prob},{hr},{u.quality},{u.latency_s * 1e3:.3f}\n"


def run(monitor: DrowsinessMonitor, chunks, *, out=None, on_update=None, resampler=None, rate_watch=None) -> dict:
    """Drive ``monitor`` over ``chunks``; each update is written to ``out`` (an open text file
    whose header is already written) as one complete, flushed line and passed to ``on_update``
    with the stream's live flags (``stalled``, ``rate_hz``). Returns a summary."""
    latencies: list[float] = []
    decided = drowsy = 0
    flags: dict = {"stalled": False, "rate_hz": None}

    def emit(updates: list[Update], ingest_s: float) -> None:
        nonlocal decided, drowsy
        for u in updates:
            # the update's compute latency: its own features and network, plus the peak
            # detection of the segment that completed it (shared by the updates it completed)
            u.latency_s += ingest_s / max(1, len(updates))
            latencies.append(u.latency_s)
            if u.theta is not None:
                decided += 1
                drowsy += u.theta
            if out is not None:
                out.write(csv_row(u))
                out.flush()
            if on_update is not None:
                on_update(u, flags)

    for chunk in chunks:
        flags["stalled"] = chunk.stalled
        if chunk.stalled:
            if on_update is not None:
                on_update(None, flags)
            continue
        if rate_watch is not None:
            rate_watch.add(chunk.samples.size)
            flags["rate_hz"] = rate_watch.mismatch()
        x = chunk.samples if resampler is None else resampler.push(chunk.samples)
        t0 = time.perf_counter()
        before = monitor.rpeaks.next_segment
        updates = monitor.push(x)
        spent = time.perf_counter() - t0 - sum(u.latency_s for u in updates)
        emit(updates, max(0.0, spent) if monitor.rpeaks.next_segment > before else 0.0)
    if resampler is not None:
        emit(monitor.push(resampler.push(np.zeros(0), final=True)), 0.0)
    t0 = time.perf_counter()
    updates = monitor.close()
    emit(updates, max(0.0, time.perf_counter() - t0 - sum(u.latency_s for u in updates)))
    lat = np.asarray(latencies) * 1e3
    return {
        "updates": len(latencies),
        "decided": decided,
        "drowsy_fraction": drowsy / decided if decided else float("nan"),
        "latency_ms_median": float(np.median(lat)) if lat.size else float("nan"),
        "latency_ms_p99": float(np.percentile(lat, 99)) if lat.size else float("nan"),
        "capsules_computed": monitor.capsules_computed,
        "capsules_used": len(latencies) * len(monitor.offsets),
        "stride_s": monitor.stride / monitor.fs,
    }
