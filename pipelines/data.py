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
    ecg_channel: str = ""  # the label of the channel read as the ECG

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


def open_edf(path: Path, what: str = "not a readable EDF/EDF+ file"):
    """``pyedflib.EdfReader`` with its C library's own messages kept off the terminal (it prints
    "filesize ... != ..." to the process's stdout, which glued itself to our one-line error) and
    folded into the error instead."""
    import os
    import sys
    import tempfile

    import pyedflib

    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 1)
        try:
            reader = pyedflib.EdfReader(str(path))
        except OSError as exc:
            os.dup2(saved, 1)
            sink.seek(0)
            said = sink.read().decode(errors="replace").strip()
            reason = str(exc).replace(str(path), "").strip(" :") or "corrupt header"
            raise DataError(f"{path}: {what} ({reason}{'; ' + said if said else ''})") from None
        finally:
            os.dup2(saved, 1)
            os.close(saved)
    return reader


def read_edf_annotations(path: Path) -> np.ndarray:
    if not path.is_file():
        raise DataError(f"{path}: annotation file not found (expected beside the recording)")
    reader = open_edf(path, "annotation file is not a readable EDF+ file")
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
    reader = open_edf(path)
    try:
        labels = [label.strip() for label in reader.getSignalLabels()]
        try:
            rates = [float(reader.getSampleFrequency(i)) for i in range(reader.signals_in_file)]
        except ZeroDivisionError:
            raise DataError(f"{path}: the EDF header's data records last 0 s (damaged header)") from None
        idx = find_ecg_channel(labels, ecg_channel, path)
        check_edf_channel(reader, idx, labels[idx], path)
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
    check_samples(ecg, rate, f"{path}: ECG channel '{labels[idx]}'")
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
    return Recording(subject, trial, ecg, float(sampling_rate), events, path, labels, rates, rate, dropped, labels[idx])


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
    check_wfdb_header(base.with_suffix(".hea"))
    try:
        record = wfdb.rdrecord(str(base))
    except Exception as exc:
        raise DataError(f"{base}: not a readable WFDB record ({exc})") from None
    labels = [str(n) for n in record.sig_name]
    idx = find_ecg_channel(labels, ecg_channel, base.with_suffix(".hea"))
    gain = float(record.adc_gain[idx]) if record.adc_gain is not None else 1.0
    if not np.isfinite(gain) or gain == 0:
        raise DataError(
            f"{base.with_suffix('.hea')}: signal '{labels[idx]}' has gain {gain!r}; expected a finite, non-zero gain"
        )
    units = (record.units[idx] or "mV").strip().lower()
    ecg = record.p_signal[:, idx].astype(float) * {"uv": 1e-3, "v": 1e3}.get(units, 1.0)
    rate = float(record.fs)
    check_samples(ecg, rate, f"{base}: signal '{labels[idx]}'")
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
        subject,
        trial,
        ecg,
        float(sampling_rate),
        events,
        base,
        labels,
        [rate] * len(labels),
        rate,
        dropped,
        labels[idx],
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


MAX_RATE_HZ = 10000.0  # an ECG needs no more; a header above it is damaged
MIN_RATE_HZ = 50.0  # below this no R-peak is placed within 20 ms: not a usable ECG
MAX_DURATION_S = 48 * 3600.0  # longer than any drive: a damaged header (it would ask for GiB)


def check_wfdb_header(hea: Path) -> None:
    """The record line of a WFDB header, read by hand before wfdb does (wfdb falls back to
    250 Hz on a sampling frequency it cannot parse): a finite positive frequency, a
    non-negative sample count."""
    try:
        lines = [x for x in hea.read_text(errors="replace").splitlines() if x.strip() and not x.startswith("#")]
    except OSError as exc:
        raise DataError(f"{hea}: WFDB header unreadable ({exc.strerror})") from None
    if not lines:
        raise DataError(f"{hea}: WFDB header is empty")
    fields = lines[0].split()
    if len(fields) < 2:
        raise DataError(f"{hea}: WFDB record line '{lines[0]}' lacks the number of signals")
    if len(fields) >= 3:
        token = fields[2].split("/")[0].split("(")[0]
        try:
            fs = float(token)
        except ValueError:
            fs = float("nan")
        if not (np.isfinite(fs) and MIN_RATE_HZ <= fs <= MAX_RATE_HZ):
            raise DataError(
                f"{hea}: sampling frequency {fields[2]!r}: expected {MIN_RATE_HZ:g} to {MAX_RATE_HZ:g} Hz "
                "(an ECG's rate)"
            )
        if len(fields) >= 4:
            if not fields[3].isdigit():
                raise DataError(f"{hea}: number of samples {fields[3]!r}: expected a non-negative integer")
            if int(fields[3]) / fs > MAX_DURATION_S:
                raise DataError(f"{hea}: {int(fields[3])} samples at {fs:g} Hz is over 48 h: a damaged header")
    for line in lines[1 : 1 + int(fields[1]) if fields[1].isdigit() else 1]:
        parts = line.split()
        if len(parts) >= 3:  # file name, format, gain(baseline)/units
            token = parts[2].split("/")[0].split("(")[0]
            try:
                gain = float(token)
            except ValueError:
                gain = float("nan")
            if not np.isfinite(gain) or gain < 0:
                raise DataError(f"{hea}: signal line '{line.strip()}': ADC gain {parts[2]!r} is not a number >= 0")


