"""Recordings: EDF/EDF+ (pyedflib) and WFDB (wfdb) read into one ``Recording``.

DDDB layout: ``{ID}_{trial}.edf`` with the signals and ``{ID}_{trial}_annotations.edf``
with the EDF+ annotations of the drowsiness button presses. A WFDB record is a
``.hea``/``.dat`` pair. Events (drowsiness marks) are optional: they come from the
``_annotations.edf`` file or the inline EDF+ annotations, or, for WFDB, from the
annotation file whose extension ``data.event_annotation`` names (default none: a
WFDB ``.atr`` file holds *beat* annotations, not drowsiness). Only ``extract``
needs events (``require_events=True``); ``inspect``, ``detect`` and ``monitor``
read any recording.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

from .errors import DataError

ECG_PATTERN = re.compile(r"(ecg|ekg)", re.IGNORECASE)
# Standard lead names, taken as ECG when no label says ECG/EKG: limb and augmented leads,
# precordial V1-V6, MIT-BIH's modified leads (MLII, MLIII, ML...), "Lead II", CM5-style
# bipolar chest leads, and the DDDB's DIII.
LEAD_PATTERN = re.compile(
    r"^(lead\s*)?(i{1,3}|avr|avl|avf|v[1-6]|ml\w*|d(i{1,3})|cm\d|cc\d|modified\s+lead\s+\w+)$", re.IGNORECASE
)
STEM_PATTERN = re.compile(r"^(?P<subject>.+?)_(?P<trial>\d+)$")


@dataclass
class Recording:
    """One trial of one subject: the ECG, its rate and the drowsiness events."""

    subject: str
    trial: int
    ecg: np.ndarray  # float64, mV
    sampling_rate: float
    events_s: np.ndarray  # onsets of the button presses, seconds from the start
    path: Path
    channels: list[str] = field(default_factory=list)
    channel_rates: list[float] = field(default_factory=list)
    original_rate: float | None = None
    dropped_events: int = 0

    @property
    def duration_s(self) -> float:
        return self.ecg.size / self.sampling_rate

    @property
    def stem(self) -> str:
        return f"{self.subject}_{self.trial}"


def subject_and_trial(path: Path) -> tuple[str, int]:
    m = STEM_PATTERN.match(path.stem)
    if not m:
        return path.stem, 1
    return m.group("subject"), int(m.group("trial"))


def find_ecg_channel(labels: list[str], wanted: str | None, path: Path) -> int:
    if wanted is not None:
        for i, label in enumerate(labels):
            if label.strip().lower() == wanted.strip().lower():
                return i
        raise DataError(f"{path}: no channel named '{wanted}' (--ecg-channel); channels found: {', '.join(labels)}")
    matches = [i for i, label in enumerate(labels) if ECG_PATTERN.search(label)]
    if not matches:
        matches = [i for i, label in enumerate(labels) if LEAD_PATTERN.match(label.strip())]
    if not matches:
        raise DataError(
            f"{path}: no ECG channel (no label contains ECG or EKG or is a standard lead name); channels found: "
            f"{', '.join(labels) or 'none'}; name one with --ecg-channel"
        )
    return matches[0]


def _no_events(path: Path, what: str) -> DataError:
    return DataError(f"{path}: no drowsiness events ({what}); extract needs them to place the drowsy windows")


def resample(x: np.ndarray, rate: float, target: float) -> np.ndarray:
    """Polyphase resampling to ``target`` Hz (exact rational ratio)."""
    if abs(rate - target) < 1e-9:
        return x
    ratio = Fraction(target / rate).limit_denominator(1000)
    from scipy import signal  # here, not at the top: config checks import this module

    return signal.resample_poly(x, ratio.numerator, ratio.denominator)


def _clean_events(events: np.ndarray, duration_s: float, path: Path) -> tuple[np.ndarray, int]:
    events = np.asarray(events, dtype=float)
    inside = (events >= 0) & (events <= duration_s)
    dropped = int((~inside).sum())
    if dropped:
        warnings.warn(f"{path}: {dropped} event(s) outside the recording (0-{duration_s:.0f} s) dropped", stacklevel=3)
    return np.sort(events[inside]), dropped


def annotation_path(path: Path) -> Path:
    return path.with_name(f"{path.stem}_annotations.edf")


def read_edf_annotations(path: Path) -> np.ndarray:
    import pyedflib

    if not path.is_file():
        raise DataError(f"{path}: annotation file not found (expected beside the recording)")
    try:
        reader = pyedflib.EdfReader(str(path))
    except OSError as exc:
        reason = str(exc).replace(str(path), "").strip(" :") or "corrupt header"
        raise DataError(f"{path}: annotation file is not a readable EDF+ file ({reason})") from None
    try:
        onsets, _, _ = reader.readAnnotations()
    finally:
        reader.close()
    return np.asarray(onsets, dtype=float)


def read_edf(
    path: str | Path,
    *,
    sampling_rate: float = 128,
    ecg_channel: str | None = None,
    annotations: str | Path | None = None,
    require_events: bool = True,
) -> Recording:
    """Read an EDF/EDF+/BDF recording and its events (``_annotations.edf`` beside it, else the
    inline EDF+ annotations; with ``require_events=False`` a recording without either has none).

    Examples
    --------
    >>> rec = read_edf("data/dddb-synth/01M_1.edf")  # doctest: +SKIP
    >>> rec.sampling_rate, rec.events_s[:3]  # doctest: +SKIP
    (128.0, array([ 915.3, 1402.1, 1833.0]))
    """
    import pyedflib

    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: recording not found")
    try:
        reader = pyedflib.EdfReader(str(path))
    except OSError as exc:
        reason = str(exc).replace(str(path), "").strip(" :") or "corrupt header"
        raise DataError(f"{path}: not a readable EDF/EDF+ file ({reason})") from None
    try:
        labels = [label.strip() for label in reader.getSignalLabels()]
        rates = [float(reader.getSampleFrequency(i)) for i in range(reader.signals_in_file)]
        idx = find_ecg_channel(labels, ecg_channel, path)
        try:
            raw = reader.readSignal(idx)
        except Exception as exc:  # pyedflib raises bare errors on short data records
            raise DataError(f"{path}: ECG channel '{labels[idx]}' cannot be read ({exc})") from None
        expected = int(reader.getNSamples()[idx])
        if raw.size < expected or raw.size == 0:
            raise DataError(f"{path}: truncated EDF ({raw.size} of {expected} ECG samples)")
        dim = reader.getPhysicalDimension(idx).strip().lower()
        inline: list | np.ndarray = (
            reader.readAnnotations()[0]
            if reader.filetype in (pyedflib.FILETYPE_EDFPLUS, pyedflib.FILETYPE_BDFPLUS)
            else []
        )
    finally:
        reader.close()
    ecg = raw * {"uv": 1e-3, "µv": 1e-3, "v": 1e3}.get(dim, 1.0)  # to mV
    rate = rates[idx]
    ecg = resample(ecg, rate, sampling_rate)
    ann = Path(annotations) if annotations is not None else annotation_path(path)
    if annotations is None and not ann.exists() and len(inline):
        events = np.asarray(inline, dtype=float)  # EDF+ with inline annotations
    elif annotations is None and not ann.exists() and not require_events:
        events = np.zeros(0)
    else:
        events = read_edf_annotations(ann)
    subject, trial = subject_and_trial(path)
    duration = ecg.size / sampling_rate
    events, dropped = _clean_events(events, duration, ann)
    return Recording(subject, trial, ecg, float(sampling_rate), events, path, labels, rates, rate, dropped)


def read_wfdb(
    path: str | Path,
    *,
    sampling_rate: float = 128,
    ecg_channel: str | None = None,
    event_annotation: str | None = None,
    require_events: bool = True,
) -> Recording:
    """Read a WFDB record (``.hea`` + signal file); events from the annotation file with extension
    ``event_annotation`` (its sample indices), none when that is ``None``.

    Examples
    --------
    >>> rec = read_wfdb("tests/data/mitdb/100_5min", require_events=False)  # doctest: +SKIP
    >>> rec.original_rate, rec.sampling_rate, rec.events_s.size  # doctest: +SKIP
    (360.0, 128.0, 0)
    """
    import wfdb

    path = Path(path)
    base = path.with_suffix("") if path.suffix in (".hea", ".dat") else path
    if not base.with_suffix(".hea").is_file():
        raise DataError(f"{base.with_suffix('.hea')}: WFDB header not found")
    try:
        record = wfdb.rdrecord(str(base))
    except Exception as exc:
        raise DataError(f"{base}: not a readable WFDB record ({exc})") from None
    labels = [str(n) for n in record.sig_name]
    idx = find_ecg_channel(labels, ecg_channel, base.with_suffix(".hea"))
    units = (record.units[idx] or "mV").strip().lower()
    ecg = record.p_signal[:, idx].astype(float) * {"uv": 1e-3, "v": 1e3}.get(units, 1.0)
    rate = float(record.fs)
    if event_annotation is None:
        if require_events:
            raise _no_events(
                base.with_suffix(".hea"),
                "a WFDB record's events come from the annotation file that data.event_annotation names; it is null",
            )
        events = np.zeros(0)
        ann_file = base.with_suffix(".hea")
    else:
        ann_file = base.with_suffix(f".{event_annotation}")
        if not ann_file.is_file():
            if require_events:
                raise DataError(f"{ann_file}: annotation file not found (expected beside the WFDB record)")
            events = np.zeros(0)
        else:
            try:
                ann = wfdb.rdann(str(base), event_annotation)
            except Exception as exc:
                raise DataError(f"{ann_file}: annotation file unreadable ({exc})") from None
            events = np.asarray(ann.sample, dtype=float) / rate
    ecg = resample(ecg, rate, sampling_rate)
    subject, trial = subject_and_trial(base)
    events, dropped = _clean_events(events, ecg.size / sampling_rate, ann_file)
    return Recording(
        subject, trial, ecg, float(sampling_rate), events, base, labels, [rate] * len(labels), rate, dropped
    )


def read_recording(
    path: str | Path,
    *,
    sampling_rate: float = 128,
    ecg_channel: str | None = None,
    event_annotation: str | None = None,
    require_events: bool = False,
) -> Recording:
    """EDF/EDF+/BDF or WFDB, chosen by the file's extension. Events are optional unless
    ``require_events`` (``extract``)."""
    path = Path(path)
    if path.suffix.lower() in (".edf", ".bdf"):
        return read_edf(path, sampling_rate=sampling_rate, ecg_channel=ecg_channel, require_events=require_events)
    if path.suffix.lower() in (".hea", ".dat", ""):
        return read_wfdb(
            path,
            sampling_rate=sampling_rate,
            ecg_channel=ecg_channel,
            event_annotation=event_annotation,
            require_events=require_events,
        )
    raise DataError(f"{path}: unknown recording format (expected .edf, .bdf or a WFDB .hea record)")


def header_duration_s(path: str | Path) -> float | None:
    """A recording's length from its header alone (``None`` where the header cannot say; the
    reader then reports what is wrong): cheap checks before any work."""
    path = Path(path)
    try:
        if path.suffix.lower() in (".edf", ".bdf"):
            import pyedflib

            with pyedflib.EdfReader(str(path)) as f:
                return float(f.getFileDuration())
        import wfdb

        h = wfdb.rdheader(str(path.with_suffix("")))
        if h.sig_len and h.fs and h.fs > 0:
            return float(h.sig_len) / float(h.fs)
    except Exception:  # noqa: BLE001 - a damaged header is the reader's to report, in one line
        return None
    return None


def list_recordings(data_dir: str | Path) -> list[Path]:
    """Every recording in a directory (EDF signal files and WFDB headers), sorted."""
    data_dir = Path(data_dir)
    if not data_dir.is_dir():
        raise DataError(f"{data_dir}: data directory does not exist")
    edf = [p for ext in ("*.edf", "*.bdf") for p in data_dir.glob(ext) if not p.stem.endswith("_annotations")]
    hea = list(data_dir.glob("*.hea"))
    found = sorted(edf + hea)
    if not found:
        raise DataError(f"{data_dir}: data directory holds no recordings (*.edf or WFDB *.hea)")
    return found


def describe(
    path: str | Path, *, sampling_rate: float = 128, ecg_channel: str | None = None, event_annotation: str | None = None
) -> dict:
    """What ``drowsy inspect`` prints: channels, rates, duration, events (none is fine)."""
    rec = read_recording(path, sampling_rate=sampling_rate, ecg_channel=ecg_channel, event_annotation=event_annotation)
    return {
        "path": str(rec.path),
        "subject": rec.subject,
        "trial": rec.trial,
        "channels": [{"label": lab, "rate_hz": r} for lab, r in zip(rec.channels, rec.channel_rates)],
        "ecg_rate_hz": rec.original_rate,
        "resampled_to_hz": rec.sampling_rate,
        "duration_s": round(rec.duration_s, 3),
        "events_s": [round(float(e), 3) for e in rec.events_s],
        "dropped_events": rec.dropped_events,
    }
