"""Lab Streaming Layer in and out: an ECG stream from an amplifier or chest strap as the
monitor's source, and θ published back as a stream a recorder (LabRecorder) or a driving
simulator subscribes to.

**In** (``drowsy monitor --lsl QUERY``): ``QUERY`` is ``name=...``, ``type=...`` or
``source_id=...`` (a bare word is a name). The stream's channel is chosen by label as a file's
is (``data.ecg_channel`` / ``--ecg-channel``, else the one channel, else the label saying ECG or
EKG or a standard lead), its nominal rate is the input rate (resampled to the detector's as
standard input is) and its timestamps place the samples: a jump of more than ``1 / rate +
monitor.lsl_gap_s`` between consecutive samples is a gap, filled with NaN samples, so the
monitor's quality rules flag it as they flag NaN on standard input; the arrival rate is judged
on the timestamps (``RateWatch``), no sample for ``monitor.stall_s`` is a stall. The stream ends
when its outlet goes away, or after ``--duration`` seconds of samples.

**Out** (``--publish NAME`` / ``monitor.publish``): an irregular-rate stream of type
``Drowsiness``, three float32 channels ``theta`` (1 drowsy, 0 alert, NaN unknown),
``probability`` (calibrated P(drowsy), NaN unknown) and ``quality`` (the index of the update's
signal flag in ``QUALITY_ORDER``, ``len(QUALITY_ORDER)`` while calibrating), one sample per
update stamped with the LSL time of the window's last sample (for a file or standard input,
which carry no LSL time, the time of the update). The stream's description names the
detector, its threshold and the flags.

Needs the optional ``lsl`` extra (``pip install 'drowsy[lsl]'``: pylsl, whose wheel ships liblsl).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import ConfigError, DataError
from .monitor import CALIBRATING, QUALITY_ORDER, Update

QUERY_PROPS = ("name", "type", "source_id")
THETA_CHANNELS = (("theta", "1 drowsy / 0 alert / NaN unknown"), ("probability", "P(drowsy)"), ("quality", "flag"))


def require_pylsl(option: str):
    """``pylsl``, or one line naming the extra (checked before any work)."""
    try:
        import pylsl
    except ImportError:
        raise ConfigError(f"{option} needs the optional 'lsl' extra (pip install 'drowsy[lsl]': pylsl)") from None
    except RuntimeError as exc:  # the wheel's liblsl cannot load on this machine
        raise ConfigError(
            f"{option}: pylsl is installed but liblsl does not load ({str(exc).splitlines()[0]})"
        ) from None
    return pylsl


def parse_query(text: str) -> tuple[str, str]:
    """``name=X`` / ``type=X`` / ``source_id=X`` (a bare word is a name) -> (property, value)."""
    prop, eq, value = text.partition("=")
    if not eq:
        prop, value = "name", text
    if prop not in QUERY_PROPS or not value:
        raise ConfigError(f"--lsl {text!r}: expected name=NAME, type=TYPE or source_id=ID (or a bare stream name)")
    return prop, value


def _describe(info) -> str:
    return (
        f"'{info.name()}' (type {info.type() or '-'}, {info.channel_count()} ch, {info.nominal_srate():g} Hz, "
        f"source_id '{info.source_id() or '-'}')"
    )


def channel_labels(info) -> list[str]:
    """The channel labels of a stream's description (``ch1`` ... where it gives none)."""
    labels, ch = [], info.desc().child("channels").child("channel")
    while not ch.empty():
        labels.append(ch.child_value("label"))
        ch = ch.next_sibling()
    n = info.channel_count()
    if len(labels) != n:
        labels = [""] * n
    return [label or f"ch{i + 1}" for i, label in enumerate(labels)]


@dataclass
class LslSource:
    """A resolved ECG stream: its inlet, nominal rate and the channel read as the ECG."""

    inlet: Any  # pylsl.StreamInlet (pylsl is optional: imported where used)
    rate: float
    channel: int
    label: str
    description: str


