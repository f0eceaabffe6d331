"""Nested leave-one-subject-out, calibration and in-fold feature selection: what may see which
windows, asserted on indices."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from conftest import tiny_config
from pipelines.cache import ArtifactStore
from pipelines.cnm import by_name
from pipelines.config import merge
from pipelines.detect import calibration as C
from pipelines.extract import extract
from pipelines.features import sweep
from pipelines.synth import synthesize

CONFIGS = ["C6400_N6_M72", "C10240_N2_M50"]


def loso_cfg(**over):
    cfg = tiny_config(subjects=4, minutes=40.0, events_per_hour=[8.0, 10.0])
    base = {"detect": {"max_epochs": 3, "patience": 2, "n_jobs": 1,
                       "loso": {"configs": CONFIGS, "models": ["rnn", "gru"], "inner_folds": 2, "bootstrap": 200}}}
    return merge(merge(cfg, base, "test"), over, "test")


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    root = tmp_path_factory.mktemp("loso")
    cfg = loso_cfg()
    synthesize(root / "cohort", cfg)
    store = ArtifactStore(root / "art")
    ext = extract(cfg, store, root / "cohort")
    return cfg, store, sweep(cfg, store, ext, by_name(CONFIGS, cfg)), root


@pytest.fixture(scope="module")
def spied(world):
    """The study run once in-process, recording every fit's indices and every calibration."""
    import pipelines.detect.cv as B
    import pipelines.detect.final as F
    import pipelines.detect.loso as L

    cfg, store, arts, _ = world
    log = {"fold": [], "detector": [], "calibration": []}
    real_fold, real_det, real_cal = B.fit_fold, F.fit_detector, F.fit_calibration

    def fold(X, y, model, hp, train, val, test, holdout, *a, **k):
        log["fold"].append((np.asarray(train), np.asarray(val), np.asarray(test)))
        return real_fold(X, y, model, hp, train, val, test, holdout, *a, **k)

    def det(X, y, groups, pool, *a, **k):
        out = real_det(X, y, groups, pool, *a, **k)
        log["detector"].append((np.asarray(pool), out["train"], out["val"]))
        return out

    def cal(y, prob, method):
        log["calibration"].append(len(y))
        return real_cal(y, prob, method)

    mp = pytest.MonkeyPatch()
    mp.setattr(L, "fit_fold", fold)
    mp.setattr(F, "fit_detector", det)
    mp.setattr(F, "fit_calibration", cal)
    try:
        art = L.nested_loso(cfg, store, arts, force=True)
    finally:
        mp.undo()
    X, y, groups, rows, _ = L.aligned(arts, cfg)
    return art, log, groups, y


def test_no_left_out_subject_reaches_its_own_selection_stopping_calibration_or_threshold(spied):
    art, log, groups, y = spied
    subjects = sorted(set(groups))
    n_cands = 2 * 2
    # two studies on the same windows: the personal baseline's, then the raw features'
    # (detect.loso.compare_baseline); each is the whole nested loop
    studies = 2
    per_study = len(log["fold"]) // studies
    for k in range(studies):
        folds = log["fold"][k * per_study : (k + 1) * per_study]
        # inner fits come in outer-subject order: each outer fold's fits touch only the other subjects
        per_outer = len(folds) // len(subjects)
        assert per_outer == n_cands * 2  # 2 inner folds x 4 candidates
        for i, s in enumerate(subjects):
            for train, val, test in folds[i * per_outer : (i + 1) * per_outer]:
                seen = np.concatenate([train, val, test])
                assert s not in set(groups[seen]), f"outer subject {s} reached its own inner selection"
                assert not set(train) & set(test) and not set(val) & set(test)
    # the outer detectors: trained, stopped, calibrated and thresholded without their subject
    assert len(log["detector"]) == studies * len(subjects) and len(log["calibration"]) == studies * len(subjects)
    per = pd.read_csv(art.file("loso_subjects.csv"))
    for s, (pool, train, val) in zip(subjects * studies, log["detector"]):
        assert s not in set(groups[pool]) and set(train) | set(val) <= set(pool)
    assert log["calibration"] == [len(v) for _, _, v in log["detector"]]  # fitted on the validation windows
    assert list(per.subject) == subjects
    assert art.summary["baseline"] != "none" and "without_baseline" in art.summary


