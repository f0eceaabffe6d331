"""Cross-validation fits per minute: the straightforward loop vs ours, side by side in one run.

Straightforward: the paper's recipe fitted fold after fold in one process, Adam on
mini-batches of 48, up to ``--epochs`` epochs with early stopping. Ours (what
``drowsy sweep-configs`` phase 1 does): full-batch epochs on the small window
tensors, the folds spread over joblib workers with one torch thread each. Same
data (the default cohort's C6400_N6_M72 capsules), same model (RNN 3 x 40), same
folds, same epoch cap and patience.

Run: ``.venv/bin/python benchmarks/bench_cv.py [--epochs 30] [--folds 5]``

``--search``: the pruned search against the full grid, side by side on the same data (the
selection protocol's folds of C6400_N6_M72, the default cohort's best configuration): every
candidate of a grid cross-validated at ``--max-epochs``, and scikit-learn's successive halving
(``detect.search.strategy: halving``) over the same grid, whose winner is then cross-validated
at ``--max-epochs``. Prints both winners' mean CV F1, the fit-epoch budgets and their ratio.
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
from pipelines.detect.cv import fit_fold, plans, window_data  # noqa: E402
from pipelines.features import sweep  # noqa: E402
from pipelines.pipeline import resolve  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--search", action="store_true", help="pruned search vs full grid instead")
    ap.add_argument("--model", default="gru")
    ap.add_argument("--max-epochs", type=int, default=40)
    args = ap.parse_args()
    if args.search:
        return search_vs_grid(args)
    cfg = load_config(None, {"detect": {"folds": args.folds}})
    store = ArtifactStore(Path(tempfile.gettempdir()) / "drowsy-bench-artifacts")
    hrv_art = sweep(cfg, store, resolve("extract", cfg, store), by_name(["C6400_N6_M72"], cfg))["C6400_N6_M72"]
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


def search_vs_grid(args) -> None:
    import itertools

    import numpy as np

    from pipelines.detect.cv import _parallel, fold_columns
    from pipelines.detect.search import halving_search

    space = {"units": [40, 100, 150], "layers": [1, 2], "dropout": [0.15, 0.25], "lr": [0.001, 0.002],
             "batch_size": [64]}
    cfg = load_config(None, {"detect": {"folds": args.folds, "search": {"max_epochs": args.max_epochs,
                                                                        "space": space, "strategy": "halving"}}})
    store = ArtifactStore(Path(tempfile.gettempdir()) / "drowsy-bench-artifacts")
    hrv_art = sweep(cfg, store, resolve("extract", cfg, store), by_name(["C6400_N6_M72"], cfg))["C6400_N6_M72"]
    X, y, groups, rows, feats = window_data(hrv_art, cfg)
    plan = plans(y, groups, cfg)[cfg["detect"]["protocol"]]
    cols = [fold_columns(X, rows, feats, fo.train, cfg) for fo in plan.folds]
    base = cfg["detect"]["models"][args.model]
    settings = {"max_epochs": args.max_epochs, "patience": cfg["detect"]["patience"], "threshold": 0.5,
                "device": "cpu"}
    keys = sorted(space)
    grid = [dict(zip(keys, combo)) for combo in itertools.product(*(space[k] for k in keys))]
    n_folds = len(plan.folds)

    def cross_validate(pool, cand):
        fits = list(pool(delayed(fit_fold)(X, y, args.model, {**base, **cand}, fo.train, fo.val, fo.test,
                                           plan.holdout, settings, cfg["seed"] + 1000 * f, cols[f])
                         for f, fo in enumerate(plan.folds)))
        return float(np.mean([r["test"]["f1"] for r in fits])), sum(r["epochs"] for r in fits)

    with _parallel(cfg) as pool:
        t0 = time.perf_counter()
        scored = []
        trained = 0
        for cand in grid:
            f1, ep = cross_validate(pool, cand)
            scored.append((f1, cand))
            trained += ep
        grid_s = time.perf_counter() - t0
        grid_f1, grid_best = max(scored, key=lambda t: t[0])
        t0 = time.perf_counter()
        hs = halving_search(X, y, args.model, base, plan, cols, settings, cfg["seed"], cfg, pool.n_jobs)
        winner = {k: v for k, v in hs.best_params_.items() if k in space}
        halving_f1, _ = cross_validate(pool, winner)
        halving_s = time.perf_counter() - t0
    grid_budget = len(grid) * n_folds * args.max_epochs
    halving_budget = sum(int(c) * n_folds * int(r) for c, r in zip(hs.n_candidates_, hs.n_resources_))
    halving_budget += n_folds * args.max_epochs
    rank = sorted((f for f, _ in scored), reverse=True).index(next(f for f, c in scored if c == winner)) + 1
    print(f"{args.model} on C6400_N6_M72, {len(y)} windows, {n_folds} {cfg['detect']['protocol']}-protocol folds, "
          f"{len(grid)} candidates, <= {args.max_epochs} epochs")
    print(f"full grid: winner {grid_best} mean CV F1 {grid_f1:.3f}; fit-epoch budget {grid_budget} "
          f"(trained {trained} with early stopping); {grid_s:.0f} s")
    print(f"halving (rungs {list(map(int, hs.n_candidates_))} candidates x {list(map(int, hs.n_resources_))} epochs): "
          f"winner {winner} mean CV F1 {halving_f1:.3f} (rank {rank} of {len(grid)} in the full grid); "
          f"fit-epoch budget {halving_budget}; {halving_s:.0f} s")
    print(f"search: halving/grid fit-epochs {halving_budget / grid_budget:.3f} (goal <= 0.2), "
          f"wall {halving_s / grid_s:.3f}; F1 gap to the grid's winner {grid_f1 - halving_f1:+.3f} (goal <= 0.01)")


def _warm() -> None:
    import torch  # noqa: F401


if __name__ == "__main__":
    main()