def resolve_ecg(query: str, timeout_s: float, buffer_s: float, ecg_channel: str | None) -> LslSource:
    """The stream ``query`` names, opened; one clear line if none appears within ``timeout_s``
    (listing the streams that did), if it has no nominal rate or no ECG channel."""
    from pathlib import Path

    from .data import MAX_RATE_HZ, MIN_RATE_HZ, find_ecg_channel

    pylsl = require_pylsl("--lsl")
    prop, value = parse_query(query)
    found = pylsl.resolve_byprop(prop, value, 1, timeout_s)
    if not found:
        seen = pylsl.resolve_streams(min(1.0, timeout_s))
        listed = "; ".join(_describe(s) for s in seen) if seen else "none"
        raise DataError(
            f"--lsl {query}: no LSL stream with {prop} '{value}' within {timeout_s:g} s (streams seen: {listed})"
        )
    inlet = pylsl.StreamInlet(
        found[0], max_buflen=int(np.ceil(buffer_s)), recover=False, processing_flags=pylsl.proc_clocksync
    )
    info = inlet.info(timeout_s)
    rate = float(info.nominal_srate())
    desc = _describe(info)
    if not MIN_RATE_HZ <= rate <= MAX_RATE_HZ:
        raise DataError(
            f"--lsl {query}: stream {desc} has nominal rate {rate:g} Hz; an ECG stream needs a regular rate of "
            f"{MIN_RATE_HZ:g} to {MAX_RATE_HZ:g} Hz"
        )
    labels = channel_labels(info)
    idx = 0 if len(labels) == 1 and ecg_channel is None else find_ecg_channel(labels, ecg_channel, Path(f"LSL {desc}"))
    inlet.open_stream(timeout_s)
    return LslSource(inlet, rate, idx, labels[idx], desc)


def fill_gaps(samples: np.ndarray, stamps: np.ndarray, last: float | None, rate: float, gap_s: float) -> np.ndarray:
    """``samples`` with NaN samples where the timestamps jump by more than ``1 / rate + gap_s``
    (the number of missing samples from the jump), ``last`` the stamp of the sample before them."""
    if samples.size == 0:
        return samples
    prev = np.concatenate([[stamps[0] - 1.0 / rate if last is None else last], stamps[:-1]])
    missing = np.where(stamps - prev > 1.0 / rate + gap_s, np.rint((stamps - prev) * rate).astype(np.int64) - 1, 0)
    if not missing.any():
        return samples
    out = np.full(samples.size + int(missing.sum()), np.nan)
    out[np.arange(samples.size) + np.cumsum(missing)] = samples
    return out


def read_lsl(source: LslSource, stall_s: float, gap_s: float, on_start=None):
    """Chunks of the ECG channel as they arrive (``Chunk(stalled=True)`` after ``stall_s`` without
    a sample), gaps filled with NaN, each stamped with the LSL time of its last sample; ends when
    the outlet goes away. ``on_start(stamp)`` receives the LSL time of the first sample."""
    from pylsl.util import LostError

    from .stream import Chunk

    last, quiet_since = None, time.monotonic()
    while True:
        try:
            block, stamps = source.inlet.pull_chunk(timeout=min(0.2, stall_s), max_samples=4096)
        except LostError:
            return
        if not stamps:
            if time.monotonic() - quiet_since >= stall_s:
                quiet_since = time.monotonic()
                yield Chunk(np.zeros(0), stalled=True)
            continue
        quiet_since = time.monotonic()
        stamps = np.asarray(stamps, dtype=float)
        values = np.asarray(block, dtype=float)[:, source.channel]
        values[~np.isfinite(values)] = np.nan
        if last is None and on_start is not None:
            on_start(float(stamps[0]))
        x = fill_gaps(values, stamps, last, source.rate, gap_s)
        last = float(stamps[-1])
        yield Chunk(x, stamp=last)


class ThetaOutlet:
    """θ, P and the quality flag published as an LSL stream (see the module docstring)."""

    def __init__(self, name: str, meta: dict, linger_s: float):
        pylsl = require_pylsl("--publish")
        self.pylsl = pylsl
        info = pylsl.StreamInfo(
            name, "Drowsiness", len(THETA_CHANNELS), pylsl.IRREGULAR_RATE, "float32", f"drowsy:{name}"
        )
        chans = info.desc().append_child("channels")
        for label, unit in THETA_CHANNELS:
            ch = chans.append_child("channel")
            ch.append_child_value("label", label)
            ch.append_child_value("unit", unit)
        det = info.desc().append_child("detector")
        det.append_child_value("model", str(meta.get("model", "")))
        det.append_child_value("cnm", str(meta.get("cnm", {}).get("name", "")))
        det.append_child_value("threshold", f"{meta.get('threshold', float('nan')):g}")
        det.append_child_value("quality_codes", ",".join(QUALITY_ORDER + (CALIBRATING,)))
        self.outlet = pylsl.StreamOutlet(info)
        self.linger_s = linger_s

    @staticmethod
    def sample(u: Update) -> list[float]:
        quality = QUALITY_ORDER.index(u.quality) if u.quality in QUALITY_ORDER else len(QUALITY_ORDER)
        theta = float("nan") if u.theta is None else float(u.theta)
        return [theta, float(u.probability), float(quality)]

    def push(self, u: Update, stamp: float | None) -> None:
        self.outlet.push_sample(self.sample(u), self.pylsl.local_clock() if stamp is None else stamp)

    def close(self) -> None:
        """Wait ``linger_s`` so a subscriber receives the last update, then withdraw the stream."""
        if self.outlet.have_consumers():
            time.sleep(self.linger_s)
        del self.outlet
