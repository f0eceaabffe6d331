"""Phase 1 of the detector benchmark (stage ``cv``): every CNM configuration x the five models,
both protocols, cross-validated with default settings; and the fold machinery the search, the
final detector and the LOSO study share (``window_data``, ``plans``, ``fit_fold``).

Phase 1 is cached per configuration, so an interrupted benchmark resumes with the
configurations it had not finished. Work runs in parallel over (configuration, model,
protocol, fold) with joblib, one torch thread per worker.
"""

from __future__ import annotations

import contextlib
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd
from joblib import Parallel, delayed

from ..cache import Artifact, ArtifactStore
from ..errors import DataError
from ..features import load_features, load_reference
from ..progress import Progress, ensure
from ..reads import stage_function
from ..settings import Settings
from ..stages import cache_params
from ..threads import released
from .protocol import PROTOCOLS, Plan, make_plan, metrics
from .settings import MODELS, validate  # noqa: F401  (validate re-exported: the stage's checks)

METRICS = ["accuracy", "f1", "precision", "recall", "roc_auc", "brier"]
LABEL = {"rnn": "RNN", "lstm": "LSTM", "gru": "GRU", "cnn_lstm": "CNN-LSTM", "ae_lstm": "AE-LSTM"}


def device(cfg: Settings) -> str:
    import torch

    want = cfg.detect.device
    if want == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    return want


# --------------------------------------------------------------------------- data
def window_data(
    hrv_art: Artifact, cfg: Settings, baseline: str | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, pd.DataFrame, list[str]]:
    """(X, y, groups, windows, features) relative to each recording's baseline
    (``detect.baseline``, or ``baseline``), after the configured feature subset and NaN policy."""
    from ..baseline import per_window, settings

    X, names, rows = load_features(hrv_art)
    wanted = cfg.detect.features
    cols = list(range(len(names)))
    if wanted:
        missing = [f for f in wanted if f not in names]
        if missing:
            raise DataError(f"{hrv_art.path}: features {', '.join(missing)} (detect.features) were not computed")
        cols = [names.index(f) for f in wanted]
        X, names = X[:, :, cols], list(wanted)
    if np.all(np.isnan(X)):
        raise DataError(
            f"configuration {hrv_art.manifest['params']['cnm']}: every feature is NaN "
            "(capsules too short for any feature?)"
        )
    base = settings(cfg)
    if baseline is not None:
        base["method"] = baseline
    if base["method"] != "none":
        C = int(json.loads(hrv_art.file("features.json").read_text())["C"])
        fs = float(cfg.data.sampling_rate)
        grids = {k: (starts, G[:, cols]) for k, (starts, G) in load_reference(hrv_art).items()}
        X = per_window(X, rows, grids, base, C, fs)
    if cfg.detect.nan_policy == "drop":
        keep = ~np.isnan(X).any(axis=(1, 2))
        X, rows = X[keep], rows[keep].reset_index(drop=True)
    if len(rows) < 10 or rows.label.nunique() < 2:
        raise DataError(
            f"configuration {hrv_art.manifest['params']['cnm']}: too few usable windows "
            f"({len(rows)}) for cross-validation"
        )
    return X, rows.label.to_numpy(), rows.subject.astype(str).to_numpy(), rows, names


def plans(y: np.ndarray, groups: np.ndarray, cfg: Settings) -> dict[str, Plan]:
    d = cfg.detect
    return {
        p: make_plan(y, groups, p, folds=d.folds, test_size=d.test_size, val_fraction=d.val_fraction, seed=cfg.seed)
        for p in PROTOCOLS
    }


# --------------------------------------------------------------------------- one fit
def fold_columns(
    X: np.ndarray, rows: pd.DataFrame, feats: list[str], train: np.ndarray, cfg: Settings
) -> list[int] | None:
    """``features.top_k``: the k best feature columns ranked on the fold's training windows only
    (``None``: every feature)."""
    k = cfg.features.top_k
    if k is None:
        return None
    from ..ranking import top_features

    return top_features(X[train], feats, rows.iloc[train].reset_index(drop=True), cfg, k)


