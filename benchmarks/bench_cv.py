"""Cross-validation fits per minute: the straightforward loop vs ours, side by side in one run.

Straightforward: the paper's recipe fitted fold after fold in one process, Adam on
mini-batches of 48, up to ``--epochs`` epochs with early stopping. Ours (what
``drowsy sweep-configs`` phase 1 does): full-batch epochs on the small window
tensors, the folds spread over joblib workers with one torch thread each. Same
data (the default cohort's C6400_N6_M72 capsules), same model (RNN 3 x 40), same
folds, same epoch cap and patience.

Run: ``.venv/bin/python benchmarks/bench_cv.py [--epochs 30] [--folds 5]``
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from joblib import Parallel, delayed  # noqa: E402

from pipelines.cache import ArtifactStore  # noqa: E402
from pipelines.cnm import by_name  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.detect.benchmark import fit_fold, plans, window_data  # noqa: E402
from pipelines.features import sweep  # noqa: E402
from pipelines.pipeline import extract_stage  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--folds", type=int, default=5)
    args = ap.parse_args()
    cfg = load_config(None, {"detect": {"folds": args.folds}})
    store = ArtifactStore(Path(tempfile.gettempdir()) / "drowsy-bench-artifacts")
    hrv_art = sweep(cfg, store, extract_stage(cfg, store), by_name(["C6400_N6_M72"], cfg))["C6400_N6_M72"]
    X, y, groups, _, _ = window_data(hrv_art, cfg)
    plan = plans(y, groups, cfg)["paper"]
    hp = cfg["detect"]["models"]["rnn"]
    settings = {"max_epochs": args.epochs, "patience": cfg["detect"]["patience"], "threshold": 0.5, "device": "cpu"}
    folds = plan.folds

    import torch

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    slow = [fit_fold(X, y, "rnn", dict(hp, batch_size=48), fo.train, fo.val, fo.test, plan.holdout, settings, f)
            for f, fo in enumerate(folds)]
    straight = len(folds) / (time.perf_counter() - t0) * 60
    n_jobs = os.cpu_count() or 1
    # phase 1 keeps one worker pool for its hundreds of fits: start it (processes, imports) before
    # the clock, as it is started once there, so the rate below is the steady-state one
    list(Parallel(n_jobs=n_jobs)(delayed(_warm)() for _ in range(n_jobs)))
    t0 = time.perf_counter()
    fast = list(Parallel(n_jobs=n_jobs)(delayed(fit_fold)(X, y, "rnn", dict(hp, batch_size=0), fo.train, fo.val,
                                                          fo.test, plan.holdout, settings, f)
                                        for f, fo in enumerate(folds)))
    ours = len(folds) / (time.perf_counter() - t0) * 60
    acc = lambda fits: sum(f["test"]["accuracy"] for f in fits) / len(fits)
    print(f"{len(folds)} folds of RNN 3x40 on {len(y)} windows, <= {args.epochs} epochs")
    print(f"straightforward (mini-batch 48, sequential)  {straight:8.1f} fits/min   test accuracy {acc(slow):.3f}")
    print(f"ours (full-batch epochs, {n_jobs} workers)         {ours:8.1f} fits/min   test accuracy {acc(fast):.3f}"
          f"   ratio {ours / straight:.1f}x")


def _warm() -> None:
    import torch  # noqa: F401


if __name__ == "__main__":
    main()
