"""The ``extract`` stage: R-peaks once per recording, then DEWs and balanced NSRWs.

Artefact files (``artifacts/extract/<key>/``):

``windows.csv``
    one row per window: ``window_id, subject, trial, label (1 DEW / 0 NSRW),
    start_s, event_s, n_peaks, recording``.
``ecg.npy``
    float32 ``windows x L`` raw ECG (mV).
``peaks.npy`` / ``peak_offsets.npy``
    R-peak sample indices relative to each window's start, concatenated;
    window ``i`` owns ``peaks[offsets[i]:offsets[i + 1]]``.
``rejected.csv``
    windows that were rejected, with the reason.
``recordings.csv``
    per recording: duration, events, dropped events, windows, R-peak scores, DEWs that fell
    inside the baseline period and the baseline period's beats.
``recording_peaks.npy`` / ``recording_offsets.npy``
    every recording's R-peaks (recordings.csv's order): the driver's own reference
    (``pipelines.baseline``).
"""

from __future__ import annotations

import warnings
import zlib
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd
from joblib import Parallel, delayed

from . import windows as W
from .cache import Artifact, ArtifactStore, content_sha256
from .data import check_ecg_channel, header_duration_s, list_recordings, read_recording
from .errors import DataError
from .progress import Progress, ensure
from .reads import stage_function
from .settings import Settings
from .stages import cache_params
from .threads import cores, released, worker_pool

STAGE = "extract"


def stage_params(cfg: Settings) -> dict:
    return cache_params(cfg, STAGE)


def detect_rpeaks(
    ecg: np.ndarray, sampling_rate: float, clean_method: str, peak_method: str, correct: bool
) -> tuple[np.ndarray, np.ndarray]:
    """R-peaks of a whole recording: (as detected, after artefact correction)."""
    import neurokit2 as nk

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        clean = nk.ecg_clean(ecg, sampling_rate=int(sampling_rate), method=clean_method)
        _, info = nk.ecg_peaks(clean, sampling_rate=int(sampling_rate), method=peak_method)
        detected = np.asarray(info["ECG_R_Peaks"], dtype=np.int64)
        if not correct or detected.size < 4:
            return detected, detected
        _, fixed = nk.signal_fixpeaks(detected, sampling_rate=int(sampling_rate), iterative=True, method="Kubios")
    fixed = np.unique(np.asarray(fixed, dtype=np.int64))
    return detected, fixed[(fixed >= 0) & (fixed < ecg.size)]


def score_peaks(reference: np.ndarray, test: np.ndarray, tolerance_samples: int) -> dict:
    """Sensitivity and positive predictivity (wfdb.processing.compare_annotations)."""
    from wfdb.processing import compare_annotations

    c = compare_annotations(np.asarray(reference, dtype=np.int64), np.asarray(test, dtype=np.int64), tolerance_samples)
    return {"tp": int(c.tp), "fp": int(c.fp), "fn": int(c.fn)}


