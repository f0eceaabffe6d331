import json

import numpy as np
import pandas as pd
import pytest
import torch

from pipelines.config import merge
from pipelines.cache import ArtifactStore
from pipelines.config import load_config
from pipelines.detect import models as M
from pipelines.detect.cv import fit_fold, plans, window_data
from pipelines.detect.settings import validate
from pipelines.detect.final import Detector, detect_recording
from pipelines.detect.protocol import PROTOCOLS, make_plan
from pipelines.errors import ConfigError, DataError, DrowsyError


@pytest.mark.parametrize("name", M.MODELS)
def test_each_model_trains_a_couple_of_epochs(world, name):
    cfg, _, hrv_arts, _ = world
    X, y, groups, _, _ = window_data(hrv_arts["C6400_N6_M72"], cfg)
    plan = plans(y, groups, cfg)["paper"]
    fold = plan.folds[0]
    hp = cfg["detect"]["models"][name]
    settings = {"max_epochs": 2, "patience": 2, "threshold": 0.5, "device": "cpu"}
    res = fit_fold(X, y, name, hp, fold.train, fold.val, fold.test, plan.holdout, settings, seed=1)
    assert res["epochs"] == 2
    assert set(res["test"]) == {"accuracy", "f1", "precision", "recall", "roc_auc", "brier"}
    p = res["holdout_prob"]
    assert p.shape == (len(plan.holdout),) and np.all((p >= 0) & (p <= 1))
    again = fit_fold(X, y, name, hp, fold.train, fold.val, fold.test, plan.holdout, settings, seed=1)
    assert np.array_equal(again["holdout_prob"], p)  # same seed, same numbers


def test_architectures_match_their_description():
    hp = {"units": 40, "layers": 3, "dropout": 0.25, "l2": 0.28, "lr": 0.002, "batch_size": 48}
    rnn = M.build_model("rnn", 27, hp)
    assert isinstance(rnn.rnn, torch.nn.RNN) and rnn.rnn.num_layers == 3 and rnn.rnn.hidden_size == 40
    assert rnn.rnn.dropout == 0.25 and rnn.head.in_features == 40
    assert float(M.l2_penalty(rnn).detach()) == pytest.approx(float((rnn.head.weight.detach() ** 2).sum()))
    ae = M.build_model("ae_lstm", 27, {**hp, "ae_weight": 0.5})
    logit, recon = ae(torch.zeros(4, 6, 27))
    assert logit.shape == (4,) and recon.shape == (4, 6, 27)
    cnn = M.build_model("cnn_lstm", 27, {**hp, "filters": 16, "kernel": 3})
    assert cnn(torch.zeros(5, 2, 27))[0].shape == (5,)  # "same" padding works for N = 2


def test_protocols_keep_training_and_test_apart(world):
    cfg, _, hrv_arts, _ = world
    _, y, groups, rows, _ = window_data(hrv_arts["C6400_N6_M72"], cfg)
    for protocol in PROTOCOLS:
        plan = make_plan(y, groups, protocol, folds=3, test_size=0.2, val_fraction=0.15, seed=0)
        for fold in plan.folds:
            parts = [set(fold.train), set(fold.val), set(fold.test), set(plan.holdout)]
            for i in range(4):
                for j in range(i + 1, 4):
                    assert not parts[i] & parts[j], f"{protocol}: a window leaks between splits"
            if protocol == "subject":
                seen = set(groups[fold.train]) | set(groups[fold.val])
                assert not seen & set(groups[fold.test]), "a subject is in training and test"
                assert not seen & set(groups[plan.holdout]), "a subject is in training and the hold-out set"
        tested = np.concatenate([f.test for f in plan.folds])
        assert np.array_equal(np.sort(tested), np.setdiff1d(np.arange(len(y)), plan.holdout))


