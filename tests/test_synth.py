import json
import warnings

import numpy as np
import pandas as pd
import pyedflib
import pytest

from conftest import tiny_config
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
    cfg2 = dict(cfg, seed=1)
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
def test_classes_separable_by_hrv_but_not_by_heart_rate(tmp_path):
    """Subject-grouped CV: mean HR alone <= 75 %, a handful of HRV features >= 80 %."""
    import neurokit2 as nk
    from sklearn.linear_model import LogisticRegression
    from sklearn.model_selection import GroupKFold, cross_val_score
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    cfg = tiny_config(subjects=8, minutes=60.0, events_per_hour=[6.0, 9.0])
    cfg["paths"]["synth_dir"] = str(tmp_path / "cohort")
    art = extract(cfg, ArtifactStore(tmp_path / "art"))
    meta, _, peaks = load_windows(art)
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for p in peaks:
            t = nk.hrv_time(p, sampling_rate=128)
            f = nk.hrv_frequency(p, sampling_rate=128)
            rows.append({"HR": 60000.0 / t.HRV_MeanNN.iloc[0], "RMSSD": t.HRV_RMSSD.iloc[0],
                         "SDNN": t.HRV_SDNN.iloc[0], "LFHF": f.HRV_LFHF.iloc[0], "HF": f.HRV_HF.iloc[0]})
    X, y, groups = pd.DataFrame(rows), meta.label.to_numpy(), meta.subject.to_numpy()
    assert len(X) >= 60 and abs(y.mean() - 0.5) < 0.05
    model = make_pipeline(StandardScaler(), LogisticRegression())
    cv = GroupKFold(n_splits=4)
    hr_only = cross_val_score(model, X[["HR"]], y, groups=groups, cv=cv).mean()
    hrv = cross_val_score(model, X, y, groups=groups, cv=cv).mean()
    print(f"HR-only accuracy {hr_only:.3f}, HRV accuracy {hrv:.3f}")
    assert hr_only <= 0.75, hr_only
    assert hrv >= 0.80, hrv
