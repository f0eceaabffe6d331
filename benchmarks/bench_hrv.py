"""HRV capsule features: the naive per-capsule NeuroKit2 path vs our engine, side by side.

(a) naive, as the paper implies: for every capsule, ``neurokit2.ecg_clean`` +
    ``ecg_peaks`` on the capsule's ECG, then ``hrv_time`` + ``hrv_frequency``;
(b) ours: R-peaks found once per window (extract), RR sliced per capsule, time
    domain vectorised, spectra batched (``pipelines.hrv.hrv_batch``).

Both run in this one process (single core) on the same windows of the default
synthetic cohort, configuration C6400_N6_M72 and a long-N one (C6144_N151_M99).
``--full`` also times the whole sweep (every configuration, every window, all
cores) as ``drowsy sweep-configs --all`` runs it.

Run: ``.venv/bin/python benchmarks/bench_hrv.py [--windows 20] [--full]``
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

from pipelines.cache import ArtifactStore  # noqa: E402
from pipelines.cnm import by_name, enumerate_configs  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.extract import load_windows  # noqa: E402
from pipelines.hrv import hrv_batch, options_from_config  # noqa: E402
from pipelines.pipeline import resolve  # noqa: E402


def naive(ecg_windows, starts, length, fs):
    import neurokit2 as nk

    n = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for ecg in ecg_windows:
            for s in starts:
                seg = ecg[s:s + length].astype(float)
                clean = nk.ecg_clean(seg, sampling_rate=fs)
                _, info = nk.ecg_peaks(clean, sampling_rate=fs)
                peaks = info["ECG_R_Peaks"]
                nk.hrv_time(peaks, sampling_rate=fs)
                nk.hrv_frequency(peaks, sampling_rate=fs)
                n += 1
    return n


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--windows", type=int, default=440)
    ap.add_argument("--full", action="store_true", help="also time the full sweep over all configurations")
    args = ap.parse_args()
    cfg = load_config(None)
    fs = cfg["data"]["sampling_rate"]
    store = ArtifactStore(Path(tempfile.gettempdir()) / "drowsy-bench-artifacts")
    art = resolve("extract", cfg, store)
    meta, ecg, peaks = load_windows(art)
    features, options = cfg["hrv"]["features"], options_from_config(cfg)
    print(f"{args.windows} windows of the default synthetic cohort, {len(features)} features, one core")
    for name in ("C6400_N6_M72", "C6144_N151_M99"):
        c = by_name([name], cfg)[0]
        starts = c.starts()
        naive_windows = max(1, 20 // max(1, c.N // 6))  # the naive rate does not depend on batch size
        naive(ecg[:1], starts[:1], c.C, fs)  # warm-up: imports and first-call costs are not the method's
        t0 = time.perf_counter()
        n_naive = naive(ecg[:naive_windows], starts, c.C, fs)
        t_naive = time.perf_counter() - t0
        with threadpool_limits(1):
            hrv_batch(peaks[:2], fs, starts, c.C, features, options)  # warm-up (imports, caches)
            reps, t_ours, n_ours = 0, 0.0, 0
            while t_ours < 2.0:
                t0 = time.perf_counter()
                X = hrv_batch(peaks[:args.windows], fs, starts, c.C, features, options)
                t_ours += time.perf_counter() - t0
                n_ours += X.shape[0] * X.shape[1]
                reps += 1
        a, b = n_naive / t_naive, n_ours / t_ours
        print(f"{name:15s} naive {a:9.1f} capsules/s   ours {b:9.1f} capsules/s   ratio {b / a:6.1f}x")
    if args.full:
        from pipelines.features import sweep

        all_cfg = load_config(None, {"cnm": {"configs": None}})
        configs = enumerate_configs(all_cfg)
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            arts = sweep(all_cfg, ArtifactStore(tmp), art, configs)
            dt = time.perf_counter() - t0
            n_caps = sum(a.summary["shape"][0] * a.summary["shape"][1] for a in arts.values())
        print(f"full sweep: {len(configs)} configurations, {n_caps:,} capsules, {dt:.1f} s on "
              f"{os.cpu_count()} cores ({n_caps / dt:,.0f} capsules/s; target 300 s: {300 / dt:.2f}x)")


if __name__ == "__main__":
    main()