def process_recording(path: Path, cfg: Settings) -> dict:
    """Everything extract does for one recording (runs in a worker)."""
    e, fs = cfg.extract, float(cfg.data.sampling_rate)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rec = read_recording(
            path,
            sampling_rate=fs,
            ecg_channel=cfg.data.ecg_channel,
            event_annotation=cfg.data.event_annotation,
            require_events=True,
        )
    notes = [str(w.message) for w in caught]
    check_ecg_channel(rec)  # an EEG channel chosen by mistake is one clear line, not 100 % drowsy
    detected, peaks = detect_rpeaks(rec.ecg, fs, e.clean_method, e.peak_method, e.correct_peaks)
    L_s = e.window_s
    L = int(round(L_s * fs))
    dews, outside = W.select_dews(rec.events_s, rec.duration_s, L_s, e.dew_align, e.dew_min_gap_s)
    rejected: Counter[str] = Counter()
    if outside:
        rejected["window_outside_recording"] += outside
    out_windows, rejected_rows = [], []

    def take(w: W.Window):
        i0 = int(round(w.start_s * fs))
        seg = rec.ecg[i0 : i0 + L]
        lo, hi = np.searchsorted(peaks, [i0, i0 + L])
        rel = peaks[lo:hi] - i0
        reason = W.window_quality(seg, rel, fs, e.reject)
        if reason is not None:
            rejected[reason] += 1
            rejected_rows.append(
                {"subject": rec.subject, "trial": rec.trial, "label": w.label, "start_s": w.start_s, "reason": reason}
            )
            return False
        out_windows.append((w, seg.astype(np.float32), rel.astype(np.int32)))
        return True

    # the personal baseline period [0, baseline_s): no window is placed in it (a window is never
    # scored against a baseline that contains it); its beats are the driver's alert reference
    B_s = float(e.baseline_s)
    if B_s > 0 and rec.duration_s < B_s + L_s:
        raise DataError(
            f"{path}: recording is {rec.duration_s:.0f} s long, shorter than its baseline period "
            f"(extract.baseline_s {B_s:g} s) plus one {L_s:g} s window"
        )
    inside = [w for w in dews if w.start_s < B_s]
    if inside:
        rejected["inside_baseline"] += len(inside)
    kept_dews = [w for w in dews if w.start_s >= B_s and take(w)]
    forbidden = W.forbidden_intervals(rec.events_s, dews, L_s, e.nsrw_guard_s)
    if B_s > 0:
        forbidden = np.vstack([forbidden, [[-L_s, B_s]]])
    rng = np.random.default_rng([cfg.seed, zlib.crc32(rec.stem.encode())])
    wanted = len(kept_dews) * e.nsrw_per_dew
    chosen: list[float] = []
    slots = list(W.nsrw_slots(rec.duration_s, L_s, forbidden, rng))  # disjoint by construction
    if e.nsrw_time_matched:
        # each DEW gets the usable free slot nearest to it in time, so NSRWs have the DEWs'
        # time-on-task distribution and "late in the drive" is no shortcut to the label
        for target in [w.start_s for w in kept_dews for _ in range(e.nsrw_per_dew)]:
            while slots:
                start = slots.pop(int(np.argmin([abs(x - target) for x in slots])))
                if take(W.Window(float(start), 0, float("nan"))):
                    chosen.append(float(start))
                    break
    else:  # the paper's way: anywhere far enough from every press
        for start in slots:
            if len(chosen) >= wanted:
                break
            if take(W.Window(float(start), 0, float("nan"))):
                chosen.append(float(start))
    row = {
        "recording": path.name,
        "subject": rec.subject,
        "trial": rec.trial,
        "duration_s": round(rec.duration_s, 3),
        "events": int(rec.events_s.size),
        "dropped_events": rec.dropped_events,
        "dew": len(kept_dews),
        "nsrw": len(chosen),
        "nsrw_shortfall": wanted - len(chosen),
        "beats": int(peaks.size),
        "dew_inside_baseline": len(inside),
        "baseline_beats": int((peaks < int(round(B_s * fs))).sum()),
    }
    truth = path.with_name(f"{path.stem}_rpeaks.npy")
    if truth.is_file():
        ref = np.load(truth, allow_pickle=False)
        tol = int(round(e.peak_tolerance_s * fs))
        for tag, test in (("detected", detected), ("corrected", peaks)):
            for k, v in score_peaks(ref, test, tol).items():
                row[f"{tag}_{k}"] = v
    out_windows.sort(key=lambda t: (t[0].start_s, -t[0].label))
    return {
        "row": row,
        "windows": out_windows,
        "rejected": dict(rejected),
        "rejected_rows": rejected_rows,
        "peaks": peaks.astype(np.int32),
        "notes": notes,
        "subject": rec.subject,
        "trial": rec.trial,
    }