def test_loso_reports_per_subject_scores_intervals_selection_and_optimism(spied):
    art, _, groups, y = spied
    s = art.summary
    per = pd.read_csv(art.file("loso_subjects.csv"))
    pred = pd.read_csv(art.file("loso_predictions.csv"))
    assert len(pred) == len(y) and set(pred.subject) == set(groups)  # every window scored once, out of sample
    for k in ("accuracy", "f1", "roc_auc", "brier"):
        assert s[k]["mean"] == pytest.approx(per[k].mean())
        lo, hi = s[k]["ci95"]
        assert lo <= s[k]["mean"] <= hi
    assert s["optimism_f1"]["mean"] == pytest.approx((per.inner_best_f1 - per.f1).mean())
    assert sum(r["selected"] for r in s["selection"]) == len(per)
    # the Brier score of each subject from its predictions, independently
    for r in per.itertuples():
        p = pred[pred.subject == r.subject]
        assert r.brier == pytest.approx(np.mean((p.probability - p.label) ** 2), abs=1e-5)


def test_outer_detectors_are_kept_and_loadable(spied, world):
    from pipelines.detect.final import Detector

    art, _, groups, _ = spied
    for s in sorted(set(groups)):
        det = Detector(art, f"outer_{s}.json", f"outer_{s}.pt")
        assert det.meta["outer_subject"] == s and "calibration" in det.meta


def test_bootstrap_interval_matches_a_direct_resampling():
    from pipelines.detect.loso import bootstrap_ci

    v = np.array([0.6, 0.7, 0.8, 0.9, 0.55])
    lo, hi = bootstrap_ci(v, 4000, 0)
    rng = np.random.default_rng([0, 2718])
    means = v[rng.integers(0, 5, size=(4000, 5))].mean(axis=1)
    assert (lo, hi) == pytest.approx(tuple(np.percentile(means, [2.5, 97.5])))
    assert lo < v.mean() < hi


@pytest.mark.parametrize("method", ["platt", "isotonic"])
def test_calibration_repairs_a_miscalibrated_detector_on_held_out_data(method):
    """Overconfident scores (a good ranking, probabilities pushed to 0 and 1): calibration fitted on
    one half lowers the Brier score on the other half; the ranking is unchanged (Platt)."""
    rng = np.random.default_rng(3)
    y = rng.integers(0, 2, 2000)
    z = rng.normal(0, 1, 2000) + (2 * y - 1) * 0.8
    raw = 1 / (1 + np.exp(-4 * z))  # logits 4x too large
    fit, test = slice(0, 1000), slice(1000, None)
    cal = C.fit_calibration(y[fit], raw[fit], method)
    after = C.calibrate(cal, raw[test])
    assert C.brier(y[test], after) < C.brier(y[test], raw[test]) - 0.01
    if method == "platt":
        assert 0.3 < cal["slope"] < 0.5  # the true log-odds are 1.6 z, the raw logit 4 z: slope 0.4
        from sklearn.metrics import roc_auc_score

        assert roc_auc_score(y[test], after) == pytest.approx(roc_auc_score(y[test], raw[test]), abs=1e-4)


def test_calibration_is_the_identity_without_enough_of_both_classes():
    y = np.array([1] * 30 + [0] * 3)
    assert C.fit_calibration(y, np.linspace(0.1, 0.9, 33), "platt") == {"method": "none"}
    p = np.array([0.2, 0.7])
    assert np.array_equal(C.calibrate({"method": "none"}, p), p) and np.array_equal(C.calibrate(None, p), p)


def test_reliability_rows_count_every_window():
    rng = np.random.default_rng(0)
    p, y = rng.uniform(size=500), rng.integers(0, 2, 500)
    rows = C.reliability(y, p, bins=10)
    assert sum(r["windows"] for r in rows) == 500
    r0 = rows[0]
    m = p < 0.1
    assert r0["mean_predicted"] == pytest.approx(p[m].mean()) and r0["observed"] == pytest.approx(y[m].mean())


