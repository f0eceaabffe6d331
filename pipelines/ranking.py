"""``drowsy features``: rank the capsule HRV features with the paper's four methods.

Recursive feature elimination (logistic regression), mutual information, random
forest impurity importance and permutation importance, each computed inside
subject-grouped cross-validation (``GroupKFold`` by subject): the model or
estimate is fitted on the training subjects only and permutation importance is
scored on the held-out subjects, so no subject is in both fit and score. Rows are
capsules (each with its window's label); NaNs are imputed with the training
median. Each method's scores are averaged over folds and normalised to [0, 1]
(divided by the best feature's); ``mean`` is their average and orders the table.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .cache import Artifact, ArtifactStore
from .config import require, validates
from .features import load_features
from .plotting import pyplot
from .progress import Progress, ensure
from .reads import stage_function
from .settings import Settings
from .stages import cache_params

STAGE = "features"
METHODS = ["RFE", "MI", "RF", "PI"]


@validates
def validate(cfg: Settings) -> None:
    f = cfg.features
    require(f.folds >= 2, "features.folds", "at least 2", f.folds)
    require(f.rf_trees >= 1, "features.rf_trees", "at least 1", f.rf_trees)
    require(f.permutation_repeats >= 1, "features.permutation_repeats", "at least 1", f.permutation_repeats)
    require(
        f.top_k is None or (isinstance(f.top_k, int) and f.top_k >= 1),
        "features.top_k",
        "null or a positive integer",
        f.top_k,
    )


def capsule_rows(X: np.ndarray, windows: pd.DataFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n_win, n_caps, n_feat = X.shape
    rows = X.reshape(n_win * n_caps, n_feat).astype(np.float64)
    y = np.repeat(windows["label"].to_numpy(), n_caps)
    groups = np.repeat(windows["subject"].astype(str).to_numpy(), n_caps)
    return rows, y, groups


def rank_features(X: np.ndarray, names: list[str], windows: pd.DataFrame, cfg: Settings) -> pd.DataFrame:
    """Features x methods table of normalised importances (grouped CV)."""
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.feature_selection import RFE, mutual_info_classif
    from sklearn.impute import SimpleImputer
    from sklearn.inspection import permutation_importance
    from sklearn.linear_model import LogisticRegression
    from sklearn.model_selection import GroupKFold
    from sklearn.preprocessing import StandardScaler

    validate(cfg)
    f = cfg.features
    seed = cfg.seed
    rows, y, groups = capsule_rows(X, windows)
    usable = ~np.all(np.isnan(rows), axis=0)
    n_groups = len(np.unique(groups))
    if n_groups >= 2:
        splits = GroupKFold(n_splits=min(f.folds, n_groups)).split(rows, y, groups)
    else:  # one subject (a small training fold): folds over its windows' capsules, by window
        window_of = np.repeat(np.arange(X.shape[0]), X.shape[1])
        splits = GroupKFold(n_splits=min(f.folds, X.shape[0])).split(rows, y, window_of)
    scores = {m: np.zeros(len(names)) for m in METHODS}
    n_folds = 0
    for fold, (train, test) in enumerate(splits):
        imputer = SimpleImputer(strategy="median", keep_empty_features=True).fit(rows[train])
        scaler = StandardScaler().fit(imputer.transform(rows[train]))
        Xtr = scaler.transform(imputer.transform(rows[train]))
        Xte = scaler.transform(imputer.transform(rows[test]))
        rfe = RFE(LogisticRegression(max_iter=2000), n_features_to_select=1, step=f.rfe_step).fit(Xtr, y[train])
        scores["RFE"] += (len(names) - rfe.ranking_) / max(len(names) - 1, 1)
        scores["MI"] += mutual_info_classif(Xtr, y[train], random_state=seed + fold)
        rf = RandomForestClassifier(n_estimators=f.rf_trees, random_state=seed + fold, n_jobs=1).fit(Xtr, y[train])
        scores["RF"] += rf.feature_importances_
        pi = permutation_importance(
            rf, Xte, y[test], n_repeats=f.permutation_repeats, random_state=seed + fold, scoring="accuracy"
        )
        scores["PI"] += np.clip(pi.importances_mean, 0, None)
        n_folds += 1
    table = pd.DataFrame({m: s / n_folds for m, s in scores.items()}, index=names)
    table[~usable] = 0.0
    norm = table / table.max(axis=0).replace(0, 1)
    norm["mean"] = norm[METHODS].mean(axis=1)
    norm.index.name = "feature"
    return norm.sort_values(["mean"] + METHODS, ascending=False)


def top_features(X: np.ndarray, names: list[str], windows: pd.DataFrame, cfg: Settings, k: int) -> list[int]:
    """Column indices of the ``k`` best features by the four methods' mean rank, ranked on the
    windows given (a training fold's, never its test windows), in the original column order."""
    table = rank_features(X, names, windows, cfg)
    best = set(table.index[:k])
    return [i for i, n in enumerate(names) if n in best]


def plot_ranking(table: pd.DataFrame, path: Path, title: str) -> None:
    plt = pyplot()

    shown = table.head(15)
    fig, ax = plt.subplots(figsize=(11, 4.8))
    width = 0.2
    x = np.arange(len(shown))
    for j, m in enumerate(METHODS):
        ax.bar(x + (j - 1.5) * width, shown[m], width, label=m)
    ax.set_xticks(x, [n.replace("HRV_", "") for n in shown.index], rotation=45, ha="right")
    ax.set_ylabel("normalised importance (0-1)")
    ax.set_title(title)
    ax.legend(ncols=4, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=120, metadata={"Software": None})
    plt.close(fig)


@stage_function(STAGE)
def rank(
    cfg: Settings, store: ArtifactStore, hrv_art: Artifact, *, force: bool = False, progress: Progress | None = None
) -> Artifact:
    validate(cfg)
    progress = ensure(progress)
    X, names, windows = load_features(hrv_art)
    cnm = hrv_art.summary["cnm"]
    params = cache_params(cfg, STAGE, cnm=cnm)

    def build(tmp: Path) -> dict:
        table = rank_features(X, names, windows, cfg)
        table.round(6).to_csv(tmp / "ranking.csv")
        (tmp / "ranking.md").write_text(_markdown(table, cnm))
        plot_ranking(table, tmp / "ranking.png", f"HRV feature importance ({cnm}, subject-grouped CV)")
        k = cfg.features.top_k
        top = list(table.index[:k]) if k else list(names)
        return {
            "cnm": cnm,
            "top_features": list(table.index[:10]),
            "selected": top,
            "methods": METHODS,
            "folds": int(min(cfg.features.folds, windows.subject.nunique())),
        }

    return store.publish(STAGE, params, {"hrv": hrv_art.key}, build, force=force, progress=progress)


def _markdown(table: pd.DataFrame, cnm: str) -> str:
    lines = [
        f"# HRV feature ranking — {cnm}",
        "",
        "Normalised importance (1 = the method's best feature), subject-grouped CV.",
        "",
        "| feature | " + " | ".join(METHODS) + " | mean |",
        "|---|" + "---:|" * (len(METHODS) + 1),
    ]
    for name, row in table.iterrows():
        lines.append(f"| {name} | " + " | ".join(f"{row[m]:.3f}" for m in METHODS) + f" | {row['mean']:.3f} |")
    return "\n".join(lines) + "\n"
