"""A live ECG stream and its log: where the samples come from (a replayed recording, standard
input as text or float32), the checks on the way in (the arrival rate, a resampler to the
detector's rate), and the monitor's CSV protocol (the header before any row, each row whole and
flushed, a ``.status.json`` beside it saying whether the run completed and why not).

``MonitorSession`` is what ``drowsy monitor`` runs; the engine itself is
``pipelines.monitor.DrowsinessMonitor``.
"""

from __future__ import annotations

import json
import signal
import time
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

from .errors import ConfigError, DataError
from .monitor import DrowsinessMonitor, Update
from .settings import Settings


class RateWatch:
    """Compares a live stream's arrival rate with its declared rate (``--rate``, an LSL stream's
    nominal rate): a sender at the wrong rate shifts every HRV feature, so a mismatch beyond
    ``tolerance`` is a flag. ``now`` is the arrival time of a chunk's last sample (the wall clock
    by default, an LSL stream's own timestamps); the first chunk only starts the clock, since its
    samples all lie before it."""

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
            return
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
    stamp: float | None = None  # the source's clock at the last sample (LSL time), where it has one


def first_seconds(chunks, seconds: float | None, rate: float):
    """The first ``seconds`` of samples of ``chunks`` (all of them for ``None``); stops pulling there."""
    if seconds is None:
        yield from chunks
        return
    left = int(round(seconds * rate))
    for chunk in chunks:
        if chunk.samples.size >= left:
            yield Chunk(chunk.samples[:left], chunk.stalled, chunk.stamp)
            return
        left -= chunk.samples.size
        yield chunk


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


def _finite_or_nan(x: np.ndarray) -> np.ndarray:
    """Samples as float64, every non-finite one (a NaN payload, an infinity) a lost sample: the
    quality rules flag it, and no RuntimeWarning is printed per chunk of garbage."""
    with np.errstate(invalid="ignore", over="ignore"):
        y = x.astype(float)
    y[~np.isfinite(y)] = np.nan
    return y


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
                        q.put(_finite_or_nan(np.frombuffer(data[:cut], dtype="<f4")))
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
                        q.put(_finite_or_nan(np.asarray(values)))
                        values = []
                if values:
                    q.put(_finite_or_nan(np.asarray(values)))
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
        if rate_watch is not None:  # on the source's own clock where it has one (LSL timestamps)
            rate_watch.add(chunk.samples.size, now=chunk.stamp)
            flags["rate_hz"] = rate_watch.mismatch(now=chunk.stamp)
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


def check_options(
    *, speed: float, fmt: str, rate: float | None, overlap: float | None, duration: float | None = None
) -> None:
    """``drowsy monitor``'s options, before any work."""
    import math

    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"--duration {duration:g}: expected a positive number of seconds of stream")
    if not (math.isfinite(speed) and 0 <= speed <= 10000):
        raise ConfigError(f"--speed {speed:g}: expected 0 (as fast as possible) or a factor up to 10000")
    if fmt not in ("text", "f32"):
        raise ConfigError(f"--format {fmt}: expected text or f32")
    if rate is not None and not (math.isfinite(rate) and 0 < rate <= 10000):
        raise ConfigError(f"--rate {rate:g}: expected a sampling rate in Hz, above 0 and at most 10000")
    if overlap is not None and not 0 <= overlap < 1:
        raise ConfigError(f"--overlap {overlap}: expected a fraction in [0, 1)")