def test_top_k_features_are_ranked_on_training_windows_only(world, monkeypatch):
    """features.top_k: every fold's ranking sees only that fold's training windows (never its
    validation, test or hold-out windows), and the fold trains on exactly those k features."""
    import pipelines.detect.cv as B
    import pipelines.ranking as R

    cfg, store, arts, _ = world
    cfg = merge(cfg, {"features": {"top_k": 3, "rf_trees": 20, "permutation_repeats": 1, "folds": 2},
                      "detect": {"benchmark_models": ["rnn"]}}, "test")
    ranked, trained = [], []
    real_top, real_fit = R.top_features, B.fit_fold

    def top(X, names, windows, c, k):
        ranked.append(set(windows.window_id))
        return real_top(X, names, windows, c, k)

    def fit(X, y, model, hp, train, val, test, holdout, settings, seed, columns=None):
        trained.append((columns, set(train), set(val), set(test), set(holdout)))
        return real_fit(X, y, model, hp, train, val, test, holdout, settings, seed, columns)

    monkeypatch.setattr(R, "top_features", top)
    monkeypatch.setattr(B, "fit_fold", fit)
    X, y, groups, rows, feats = B.window_data(arts["C6400_N6_M72"], cfg)
    pl = B.plans(y, groups, cfg)
    for p in pl.values():
        for fo in p.folds:
            cols = B.fold_columns(X, rows, feats, fo.train, cfg)
            assert len(cols) == 3
            ids = ranked[-1]
            assert ids == set(rows.window_id.iloc[fo.train])
            for other in (fo.val, fo.test, p.holdout):
                assert not ids & set(rows.window_id.iloc[other])
    B.phase1(cfg, ArtifactStore(store.root.parent / "topk"), {"C6400_N6_M72": arts["C6400_N6_M72"]})
    assert trained and all(c is not None and len(c) == 3 for c, *_ in trained)


@pytest.mark.slow
def test_time_matched_nsrws_follow_the_dews_through_the_drive(tmp_path):
    """extract.nsrw_time_matched: each DEW's NSRW is the usable slot nearest to it, so the NSRWs'
    time in the drive follows the DEWs' (presses come late in the drive; NSRWs anywhere do not)."""
    from pipelines.extract import load_windows

    cfg = tiny_config(subjects=2, trials=1, minutes=100.0, events_per_hour=[6.0, 8.0])
    synthesize(tmp_path / "cohort", cfg)

    def windows(matched: bool) -> pd.DataFrame:
        c = merge(cfg, {"extract": {"nsrw_time_matched": matched}}, "test")
        return load_windows(extract(c, ArtifactStore(tmp_path / f"art-{matched}"), tmp_path / "cohort"))[0]

    def nearest(meta: pd.DataFrame) -> float:
        d = []
        for _, g in meta.groupby(["subject", "trial"]):
            dew, nsrw = g[g.label == 1].start_s.to_numpy(), g[g.label == 0].start_s.to_numpy()
            d += [np.min(np.abs(nsrw - t)) for t in dew]
        return float(np.mean(d))

    matched, anywhere = windows(True), windows(False)
    assert (matched.label == 0).sum() == (anywhere.label == 0).sum()  # the same balance either way
    assert nearest(matched) < nearest(anywhere)
    gap = abs(matched[matched.label == 1].start_s.mean() - matched[matched.label == 0].start_s.mean())
    gap_any = abs(anywhere[anywhere.label == 1].start_s.mean() - anywhere[anywhere.label == 0].start_s.mean())
    assert gap < gap_any


@pytest.mark.parametrize("yaml_text, needle", [
    ("detect:\n  outer: sometimes\n", "detect.outer"),
    ("features:\n  top_k: 0\n", "features.top_k"),
    ("features:\n  top_k: 99\n", "features.top_k"),
    ("detect:\n  calibration: magic\n", "detect.calibration"),
    ("detect:\n  loso:\n    configs: [C1_N1_M1]\n", "unknown CNM configuration"),
    ("detect:\n  loso:\n    inner_folds: 1\n", "detect.loso.inner_folds"),
    ("synth:\n  subjects: 2\n", "at least 3 subjects"),
])
def test_bad_detection_settings_fail_in_one_line_before_any_work(tmp_path, yaml_text, needle):
    from typer.testing import CliRunner

    from drowsycli.main import app

    profile = tmp_path / "p.yaml"
    profile.write_text(yaml_text + f"paths:\n  synth_dir: {tmp_path / 'cohort'}\n  dddb_dir: {tmp_path / 'none'}\n")
    res = CliRunner().invoke(app, ["--config", str(profile), "--artifacts", str(tmp_path / "art"), "sweep-configs"])
    assert res.exit_code == 2, res.output
    assert needle in res.output and len(res.output.strip().splitlines()) == 1 and "Traceback" not in res.output
    assert not (tmp_path / "cohort").exists() and not (tmp_path / "art").exists()
