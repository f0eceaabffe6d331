"""Real ECG: the first five minutes of MIT-BIH Arrhythmia Database record 100 (360 Hz, leads MLII
and V5, cardiologist-reviewed beat annotations; ODC-By 1.0, see tests/data/mitdb/LICENSE.md).
Everything else in the suite is synthetic; this checks the reader, the resampling to 128 Hz, the
R-peak detector and the HRV engine on a recording nobody generated."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import ROOT
from test_hrv import assert_matches_neurokit

RECORD = ROOT / "tests" / "data" / "mitdb" / "100_5min"
FS = 128


@pytest.fixture(scope="module")
def record():
    import wfdb

    from pipelines.data import read_recording
    from pipelines.extract import detect_rpeaks

    rec = read_recording(RECORD.with_suffix(".hea"), sampling_rate=FS, ecg_channel="MLII")
    detected, corrected = detect_rpeaks(rec.ecg, FS, "neurokit", "neurokit", True)
    ann = wfdb.rdann(str(RECORD), "atr")
    beats = np.array([s for s, sym in zip(ann.sample, ann.symbol) if sym in "NLRBAaJSVrFejnE/fQ?"])
    return rec, detected, corrected, np.round(beats * FS / ann.fs).astype(np.int64)


def test_the_reader_resamples_the_named_lead_to_128_hz(record):
    rec, *_ = record
    assert rec.sampling_rate == FS and rec.duration_s == pytest.approx(300.0)
    assert rec.ecg.size == 300 * FS
    assert 0.5 < np.percentile(rec.ecg, 99.9) - np.median(rec.ecg) < 3.0  # R waves of ~1 mV, in mV


def test_r_peaks_match_the_reference_annotations(record):
    """Sensitivity and positive predictivity at 50 ms against the 371 annotated beats. Measured:
    as detected Se 0.9973 (the one miss is the first beat, 50 ms into the record) and PPV 1.0000;
    after NeuroKit2's artefact correction (extract.correct_peaks) Se 0.968 / PPV 0.970: the
    correction moves 11 beats of this record's irregular stretches to interpolated positions,
    which the annotation counts as one miss and one false beat each (the same effect the
    README reports on the synthetic cohort's ectopic beats, larger here)."""
    from pipelines.extract import score_peaks

    _, detected, corrected, beats = record
    assert len(beats) >= 360
    for peaks, bound in ((detected, 0.995), (corrected, 0.95)):
        s = score_peaks(beats, peaks, int(round(0.05 * FS)))
        se, ppv = s["tp"] / (s["tp"] + s["fn"]), s["tp"] / (s["tp"] + s["fp"])
        assert se >= bound and ppv >= bound, s


def test_the_hrv_engine_matches_neurokit_on_real_beats(record):
    _, _, corrected, beats = record
    for peaks in (corrected, beats):
        for start_s, length_s in ((0, 40), (30, 120), (150, 120)):
            a, b = start_s * FS, (start_s + length_s) * FS
            assert_matches_neurokit(peaks[(peaks >= a) & (peaks < b)], FS)
