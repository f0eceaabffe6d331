"""The personal baseline (pipelines/baseline.py) and the label-free personal detector
(detect/personal.py): causal, label-free, invariant to the driver's own level, the same in
training and on a live stream, and bad settings refused before any work."""

import json

import numpy as np
import pandas as pd
import pytest

from helpers import sine_ecg, write_edf
from pipelines.config import merge
from pipelines import baseline
from pipelines.config import load_config
from pipelines.detect import personal
from pipelines.errors import ConfigError, DataError
from pipelines.features import load_features, load_reference

FS = 128.0


def reference_of(cfg, art):
    base = baseline.settings(cfg)
    C = int(json.loads(art.file("features.json").read_text())["C"])
    X, _, rows = load_features(art)
    return base, C, X, rows, load_reference(art)


@pytest.mark.parametrize("reference,history", [("running", None), ("running", 900.0), ("initial", None)])
def test_a_window_is_judged_only_by_capsules_that_end_before_it(world, reference, history):
    """Overwrite every reference capsule that is not allowed to inform a window (ends after the
    window starts; or outside the history; or, initial, after the calibration period) with
    garbage: the window's features do not move. Then break one allowed capsule: they do."""
    cfg, _, arts, _ = world
    base, C, X, rows, grids = reference_of(cfg, arts["C6400_N6_M72"])
    base.update(method="robust_z", reference=reference, history_s=history)
    before = baseline.per_window(X, rows, grids, base, C, FS)
    end = int(base["baseline_s"] * FS)
    for i in range(0, len(rows), 7):
        r = rows.iloc[i]
        key = (str(r.subject), int(r.trial))
        starts, G = grids[key]
        start = int(round(r.start_s * FS))
        allowed = (starts + C <= start) & ((starts + C <= end) if reference == "initial" else True)
        if history is not None:
            allowed &= starts >= start - history * FS
        assert allowed.sum() >= 3 and not (starts[allowed] + C > start).any()
        damaged = dict(grids)
        G2 = G.copy()
        G2[~allowed] = 1e6
        damaged[key] = (starts, G2)
        one = rows.iloc[[i]]
        assert np.array_equal(baseline.per_window(X[[i]], one, damaged, base, C, FS)[0], before[i])
        G3 = G.copy()
        G3[np.flatnonzero(allowed)[: allowed.sum() // 2 + 1]] += 1e3  # most of the reference moves
        damaged[key] = (starts, G3)
        assert not np.array_equal(baseline.per_window(X[[i]], one, damaged, base, C, FS)[0], before[i])


@pytest.mark.parametrize("method", ["center", "robust_z"])
def test_the_drivers_own_level_is_removed(world, method):
    """A driver whose heart runs 9 bpm-equivalent higher (and, robust_z, whose HRV swings
    2.5 x wider) looks the same relative to their own reference: what makes a threshold transfer."""
    cfg, _, arts, _ = world
    base, C, X, rows, grids = reference_of(cfg, arts["C6400_N6_M72"])
    base["method"] = method
    a = 2.5 if method == "robust_z" else 1.0
    shifted = {k: (s, a * G + 9.0) for k, (s, G) in grids.items()}
    same = baseline.per_window(X, rows, grids, base, C, FS)
    moved = baseline.per_window(a * X + 9.0, rows, shifted, base, C, FS)
    finite = np.isfinite(same)
    assert not np.allclose(X[finite], same[finite])  # it does change the features
    assert finite.mean() > 0.6 and np.array_equal(finite, np.isfinite(moved))  # NaN: a feature undefined
    if method == "robust_z":
        # features that never vary inside a reference (pNN50 of 0 throughout) are scaled by a floor
        # that follows |median|: the continuous features are what must be invariant
        names = load_features(arts["C6400_N6_M72"])[1]
        cont = [names.index(f) for f in ("HRV_MeanNN", "HRV_SDNN", "HRV_RMSSD", "HRV_MedianNN", "HR_Mean")]
        same, moved, finite = same[..., cont], moved[..., cont], finite[..., cont]
    np.testing.assert_allclose(moved[finite], same[finite], rtol=1e-3, atol=2e-3)


def test_the_monitor_calibrates_first_then_judges_against_the_stream_so_far(trained, world):
    from pipelines.detect.final import Detector
    from pipelines.monitor import CALIBRATING, DrowsinessMonitor

    cfg, _, _, det_art = trained
    det = Detector(det_art)
    assert det.meta["baseline"]["method"] != "none"
    path = sorted((world[3] / "cohort").glob("*_1.edf"))[0]
    from pipelines.data import read_edf

    rec = read_edf(path, sampling_rate=FS)
    mon = DrowsinessMonitor(det, cfg)
    ups = mon.push(rec.ecg[: int(900 * FS)]) + mon.push(rec.ecg[int(900 * FS) :]) + mon.close()
    B = det.meta["baseline"]["baseline_s"]
    calib = [u for u in ups if u.quality == CALIBRATING]
    scored = [u for u in ups if u.quality != CALIBRATING]
    assert calib and all(u.window_start_s < B and np.isnan(u.probability) and u.theta is None for u in calib)
    assert all(u.window_start_s >= B for u in scored)
    # the countdown reaches the first scored window exactly
    assert [round(u.calibrating_s, 3) for u in calib] == [round(scored[0].window_start_s - u.window_start_s, 3)
                                                          for u in calib]
    assert np.isfinite([u.probability for u in scored if u.quality == "ok"]).all()
    # the reference grid grew with the stream, never from the future
    assert mon.ref_starts.max() + mon.C <= mon.rpeaks.final_until


def test_a_recording_shorter_than_the_calibration_period_is_one_clear_line(trained, tmp_path):
    from pipelines.detect.final import Detector, detect_recording

    cfg, _, _, det_art = trained
    path = tmp_path / "short.edf"
    write_edf(path, [sine_ecg(FS, 200)], ["ECG"], int(FS))
    with pytest.raises(DataError, match=r"short.edf: recording is 200 s long; .* at least 420 s"):
        detect_recording(path, Detector(det_art), cfg, overlap=0.5)


def test_bad_baseline_settings_are_refused_when_the_config_loads(tmp_path):
    from pipelines.checks import validate_config

    for over, needle in [
        ({"extract": {"baseline_s": -5.0}}, "extract.baseline_s"),
        ({"extract": {"baseline_s": 0.0}}, "extract.baseline_s"),  # center needs a calibration period
        ({"detect": {"baseline": {"method": "zscore"}}}, "detect.baseline.method"),
        ({"detect": {"baseline": {"reference": "future"}}}, "detect.baseline.reference"),
        ({"detect": {"baseline": {"history_s": -1.0}}}, "detect.baseline.history_s"),
        ({"hrv": {"baseline_step_s": 0.0}}, "hrv.baseline_step_s"),
        ({"detect": {"personal": {"cnm": "C5120_N9_M75"}}}, "detect.personal.cnm"),
        ({"detect": {"personal": {"false_alarms_per_hour": -1.0}}}, "detect.personal.false_alarms_per_hour"),
        ({"detect": {"personal": {"false_alarms_per_hour": 180.0}}}, "detect.personal.false_alarms_per_hour"),
    ]:
        with pytest.raises(ConfigError, match=needle.replace(".", r"\.")):
            validate_config(load_config(None, over))
    # none of that is needed without a baseline
    validate_config(load_config(None, {"extract": {"baseline_s": 0.0},
                                       "detect": {"baseline": {"method": "none"}, "personal": {"enabled": False}}}))


def test_a_calibration_period_longer_than_a_recording_fails_before_any_work(cohort_copy, tmp_path):
    from pipelines.cache import ArtifactStore
    from pipelines.extract import extract

    dest, cfg = cohort_copy
    cfg = merge(cfg, {"extract": {"baseline_s": 3000.0}}, "test")  # the tiny cohort's trials: 30 min
    with pytest.raises(DataError, match=r"\.edf: recording is 1800 s long, shorter than its calibration period"):
        extract(cfg, ArtifactStore(tmp_path / "art"), dest)
    assert not (tmp_path / "art" / "extract").exists() or not any((tmp_path / "art" / "extract").iterdir())


def test_extract_places_no_window_in_the_calibration_period_and_counts_the_dews_it_drops(tiny_extracted):
    art, _, cfg, _ = tiny_extracted
    windows = pd.read_csv(art.file("windows.csv"))
    recs = pd.read_csv(art.file("recordings.csv"))
    assert (windows.start_s >= cfg["extract"]["baseline_s"]).all()
    assert "dew_inside_baseline" in recs and art.summary["dew_inside_baseline"] == recs.dew_inside_baseline.sum()
    peaks = art.array("recording_peaks.npy")
    assert art.array("recording_offsets.npy")[-1] == peaks.size == recs.beats.sum()


def test_the_personal_detector_alarms_on_a_shift_and_rarely_on_the_alert_baseline():
    rng = np.random.default_rng(3)
    mix = rng.normal(size=(4, 4))
    alert = rng.normal(size=(400, 4)) @ mix + 50.0  # correlated features around a driver's own level
    model = personal.fit(alert[:200], variance=0.9, alpha=0.05)
    fresh = alert[200:].reshape(100, 2, 4)  # unseen alert windows of 2 capsules
    shifted = fresh + np.array([3.0, -3.0, 0.0, 0.0])  # the drowsy shift
    p_alert = personal.probability(personal.score(model, fresh), 2.0)  # the line at 2 x limit_factor 1
    p_drowsy = personal.probability(personal.score(model, shifted), 2.0)
    assert (p_alert >= 0.5).mean() <= 0.15
    assert (p_drowsy >= 0.5).mean() >= 0.9
    from sklearn.metrics import roc_auc_score

    assert roc_auc_score(np.r_[np.zeros(100), np.ones(100)], np.r_[p_alert, p_drowsy]) > 0.95
    with pytest.raises(ValueError, match="too few"):
        personal.fit(alert[:2], variance=0.9, alpha=0.05)


def test_the_alarm_line_for_a_false_alarm_rate_gives_that_rate_on_alert_driving_like_the_reference():
    """Windows of three capsules (grid offsets 0, 2, 4), scored every 10 s: at 7.2 false alarms
    an hour a fresh alert window crosses the line with probability 7.2 x 10 / 3600 = 0.02; a
    reference too short to resolve the rate gives its highest window; no rate, 2 x limit_factor."""
    rng = np.random.default_rng(11)
    mix = rng.normal(size=(4, 4))
    offsets = np.array([0, 2, 4])
    ref = rng.normal(size=(3000, 4)) @ mix + 50.0  # a long alert reference
    model = personal.fit(ref, variance=0.9, alpha=0.05)
    kw = {"step_s": 10.0, "limit_factor": 1.0}
    line = personal.alarm_line(model, ref, offsets, rate=7.2, **kw)
    fresh = rng.normal(size=(40000, 4)) @ mix + 50.0
    at = np.arange(fresh.shape[0] - 4)[:, None] + offsets[None, :]
    crossed = (personal.score(model, fresh[at]) > line).mean()
    assert 0.012 <= crossed <= 0.03, crossed
    stricter = personal.alarm_line(model, ref, offsets, rate=1.8, **kw)  # one in 200: a higher line
    assert stricter > line
    short = ref[:40]  # 36 window positions < 1 / 0.02
    scores = personal.score(model, short[np.arange(36)[:, None] + offsets[None, :]])
    assert personal.alarm_line(model, short, offsets, rate=7.2, **kw) == pytest.approx(scores.max())
    assert personal.alarm_line(model, ref, offsets, rate=None, **kw) == 2.0
