"""The label-free personal detector's alarm line: the fixed line (``limit_factor``) against the
line set for a false-alarm rate on each window's own reference (README, "The label-free
personal detector").

    .venv/bin/python benchmarks/personal_line.py [--artifacts artifacts] [--data data/dddb-synth]

On the windows the CV and LOSO tables use (``detect.personal.cnm``'s HRV artefact, built here
if missing), for ``false_alarms_per_hour`` null, 1, 2 and 5: the share of alert (NSRW) and
drowsy (DEW) windows above the line, the share the reference itself would cross (``r * step /
3600`` per scored position), pooled and per-driver ROC-AUC, accuracy, drivers with every window
flagged, the lines' spread, and the mean subject-protocol CV F1 on the benchmark's folds.
Labels are read here only to measure; the detector never reads one.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipelines.cache import ArtifactStore  # noqa: E402
from pipelines.config import load_config, merge  # noqa: E402
from pipelines.detect import personal  # noqa: E402
from pipelines.detect.cv import personal_fits, plans, window_data  # noqa: E402
from pipelines.detect.protocol import metrics  # noqa: E402
from pipelines.pipeline import resolve  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--artifacts", default=str(ROOT / "artifacts"))
    ap.add_argument("--data", default=None, help="the cohort (default: the config's)")
    ap.add_argument("--config", default=None)
    args = ap.parse_args()
    from sklearn.metrics import roc_auc_score

    cfg = load_config(args.config)
    cnm = cfg.detect.personal.cnm
    store = ArtifactStore(args.artifacts)
    hrv = resolve("hrv", cfg, store, args.data, configs=(cnm,))[cnm]
    _, y, groups, rows, _ = window_data(hrv, cfg)
    step = cfg.hrv.baseline_step_s
    print(
        f"{cnm}: {len(y)} windows ({int(y.sum())} DEW) of {len(np.unique(groups))} drivers; one position / {step:g} s"
    )
    subject = plans(y, groups, cfg)["subject"]
    for rate in (None, 1.0, 2.0, 5.0):
        c = merge(cfg, {"detect": {"personal": {"false_alarms_per_hour": rate}}}, "personal_line")
        _, lines = personal.window_scores(hrv, rows, c)
        prob = personal.window_probabilities(hrv, rows, c)[1]
        flagged = prob >= 0.5
        per = [
            roc_auc_score(y[groups == g], prob[groups == g]) for g in np.unique(groups) if len(set(y[groups == g])) == 2
        ]
        every = sum(bool(flagged[groups == g].all()) for g in np.unique(groups))
        m = metrics(y, prob, 0.5)
        cv_f1 = np.mean([f["test"]["f1"] for f in personal_fits(y, subject, prob)])
        name = f"line 2 x {c.detect.personal.limit_factor:g}" if rate is None else f"{rate:g} false alarms/h"
        reference = "" if rate is None else f" (the reference's own: {rate * step / 3600:.4f})"
        print(
            f"{name:>20}: alert flagged {flagged[y == 0].mean():.3f}{reference}, "
            f"drowsy flagged {flagged[y == 1].mean():.3f}; "
            f"pooled ROC-AUC {m['roc_auc']:.3f}, per driver {np.mean(per):.3f}, accuracy {m['accuracy']:.3f}, "
            f"drivers all flagged {every}; line median {np.nanmedian(lines):.2f} "
            f"[{np.nanpercentile(lines, 10):.2f}, {np.nanpercentile(lines, 90):.2f}]; subject-CV F1 {cv_f1:.3f}"
        )


if __name__ == "__main__":
    main()
