"""Nested leave-one-subject-out evaluation of the whole detector recipe (``detect.outer: loso``).

The outer loop leaves one subject out (all its trials). Inside, on the remaining subjects only:

1. **selection**: every candidate (CNM configuration x model) of ``detect.loso`` is scored by
   subject-grouped inner cross-validation (``inner_folds``; each inner fit stops early on a
   grouped split of its own training subjects), and the best mean inner F1 wins (ties: accuracy,
   then the longer capsule sequence, then the name);
2. **the outer detector**: the winner is trained on the remaining subjects (a grouped validation
   split stops it early, fits its calibration and tunes its threshold: ``final.fit_detector``);
3. **scoring**: the left-out subject's windows get calibrated probabilities and decisions.

So no left-out subject's window reaches the selection, the early stopping, the calibration or
the threshold of its own fold (``tests/test_detect.py`` asserts it on indices). Reported: per
subject accuracy, F1, ROC-AUC and Brier score, their mean with a subject-level bootstrap 95 %
interval, how often each candidate was selected, and the optimism of the inner score (inner best
F1 minus the outer F1). Every outer detector is kept, so the drowsiness timelines the agents see
(``timelines.timelines_stage``) come from a detector that never saw that subject.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from ..cache import Artifact, ArtifactStore
from ..errors import DataError
from ..progress import Progress, ensure
from ..reads import stage_function
from ..settings import Settings, plain
from ..settings.sections import DetectLosoSettings
from ..stages import cache_params
from ..threads import released
from .cv import _parallel, _settings, fit_fold, fold_columns, model_hparams, window_data
from .protocol import _inner_split, metrics

STAGE = "loso"
METRICS = ["accuracy", "f1", "roc_auc", "brier"]


def aligned(
    hrv_arts: dict[str, Artifact], cfg: Settings, baseline: str | None = None
) -> tuple[dict, np.ndarray, np.ndarray, pd.DataFrame, dict]:
    """Every candidate configuration's windows in one common order (the windows all have), and
    each configuration's feature names (``baseline``: another ``detect.baseline`` method)."""
    data = {name: window_data(art, cfg, baseline) for name, art in hrv_arts.items()}
    common: set = set.intersection(*(set(v[3].window_id) for v in data.values()))
    first = next(iter(data.values()))[3]
    order = [w for w in first.window_id if w in common]
    X = {}
    for name, (Xc, _, _, rows, _) in data.items():
        pos = {w: i for i, w in enumerate(rows.window_id)}
        X[name] = Xc[[pos[w] for w in order]]
    rows = first.set_index("window_id").loc[order].reset_index()
    names = {name: v[4] for name, v in data.items()}
    return X, rows.label.to_numpy(), rows.subject.astype(str).to_numpy(), rows, names


def inner_plan(y: np.ndarray, groups: np.ndarray, pool: np.ndarray, cfg: Settings, seed: int) -> list[tuple]:
    """(train, val, test) index triples of the inner folds over ``pool`` (the outer training
    subjects): subject-grouped, each with a grouped early-stopping split of its training part."""
    from sklearn.model_selection import StratifiedGroupKFold

    d = cfg.detect
    k = min(d.loso.inner_folds, len(np.unique(groups[pool])))
    split = StratifiedGroupKFold(n_splits=k, shuffle=True, random_state=seed)
    out = []
    for f, (tr, te) in enumerate(split.split(pool, y[pool], groups[pool])):
        train, val = _inner_split(pool[tr], y, groups, "subject", d.val_fraction, seed + 1 + f)
        out.append((np.sort(train), np.sort(val), np.sort(pool[te])))
    return out


