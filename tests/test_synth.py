import json
import warnings

import numpy as np
import pandas as pd
import pyedflib
import pytest

from conftest import tiny_config
from pipelines.config import merge
from pipelines.extract import extract, load_windows
from pipelines.cache import ArtifactStore
from pipelines.synth import synthesize


def test_cohort_is_shaped_like_dddb(tiny_cohort):
    dest, cfg = tiny_cohort
    meta = json.loads((dest / "cohort.json").read_text())
    assert len(meta["subjects"]) == 3
    for sid in meta["subjects"]:
        assert len(sid) == 3 and sid[:2].isdigit() and sid[2] in "MF"
        edf = dest / f"{sid}_1.edf"
        reader = pyedflib.EdfReader(str(edf))
        try:
            labels = reader.getSignalLabels()
            assert sum(lab.startswith("EEG") for lab in labels) == 4
            assert sum(lab.startswith("EOG") for lab in labels) == 2
            assert sum("ECG" in lab for lab in labels) == 1
            assert all(reader.getSampleFrequency(i) == 128 for i in range(7))
            assert reader.getDigitalMaximum(6) == 32767 and reader.getDigitalMinimum(6) == -32768
            assert reader.file_duration == pytest.approx(30 * 60)
        finally:
            reader.close()
        ann = pyedflib.EdfReader(str(dest / f"{sid}_1_annotations.edf"))
        onsets, _, _ = ann.readAnnotations()
        ann.close()
        truth = json.loads((dest / f"{sid}_1_truth.json").read_text())
        assert np.allclose(onsets, truth["events_s"], atol=1e-3)
        peaks = np.load(dest / f"{sid}_1_rpeaks.npy")
        rr = np.diff(peaks) / 128
        assert 0.5 < np.median(rr) < 1.4 and rr.min() > 0.25


def test_same_seed_same_bytes_other_seed_differs(tmp_path):
    cfg = tiny_config(subjects=1, minutes=10.0)
    a, b = synthesize(tmp_path / "a", cfg), synthesize(tmp_path / "b", cfg)
    assert (tmp_path / "a" / "01F_1.edf").read_bytes() == (tmp_path / "b" / "01F_1.edf").read_bytes()
    cfg2 = merge(cfg, {"seed": 1}, "test")
    synthesize(tmp_path / "c", cfg2)
    edf_c = next((tmp_path / "c").glob("*_1.edf"))
    assert edf_c.read_bytes() != (tmp_path / "a" / "01F_1.edf").read_bytes()
    assert a["params_digest"] == b["params_digest"]


def test_rerun_generates_nothing_and_changed_config_regenerates(tmp_path):
    cfg = tiny_config(subjects=1, minutes=10.0)
    synthesize(tmp_path / "c", cfg)
    stamp = (tmp_path / "c" / "01F_1.edf").stat().st_mtime_ns
    synthesize(tmp_path / "c", cfg)
    assert (tmp_path / "c" / "01F_1.edf").stat().st_mtime_ns == stamp
    meta = synthesize(tmp_path / "c", tiny_config(subjects=2, minutes=10.0))
    assert len(meta["subjects"]) == 2


@pytest.mark.slow
def test_classes_overlap_as_in_real_drivers(tmp_path):
    """Across drivers (leave-one-subject-out, logistic regression on five whole-window HRV
    features): mean HR alone is near chance, the HRV features are clearly better but far from
    perfect, within a driver they separate better still, and with time-matched NSRWs the time
    in the drive tells little (bounds from benchmarks/cohort_difficulty.py on this cohort,
    with margins for its size)."""
    import neurokit2 as nk
    from sklearn.linear_model import LogisticRegression
    from sklearn.metrics import roc_auc_score
    from sklearn.model_selection import LeaveOneGroupOut, cross_val_predict
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    cfg = tiny_config(subjects=8, trials=1, minutes=90.0, events_per_hour=[6.0, 9.0])
    cfg = merge(cfg, {"paths": {"synth_dir": str(tmp_path / "cohort")}}, "test")
    art = extract(cfg, ArtifactStore(tmp_path / "art"))
    meta, _, peaks = load_windows(art)
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for p in peaks:
            t = nk.hrv_time(p, sampling_rate=128)
            f = nk.hrv_frequency(p, sampling_rate=128, normalize=False)
            rows.append({"HR": 60000.0 / t.HRV_MeanNN.iloc[0], "RMSSD": t.HRV_RMSSD.iloc[0],
                         "SDNN": t.HRV_SDNN.iloc[0], "LnHF": np.log(f.HRV_HF.iloc[0]),
                         "LFHF": np.log(f.HRV_LFHF.iloc[0])})
    X, y, groups = pd.DataFrame(rows), meta.label.to_numpy(), meta.subject.to_numpy()
    X["time"] = meta.start_s.to_numpy()
    assert len(X) >= 80 and abs(y.mean() - 0.5) < 0.05
    model = make_pipeline(StandardScaler(), LogisticRegression(max_iter=1000))

    def auc(cols):
        p = cross_val_predict(model, X[cols], y, groups=groups, cv=LeaveOneGroupOut(), method="predict_proba")[:, 1]
        per = np.mean([roc_auc_score(y[groups == g], p[groups == g]) for g in np.unique(groups)])
        return roc_auc_score(y, p), per

    hr, _ = auc(["HR"])
    hrv, hrv_within = auc(["HR", "RMSSD", "SDNN", "LnHF", "LFHF"])
    time_only, _ = auc(["time"])
    print(f"LOSO ROC-AUC: HR {hr:.3f}, HRV {hrv:.3f} (within subjects {hrv_within:.3f}), time {time_only:.3f}")
    assert hr <= 0.65, hr
    assert 0.58 <= hrv <= 0.85, hrv
    assert hrv >= hr + 0.03
    assert hrv_within >= hrv  # a driver's own baseline helps: the cross-driver problem is harder
    assert time_only <= 0.70, time_only
