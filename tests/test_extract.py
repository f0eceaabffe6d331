import json

import numpy as np
import pandas as pd
import pytest

from pipelines.config import load_config, merge
from pipelines import windows as W
from pipelines.cache import ArtifactStore
from pipelines.data import read_edf
from pipelines.extract import extract, load_windows
from helpers import write_edf


def test_dew_selection_keeps_events_two_minutes_after_previous_kept():
    events = np.array([100.0, 200.0, 260.0, 330.0, 700.0])
    dews, outside = W.select_dews(events, 1000.0, 120.0, "end", 120.0)
    # 100 is too early for a full window (counted as outside), 200 is <120 s after 100 (dropped),
    # 260 is kept (160 s after 100), 330 is 70 s after 260 (dropped), 700 kept
    assert outside == 1
    assert [w.event_s for w in dews] == [260.0, 700.0]
    assert [w.start_s for w in dews] == [140.0, 580.0]
    centred, _ = W.select_dews(np.array([500.0]), 1000.0, 120.0, "center", 120.0)
    assert centred[0].start_s == 440.0


def test_nsrw_candidates_avoid_every_forbidden_interval():
    events = np.array([300.0, 800.0])
    dews, _ = W.select_dews(events, 1200.0, 120.0, "end", 120.0)
    forbidden = W.forbidden_intervals(events, dews, 120.0, 60.0)
    # forbidden: [120, 360] and [620, 860]; free: [0, 120] (1 slot), [360, 620] (2), [860, 1200] (2)
    assert W.free_stretches(1200.0, forbidden) == [(0.0, 120.0), (360.0, 620.0), (860.0, 1200.0)]
    slots = W.nsrw_slots(1200.0, 120.0, forbidden, np.random.default_rng(0))
    assert slots.size == 5 and 0.0 in slots
    for s in slots:
        for lo, hi in forbidden:
            assert s + 120.0 <= lo or s >= hi
    ordered = np.sort(slots)
    assert np.all(np.diff(ordered) >= 120.0)
    other = W.nsrw_slots(1200.0, 120.0, forbidden, np.random.default_rng(1))
    assert not np.allclose(np.sort(other), ordered)  # positions depend on the seed
    assert W.overlaps(0.0, 100.0, 120.0) and not W.overlaps(0.0, 120.0, 120.0)


def test_window_quality_reasons():
    rej = load_config(None, {"extract": {"reject": {"min_beats": 60, "min_rr_s": 0.3, "max_rr_s": 2.0,
                                                   "max_bad_rr_fraction": 0.05, "flat_mv": 0.02}}}).extract.reject
    good = np.arange(0, 15360, 128)
    ecg = np.sin(np.arange(15360) / 10)
    assert W.window_quality(ecg, good, 128, rej) is None
    assert W.window_quality(ecg * 0, good, 128, rej) == "flat_line"
    assert W.window_quality(ecg, good[:30], 128, rej) == "too_few_beats"
    bad = np.sort(np.concatenate([good, good[:20] + 10]))  # 20 RR intervals of 78 ms
    assert W.window_quality(ecg, bad, 128, rej) == "impossible_rr"


@pytest.fixture(scope="module")
def extracted(tiny_extracted):
    return tiny_extracted


def test_windows_are_disjoint_balanced_and_aligned(extracted):
    art, _, cfg, dest = extracted
    meta, ecg, peaks = load_windows(art)
    L = 120.0
    recs = pd.read_csv(art.file("recordings.csv")).set_index(["subject", "trial"])
    assert ecg.shape == (len(meta), 15360) and ecg.dtype == np.float32
    # no window starts inside the calibration period (the personal baseline's reference)
    assert cfg["extract"]["baseline_s"] > 0 and (meta.start_s >= cfg["extract"]["baseline_s"]).all()
    for (subject, trial), grp in meta.groupby(["subject", "trial"]):
        truth = json.loads((dest / f"{subject}_{trial}_truth.json").read_text())
        events = np.array(truth["events_s"])
        dew, nsrw = grp[grp.label == 1], grp[grp.label == 0]
        # one NSRW per DEW where the recording has room (the shortfall is counted, not hidden)
        assert len(dew) > 0 and len(nsrw) + recs.loc[(subject, trial), "nsrw_shortfall"] == len(dew)
        for _, d in dew.iterrows():  # default alignment: the window ends at the press
            assert d.start_s + L == pytest.approx(d.event_s)
        for _, n in nsrw.iterrows():
            for _, d in dew.iterrows():
                assert not W.overlaps(n.start_s, d.start_s, L), "DEW and NSRW intersect"
            inside = (events >= n.start_s - cfg["extract"]["nsrw_guard_s"]) & \
                     (events <= n.start_s + L + L + cfg["extract"]["nsrw_guard_s"])
            assert not inside.any(), "NSRW too close to an event"
        kept = dew.event_s.sort_values().to_numpy()
        assert np.all(np.diff(kept) >= 120.0)
    for p in peaks:
        assert p.min() >= 0 and p.max() < 15360 and np.all(np.diff(p) > 0)