def test_benchmark_tables_and_selection(trained):
    cfg, store, bench, _ = trained
    table = pd.read_csv(bench.file("cv_table.csv"))
    assert set(table.protocol) == set(PROTOCOLS) and len(table) == 4
    assert {"RNN_accuracy", "RNN_f1", "LSTM_d_accuracy", "AE-LSTM_d_f1"} <= set(table.columns)
    for p in PROTOCOLS:
        assert table[table.protocol == p].RNN_accuracy.is_monotonic_decreasing
    sel = json.loads(bench.file("selection.json").read_text())
    assert sel["protocol"] == "subject" and "highest mean CV F1" in sel["why"]
    # the winner has the highest mean CV F1 of every phase-1 candidate under its protocol
    cvs = [a for a in store.list("cv")]
    best_f1 = max(r["f1_mean"] for a in cvs for k, r in json.loads((a["path"] / "summary.json").read_text())
                  ["results"].items() if k.endswith("/subject"))
    assert sel["cv_f1_mean"] >= best_f1 - 1e-9
    cv = store.latest("cv")
    splits = json.loads(cv.file("splits.json").read_text())
    windows = pd.read_csv(next(iter(store.list("hrv")))["path"] / "windows.csv").set_index("window_id")
    for fold in splits["subject"]["folds"]:
        train_subjects = set(windows.loc[fold["train"] + fold["val"], "subject"])
        assert not train_subjects & set(windows.loc[fold["test"], "subject"])


def test_the_label_free_personal_detector_sits_in_the_cv_tables_on_the_same_folds_and_is_never_selected(
    trained, world
):
    """Its fold results are its results on each fold's test windows (nothing is fitted): computed
    here from its window probabilities and the artefact's own splits (on the first configuration:
    scoring every window against its reference is most of this test's time, and both
    configurations' rows come from one loop); its columns reach the CV table; the selection only
    ever names a network."""
    from pipelines import pipeline
    from pipelines.detect.cv import window_data
    from pipelines.detect.personal import window_probabilities
    from pipelines.detect.protocol import metrics

    cfg, store, bench, _ = trained
    _, _, hrv_arts, _ = world
    cv = pipeline.cv_stage(cfg, store, {"hrv": hrv_arts})  # the trained fixture's artefacts (cache hits)
    first = sorted(cv)[0]
    for name, art in cv.items():
        folds = pd.read_csv(art.file("folds.csv"))
        splits = json.loads(art.file("splits.json").read_text())
        if name == first:
            _, y, _, rows, _ = window_data(hrv_arts[name], cfg)
            prob = pd.Series(window_probabilities(hrv_arts[name], rows, cfg)[1], index=rows.window_id)
            label = pd.Series(y, index=rows.window_id)
        for p in PROTOCOLS:
            mine = folds[(folds.model == "personal") & (folds.protocol == p)].sort_values("fold")
            assert len(mine) == len(splits[p]["folds"]) and (mine.epochs == 0).all()
            for fold, row in zip(splits[p]["folds"], mine.itertuples()):
                if name != first:
                    continue
                want = metrics(label[fold["test"]].to_numpy(), prob[fold["test"]].to_numpy(), 0.5)
                assert row.f1 == pytest.approx(want["f1"], abs=1e-6)
                assert row.roc_auc == pytest.approx(want["roc_auc"], abs=1e-6)
            assert art.summary["personal"][p]["f1_mean"] == pytest.approx(mine.f1.mean(), abs=1e-6)
            assert not any(k.startswith("personal/") for k in art.summary["results"])
    table = pd.read_csv(bench.file("cv_table.csv"))
    for _, r in table.iterrows():
        got = cv[r.cnm].summary["personal"][r.protocol]["f1_mean"] - r.RNN_f1
        assert r["Personal-SPC_d_f1"] == pytest.approx(got, abs=1e-5)
    assert "Personal-SPC" in bench.file("cv_table.md").read_text()
    assert json.loads(bench.file("selection.json").read_text())["model"] in cfg.detect.benchmark_models