def bootstrap_ci(values: np.ndarray, n: int, seed: int) -> tuple[float, float]:
    """Percentile 95 % interval of the mean over subjects, resampling subjects."""
    values = np.asarray(values, dtype=float)
    values = values[~np.isnan(values)]
    if len(values) < 2:
        return float("nan"), float("nan")
    rng = np.random.default_rng([seed, 2718])
    means = values[rng.integers(0, len(values), size=(n, len(values)))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(lo), float(hi)


@stage_function(STAGE)
def nested_loso(
    cfg: Settings,
    store: ArtifactStore,
    hrv_arts: dict[str, Artifact],
    *,
    force: bool = False,
    progress: Progress | None = None,
) -> Artifact:
    """Run (or reuse) the nested leave-one-subject-out study over the candidate configurations."""
    progress = ensure(progress)
    lo = cfg.detect.loso
    params = cache_params(cfg, STAGE)
    inputs = {name: art.key for name, art in sorted(hrv_arts.items())}

    def build(tmp: Path) -> dict:
        X, y, groups, rows, names = aligned(hrv_arts, cfg)
        subjects = sorted(np.unique(groups))
        if len(subjects) < 3:
            raise DataError(f"detect.outer loso needs at least 3 subjects, the cohort has {len(subjects)}")
        method = cfg.detect.baseline.method
        summary = _nested(X, y, groups, rows, names, hrv_arts, cfg, tmp, progress, suffix="", keep=True)
        summary["baseline"] = method
        b = cfg.detect.baseline
        summary["reference"] = (
            f"the calibration period, each recording's first {cfg.extract.baseline_s:g} s"
            if b.reference == "initial"
            else "every capsule of the recording that ends before the window"
            + ("" if b.history_s is None else f", at most {b.history_s:g} s back")
            + f" (no window in the first {cfg.extract.baseline_s:g} s)"
        )
        studies = [(f"{method} (deployed)" if method != "none" else "none (deployed)", summary)]
        if method != "none" and lo.compare_baseline:
            # the paper's raw features on the same windows: what the personal baseline changes
            Xn, *_ = aligned(hrv_arts, cfg, baseline="none")
            raw = _nested(Xn, y, groups, rows, names, hrv_arts, cfg, tmp, progress, suffix="_none", keep=False)
            summary["without_baseline"] = _headline(raw)
            studies.append(("none (the paper's raw features)", raw))
        if cfg.detect.personal.enabled:
            per_p, pred_p = _personal(hrv_arts, rows, y, cfg)
            per_p.to_csv(tmp / "loso_personal.csv", index=False)
            pred_p.to_csv(tmp / "loso_personal_predictions.csv", index=False)
            summary["personal"] = _headline(_summarise(per_p, pred_p, cfg, lo))
            r = cfg.detect.personal.false_alarms_per_hour
            line = f"line {2 * cfg.detect.personal.limit_factor:g}" if r is None else f"line for {r:g} false alarms/h"
            studies.append((f"personal SPC (label-free, no training; {line} on its reference)", summary["personal"]))
        (tmp / "loso.md").write_text(loso_markdown(per_main(tmp), summary, studies))
        plot_subjects(per_main(tmp), summary, tmp / "loso_subjects.png")
        return summary

    return store.publish(STAGE, params, inputs, build, force=force, progress=progress)


def _nested(X, y, groups, rows, names, hrv_arts, cfg, tmp: Path, progress, *, suffix: str, keep: bool) -> dict:
    """The nested LOSO over ``X`` (one feature array per configuration); writes its tables with
    ``suffix`` and, with ``keep``, every outer detector (the timelines' detectors)."""
    import torch

    from .calibration import calibrate
    from .final import detector_meta, fit_detector
    from .training import predict_proba

    lo = cfg.detect.loso
    subjects = sorted(np.unique(groups))
    cands = [(c, m) for c in lo.configs for m in lo.models]
    settings = _settings(cfg)
    tasks, cols = [], {}
    for i, s in enumerate(subjects):
        pool = np.flatnonzero(groups != s)
        for f, (tr, va, te) in enumerate(inner_plan(y, groups, pool, cfg, cfg.seed + 17 * i)):
            for c in lo.configs:  # top-k features ranked on the inner training windows only
                cols[(s, f, c)] = fold_columns(X[c], rows, names[c], tr, cfg)
            for c, m in cands:
                tasks.append((s, f, c, m, tr, va, te))
    from joblib import delayed

    fits = {}
    with (
        _parallel(cfg) as pool,
        progress.task(f"loso: {len(subjects)} outer folds, {len(tasks)} inner fits", total=len(tasks)) as adv,
    ):
        gen = pool(
            delayed(released(fit_fold))(
                X[c], y, m, model_hparams(cfg, m, True), tr, va, te, te, settings, cfg.seed + f, cols[(s, f, c)]
            )
            for s, f, c, m, tr, va, te in tasks
        )
        for (s, f, c, m, *_), res in zip(tasks, gen):
            fits[(s, f, c, m)] = res["test"]
            adv(1)
    inner_rows = []
    for s in subjects:
        for c, m in cands:
            scores = pd.DataFrame([v for (ss, _f, cc, mm), v in fits.items() if (ss, cc, mm) == (s, c, m)])
            inner_rows.append(
                {
                    "outer_subject": s,
                    "cnm": c,
                    "model": m,
                    "N": int(c.split("_N")[1].split("_")[0]),
                    "inner_f1_mean": float(scores.f1.mean()),
                    "inner_accuracy_mean": float(scores.accuracy.mean()),
                    "inner_roc_auc_mean": float(scores.roc_auc.mean()),
                }
            )
    inner = pd.DataFrame(inner_rows)
    inner.to_csv(tmp / f"loso_inner{suffix}.csv", index=False)

    subject_rows, predictions = [], []
    for s in subjects:
        mine = inner[inner.outer_subject == s].sort_values(
            ["inner_f1_mean", "inner_accuracy_mean", "N", "cnm", "model"],
            ascending=[False, False, False, True, True],
        )
        best = mine.iloc[0]
        c, m = str(best.cnm), str(best.model)
        hp = model_hparams(cfg, m, False)
        pool, test = np.flatnonzero(groups != s), np.flatnonzero(groups == s)
        fit = fit_detector(X[c], y, groups, pool, m, hp, cfg, "subject", rows=rows, features=names[c])
        Xc = X[c] if fit["columns"] is None else X[c][:, :, fit["columns"]]
        prob = calibrate(fit["calibration"], predict_proba(fit["net"], fit["scaler"].transform(Xc[test])))
        score = metrics(y[test], prob, fit["threshold"])
        if keep:
            torch.save({k: v.cpu() for k, v in fit["net"].state_dict().items()}, tmp / f"outer_{s}.pt")
            meta = detector_meta(hrv_arts[c], cfg, m, hp, fit, "subject", fit["features"])
            meta["outer_subject"] = s
            (tmp / f"outer_{s}.json").write_text(json.dumps(plain(meta), indent=2, sort_keys=True) + "\n")
        subject_rows.append(
            {
                "subject": s,
                "cnm": c,
                "model": m,
                "windows": int(len(test)),
                "threshold": round(fit["threshold"], 4),
                "inner_best_f1": float(best.inner_f1_mean),
                **{k: score[k] for k in METRICS},
                "optimism_f1": float(best.inner_f1_mean - score["f1"]),
            }
        )
        predictions.append(
            pd.DataFrame(
                {
                    "window_id": rows.window_id.iloc[test].to_numpy(),
                    "subject": s,
                    "label": y[test],
                    "probability": np.round(prob, 6),
                    "decision": (prob >= fit["threshold"]).astype(int),
                }
            )
        )
    per = pd.DataFrame(subject_rows)
    per.to_csv(tmp / f"loso_subjects{suffix}.csv", index=False)
    pred = pd.concat(predictions, ignore_index=True)
    pred.to_csv(tmp / f"loso_predictions{suffix}.csv", index=False)
    chosen = per.groupby(["cnm", "model"]).size().rename("selected").reset_index()
    chosen = chosen.sort_values(["selected", "cnm", "model"], ascending=[False, True, True])
    chosen.to_csv(tmp / f"loso_selection{suffix}.csv", index=False)
    summary: dict = {"subjects": len(subjects), "candidates": len(cands), "inner_fits": len(tasks)}
    summary.update(_summarise(per, pred, cfg, lo))
    summary["selection"] = chosen.to_dict(orient="records")
    return summary


def _summarise(per: pd.DataFrame, pred: pd.DataFrame, cfg: Settings, lo: DetectLosoSettings) -> dict:
    """Per-driver means with subject-bootstrap intervals, and the pooled figures: ROC-AUC and
    Brier of every left-out window together, accuracy of the deployed decisions, and how many
    left-out drivers had every window flagged (a threshold that does not transfer)."""
    out: dict = {}
    for k in [m for m in METRICS + ["optimism_f1"] if m in per]:
        ci = bootstrap_ci(per[k].to_numpy(), lo.bootstrap, cfg.seed)
        out[k] = {"mean": float(per[k].mean()), "ci95": [round(ci[0], 4), round(ci[1], 4)]}
    pooled = metrics(pred.label.to_numpy(), pred.probability.to_numpy(), 0.5)
    out["pooled_roc_auc"] = pooled["roc_auc"]
    out["pooled_brier"] = pooled["brier"]
    out["pooled_accuracy"] = float((pred.decision == pred.label).mean())
    flagged = pred.groupby("subject").decision.mean()
    out["drivers_all_flagged"] = int((flagged == 1).sum())
    out["drivers_none_flagged"] = int((flagged == 0).sum())
    return out


def _headline(s: dict) -> dict:
    keep = ("pooled_roc_auc", "pooled_brier", "pooled_accuracy", "drivers_all_flagged", "drivers_none_flagged")
    return {k: s[k] for k in keep} | {k: s[k] for k in ("roc_auc", "accuracy", "f1", "brier") if k in s}


def per_main(tmp: Path) -> pd.DataFrame:
    return pd.read_csv(tmp / "loso_subjects.csv")


def _personal(hrv_arts: dict[str, Artifact], rows: pd.DataFrame, y: np.ndarray, cfg: Settings):
    """The label-free personal detector (``personal.py``) on the LOSO windows: one control model
    per window from its own recording's reference capsules; per-driver table and window predictions."""
    from . import personal

    scores, prob = personal.window_probabilities(hrv_arts[cfg.detect.personal.cnm], rows, cfg)
    pred = pd.DataFrame(
        {
            "window_id": rows.window_id.to_numpy(),
            "subject": rows.subject.astype(str).to_numpy(),
            "label": y,
            "score": np.round(scores, 6),
            "probability": np.round(prob, 6),
            "decision": (prob >= 0.5).astype(int),
        }
    )
    per = []
    for s, grp in pred.groupby("subject", sort=True):
        sc = metrics(grp.label.to_numpy(), grp.probability.to_numpy(), 0.5)
        per.append({"subject": s, "windows": int(len(grp)), **{k: sc[k] for k in METRICS}})
    return pd.DataFrame(per), pred


def loso_markdown(per: pd.DataFrame, s: dict, studies: list[tuple[str, dict]] | None = None) -> str:
    def fmt(k: str) -> str:
        return f"{s[k]['mean']:.3f} [{s[k]['ci95'][0]:.3f}, {s[k]['ci95'][1]:.3f}]"

    out = [
        "# Nested leave-one-subject-out evaluation",
        "",
        f"{s['subjects']} outer folds (one subject each); inside each, {s['candidates']} candidates "
        f"(configuration x model) selected by subject-grouped inner CV ({s['inner_fits']} inner fits in all), "
        "then trained, calibrated and thresholded on the remaining subjects only.",
        "",
        "| Mean over subjects [subject bootstrap 95 % CI] | Value |",
        "|---|---|",
        f"| Accuracy | {fmt('accuracy')} |",
        f"| F1 | {fmt('f1')} |",
        f"| ROC-AUC | {fmt('roc_auc')} |",
        f"| Brier score | {fmt('brier')} |",
        f"| Optimism of the inner CV (inner best F1 - outer F1) | {fmt('optimism_f1')} |",
        f"| Pooled ROC-AUC (all subjects' out-of-sample windows) | {s['pooled_roc_auc']:.3f} |",
        f"| Pooled accuracy (each fold's own threshold) | {s['pooled_accuracy']:.3f} |",
        f"| Left-out drivers with every window flagged drowsy | {s['drivers_all_flagged']} of {s['subjects']} |",
        "",
    ]
    if studies:
        out += [
            f"The same windows, judged three ways (personal baseline {s.get('baseline', 'none')}: "
            f"{s.get('reference', '')}; no label read):",
            "",
            "| Detector | Pooled ROC-AUC | Per-driver ROC-AUC | Pooled accuracy | Pooled Brier | Drivers all flagged |",
            "|---|---|---|---|---|---|",
        ]
        for name, t in studies:
            out.append(
                f"| {name} | {t['pooled_roc_auc']:.3f} | {t['roc_auc']['mean']:.3f} | {t['pooled_accuracy']:.3f} | "
                f"{t['pooled_brier']:.3f} | {t['drivers_all_flagged']} |"
            )
        out.append("")
    out += [
        "| Subject | Selected | Windows | Accuracy | F1 | ROC-AUC | Brier | Inner best F1 |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in per.itertuples():
        out.append(
            f"| {r.subject} | {r.model} + {r.cnm} | {r.windows} | {r.accuracy:.3f} | {r.f1:.3f} | "
            f"{r.roc_auc:.3f} | {r.brier:.3f} | {r.inner_best_f1:.3f} |"
        )
    out += ["", "| Candidate | Times selected |", "|---|---|"]
    out += [f"| {r['model']} + {r['cnm']} | {r['selected']} |" for r in s["selection"]]
    return "\n".join(out) + "\n"


def plot_subjects(per: pd.DataFrame, s: dict, path: Path) -> None:
    from ..plotting import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.4))
    x = np.arange(len(per))
    ax.bar(x, per.roc_auc, color="tab:blue", alpha=0.8, label="ROC-AUC (left-out subject)")
    ax.axhline(s["roc_auc"]["mean"], color="k", lw=1, label=f"mean {s['roc_auc']['mean']:.3f}")
    ax.axhspan(*s["roc_auc"]["ci95"], color="k", alpha=0.1, label="subject bootstrap 95 % CI")
    ax.axhline(0.5, color="tab:red", lw=0.8, ls="--", label="chance")
    ax.set_xticks(x, per.subject, rotation=45, fontsize=8)
    ax.set(ylim=(0, 1), ylabel="ROC-AUC", title="nested leave-one-subject-out: one bar per left-out subject")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120, metadata={"Software": None})
    plt.close(fig)
