"""Phase 2 of the detector benchmark (stage ``search``): a hyperparameter search on the best
configurations, pruned by successive halving over the folds."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pandas as pd
from joblib import delayed

from ..cache import Artifact, ArtifactStore
from ..config import merge
from ..progress import Progress, ensure
from ..reads import stage_function
from ..settings import Settings
from ..stages import cache_params
from ..threads import released
from .cv import _parallel, _settings, fit_fold, fold_columns, plans, summarise_fits, window_data
from .settings import MODELS, validate  # noqa: F401  (validate re-exported: the stage's checks)


def candidates(cfg: Settings) -> list[dict]:
    s = cfg.detect.search
    keys = sorted(s.space)
    grid = [dict(zip(keys, combo)) for combo in itertools.product(*(s.space[k] for k in keys))]
    if s.strategy == "grid" or s.budget >= len(grid):
        return grid
    rng = np.random.default_rng([cfg.seed, 4242])
    return [grid[i] for i in sorted(rng.choice(len(grid), size=s.budget, replace=False))]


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


def halving_search(X, y, model: str, base_hp: dict, plan, cols, settings: dict, seed: int, cfg: Settings, n_jobs: int):
    """Successive halving over the search space (scikit-learn's ``HalvingGridSearchCV``): every
    candidate on ``min_epochs``, the best 1/``factor`` on ``factor`` x more, ..., up to
    ``max_epochs``; ranked by mean CV F1 under the selection protocol. Returns the scikit-learn
    object (``cv_results_``, ``n_candidates_``, ``n_resources_``)."""
    from sklearn.experimental import enable_halving_search_cv  # noqa: F401
    from sklearn.model_selection import HalvingGridSearchCV

    s = cfg.detect.search
    h = s.halving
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
    grid = {k: list(v) for k, v in s.space.items()}
    search = HalvingGridSearchCV(
        _FoldFit(context, max_epochs=s.max_epochs),
        grid,
        resource="max_epochs",
        min_resources=h.min_epochs,
        max_resources=s.max_epochs,
        factor=h.factor,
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
    cfg: Settings,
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
    d, s = cfg.detect, cfg.detect.search
    protocol = d.protocol
    ranked = sorted(cv_arts, key=lambda n: (-best_of(cv_arts[n].summary["results"], protocol), n))
    top = ranked[: s.top_k]
    top += [n for n in s.configs if n not in top]
    cands = candidates(cfg)
    # the configuration's ranking comes from the cv artefacts (inputs); the settings are the
    # declared `detect` section
    params = cache_params(cfg, "search", top=top)
    inputs = {n: cv_arts[n].key for n in top}
    settings = dict(_settings(cfg), max_epochs=s.max_epochs)
    params["max_epochs"] = s.max_epochs

    def build(tmp: Path) -> dict:
        rows = []
        budget = {"fit_epochs": 0, "grid_fit_epochs": 0}  # upper bounds (early stopping may end fits sooner)
        rungs = []
        grid_size = len(candidates(merge(cfg, {"detect": {"search": {"strategy": "grid"}}}, "the full grid")))
        for name in top:
            X, y, groups, wrows, feats = window_data(hrv_arts[name], cfg)
            plan = plans(y, groups, cfg)[protocol]
            cols = [fold_columns(X, wrows, feats, fo.train, cfg) for fo in plan.folds]
            n_folds = len(plan.folds)
            budget["grid_fit_epochs"] += grid_size * len(s.models) * n_folds * s.max_epochs
            model_cands = {m: cands for m in s.models}
            if s.strategy == "halving":
                # scikit-learn's successive halving picks one candidate per model; it is then
                # cross-validated at the full budget like every grid candidate (comparable rows)
                for m in s.models:
                    with _parallel(cfg) as pool, progress.task(f"search {name} {m}: halving", total=1) as done:
                        hs = halving_search(X, y, m, d.models[m], plan, cols, settings, cfg.seed, cfg, pool.n_jobs)
                        done(1)
                    for i, (n_c, n_r) in enumerate(zip(hs.n_candidates_, hs.n_resources_)):
                        budget["fit_epochs"] += int(n_c) * n_folds * int(n_r)
                        rungs.append({"cnm": name, "model": m, "rung": i, "candidates": int(n_c), "epochs": int(n_r)})
                    winner = {k: v for k, v in hs.best_params_.items() if k in s.space}
                    model_cands[m] = [winner]
                    budget["fit_epochs"] += n_folds * s.max_epochs
            tasks = [(m, c, f) for m in s.models for c in range(len(model_cands[m])) for f in range(n_folds)]
            hps = {(m, c): {**d.models[m], **model_cands[m][c]} for m in s.models for c in range(len(model_cands[m]))}
            if s.strategy != "halving":
                budget["fit_epochs"] += len(tasks) * s.max_epochs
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
                        cfg.seed + 1000 * f,
                        cols[f],
                    )
                    for m, c, f in tasks
                )
                for task, res in zip(tasks, gen):
                    fits[task] = res
                    advance(1)
            for m in s.models:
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
            "strategy": s.strategy,
            "fit_epochs_budget": budget["fit_epochs"],
            "grid_fit_epochs_budget": budget["grid_fit_epochs"],
            "candidates": len(cands),
            "protocol": protocol,
            "best": best.to_dict(orient="records"),
        }

    return store.publish("search", params, inputs, build, force=force, progress=progress)


# --------------------------------------------------------------------------- selection and tables