def resolve_data_dir(
    cfg: Settings,
    data_dir: str | Path | None,
    progress: Progress | None = None,
    root: Path | None = None,
    store: ArtifactStore | None = None,
) -> Path:
    """--data-dir, else ``paths.data_dir``, else the DDDB if downloaded, else the synthetic cohort
    (generated when missing; a ``store`` that is planning raises ``MissingStage("synth")`` instead)."""
    from .synth import existing_cohort, synthesize

    explicit = data_dir or cfg.paths.data_dir
    if explicit:
        path = Path(explicit)
        list_recordings(path)  # raises a clear error when empty or missing
        return path
    dddb = Path(cfg.paths.dddb_dir)
    if dddb.is_dir() and any(p for p in dddb.glob("*.edf")):
        return dddb
    synth = Path(cfg.paths.synth_dir)
    if store is not None and existing_cohort(synth, cfg) is None:
        store.plan_check("synth", [synth])
    synthesize(synth, cfg, progress)
    return synth


def input_hashes(files: list[Path]) -> dict[str, str]:
    """Content hash of every file the stage reads (recordings, annotations, truth)."""
    out = {}
    for rec in files:
        for p in [
            rec,
            rec.with_name(f"{rec.stem}_annotations.edf"),
            rec.with_name(f"{rec.stem}_rpeaks.npy"),
            rec.with_suffix(".dat"),
            rec.with_suffix(".atr"),
        ]:
            if p.is_file() and p.name not in out:
                out[p.name] = content_sha256(p)[:16]
    return out


def check_durations(files: list[Path], cfg: Settings) -> None:
    """Every recording long enough for its calibration period and one window, from the headers,
    before any work (``extract.baseline_s`` longer than the shortest recording fails here)."""
    e = cfg.extract
    need = float(e.baseline_s) + float(e.window_s)
    for p in files:
        dur = header_duration_s(p)
        if dur is not None and float(e.baseline_s) > 0 and dur < need:
            raise DataError(
                f"{p}: recording is {dur:.0f} s long, shorter than its calibration period (extract.baseline_s "
                f"{e.baseline_s:g} s) plus one {e.window_s:g} s window"
            )


@stage_function(STAGE)
def extract(
    cfg: Settings,
    store: ArtifactStore,
    data_dir: str | Path | None = None,
    *,
    force: bool = False,
    progress: Progress | None = None,
) -> Artifact:
    """Run (or reuse) the extract stage and return its artefact."""
    W.validate(cfg)
    progress = ensure(progress)
    data_path = resolve_data_dir(cfg, data_dir, progress, store=store)
    files = list_recordings(data_path)
    check_durations(files, cfg)
    inputs = input_hashes(files)

    def build(tmp: Path) -> dict:
        n_jobs = cfg.extract.n_jobs or cores()
        results = []
        with progress.task(f"extract: {len(files)} recordings", total=len(files)) as advance:
            n = min(n_jobs, len(files))
            with worker_pool(n, ("neurokit2", "pipelines.extract")):
                gen = Parallel(n_jobs=n, return_as="generator")(
                    delayed(released(process_recording))(p, cfg) for p in files
                )
                for res in gen:
                    results.append(res)
                    advance(1)
        return write_artifact(tmp, results, cfg, progress)

    return store.publish(STAGE, stage_params(cfg), inputs, build, force=force, progress=progress)


