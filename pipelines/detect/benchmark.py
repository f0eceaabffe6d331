"""``drowsy sweep-configs``: every CNM configuration x the five models, both protocols, then a
hyperparameter search on the best configurations, then the selection of the final
(model, configuration).

Phase 1 is cached per configuration (stage ``cv``), so an interrupted benchmark
resumes with the configurations it had not finished; phase 2 (stage ``search``)
and the tables (stage ``benchmark``) are cached on top. Work runs in parallel over
(configuration, model, protocol, fold) with joblib, one torch thread per worker.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd
from joblib import Parallel, delayed

from ..cache import Artifact, ArtifactStore
from ..config import digest
from ..errors import DataError
from ..features import load_features, load_reference
from ..progress import Progress, ensure
from ..stages import cache_params, stage_function
from ..threads import released
from .protocol import PROTOCOLS, Plan, make_plan, metrics
from .settings import MODELS, validate  # noqa: F401  (validate re-exported: the stage's checks)

METRICS = ["accuracy", "f1", "precision", "recall", "roc_auc", "brier"]
LABEL = {"rnn": "RNN", "lstm": "LSTM", "gru": "GRU", "cnn_lstm": "CNN-LSTM", "ae_lstm": "AE-LSTM"}


def device(cfg: dict) -> str:
    import torch

    want = cfg["detect"]["device"]
    if want == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    return want


# --------------------------------------------------------------------------- data
def window_data(
    hrv_art: Artifact, cfg: dict, baseline: str | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, pd.DataFrame, list[str]]:
    """(X, y, groups, windows, features) relative to each recording's baseline
    (``detect.baseline``, or ``baseline``), after the configured feature subset and NaN policy."""
    from ..baseline import per_window, settings

    X, names, rows = load_features(hrv_art)
    wanted = cfg["detect"]["features"]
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
        fs = float(cfg["data"]["sampling_rate"])
        grids = {k: (starts, G[:, cols]) for k, (starts, G) in load_reference(hrv_art).items()}
        X = per_window(X, rows, grids, base, C, fs)
    if cfg["detect"]["nan_policy"] == "drop":
        keep = ~np.isnan(X).any(axis=(1, 2))
        X, rows = X[keep], rows[keep].reset_index(drop=True)
    if len(rows) < 10 or rows.label.nunique() < 2:
        raise DataError(
            f"configuration {hrv_art.manifest['params']['cnm']}: too few usable windows "
            f"({len(rows)}) for cross-validation"
        )
    return X, rows.label.to_numpy(), rows.subject.astype(str).to_numpy(), rows, names


def plans(y: np.ndarray, groups: np.ndarray, cfg: dict) -> dict[str, Plan]:
    d = cfg["detect"]
    return {
        p: make_plan(
            y, groups, p, folds=d["folds"], test_size=d["test_size"], val_fraction=d["val_fraction"], seed=cfg["seed"]
        )
        for p in PROTOCOLS
    }


# --------------------------------------------------------------------------- one fit
def fold_columns(X: np.ndarray, rows: pd.DataFrame, feats: list[str], train: np.ndarray, cfg: dict) -> list[int] | None:
    """``features.top_k``: the k best feature columns ranked on the fold's training windows only
    (``None``: every feature)."""
    k = cfg["features"]["top_k"]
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


def _settings(cfg: dict) -> dict:
    d = cfg["detect"]
    return {
        "max_epochs": d["max_epochs"],
        "patience": d["patience"],
        "threshold": d["threshold"],
        "device": device(cfg),
    }


@contextlib.contextmanager
def _parallel(cfg: dict):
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


def model_hparams(cfg: dict, model: str, phase1: bool) -> dict:
    hp = dict(cfg["detect"]["models"][model])
    if phase1 and cfg["detect"]["phase1_batch_size"] is not None:
        hp["batch_size"] = cfg["detect"]["phase1_batch_size"]
    return hp


# --------------------------------------------------------------------------- phase 1
@stage_function("cv")
def phase1(
    cfg: dict,
    store: ArtifactStore,
    hrv_arts: dict[str, Artifact],
    *,
    force: bool = False,
    progress: Progress | None = None,
) -> dict[str, Artifact]:
    """Every configuration x benchmark model x protocol x fold (default settings); one artefact per config."""
    validate(cfg)
    progress = ensure(progress)
    models = cfg["detect"]["benchmark_models"]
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
                    cfg["seed"] + 1000 * f,
                    cols[(p, f)],
                )
                for m, p, f in tasks
            )
            for task, res in zip(tasks, gen):
                results[task] = res
                advance(1)

        def build(tmp: Path, name=name, y=y, pl=pl, results=results, feats=feats, rows=rows) -> dict:
            fold_rows, summary = [], {}
            for m in models:
                for p in PROTOCOLS:
                    fits = [results[(m, p, f)] for f in range(len(pl[p].folds))]
                    for f, r in enumerate(fits):
                        fold_rows.append(
                            {"cnm": name, "model": m, "protocol": p, "fold": f, "epochs": r["epochs"], **r["test"]}
                        )
                    summary[f"{m}/{p}"] = summarise_fits(y, pl[p], fits, settings["threshold"])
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
            return {
                "cnm": name,
                "n_windows": int(len(y)),
                "features": feats,
                "results": {k: {m: round(v, 6) for m, v in s.items()} for k, s in summary.items()},
            }

        done[name] = store.publish(
            "cv", params, {"hrv": hrv_arts[name].key}, build, force=force, progress=progress, started=t_start
        )
    return {n: done[n] for n in hrv_arts}


# --------------------------------------------------------------------------- phase 2
def candidates(cfg: dict) -> list[dict]:
    s = cfg["detect"]["search"]
    keys = sorted(s["space"])
    grid = [dict(zip(keys, combo)) for combo in itertools.product(*(s["space"][k] for k in keys))]
    if s["strategy"] == "grid" or s["budget"] >= len(grid):
        return grid
    rng = np.random.default_rng([cfg["seed"], 4242])
    return [grid[i] for i in sorted(rng.choice(len(grid), size=s["budget"], replace=False))]


def best_of(results: dict, protocol: str, metric: str = "f1") -> float:
    return max(v[f"{metric}_mean"] for k, v in results.items() if k.endswith(f"/{protocol}"))


class _FoldFit:
    """scikit-learn's estimator protocol around ``fit_fold``, so that scikit-learn's successive
    halving (``HalvingGridSearchCV``) schedules the search: ``X`` holds window indices; the
    training rows of a split identify its fold (train / early-stopping validation / test and its
    feature columns); ``max_epochs`` is the resource the halving grows rung by rung."""

    _estimator_type = "classifier"

    def __init__(self, context=None, max_epochs=40, **hp):
        self.context = context
        self.max_epochs = max_epochs
        self.hp = hp

    def get_params(self, deep=True):
        return {"context": self.context, "max_epochs": self.max_epochs, **self.hp}

    def set_params(self, **params):
        for k, v in params.items():
            if k in ("context", "max_epochs"):
                setattr(self, k, v)
            else:
                self.hp[k] = v
        return self

    def __sklearn_clone__(self):
        return _FoldFit(self.context, self.max_epochs, **dict(self.hp))

    def __sklearn_tags__(self):
        from sklearn.utils import Tags, TargetTags

        return Tags(estimator_type="classifier", target_tags=TargetTags(required=True))

    def fit(self, Xi, y=None):
        c = self.context
        fold = c["by_train"][Xi[:, 0].tobytes()]
        tr, va, te, cols, f = c["folds"][fold]
        hp = {**c["base_hp"], **self.hp}
        settings = dict(c["settings"], max_epochs=int(self.max_epochs))
        seed = c["seed"] + 1000 * f
        res = released(fit_fold)(c["X"], c["y"], c["model"], hp, tr, va, te, c["holdout"], settings, seed, cols)
        self.test_ = te
        self.f1_ = float(res["test"]["f1"])
        return self

    def score(self, Xi, y=None):
        assert np.array_equal(np.sort(Xi[:, 0]), np.sort(self.test_)), "scored on another split than fitted"
        return self.f1_


def halving_search(X, y, model: str, base_hp: dict, plan, cols, settings: dict, seed: int, cfg: dict, n_jobs: int):
    """Successive halving over the search space (scikit-learn's ``HalvingGridSearchCV``): every
    candidate on ``min_epochs``, the best 1/``factor`` on ``factor`` x more, ..., up to
    ``max_epochs``; ranked by mean CV F1 under the selection protocol. Returns the scikit-learn
    object (``cv_results_``, ``n_candidates_``, ``n_resources_``)."""
    from sklearn.experimental import enable_halving_search_cv  # noqa: F401
    from sklearn.model_selection import HalvingGridSearchCV

    s = cfg["detect"]["search"]
    h = s["halving"]
    pool = np.unique(np.concatenate([np.r_[fo.train, fo.val, fo.test] for fo in plan.folds]))
    pos = {int(w): i for i, w in enumerate(pool)}
    folds, by_train, splits = [], {}, []
    for f, fo in enumerate(plan.folds):
        fit_rows = np.sort(np.r_[fo.train, fo.val])
        by_train[fit_rows.astype(pool.dtype).tobytes()] = f
        folds.append((fo.train, fo.val, fo.test, cols[f], f))
        splits.append((np.array([pos[int(w)] for w in fit_rows]), np.array([pos[int(w)] for w in np.sort(fo.test)])))
    context = {
        "X": X,
        "y": y,
        "model": model,
        "base_hp": base_hp,
        "folds": folds,
        "by_train": by_train,
        "holdout": plan.holdout,
        "settings": settings,
        "seed": seed,
    }
    grid = {k: list(v) for k, v in s["space"].items()}
    search = HalvingGridSearchCV(
        _FoldFit(context, max_epochs=s["max_epochs"]),
        grid,
        resource="max_epochs",
        min_resources=h["min_epochs"],
        max_resources=s["max_epochs"],
        factor=h["factor"],
        cv=splits,
        refit=False,
        return_train_score=False,  # the train rows hold the early-stopping split: never scored
        n_jobs=n_jobs,
        error_score="raise",
    )
    search.fit(pool.reshape(-1, 1), y[pool])
    return search


@stage_function("search")
def phase2(
    cfg: dict,
    store: ArtifactStore,
    hrv_arts: dict[str, Artifact],
    cv_arts: dict[str, Artifact],
    *,
    force: bool = False,
    progress: Progress | None = None,
) -> Artifact:
    """Hyperparameter search for the search models (selection protocol) on the top-k
    configurations by phase 1 and on those ``detect.search.configs`` names."""
    progress = ensure(progress)
    d, s = cfg["detect"], cfg["detect"]["search"]
    protocol = d["protocol"]
    ranked = sorted(cv_arts, key=lambda n: (-best_of(cv_arts[n].summary["results"], protocol), n))
    top = ranked[: s["top_k"]]
    top += [n for n in s["configs"] if n not in top]
    cands = candidates(cfg)
    # the configuration's ranking comes from the cv artefacts (inputs); the settings are the
    # declared `detect` section
    params = cache_params(cfg, "search", top=top)
    inputs = {n: cv_arts[n].key for n in top}
    settings = dict(_settings(cfg), max_epochs=s["max_epochs"])
    params["max_epochs"] = s["max_epochs"]

    def build(tmp: Path) -> dict:
        rows = []
        budget = {"fit_epochs": 0, "grid_fit_epochs": 0}  # upper bounds (early stopping may end fits sooner)
        rungs = []
        grid_size = len(candidates(dict(cfg, detect=dict(d, search=dict(s, strategy="grid")))))
        for name in top:
            X, y, groups, wrows, feats = window_data(hrv_arts[name], cfg)
            plan = plans(y, groups, cfg)[protocol]
            cols = [fold_columns(X, wrows, feats, fo.train, cfg) for fo in plan.folds]
            n_folds = len(plan.folds)
            budget["grid_fit_epochs"] += grid_size * len(s["models"]) * n_folds * s["max_epochs"]
            model_cands = {m: cands for m in s["models"]}
            if s["strategy"] == "halving":
                # scikit-learn's successive halving picks one candidate per model; it is then
                # cross-validated at the full budget like every grid candidate (comparable rows)
                for m in s["models"]:
                    with _parallel(cfg) as pool, progress.task(f"search {name} {m}: halving", total=1) as done:
                        hs = halving_search(
                            X, y, m, d["models"][m], plan, cols, settings, cfg["seed"], cfg, pool.n_jobs
                        )
                        done(1)
                    for i, (n_c, n_r) in enumerate(zip(hs.n_candidates_, hs.n_resources_)):
                        budget["fit_epochs"] += int(n_c) * n_folds * int(n_r)
                        rungs.append({"cnm": name, "model": m, "rung": i, "candidates": int(n_c), "epochs": int(n_r)})
                    winner = {k: v for k, v in hs.best_params_.items() if k in s["space"]}
                    model_cands[m] = [winner]
                    budget["fit_epochs"] += n_folds * s["max_epochs"]
            tasks = [(m, c, f) for m in s["models"] for c in range(len(model_cands[m])) for f in range(n_folds)]
            hps = {
                (m, c): {**d["models"][m], **model_cands[m][c]} for m in s["models"] for c in range(len(model_cands[m]))
            }
            if s["strategy"] != "halving":
                budget["fit_epochs"] += len(tasks) * s["max_epochs"]
            fits: dict = {}
            with (
                _parallel(cfg) as pool,
                progress.task(f"search {name}: {len(tasks)} fits", total=len(tasks)) as advance,
            ):
                gen = pool(
                    delayed(released(fit_fold))(
                        X,
                        y,
                        m,
                        hps[(m, c)],
                        plan.folds[f].train,
                        plan.folds[f].val,
                        plan.folds[f].test,
                        plan.holdout,
                        settings,
                        cfg["seed"] + 1000 * f,
                        cols[f],
                    )
                    for m, c, f in tasks
                )
                for task, res in zip(tasks, gen):
                    fits[task] = res
                    advance(1)
            for m in s["models"]:
                for c in range(len(model_cands[m])):
                    summ = summarise_fits(
                        y, plan, [fits[(m, c, f)] for f in range(len(plan.folds))], settings["threshold"]
                    )
                    rows.append(
                        {
                            "cnm": name,
                            "model": m,
                            "candidate": c,
                            **model_cands[m][c],
                            **{k: round(v, 6) for k, v in summ.items()},
                        }
                    )
        table = pd.DataFrame(rows)
        table.to_csv(tmp / "search.csv", index=False)
        best = (
            table.sort_values(["f1_mean", "accuracy_mean"], ascending=False)
            .groupby(["cnm", "model"], sort=True)
            .head(1)
            .sort_values(["model", "cnm"])
        )
        best.to_csv(tmp / "best.csv", index=False)
        if rungs:
            pd.DataFrame(rungs).to_csv(tmp / "halving.csv", index=False)
        return {
            "top_configurations": top,
            "strategy": s["strategy"],
            "fit_epochs_budget": budget["fit_epochs"],
            "grid_fit_epochs_budget": budget["grid_fit_epochs"],
            "candidates": len(cands),
            "protocol": protocol,
            "best": best.to_dict(orient="records"),
        }

    return store.publish("search", params, inputs, build, force=force, progress=progress)


# --------------------------------------------------------------------------- selection and tables
def select(cfg: dict, cv_arts: dict[str, Artifact], search_art: Artifact | None) -> dict:
    """The (model, configuration, hyperparameters) with the highest mean CV F1 under the protocol."""
    protocol = cfg["detect"]["protocol"]
    rows = []
    for name, art in cv_arts.items():
        n_caps = int(name.split("_N")[1].split("_")[0])
        for key, res in art.summary["results"].items():
            m, p = key.split("/")
            if p == protocol:
                rows.append(
                    {
                        "cnm": name,
                        "model": m,
                        "hparams": model_hparams(cfg, m, False),
                        "N": n_caps,
                        "source": "phase 1 (default settings)",
                        **res,
                    }
                )
    if search_art is not None:
        for b in search_art.summary["best"]:
            hp = {**cfg["detect"]["models"][b["model"]], **{k: b[k] for k in cfg["detect"]["search"]["space"]}}
            rows.append(
                {
                    "cnm": b["cnm"],
                    "model": b["model"],
                    "hparams": hp,
                    "N": int(b["cnm"].split("_N")[1].split("_")[0]),
                    "source": "phase 2 (tuned)",
                    **{
                        k: v
                        for k, v in b.items()
                        if k.endswith("_mean") or k.endswith("_std") or k.startswith("holdout_")
                    },
                }
            )
    table = pd.DataFrame(rows)
    keys, ascending = ["f1_mean"], [False]
    for tb in cfg["detect"]["tie_break"]:
        col = {"accuracy": "accuracy_mean", "roc_auc": "roc_auc_mean", "brier": "brier_mean", "longer_sequence": "N"}[
            tb
        ]
        keys.append(col)
        ascending.append(tb == "brier")
    best = table.sort_values(keys + ["cnm", "model"], ascending=ascending + [True, True]).iloc[0]
    why = (
        f"highest mean CV F1 under the {protocol} protocol ({best.f1_mean:.3f} ± {best.f1_std:.3f}); "
        f"ties broken by {', '.join(cfg['detect']['tie_break']) or 'name'}; {best.source}"
    )
    hp = {k: (v.item() if hasattr(v, "item") else v) for k, v in dict(best.hparams).items()}
    return {
        "cnm": best.cnm,
        "model": best.model,
        "hparams": hp,
        "protocol": protocol,
        "why": why,
        "cv_f1_mean": float(best.f1_mean),
        "cv_accuracy_mean": float(best.accuracy_mean),
    }


def cv_table(cv_arts: dict[str, Artifact], models: list[str]) -> pd.DataFrame:
    rows = []
    for name, art in cv_arts.items():
        res = art.summary["results"]
        for p in PROTOCOLS:
            base = res[f"rnn/{p}"] if f"rnn/{p}" in res else res[f"{models[0]}/{p}"]
            row = {"cnm": name, "protocol": p, "RNN_accuracy": base["accuracy_mean"], "RNN_f1": base["f1_mean"]}
            for m in models:
                if m == "rnn":
                    continue
                row[f"{LABEL[m]}_d_accuracy"] = res[f"{m}/{p}"]["accuracy_mean"] - base["accuracy_mean"]
                row[f"{LABEL[m]}_d_f1"] = res[f"{m}/{p}"]["f1_mean"] - base["f1_mean"]
            rows.append(row)
    table = pd.DataFrame(rows)
    return table.sort_values(["protocol", "RNN_accuracy"], ascending=[True, False]).reset_index(drop=True)


def cv_markdown(table: pd.DataFrame) -> str:
    out = [
        "# Cross-validated accuracy and F1 per CNM configuration",
        "",
        "RNN: mean over folds; other models: difference from the RNN (positive = better).",
        "",
    ]
    for p in PROTOCOLS:
        sub = table[table.protocol == p].drop(columns="protocol")
        title = {
            "paper": "Paper protocol (stratified windows; a subject may be in training and test)",
            "subject": "Subject-independent protocol (no subject in both training and test)",
        }[p]
        out += [f"## {title}", "", "| " + " | ".join(sub.columns) + " |", "|---" * len(sub.columns) + "|"]
        for _, r in sub.iterrows():
            cells = [r.cnm] + [f"{r[c]:+.3f}" if "_d_" in c else f"{r[c]:.3f}" for c in sub.columns[1:]]
            out.append("| " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)


def best_configurations_markdown(search_art: Artifact | None, selection: dict) -> str:
    out = ["# Best configurations after the hyperparameter search", ""]
    if search_art is None:
        out.append("No search was run (detect.search.top_k = 0 and no detect.search.configs).")
    else:
        s = search_art.summary
        out += [
            f"Search ({s['protocol']} protocol) over {len(s['top_configurations'])} configurations "
            f"({', '.join(s['top_configurations'])}), "
            f"{s['candidates']} candidate settings per model.",
            "",
            "| Model | Configuration | Units | Dropout | Layers | Learning rate | Batch size | Accuracy | F1 |",
            "|---|---|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for b in s["best"]:
            out.append(
                f"| {LABEL[b['model']]} | {b['cnm']} | {b['units']} | {b['dropout']} | {b['layers']} | "
                f"{b['lr']} | {b['batch_size']} | {b['accuracy_mean']:.4f} | {b['f1_mean']:.4f} |"
            )
    out += ["", f"**Selected:** {LABEL[selection['model']]} + {selection['cnm']} — {selection['why']}.", ""]
    return "\n".join(out)


@stage_function("benchmark")
def benchmark(
    cfg: dict,
    store: ArtifactStore,
    hrv_arts: dict[str, Artifact],
    *,
    force: bool = False,
    progress: Progress | None = None,
) -> Artifact:
    """Phase 1, phase 2 and the selection; publishes the tables (stage ``benchmark``)."""
    validate(cfg)
    progress = ensure(progress)
    cv_arts = phase1(cfg, store, hrv_arts, force=force, progress=progress)
    search_art = None
    if cfg["detect"]["search"]["top_k"] > 0 or cfg["detect"]["search"]["configs"]:
        search_art = phase2(cfg, store, hrv_arts, cv_arts, force=force, progress=progress)
    inputs = {f"cv:{n}": a.key for n, a in cv_arts.items()}
    if search_art is not None:
        inputs["search"] = search_art.key
    params = cache_params(cfg, "benchmark")

    def build(tmp: Path) -> dict:
        table = cv_table(cv_arts, cfg["detect"]["benchmark_models"])
        table.round(6).to_csv(tmp / "cv_table.csv", index=False)
        (tmp / "cv_table.md").write_text(cv_markdown(table))
        selection = select(cfg, cv_arts, search_art)
        (tmp / "best_configurations.md").write_text(best_configurations_markdown(search_art, selection))
        (tmp / "selection.json").write_text(json.dumps(selection, indent=2, sort_keys=True) + "\n")
        return {
            "selection": selection,
            "configurations": len(cv_arts),
            "digest": digest(table.round(6).values.tolist()),
        }

    return store.publish("benchmark", params, inputs, build, force=force, progress=progress)