def test_detector_round_trips_through_its_artifact(trained):
    cfg, store, _, det_art = trained
    det = Detector(det_art)
    meta = det.meta
    hrv_art = [a for a in store.list("hrv") if json.loads((a["path"] / "features.json").read_text())["cnm"]
               == meta["cnm"]["name"]][0]

    art = store.load("hrv", hrv_art["key"])
    X, _, _, rows, feats = window_data(art, cfg)
    saved = pd.read_csv(det_art.file("holdout_predictions.csv"))
    index = rows.reset_index().set_index("window_id").loc[saved.window_id, "index"].to_numpy()
    assert np.allclose(det.predict(X[index]), saved.probability, atol=1e-6)
    reloaded = Detector(store.load("detector", det_art.key))
    assert np.array_equal(reloaded.predict(X[:20]), det.predict(X[:20]))
    det.check_features(feats, "test")
    with pytest.raises(DrowsyError, match="another feature set"):
        det.check_features(feats[::-1], "hrv artefact")


def test_detect_scores_drowsy_windows_higher(trained, world):
    cfg, _, _, det_art = trained
    root = world[3]
    det = Detector(det_art)
    path = root / "cohort" / "01F_1.edf"
    timeline, rec = detect_recording(path, det, cfg, overlap=0.9)
    assert timeline.time_s.diff().dropna().round(3).unique().tolist() == [12.0]
    ends = timeline.time_s.to_numpy()
    near = np.zeros(len(ends), bool)
    far = np.ones(len(ends), bool)
    for e in rec.events_s:
        near |= (ends >= e - 20) & (ends <= e + 5)
        far &= np.abs(ends - e) > 240
    assert near.sum() >= 3 and far.sum() >= 3
    assert timeline.probability[near].mean() > timeline.probability[far].mean()


def test_detect_rejects_a_recording_shorter_than_one_window(trained, tmp_path):
    from helpers import sine_ecg, write_edf

    cfg, _, _, det_art = trained
    write_edf(tmp_path / "s_1.edf", [sine_ecg(128, 90)], ["ECG"], 128, events=[10.0])
    with pytest.raises(DataError, match="shorter than one 120 s window"):
        detect_recording(tmp_path / "s_1.edf", Detector(det_art), cfg, overlap=0.9)


def test_detector_from_another_feature_set_is_refused(trained, tmp_path):
    import shutil

    from pipelines.cache import Artifact

    _, _, _, det_art = trained
    bad = tmp_path / "det"
    shutil.copytree(det_art.path, bad)
    meta = json.loads((bad / "detector.json").read_text())
    meta["features"] = meta["features"][:-1]
    (bad / "detector.json").write_text(json.dumps(meta))
    art = Artifact("detector", "x", bad, {"files": {"detector.json": {}, "model.pt": {}}})
    with pytest.raises(DrowsyError, match="feature set mismatch"):
        Detector(art)


def test_all_nan_configuration_is_rejected(world, tmp_path):
    cfg, _, hrv_arts, _ = world
    store = ArtifactStore(tmp_path)
    src = hrv_arts["C10240_N2_M50"]

    def build(tmp):
        X = np.load(src.file("X.npy"))
        np.save(tmp / "X.npy", np.full_like(X, np.nan))
        for name in ("features.json", "windows.csv"):
            (tmp / name).write_text((src.path / name).read_text())
        return {}

    art = store.publish("hrv", {"cnm": "C10240_N2_M50"}, {}, build)
    with pytest.raises(DataError, match="every feature is NaN"):
        window_data(art, cfg)


@pytest.mark.parametrize("key, value, needle", [
    ("dropout", -0.1, "detect.models.rnn.dropout"),
    ("units", 0, "detect.models.rnn.units"),
    ("lr", 0.0, "detect.models.rnn.lr"),
])
def test_invalid_hyperparameters_name_the_key(key, value, needle):
    cfg = load_config(None, {"detect": {"models": {"rnn": {key: value}}}})
    with pytest.raises(ConfigError, match=needle):
        validate(cfg)


def test_threshold_is_tuned_on_validation_only():
    from pipelines.detect.final import tune_threshold

    y = np.array([0, 0, 0, 1, 1, 1])
    prob = np.array([0.55, 0.6, 0.62, 0.8, 0.9, 0.95])
    t = tune_threshold(y, prob, 0.5)
    assert 0.62 < t <= 0.8  # separates the classes, which 0.5 does not
    assert tune_threshold(np.ones(4, int), prob[:4], 0.5) == 0.5


