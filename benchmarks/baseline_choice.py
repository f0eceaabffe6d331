"""Choose the personal baseline (``detect.baseline``) on a tuning cohort nothing is reported on.

The cohort is generated with its own seed (default 101: not the reported cohort's 0 nor the
transfer check's), extracted and swept like the default study; then every variant (method x
reference x history) is scored by subject-grouped cross-validation (each left-out group of
drivers predicted by networks trained on the others, the inner early-stopping split grouped
too) with the default profile's networks. Printed per variant: pooled ROC-AUC (every left-out
window together, the number that exposes a threshold that does not transfer), mean per-driver
ROC-AUC, pooled accuracy at 0.5 and how many drivers had every window flagged. The default
profile's choice is the variant with the best pooled ROC-AUC here.

    .venv/bin/python benchmarks/baseline_choice.py                 # ~2 min on 2 cores
    .venv/bin/python benchmarks/baseline_choice.py --cohort-seed 7 --folds 5 --models rnn
"""

from __future__ import annotations

import argparse
import copy
import itertools
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipelines.cache import ArtifactStore  # noqa: E402
from pipelines.cnm import by_name  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.detect.cv import _settings, fit_fold, model_hparams, window_data  # noqa: E402
from pipelines.detect.protocol import _inner_split, metrics  # noqa: E402
from pipelines.extract import extract  # noqa: E402
from pipelines.features import sweep  # noqa: E402
from pipelines.synth import synthesize  # noqa: E402

VARIANTS = [("none", "initial", None)] + [
    (m, r, h)
    for m, (r, h) in itertools.product(
        ["center", "robust_z"], [("initial", None), ("running", 1200.0), ("running", 3600.0), ("running", None)]
    )
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cohort-seed", type=int, default=101)
    ap.add_argument("--config", default=None, help="profile (default: the defaults)")
    ap.add_argument("--cnm", default="C6400_N6_M72")
    ap.add_argument("--models", nargs="+", default=["rnn", "gru"])
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--work", default="artifacts-tuning", help="artefact store and cohort of the tuning run")
    ap.add_argument("--baseline-s", type=float, nargs="+", default=[300.0, 120.0, 600.0],
                    help="calibration periods (extract.baseline_s): every variant on the first, the chosen on the rest")
    ap.add_argument("--chosen", nargs=3, default=["center", "running", 3600.0], metavar=("METHOD", "REF", "HISTORY"),
                    help="the variant scored on the other calibration periods")
    args = ap.parse_args()

    for baseline_s in args.baseline_s:
        base = load_config(args.config, {"seed": args.cohort_seed, "extract": {"baseline_s": baseline_s}})
        study(base, args, VARIANTS if baseline_s == args.baseline_s[0] else [tuple(args.chosen)])


def study(base: dict, args, variants) -> None:
    work = ROOT / args.work
    cohort = work / f"cohort-seed{args.cohort_seed}"
    synthesize(cohort, base)
    store = ArtifactStore(work / "store")
    ex = extract(base, store, cohort)
    art = sweep(base, store, ex, by_name([args.cnm], base))[args.cnm]
    print(
        f"\ntuning cohort: seed {args.cohort_seed}, extract.baseline_s {base['extract']['baseline_s']:g}: "
        f"{ex.summary['windows']} windows; {args.cnm}; models {args.models}"
    )
    print("| method | reference | history_s | pooled ROC-AUC | per-driver ROC-AUC | pooled accuracy | all flagged |")
    print("|---|---|---|---|---|---|---|")
    from sklearn.model_selection import StratifiedGroupKFold

    for method, reference, history in variants:
        cfg = copy.deepcopy(base)
        history = None if history in (None, "None", "null") else float(history)
        cfg["detect"]["baseline"].update(method=method, reference=reference, history_s=history)
        t0 = time.perf_counter()
        X, y, groups, rows, _ = window_data(art, cfg)
        settings = _settings(cfg)
        rows_out = []
        for model in args.models:
            prob = np.full(len(y), np.nan)
            split = StratifiedGroupKFold(n_splits=args.folds, shuffle=True, random_state=cfg["seed"])
            for f, (tr, te) in enumerate(split.split(X, y, groups)):
                train, val = _inner_split(tr, y, groups, "subject", cfg["detect"]["val_fraction"], cfg["seed"] + f)
                res = fit_fold(
                    X, y, model, model_hparams(cfg, model, True), train, val, te, te, settings, cfg["seed"] + f
                )
                prob[te] = res["holdout_prob"]
            per = [metrics(y[groups == g], prob[groups == g])["roc_auc"] for g in np.unique(groups)]
            flagged = sum(bool((prob[groups == g] >= 0.5).all()) for g in np.unique(groups))
            pooled = metrics(y, prob)
            rows_out.append((pooled["roc_auc"], float(np.nanmean(per)), pooled["accuracy"], flagged))
        m = np.mean(rows_out, axis=0)
        print(
            f"| {method} | {reference} | {history} | {m[0]:.3f} | {m[1]:.3f} | {m[2]:.3f} | {m[3]:.1f} |"
            f"  <!-- {time.perf_counter() - t0:.0f} s -->",
            flush=True,
        )


if __name__ == "__main__":
    main()