def check_edf_channel(reader, idx: int, label: str, path: Path) -> None:
    """An EDF channel whose header can be turned into physical values (digital min < max,
    physical min != max, a positive sample rate)."""
    dmin, dmax = reader.getDigitalMinimum(idx), reader.getDigitalMaximum(idx)
    pmin, pmax = reader.getPhysicalMinimum(idx), reader.getPhysicalMaximum(idx)
    if not dmin < dmax:
        raise DataError(f"{path}: ECG channel '{label}' has digital minimum {dmin} >= maximum {dmax} (damaged header)")
    if not (np.isfinite(pmin) and np.isfinite(pmax)) or pmin == pmax:
        raise DataError(f"{path}: ECG channel '{label}' has physical range {pmin} to {pmax} (damaged header)")
    rate = float(reader.getSampleFrequency(idx))
    if not (np.isfinite(rate) and MIN_RATE_HZ <= rate <= MAX_RATE_HZ):
        raise DataError(
            f"{path}: ECG channel '{label}' has sampling rate {rate:g} Hz; expected {MIN_RATE_HZ:g} to "
            f"{MAX_RATE_HZ:g} Hz (an ECG's rate)"
        )
    if reader.getFileDuration() > MAX_DURATION_S:
        raise DataError(f"{path}: {reader.getFileDuration()} s long, over 48 h: a damaged header")


def check_samples(ecg: np.ndarray, rate: float, what: str) -> None:
    """Samples a reader produced: some, mostly finite."""
    if ecg.size == 0:
        raise DataError(f"{what}: no samples (an empty recording)")
    bad = ~np.isfinite(ecg)
    if bad.mean() > 0.5:
        raise DataError(f"{what}: {bad.mean():.0%} of the samples are not finite numbers (damaged data or header)")


def implausible_ecg(ecg: np.ndarray, fs: float, seconds: float = 300.0) -> str | None:
    """Why the first ``seconds`` of ``ecg`` do not look like an ECG (``None`` when they do):
    beats at a physiological rate (30-200 bpm) and successive intervals that change little
    (median |ΔRR| under 20 % of the median RR; an EEG or EOG channel gives peaks at random)."""
    import warnings

    import neurokit2 as nk

    x = np.asarray(ecg[: int(seconds * fs)], dtype=float)
    x = x[np.isfinite(x)]
    if x.size < 10 * fs or np.std(x) == 0:
        return "too short or flat to find beats"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            _, info = nk.ecg_peaks(nk.ecg_clean(x, sampling_rate=int(fs)), sampling_rate=int(fs))
        except Exception:  # noqa: BLE001 - NeuroKit2 fails on signals without beats
            return "no beats found"
    peaks = np.asarray(info["ECG_R_Peaks"], dtype=float)
    if peaks.size < 10:
        return f"{peaks.size} beats found in the first {x.size / fs:.0f} s"
    rr = np.diff(peaks) / fs
    hr = 60 / np.median(rr)
    irregular = np.median(np.abs(np.diff(rr))) / np.median(rr)
    if not 30 <= hr <= 200:
        return f"a heart rate of {hr:.0f} bpm in the first {x.size / fs:.0f} s"
    if irregular > 0.2:
        return f"beat intervals that jump by {irregular:.0%} from one beat to the next"
    return None


def check_ecg_channel(rec: Recording, option: str = "data.ecg_channel / --ecg-channel") -> None:
    """One clear error when the chosen channel does not look like an ECG, naming the channels of
    the file that do (EDF; the check reads each of them only on this failure path)."""
    why = implausible_ecg(rec.ecg, rec.sampling_rate)
    if why is None:
        return
    chosen = rec.ecg_channel
    others = []
    if rec.path.suffix.lower() in (".edf", ".bdf"):
        with open_edf(rec.path) as f:
            for i, label in enumerate(rec.channels):
                if label != chosen and f.getSampleFrequency(i) >= MIN_RATE_HZ:
                    x = f.readSignal(i, n=int(300 * f.getSampleFrequency(i)))
                    if implausible_ecg(x, float(f.getSampleFrequency(i))) is None:
                        others.append(label)
    hint = f"channels that do look like an ECG: {', '.join(others)}" if others else "no channel of it looks like one"
    raise DataError(f"{rec.path}: channel '{chosen}' does not look like an ECG ({why}); {hint}; choose with {option}")


def header_duration_s(path: str | Path) -> float | None:
    """A recording's length from its header alone (``None`` where the header cannot say; the
    reader then reports what is wrong): cheap checks before any work."""
    path = Path(path)
    try:
        if path.suffix.lower() in (".edf", ".bdf"):
            with open_edf(path) as f:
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