def test_detect_reads_a_real_format_wfdb_record_without_events(trained, world, tmp_path):
    """A PhysioNet-style record: 360 Hz, leads MLII and V1 (no label says ECG), a .atr file of
    *beat* labels, a name outside the DDDB pattern. detect reads it (events: none) and gives
    the timeline of the same ECG read from EDF at 128 Hz."""
    import wfdb
    from scipy import signal

    from pipelines.data import read_edf, read_recording

    cfg, _, _, det_art = trained
    det = Detector(det_art)
    edf = world[3] / "cohort" / "01F_1.edf"
    ecg = read_edf(edf).ecg[: 128 * 600]
    up = signal.resample_poly(ecg, 45, 16)  # 128 Hz -> 360 Hz
    wfdb.wrsamp("208", fs=360, units=["mV", "mV"], sig_name=["MLII", "V1"],
                p_signal=np.column_stack([up, -0.5 * up]), write_dir=str(tmp_path), fmt=["16", "16"])
    beats = np.arange(100, up.size - 100, 300)
    wfdb.wrann("208", "atr", beats, np.array(["N"] * beats.size), write_dir=str(tmp_path))
    rec = read_recording(tmp_path / "208.hea", sampling_rate=128)
    assert rec.subject == "208" and rec.channels[0] == "MLII" and rec.original_rate == 360
    assert rec.events_s.size == 0  # beat labels are not drowsiness events
    timeline, _ = detect_recording(tmp_path / "208.hea", det, cfg, overlap=0.9)
    from helpers import write_edf

    write_edf(tmp_path / "x_1.edf", [ecg], ["ECG"], 128)
    reference, _ = detect_recording(tmp_path / "x_1.edf", det, cfg, overlap=0.9)
    assert len(timeline) == len(reference) == 41
    assert np.abs(timeline.probability - reference.probability).max() < 0.02
    with pytest.raises(DataError, match="208.hea: no drowsiness events .*extract needs them"):
        read_recording(tmp_path / "208.hea", require_events=True)


def _cv(results):
    """A crafted cv artefact: only ``summary["results"]`` is read by select()."""
    from types import SimpleNamespace

    full = {}
    for key, r in results.items():
        full[key] = {"f1_mean": r[0], "f1_std": 0.01, "accuracy_mean": r[1], "roc_auc_mean": r[2], "brier_mean": r[3]}
    return SimpleNamespace(summary={"results": full})


@pytest.mark.parametrize("tie_break, cvs, expected", [
    # the highest mean F1 wins, whatever else
    ([], {"C6400_N6_M72": {"rnn/subject": (0.70, 0.9, 0.9, 0.1), "gru/subject": (0.72, 0.5, 0.5, 0.3)}},
     ("C6400_N6_M72", "gru")),
    # another protocol's better F1 does not count
    ([], {"C6400_N6_M72": {"rnn/subject": (0.70, 0.6, 0.6, 0.2), "gru/paper": (0.99, 0.9, 0.9, 0.1)}},
     ("C6400_N6_M72", "rnn")),
    # equal F1: accuracy, then the longer sequence (more capsules)
    (["accuracy", "longer_sequence"], {"C6400_N6_M72": {"rnn/subject": (0.7, 0.60, 0.5, 0.2)},
                                       "C10240_N2_M50": {"lstm/subject": (0.7, 0.65, 0.5, 0.2)}},
     ("C10240_N2_M50", "lstm")),
    (["accuracy", "longer_sequence"], {"C6400_N6_M72": {"rnn/subject": (0.7, 0.6, 0.5, 0.2)},
                                       "C10240_N2_M50": {"lstm/subject": (0.7, 0.6, 0.5, 0.2)}},
     ("C6400_N6_M72", "rnn")),
    # Brier: lower is better; ROC-AUC: higher
    (["brier"], {"C6400_N6_M72": {"rnn/subject": (0.7, 0.6, 0.5, 0.25), "gru/subject": (0.7, 0.6, 0.5, 0.20)}},
     ("C6400_N6_M72", "gru")),
    (["roc_auc"], {"C6400_N6_M72": {"rnn/subject": (0.7, 0.6, 0.61, 0.2), "gru/subject": (0.7, 0.6, 0.60, 0.2)}},
     ("C6400_N6_M72", "rnn")),
    # nothing left to break the tie: configuration, then model name
    ([], {"C6400_N6_M72": {"rnn/subject": (0.7, 0.6, 0.5, 0.2), "gru/subject": (0.7, 0.6, 0.5, 0.2)},
          "C5120_N5_M50": {"lstm/subject": (0.7, 0.6, 0.5, 0.2)}},
     ("C5120_N5_M50", "lstm")),
])
def test_select_applies_f1_then_every_tie_break(tie_break, cvs, expected):
    from pipelines.detect.benchmark import select

    cfg = load_config(None)
    cfg = merge(cfg, {"detect": {"protocol": "subject", "tie_break": tie_break}}, "test")
    sel = select(cfg, {name: _cv(res) for name, res in cvs.items()}, None)
    assert (sel["cnm"], sel["model"]) == expected
    assert (", ".join(tie_break) or "name") in sel["why"]


