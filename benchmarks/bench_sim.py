"""Simulator throughput, radar on, side by side in one run (env-steps per second, one core):

1. the single Gymnasium env with ``sklearn.cluster.DBSCAN`` doing the clustering;
2. the single env with our compiled clustering (what ships);
3. the batched simulator (``VectorLongitudinalEnv``) at B = 256 and B = 1024.

Run: ``.venv/bin/python benchmarks/bench_sim.py``
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from pipelines.sim import radar  # noqa: E402
from pipelines.sim.env import LongitudinalBrakingEnv, VectorLongitudinalEnv  # noqa: E402


def sklearn_cluster_batch(points, radial_v, valid, eps, min_samples, lane, min_height, nothing):
    from sklearn.cluster import DBSCAN

    B = points.shape[0]
    d_rel, v_rel, seen = np.full(B, nothing), np.zeros(B), np.zeros(B, bool)
    for b in range(B):
        pts, vr = points[b][valid[b]], radial_v[b][valid[b]]
        if len(pts) == 0:
            continue
        labels = DBSCAN(eps=eps, min_samples=min_samples).fit(pts).labels_ if len(pts) > 1 else np.zeros(1, int)
        cents = [(pts[labels == c].mean(0), vr[labels == c].mean()) for c in set(labels) - {-1}]
        lead = [(c, v) for c, v in cents if abs(c[1]) <= lane and c[2] >= min_height]
        if lead:
            d_rel[b] = np.mean([c[0] for c, _ in lead])
            v_rel[b] = np.mean([v for _, v in lead])
            seen[b] = True
    return d_rel, v_rel, seen


def single(steps: int) -> float:
    env = LongitudinalBrakingEnv()
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 6, steps)
    t0 = time.perf_counter()
    for a in actions:
        *_, term, trunc, _ = env.step(int(a))
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def batched(B: int, steps: int) -> float:
    env = VectorLongitudinalEnv(B, seed=0)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    env.step(rng.integers(0, 6, B))  # compile / warm up
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(rng.integers(0, 6, B))
    return B * steps / (time.perf_counter() - t0)


def main() -> None:
    single(50)  # warm-up (numba caches, imports)
    ours = single(3000)
    original = radar.cluster_batch
    radar.cluster_batch = sklearn_cluster_batch
    try:
        slow = single(300)
    finally:
        radar.cluster_batch = original
    rows = [("single env, sklearn DBSCAN", slow), ("single env, ours", ours),
            ("batched B=256", batched(256, 200)), ("batched B=1024", batched(1024, 100))]
    for name, rate in rows:
        print(f"{name:28s} {rate:12,.0f} env-steps/s   ({rate / slow:7.1f}x the sklearn single env)")


if __name__ == "__main__":
    main()