def write_artifact(tmp: Path, results: list[dict], cfg: Settings, progress: Progress) -> dict:
    fs = float(cfg.data.sampling_rate)
    L = int(round(cfg.extract.window_s * fs))
    rows, ecg, peaks, offsets = [], [], [], [0]
    for res in results:
        for note in res["notes"]:
            progress.message(f"warning: {note}")
        for w, seg, rel in res["windows"]:
            rows.append(
                {
                    "window_id": f"{res['subject']}_{res['trial']}_{'DEW' if w.label else 'NSRW'}_{w.start_s:.1f}",
                    "subject": res["subject"],
                    "trial": res["trial"],
                    "label": w.label,
                    "start_s": w.start_s,
                    "event_s": w.event_s,
                    "n_peaks": int(rel.size),
                    "recording": res["row"]["recording"],
                }
            )
            ecg.append(seg)
            peaks.append(rel)
            offsets.append(offsets[-1] + rel.size)
    if not rows:
        raise DataError("extract: no usable window in any recording (no events, or every window was rejected)")
    pd.DataFrame(rows).to_csv(tmp / "windows.csv", index=False)
    np.save(tmp / "ecg.npy", np.stack(ecg).astype(np.float32).reshape(-1, L))
    np.save(tmp / "peaks.npy", np.concatenate(peaks).astype(np.int32))
    np.save(tmp / "peak_offsets.npy", np.asarray(offsets, dtype=np.int64))
    rej_rows = [r for res in results for r in res["rejected_rows"]]
    pd.DataFrame(rej_rows, columns=["subject", "trial", "label", "start_s", "reason"]).to_csv(
        tmp / "rejected.csv", index=False
    )
    recs = pd.DataFrame([res["row"] for res in results])
    recs.to_csv(tmp / "recordings.csv", index=False)
    # every recording's beats, in recordings.csv's order: the personal baseline's reference
    beats = [res["peaks"] for res in results]
    np.save(tmp / "recording_peaks.npy", np.concatenate(beats).astype(np.int32))
    np.save(tmp / "recording_offsets.npy", np.cumsum([0] + [b.size for b in beats]).astype(np.int64))
    return summarise(pd.DataFrame(rows), recs, results)


def summarise(windows: pd.DataFrame, recs: pd.DataFrame, results: list[dict]) -> dict:
    per_subject = {}
    for subject, grp in windows.groupby("subject", sort=True):
        rej: Counter[str] = Counter()
        for res in results:
            if res["subject"] == subject:
                rej.update(res["rejected"])
        per_subject[subject] = {
            "dew": int((grp.label == 1).sum()),
            "nsrw": int((grp.label == 0).sum()),
            "rejected": dict(sorted(rej.items())),
        }
    reasons: Counter[str] = Counter()
    for res in results:
        reasons.update(res["rejected"])
    summary = {
        "recordings": int(len(recs)),
        "windows": int(len(windows)),
        "dew": int((windows.label == 1).sum()),
        "nsrw": int((windows.label == 0).sum()),
        "rejected": dict(sorted(reasons.items())),
        "dropped_events": int(recs["dropped_events"].sum()),
        "nsrw_shortfall": int(recs["nsrw_shortfall"].sum()),
        "dew_inside_baseline": int(recs["dew_inside_baseline"].sum()),
        "per_subject": per_subject,
    }
    if "detected_tp" in recs:
        for tag in ("detected", "corrected"):
            tp, fp, fn = (int(recs[f"{tag}_{k}"].sum()) for k in ("tp", "fp", "fn"))
            summary[f"rpeaks_{tag}"] = {
                "sensitivity": round(tp / max(tp + fn, 1), 6),
                "ppv": round(tp / max(tp + fp, 1), 6),
                "tp": tp,
                "fp": fp,
                "fn": fn,
            }
    return summary


def load_recording_peaks(art: Artifact) -> tuple[pd.DataFrame, list[np.ndarray]]:
    """(recordings table, every recording's R-peaks, whole-recording sample indices)."""
    recs = pd.read_csv(art.file("recordings.csv"))
    peaks, offsets = art.array("recording_peaks.npy"), art.array("recording_offsets.npy")
    if offsets.size != len(recs) + 1 or offsets[-1] != peaks.size:
        raise DataError(f"{art.path}: R-peaks are inconsistent with recordings.csv (recording_offsets.npy)")
    return recs, [peaks[offsets[i] : offsets[i + 1]] for i in range(len(recs))]


def load_windows(art: Artifact) -> tuple[pd.DataFrame, np.ndarray, list[np.ndarray]]:
    """(metadata, ECG matrix, per-window R-peaks) from an extract artefact."""
    meta = pd.read_csv(art.file("windows.csv"))
    peaks, offsets = art.array("peaks.npy"), art.array("peak_offsets.npy")
    if offsets.size != len(meta) + 1 or offsets[-1] != peaks.size:
        raise DataError(f"{art.path}: windows artefact has inconsistent R-peaks (peak_offsets.npy)")
    per_window = [peaks[offsets[i] : offsets[i + 1]] for i in range(len(meta))]
    return meta, art.array("ecg.npy"), per_window
