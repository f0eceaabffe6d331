"""Detection on a cohort nothing was tuned on: the default study's nested LOSO and its alarm
figures on a synthetic cohort drawn with another seed (the cohort's settings unchanged).

    nice .venv/bin/python benchmarks/transfer_check.py --cohort-seed 2      # ~15 min on 2 cores

It builds, in its own artefact root (``artifacts-transfer/``), what ``drowsy sweep-configs``
and ``drowsy train-agent`` build for detection: extract, the HRV of the LOSO candidates, the
nested LOSO (``detect.loso.compare_baseline`` off: the deployed recipe only) and the
timelines with their alarm figures; then prints them beside the default cohort's, read from
``artifacts/`` when that holds them.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipelines.cache import ArtifactStore  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.pipeline import resolve  # noqa: E402
from pipelines.report import for_config  # noqa: E402
from pipelines.synth import synthesize  # noqa: E402


def figures(lo, tl) -> dict:
    s, a = lo.summary, tl.summary["alarm"]
    return {
        "pooled ROC-AUC": s["pooled_roc_auc"],
        "per-driver ROC-AUC": s["roc_auc"]["mean"],
        "pooled accuracy": s["pooled_accuracy"],
        "drivers all flagged": s["drivers_all_flagged"],
        "episodes detected": a["detected_fraction"],
        "median delay (s)": a["median_delay_s"],
        "false alarms per alert hour": a["false_alarms_per_h"],
        "p vs theta shifted": a["p_value_vs_shifted"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cohort-seed", type=int, default=2)
    ap.add_argument("--work", default="artifacts-transfer")
    args = ap.parse_args()
    cfg = load_config(None, {"seed": args.cohort_seed, "detect": {"loso": {"compare_baseline": False}}})
    work = ROOT / args.work
    cohort = work / f"cohort-seed{args.cohort_seed}"
    synthesize(cohort, cfg)
    store = ArtifactStore(work / "store")
    tl = resolve("timelines", cfg, store, cohort)
    lo = store.load("loso", tl.manifest["inputs"]["detector"])
    other = figures(lo, tl)
    ref = None
    base = load_config(None)
    lo0, tl0 = for_config(ArtifactStore(ROOT / "artifacts"), "loso", base)[0], None
    if lo0 is not None:
        tl0 = for_config(ArtifactStore(ROOT / "artifacts"), "timelines", base)[0]
    if lo0 is not None and tl0 is not None:
        ref = figures(lo0, tl0)
    print(f"| | default cohort (seed 0) | cohort seed {args.cohort_seed} |")
    print("|---|---|---|")
    for k, v in other.items():
        r = "-" if ref is None else f"{ref[k]:.3f}"
        print(f"| {k} | {r} | {v:.3f} |")


if __name__ == "__main__":
    main()