@dataclass
class MonitorSession:
    """One ``drowsy monitor`` run: the detector, its source and the CSV log, checked before the
    stream starts. ``source`` is a recording path, ``"-"`` (standard input at ``rate``, or at
    the detector's rate, in ``fmt``) or ``None`` with ``lsl`` (a Lab Streaming Layer query,
    ``pipelines.lsl``). ``publish`` names an LSL stream that θ is published to; ``duration_s``
    ends the run after that many seconds of samples."""

    detector: object
    cfg: Settings
    source: str | None
    speed: float = 1.0
    rate: float | None = None
    fmt: str = "text"
    overlap: float | None = None
    out_csv: Path | None = None
    lsl: str | None = None
    publish: str | None = None
    duration_s: float | None = None
    label: str = field(init=False, default="")

    def __post_init__(self) -> None:
        meta = self.detector.meta  # type: ignore[attr-defined]
        self.fs = float(meta["sampling_rate"])
        self.window = int(round(meta["window_s"] * self.fs))
        stride = None if self.overlap is None else max(1, int(round(self.window * (1 - self.overlap))))
        self.monitor = DrowsinessMonitor(self.detector, self.cfg, stride=stride)
        self.resampler: StreamResampler | None = None
        self.rate_watch: RateWatch | None = None
        m = self.cfg.monitor
        self.start_stamp: float | None = None  # the LSL time of the first sample (LSL sources)
        self.outlet = None
        if self.lsl is not None:
            from .lsl import read_lsl, resolve_ecg

            src = resolve_ecg(self.lsl, m.lsl_timeout_s, m.lsl_buffer_s, self.cfg.data.ecg_channel)
            self.rate = src.rate
            if abs(self.rate - self.fs) > 1e-9:
                self.resampler = StreamResampler(self.rate, self.fs)
            self.rate_watch = RateWatch(self.rate, m.rate_tolerance)
            self.chunks = read_lsl(src, m.stall_s, m.lsl_gap_s, on_start=self._started)
            self.label = f"LSL stream {src.description}, channel '{src.label}'"
        elif self.source == "-":
            import sys

            self.rate = self.rate or self.fs
            if abs(self.rate - self.fs) > 1e-9:
                self.resampler = StreamResampler(self.rate, self.fs)
            self.rate_watch = RateWatch(self.rate, m.rate_tolerance)
            self.chunks = read_stdin(sys.stdin.buffer, self.fmt, m.stall_s)
            self.label = f"standard input at {self.rate:g} Hz"
        else:
            from .data import check_ecg_channel, read_recording
            from .detect.final import check_baseline_fits

            d = self.cfg.data
            assert self.source is not None  # a recording path (the CLI requires one of source / --lsl)
            rec = read_recording(
                self.source, sampling_rate=self.fs, ecg_channel=d.ecg_channel, event_annotation=d.event_annotation
            )
            check_baseline_fits(meta, rec.duration_s, str(self.source))
            check_ecg_channel(rec)
            self.chunks = replay(rec.ecg, self.fs, self.speed)
            speed = "full speed" if self.speed == 0 else f"{self.speed:g}x"
            self.label = f"{rec.path.name} ({rec.duration_s / 60:.1f} min) at {speed}"
            self.rate = self.fs
        self.chunks = first_seconds(self.chunks, self.duration_s, self.rate)
        if self.publish:
            from .lsl import ThetaOutlet

            self.outlet = ThetaOutlet(self.publish, meta, m.lsl_linger_s)
            self.label += f"; θ published as LSL stream '{self.publish}'"

    def _started(self, stamp: float) -> None:
        self.start_stamp = stamp

    def stamp_of(self, u: Update) -> float | None:
        """The LSL time of an update's last window sample (``None`` for a source without LSL time)."""
        return None if self.start_stamp is None else self.start_stamp + u.time_s - 1.0 / self.fs

    def run(self, on_update=None) -> dict:
        """Drive the monitor to the end of the stream; SIGTERM unwinds like Ctrl-C. The CSV's header
        is on disk under its name before any row; ``CSV.status.json`` says how the run ended.
        Raises ``DataError`` when no window had a usable signal."""
        handle = None
        if self.out_csv is not None:
            self.out_csv.parent.mkdir(parents=True, exist_ok=True)
            tmp_path = self.out_csv.with_name(f".{self.out_csv.name}.tmp")
            handle = tmp_path.open("w")
            handle.write(",".join(CSV_COLUMNS) + "\n")  # the header before any row: never a headless CSV
            handle.flush()
            tmp_path.replace(self.out_csv)  # the header is on disk under its name; rows are appended whole
        status: dict = {"complete": False, "reason": "interrupted"}
        summary: dict = {"updates": 0}

        def on_term(signum, frame):  # SIGTERM unwinds like Ctrl-C: the terminal and the CSV are restored
            raise KeyboardInterrupt

        def publish_then(u, flags) -> None:
            if u is not None and self.outlet is not None:
                self.outlet.push(u, self.stamp_of(u))
            if on_update is not None:
                on_update(u, flags)

        previous = signal.signal(signal.SIGTERM, on_term)
        t_start = time.perf_counter()
        try:
            summary = run(
                self.monitor,
                self.chunks,
                out=handle,
                on_update=publish_then,
                resampler=self.resampler,
                rate_watch=self.rate_watch,
            )
            if summary["updates"] == 0:
                status["reason"] = "no complete window: the stream ended before one window"
            elif summary["decided"] == 0:
                status["reason"] = "no window with a usable signal (theta unknown throughout)"
            else:
                status = {"complete": True, "reason": "end of stream"}
        except Exception as exc:
            status["reason"] = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise
        finally:
            signal.signal(signal.SIGTERM, previous)
            if self.outlet is not None:
                self.outlet.close()
            if handle is not None and self.out_csv is not None:
                handle.close()
                side = self.out_csv.with_name(self.out_csv.name + ".status.json")
                rows = sum(1 for _ in self.out_csv.open()) - 1
                side.write_text(json.dumps({**status, "rows": rows}, indent=2) + "\n")
        summary["wall_s"] = time.perf_counter() - t_start
        if not status["complete"]:
            what = self.source if self.lsl is None else f"--lsl {self.lsl}"
            raise DataError(f"monitor {what}: {status['reason']} ({summary['updates']} update(s))")
        return summary
