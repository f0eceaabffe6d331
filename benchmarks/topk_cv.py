"""The paper's feature selection in the loop: phase-1 CV of one configuration with every feature
and with the top-k features ranked inside each training fold (``features.top_k``), side by side,
both protocols, on the default profile's cohort (its HRV artefact is reused from the store).

    .venv/bin/python benchmarks/topk_cv.py [--cnm C6400_N6_M72] [--k 10] [--artifacts artifacts]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pipelines.cache import ArtifactStore  # noqa: E402
from pipelines.cnm import by_name  # noqa: E402
from pipelines.config import load_config, merge  # noqa: E402
from pipelines.detect.cv import LABEL, phase1  # noqa: E402
from pipelines.features import sweep  # noqa: E402
from pipelines.pipeline import resolve  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cnm", default="C6400_N6_M72")
    ap.add_argument("--k", type=int, default=10)
    ap.add_argument("--artifacts", default="artifacts")
    a = ap.parse_args()
    cfg = load_config(None)
    store = ArtifactStore(a.artifacts)
    hrv = sweep(cfg, store, resolve("extract", cfg, store), by_name([a.cnm], cfg))[a.cnm]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in (None, a.k):
            c = merge(cfg, {"features": {"top_k": k}}, "benchmark")
            t0 = time.perf_counter()
            art = phase1(c, ArtifactStore(Path(tmp) / f"k{k}"), {a.cnm: hrv})[a.cnm]
            secs = time.perf_counter() - t0
            for key, res in art.summary["results"].items():
                model, protocol = key.split("/")
                rows.append(
                    {
                        "features": "all" if k is None else f"top {k} (per fold)",
                        "protocol": protocol,
                        "model": LABEL[model],
                        "accuracy": round(res["accuracy_mean"], 3),
                        "f1": round(res["f1_mean"], 3),
                        "roc_auc": round(res["roc_auc_mean"], 3),
                        "seconds": round(secs, 1),
                    }
                )
    table = pd.DataFrame(rows).sort_values(["protocol", "model", "features"])
    print(f"phase-1 CV of {a.cnm}, default profile (5 folds, mean over folds):")
    print(table.to_string(index=False))


if __name__ == "__main__":
    main()