def test_select_takes_a_tuned_candidate_that_beats_phase_one():
    from types import SimpleNamespace

    from pipelines.detect.benchmark import select

    cfg = load_config(None)
    cfg = merge(cfg, {"detect": {"protocol": "subject", "tie_break": []}}, "test")
    space = cfg["detect"]["search"]["space"]
    tuned = {"cnm": "C6400_N6_M72", "model": "lstm", "f1_mean": 0.8, "f1_std": 0.0, "accuracy_mean": 0.5,
             **{k: v[0] for k, v in space.items()}}
    search = SimpleNamespace(summary={"best": [tuned]})
    sel = select(cfg, {"C6400_N6_M72": _cv({"rnn/subject": (0.7, 0.9, 0.9, 0.1)})}, search)
    assert sel["model"] == "lstm" and "phase 2 (tuned)" in sel["why"]
    assert {k: sel["hparams"][k] for k in space} == {k: v[0] for k, v in space.items()}


@pytest.mark.slow
def test_cv_on_loky_workers_and_on_a_dask_local_cluster_is_bit_identical_to_one_process(trained, world, tmp_path):
    """Phase 1 on two loky workers, and on Dask (a LocalCluster, as a user's cluster would be),
    gives the very files the fixture's run in one process gave: every fit seeds its own streams
    and runs on one torch / BLAS thread."""
    from dask.distributed import LocalCluster

    from pipelines.detect.cv import phase1

    cfg, store, hrv_arts, _ = world
    assert cfg.detect.n_jobs == 1
    one = {"C6400_N6_M72": hrv_arts["C6400_N6_M72"]}  # one configuration's folds: every model, every fold
    ref = phase1(cfg, store, one)  # the artefacts the trained fixture built in one process (cache hits)
    loky = phase1(merge(cfg, {"detect": {"n_jobs": 2}}, "test"), ArtifactStore(tmp_path / "loky"), one)
    with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None,
                      processes=True) as cluster:
        dask_cfg = merge(cfg, {"detect": {"backend": "dask", "scheduler": cluster.scheduler_address}}, "test")
        got = phase1(dask_cfg, ArtifactStore(tmp_path / "dask"), one)
    for other in (loky, got):
        assert other.keys() == ref.keys() == one.keys()
        for name in ref:
            assert other[name].key == ref[name].key  # the backend and worker count are not part of the artefact ...
            for f in ("folds.csv", "splits.json"):  # ... and do not change it
                assert other[name].file(f).read_bytes() == ref[name].file(f).read_bytes(), (name, f)


def test_unknown_search_strategy_and_unreachable_cv_scheduler(world, tmp_path):
    import socket

    from pipelines.detect.cv import phase1

    cfg, _, hrv_arts, _ = world
    bad = merge(cfg, {"detect": {"search": {"strategy": "hyperband"}}}, "test")
    with pytest.raises(ConfigError, match="detect.search.strategy.*grid, random or halving.*hyperband"):
        validate(bad)
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    unreachable = merge(cfg, {"detect": {"backend": "dask", "scheduler": f"tcp://127.0.0.1:{port}",
                                         "connect_timeout_s": 2.0}}, "test")
    with pytest.raises(DrowsyError, match=f"--scheduler tcp://127.0.0.1:{port}: cannot reach .* within 2 s"):
        phase1(unreachable, ArtifactStore(tmp_path), hrv_arts)