def fit_fold(
    X: np.ndarray,
    y: np.ndarray,
    model: str,
    hp: dict,
    train,
    val,
    test,
    holdout,
    settings: dict,
    seed: int,
    columns: list[int] | None = None,
) -> dict:
    """Fit on ``train`` (early stopping on ``val``); score ``test``; predict ``holdout``. ``columns``:
    the feature subset of this fold (ranked on its training windows), or all."""
    from threadpoolctl import threadpool_limits

    from ..threads import torch_threads
    from .training import fit_scaled, predict_proba

    if columns is not None:
        X = X[:, :, columns]
    # one torch and one BLAS thread per fit: the workers are the parallelism (on a Dask worker too)
    with torch_threads(1), threadpool_limits(limits=1):
        net, scaler, hist = fit_scaled(
            X,
            y,
            model,
            hp,
            train,
            val,
            max_epochs=settings["max_epochs"],
            patience=settings["patience"],
            seed=seed,
            device=settings["device"],
        )
        p_test = predict_proba(net, scaler.transform(X[test]), settings["device"])
        p_hold = predict_proba(net, scaler.transform(X[holdout]), settings["device"])
    return {"test": metrics(y[test], p_test, settings["threshold"]), "holdout_prob": p_hold, "epochs": hist["epochs"]}


def _settings(cfg: Settings) -> dict:
    d = cfg.detect
    return {
        "max_epochs": d.max_epochs,
        "patience": d.patience,
        "threshold": d.threshold,
        "device": device(cfg),
    }


@contextlib.contextmanager
def _parallel(cfg: Settings):
    """The fits' worker pool: ``detect.backend`` (loky, or Dask on ``detect.scheduler`` / a local
    cluster), one torch and BLAS thread per fit; one process on CUDA. Every fit seeds its own
    streams, so the results are bit-identical whatever the backend (tests/test_loso.py)."""
    from ..features import execution

    if device(cfg) == "cuda":
        yield Parallel(n_jobs=1, return_as="generator")
        return
    with execution(cfg, "detect") as n:
        yield Parallel(n_jobs=n, return_as="generator")


def summarise_fits(y: np.ndarray, plan: Plan, fits: list[dict], threshold: float) -> dict:
    fold_metrics = pd.DataFrame([f["test"] for f in fits])
    out = {f"{m}_mean": float(fold_metrics[m].mean()) for m in METRICS}
    out.update({f"{m}_std": float(fold_metrics[m].std(ddof=0)) for m in METRICS})
    ensemble = np.mean([f["holdout_prob"] for f in fits], axis=0)
    out.update({f"holdout_{m}": v for m, v in metrics(y[plan.holdout], ensemble, threshold).items()})
    out["epochs_mean"] = float(np.mean([f["epochs"] for f in fits]))
    return out


def personal_fits(y: np.ndarray, plan: Plan, prob: np.ndarray) -> list[dict]:
    """The label-free personal detector's "fits" of a plan: nothing is trained, so each fold is
    its probabilities ``prob`` on the fold's test windows (its alarm line at P 0.5)."""
    held = prob[plan.holdout]
    return [{"test": metrics(y[fo.test], prob[fo.test], 0.5), "holdout_prob": held, "epochs": 0} for fo in plan.folds]


def model_hparams(cfg: Settings, model: str, phase1: bool) -> dict:
    hp = dict(cfg.detect.models[model])
    if phase1 and cfg.detect.phase1_batch_size is not None:
        hp["batch_size"] = cfg.detect.phase1_batch_size
    return hp


