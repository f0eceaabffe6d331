"""How hard is the synthetic cohort? Simple, independent detectors on its windows, per protocol.

The default cohort (or ``--set synth.KEY=VALUE`` variants) is generated and extracted twice:
NSRWs placed anywhere far from the presses (the paper's way) and time-matched to the DEWs
(``extract.nsrw_time_matched``). Five whole-window HRV features per window are computed with
NeuroKit2 (independently of our HRV engine), and a standardised logistic regression is scored by

* leave-one-subject-out (each subject's windows scored by a model of the other subjects): the
  pooled ROC-AUC and the mean per-subject ROC-AUC, for HRV features and for mean HR alone;
* stratified 5-fold over windows (the paper's protocol: a subject's windows on both sides), also
  with a random forest, which can learn each subject's baseline (the identity shortcut);
* the window's time in the drive alone (the time-on-task shortcut), under LOSO.

Targets the cohort was calibrated to (README, "The synthetic cohort"): subject-independent
ROC-AUC of HRV features 0.65-0.80, mean HR alone near chance (< 0.62), the window-level protocol
visibly above the subject protocol, and with time-matched NSRWs the time in the drive near chance.

    .venv/bin/python benchmarks/cohort_difficulty.py [--set synth.subjects=10 ...]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pipelines.cache import ArtifactStore  # noqa: E402
from pipelines.config import load_config, merge  # noqa: E402
from pipelines.extract import extract, load_windows  # noqa: E402
from pipelines.synth import synthesize  # noqa: E402

FEATURES = ["HR", "RMSSD", "SDNN", "LnHF", "LFHF"]


def window_features(art) -> pd.DataFrame:
    import neurokit2 as nk

    meta, _, peaks = load_windows(art)
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for p in peaks:
            t = nk.hrv_time(p, sampling_rate=128)
            f = nk.hrv_frequency(p, sampling_rate=128, normalize=False)
            rows.append(
                {
                    "HR": 60000.0 / t.HRV_MeanNN.iloc[0],
                    "RMSSD": t.HRV_RMSSD.iloc[0],
                    "SDNN": t.HRV_SDNN.iloc[0],
                    "LnHF": np.log(f.HRV_HF.iloc[0] + 1e-12),
                    "LFHF": np.log(f.HRV_LFHF.iloc[0] + 1e-12),
                }
            )
    out = pd.DataFrame(rows)
    out["time_s"] = meta.start_s.to_numpy()
    out["label"], out["subject"] = meta.label.to_numpy(), meta.subject.to_numpy()
    return out.replace([np.inf, -np.inf], np.nan).dropna()


def scores(df: pd.DataFrame, cols: list[str], forest: bool = False) -> dict[str, float]:
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.linear_model import LogisticRegression
    from sklearn.metrics import roc_auc_score
    from sklearn.model_selection import LeaveOneGroupOut, StratifiedKFold, cross_val_predict
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    X, y, g = df[cols].to_numpy(), df.label.to_numpy(), df.subject.to_numpy()
    model = (
        RandomForestClassifier(300, min_samples_leaf=3, random_state=0, n_jobs=-1)
        if forest
        else make_pipeline(StandardScaler(), LogisticRegression(max_iter=1000))
    )
    loso = cross_val_predict(model, X, y, groups=g, cv=LeaveOneGroupOut(), method="predict_proba")[:, 1]
    window = cross_val_predict(
        model, X, y, cv=StratifiedKFold(5, shuffle=True, random_state=0), method="predict_proba"
    )[:, 1]
    per_subject = [roc_auc_score(y[g == s], loso[g == s]) for s in np.unique(g) if len(np.unique(y[g == s])) == 2]
    return {
        "loso_auc": roc_auc_score(y, loso),
        "loso_auc_per_subject": float(np.mean(per_subject)),
        "window_auc": roc_auc_score(y, window),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--set", action="append", default=[], help="KEY=VALUE config override (YAML value).")
    ap.add_argument("--matched-only", action="store_true", help="Only the time-matched NSRWs (the default).")
    a = ap.parse_args()
    import yaml

    over: dict = {}
    for item in a.set:
        key, value = item.split("=", 1)
        node = over
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = yaml.safe_load(value)
    with tempfile.TemporaryDirectory(prefix="drowsy-cohort-") as tmp:
        base = merge(load_config(None), over, "--set")
        base["paths"]["synth_dir"] = str(Path(tmp) / "cohort")
        synthesize(base["paths"]["synth_dir"], base)
        for matched in (True,) if a.matched_only else (False, True):
            cfg = merge(base, {"extract": {"nsrw_time_matched": matched}}, "benchmark")
            df = window_features(extract(cfg, ArtifactStore(Path(tmp) / "art")))
            hrv, hr, tot = scores(df, FEATURES), scores(df, ["HR"]), scores(df, ["time_s"])
            rf = scores(df, FEATURES, forest=True)
            dew_t, nsrw_t = df.time_s[df.label == 1].median() / 60, df.time_s[df.label == 0].median() / 60
            print(
                f"NSRW {'time-matched' if matched else 'anywhere   '}: {len(df)} windows, "
                f"{df.subject.nunique()} subjects; median minute in drive DEW {dew_t:.0f} / NSRW {nsrw_t:.0f}"
            )
            print(
                f"  HRV features: LOSO ROC-AUC {hrv['loso_auc']:.3f} (per subject {hrv['loso_auc_per_subject']:.3f}), "
                f"window-level 5-fold {hrv['window_auc']:.3f}"
            )
            print(
                f"  HRV features, random forest (can learn who is who): LOSO {rf['loso_auc']:.3f}, "
                f"window-level 5-fold {rf['window_auc']:.3f}"
            )
            print(f"  mean HR alone: LOSO {hr['loso_auc']:.3f}; time in drive alone: LOSO {tot['loso_auc']:.3f}")


if __name__ == "__main__":
    main()