@pytest.mark.slow
def test_halving_search_prunes_by_rungs_and_keeps_the_winner_comparable(world, tmp_path):
    from pipelines.detect.cv import phase1
    from pipelines.detect.search import phase2

    cfg, store, hrv_arts, _ = world
    space = {"units": [8, 16, 32], "layers": [1, 2], "dropout": [0.2], "lr": [0.001, 0.003], "batch_size": [0]}
    search = {**cfg["detect"]["search"], "strategy": "halving", "top_k": 1, "models": ["rnn"], "max_epochs": 9,
              "space": space, "halving": {"min_epochs": 1, "factor": 3}}
    c = merge(cfg, {"detect": {"search": search}}, "test")
    cv = phase1(cfg, store, hrv_arts)
    art = phase2(c, ArtifactStore(tmp_path), hrv_arts, cv)
    rungs = pd.read_csv(art.file("halving.csv"))
    assert rungs.candidates.tolist() == [12, 4, 2] and rungs.epochs.tolist() == [1, 3, 9]
    n_folds = len(plans(*window_data(hrv_arts[art.summary["top_configurations"][0]], cfg)[1:3], cfg)["subject"].folds)
    assert art.summary["fit_epochs_budget"] == (12 * 1 + 4 * 3 + 2 * 9 + 9) * n_folds  # rungs + the winner's full CV
    assert art.summary["grid_fit_epochs_budget"] == 12 * 9 * n_folds
    best = pd.read_csv(art.file("best.csv"))
    assert len(best) == 1 and best.f1_mean.notna().all()  # the winner, cross-validated at the full budget
    assert set(best.columns) >= set(space)


def test_search_covers_the_named_configurations_besides_the_top_k(world, tmp_path):
    """detect.search.configs: the named configurations are searched besides the top_k by phase 1
    (a paper's own), each once; with top_k 0 only they are searched."""
    from pipelines.detect.cv import phase1
    from pipelines.detect.search import best_of, phase2

    cfg, store, hrv_arts, _ = world
    cv = phase1(cfg, store, hrv_arts)
    ranked = sorted(cv, key=lambda n: (-best_of(cv[n].summary["results"], "subject"), n))
    space = {"units": [8], "layers": [1], "dropout": [0.2], "lr": [0.003], "batch_size": [0]}

    def searched(top_k, names):
        search = {**cfg["detect"]["search"], "strategy": "grid", "top_k": top_k, "configs": names,
                  "models": ["rnn"], "max_epochs": 2, "space": space}
        c = merge(cfg, {"detect": {"search": search}}, "test")
        validate(c)
        art = phase2(c, ArtifactStore(tmp_path / f"{top_k}-{'-'.join(names)}"), hrv_arts, cv)
        best = pd.read_csv(art.file("best.csv"))
        assert sorted(best.cnm) == sorted(art.summary["top_configurations"])  # each searched one has its winner
        return art.summary["top_configurations"]

    assert searched(1, [ranked[1]]) == [ranked[0], ranked[1]]
    assert searched(1, [ranked[0]]) == [ranked[0]]  # named and ranked: searched once
    assert searched(0, [ranked[1]]) == [ranked[1]]


@pytest.mark.parametrize("names, needle", [
    (["C6400_N6_M7"], "unknown CNM configuration 'C6400_N6_M7'; nearest valid: C6400_N6_M72"),
    (["C5120_N5_M50"], "detect.search.configs.*configurations the sweep runs.*C5120_N5_M50"),
    ("C6400_N6_M72", "detect.search.configs' expects a list"),  # a typed setting: refused when it is set
])
def test_named_search_configurations_are_checked(names, needle):
    cfg = load_config(None)
    with pytest.raises(ConfigError, match=needle):
        validate(merge(cfg, {"detect": {"search": {"configs": names}}}, "test"))