# --------------------------------------------------------------------------- phase 1
@stage_function("cv")
def phase1(
    cfg: Settings,
    store: ArtifactStore,
    hrv_arts: dict[str, Artifact],
    *,
    force: bool = False,
    progress: Progress | None = None,
) -> dict[str, Artifact]:
    """Every configuration x benchmark model x protocol x fold (default settings); one artefact per config."""
    validate(cfg)
    progress = ensure(progress)
    models = cfg.detect.benchmark_models
    # the whole `detect` section and the seed are in the key (pipelines/stages.py); the benchmark
    # models' phase-1 settings follow from it
    params = cache_params(cfg, "cv")
    done, pending = {}, []
    fresh = 0
    for name, art in hrv_arts.items():
        hit, new = (None, False) if force else store.lookup("cv", store.key("cv", params, {"hrv": art.key}), progress)
        fresh += new
        if hit is not None:
            done[name] = hit
        else:
            pending.append(name)
    if fresh or (done and pending):  # one status line per command
        progress.message(f"cv: {len(done)} configuration(s) cached, {len(pending)} to fit")
    store.plan_check("cv", pending)
    settings = _settings(cfg)
    for name in pending:
        t_start = time.perf_counter()
        X, y, groups, rows, feats = window_data(hrv_arts[name], cfg)
        pl = plans(y, groups, cfg)
        tasks = [(m, p, f) for m in models for p in PROTOCOLS for f in range(len(pl[p].folds))]
        cols = {
            (p, f): fold_columns(X, rows, feats, pl[p].folds[f].train, cfg)
            for p in PROTOCOLS
            for f in range(len(pl[p].folds))
        }
        results = {}
        with _parallel(cfg) as pool, progress.task(f"cv {name}: {len(tasks)} fits", total=len(tasks)) as advance:
            gen = pool(
                delayed(released(fit_fold))(
                    X,
                    y,
                    m,
                    model_hparams(cfg, m, True),
                    pl[p].folds[f].train,
                    pl[p].folds[f].val,
                    pl[p].folds[f].test,
                    pl[p].holdout,
                    settings,
                    cfg.seed + 1000 * f,
                    cols[(p, f)],
                )
                for m, p, f in tasks
            )
            for task, res in zip(tasks, gen):
                results[task] = res
                advance(1)
        # the label-free personal detector on the same windows and folds: nothing to fit, so a
        # fold's result is its result on the fold's test windows (detect/personal.py)
        personal = None
        if cfg.detect.personal.enabled:
            from .personal import window_probabilities

            personal = window_probabilities(hrv_arts[name], rows, cfg)[1]

        def build(tmp: Path, name=name, y=y, pl=pl, results=results, feats=feats, rows=rows, personal=personal) -> dict:
            fold_rows, summary, label_free = [], {}, {}
            for m in models:
                for p in PROTOCOLS:
                    fits = [results[(m, p, f)] for f in range(len(pl[p].folds))]
                    for f, r in enumerate(fits):
                        fold_rows.append(
                            {"cnm": name, "model": m, "protocol": p, "fold": f, "epochs": r["epochs"], **r["test"]}
                        )
                    summary[f"{m}/{p}"] = summarise_fits(y, pl[p], fits, settings["threshold"])
            for p in PROTOCOLS if personal is not None else ():
                fits = personal_fits(y, pl[p], personal)
                fold_rows += [
                    {"cnm": name, "model": "personal", "protocol": p, "fold": f, "epochs": 0, **r["test"]}
                    for f, r in enumerate(fits)
                ]
                label_free[p] = summarise_fits(y, pl[p], fits, 0.5)
            pd.DataFrame(fold_rows).round(6).to_csv(tmp / "folds.csv", index=False)
            (tmp / "splits.json").write_text(
                json.dumps(
                    {
                        p: {
                            "holdout": rows.window_id.iloc[pl[p].holdout].tolist(),
                            "folds": [
                                {
                                    "train": rows.window_id.iloc[fo.train].tolist(),
                                    "val": rows.window_id.iloc[fo.val].tolist(),
                                    "test": rows.window_id.iloc[fo.test].tolist(),
                                }
                                for fo in pl[p].folds
                            ],
                        }
                        for p in PROTOCOLS
                    }
                )
                + "\n"
            )
            out = {
                "cnm": name,
                "n_windows": int(len(y)),
                "features": feats,
                "results": {k: {m: round(v, 6) for m, v in s.items()} for k, s in summary.items()},
            }
            if label_free:  # apart from `results`: it is never a candidate for the final detector
                out["personal"] = {p: {m: round(v, 6) for m, v in s.items()} for p, s in label_free.items()}
            return out

        done[name] = store.publish(
            "cv", params, {"hrv": hrv_arts[name].key}, build, force=force, progress=progress, started=t_start
        )
    return {n: done[n] for n in hrv_arts}


# --------------------------------------------------------------------------- phase 2