def test_rpeak_detection_scores_against_ground_truth(extracted):
    s = extracted[0].summary
    assert s["rpeaks_detected"]["sensitivity"] >= 0.995
    assert s["rpeaks_detected"]["ppv"] >= 0.995
    assert s["rpeaks_corrected"]["tp"] > 0
    assert set(s["per_subject"]) == {"01F", "02F", "03F"}


def test_rerun_hits_cache_and_force_is_byte_identical(extracted):
    """... and the forced rebuild runs on two worker processes: the worker count is not part of
    the key and does not change a byte (the fixture extracted in this process)."""
    art, store, cfg, dest = extracted
    again = extract(cfg, store, dest)
    assert again.cached and again.path == art.path
    before = {k: v["sha256"] for k, v in art.manifest["files"].items()}
    assert cfg.extract.n_jobs == 1
    forced = extract(merge(cfg, {"extract": {"n_jobs": 2}}, "test"), store, dest, force=True)
    assert forced.key == art.key
    after = {k: v["sha256"] for k, v in forced.manifest["files"].items()}
    assert before == after


def test_changed_parameter_gives_windows_that_honour_it(extracted):
    """A new nsrw_guard_s gives a new artefact whose normal windows keep the new guard from every
    press and every drowsy window (and the old artefact stays)."""
    from pipelines.data import read_edf

    art, store, cfg, dest = extracted

    def closest(a, guard):
        meta = load_windows(a)[0]
        nearest = []
        for rec, w in meta.groupby("recording"):
            events = read_edf(dest / rec).events_s
            dews = w[w.label == 1].start_s.to_numpy()
            for s in w[w.label == 0].start_s:
                e, d = s + 120.0, events
                # distance from the NSRW [s, e] to each press and to each DEW [ds, ds + 120]
                to_events = np.maximum(0, np.maximum(d - e, s - d))
                to_dews = np.maximum(0, np.maximum(dews - e, s - (dews + 120.0)))
                nearest.append(min(to_events.min(initial=np.inf), to_dews.min(initial=np.inf)))
        return min(nearest)

    assert closest(art, cfg["extract"]["nsrw_guard_s"]) >= cfg["extract"]["nsrw_guard_s"]
    other = merge(cfg, {"extract": {"nsrw_guard_s": 240.0}}, "test")
    art2 = extract(other, store, dest)
    assert art2.key != art.key and art.path.exists()
    assert closest(art2, 240.0) >= 240.0 > closest(art, 60.0)  # the wider guard moved some windows


def test_unusable_window_is_rejected_with_reason(cohort_copy, tmp_path):
    dest, cfg = cohort_copy
    rec = read_edf(dest / "01F_1.edf")
    first = rec.events_s[rec.events_s > 130][0]
    ecg = rec.ecg.copy()
    ecg[int((first - 125) * 128): int((first + 5) * 128)] = 0.0  # electrode off: a flat line
    for f in dest.glob("01F_1*"):
        if f.name != "01F_1_annotations.edf":
            f.unlink()
    write_edf(dest / "01F_1.edf", [ecg], ["ECG"], 128)
    art = extract(cfg, ArtifactStore(tmp_path / "art"), dest)
    s = art.summary
    assert s["rejected"].get("flat_line", 0) >= 1
    assert s["per_subject"]["01F"]["rejected"]["flat_line"] >= 1
    rejected = pd.read_csv(art.file("rejected.csv"))
    assert "flat_line" in set(rejected.reason)
    assert "rpeaks_detected" in s  # the other recordings still have ground truth
