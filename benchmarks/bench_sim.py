"""Simulator throughput, radar on, side by side in one run (env-steps per second, one core):

1. the single Gymnasium env with ``sklearn.cluster.DBSCAN`` doing the clustering;
2. the single env with our compiled clustering (what ships);
3. the batched simulator (``VectorLongitudinalEnv``) at B = 256 and B = 1024;
4. the batched simulator at B = 256 with the previous compiled clustering (every pair measured,
   neighbourhoods as a boolean matrix) against what ships (each pair once, dropped on depth
   first, neighbour lists): the same observations bit for bit, and the ratio.

Run: ``.venv/bin/python benchmarks/bench_sim.py``
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

from pipelines.sim import radar  # noqa: E402
from pipelines.sim.dbscan import lead_estimate  # noqa: E402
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


@njit(cache=True)
def _exhaustive_dbscan(points, valid, eps, min_samples, nb, count, labels, stack) -> int:
    """The previous kernel (before 2026-12-17): every ordered pair measured, a boolean matrix."""
    n, dim = points.shape
    eps2 = eps * eps
    nb[:, :] = False
    count[:] = 0
    for i in range(n):
        if not valid[i]:
            continue
        for j in range(n):
            if not valid[j]:
                continue
            d2 = 0.0
            for k in range(dim):
                diff = points[i, k] - points[j, k]
                d2 += diff * diff
            if d2 <= eps2:
                nb[i, j] = True
                count[i] += 1
    labels[:] = -1
    label = 0
    for i in range(n):
        if labels[i] != -1 or count[i] < min_samples or not valid[i]:
            continue
        top = 0
        labels[i] = label
        stack[top] = i
        top += 1
        while top > 0:
            top -= 1
            p = stack[top]
            if count[p] < min_samples:
                continue
            for q in range(n):
                if nb[p, q] and labels[q] == -1:
                    labels[q] = label
                    stack[top] = q
                    top += 1
        label += 1
    return label


@njit(cache=True)
def exhaustive_cluster_batch(points, radial_v, valid, eps, min_samples, lane_half_width, min_height, nothing):
    """``cluster_batch`` around the previous kernel (the lead estimate is computed alike)."""
    B, P, _ = points.shape
    d_rel = np.full(B, nothing)
    v_rel = np.zeros(B)
    seen = np.zeros(B, dtype=np.bool_)
    nb = np.empty((P, P), dtype=np.bool_)
    count = np.empty(P, dtype=np.int64)
    labels = np.empty(P, dtype=np.int64)
    stack = np.empty(P, dtype=np.int64)
    sx, sy, sz, sv, cnt = np.empty(P), np.empty(P), np.empty(P), np.empty(P), np.empty(P)
    for b in range(B):
        n_valid = 0
        last = -1
        for i in range(P):
            if valid[b, i]:
                n_valid += 1
                last = i
        if n_valid == 1:
            if abs(points[b, last, 1]) <= lane_half_width and points[b, last, 2] >= min_height:
                d_rel[b], v_rel[b], seen[b] = points[b, last, 0], radial_v[b, last], True
            continue
        k = _exhaustive_dbscan(points[b], valid[b], eps, min_samples, nb, count, labels, stack)
        if k <= 0:
            continue
        d_rel[b], v_rel[b], seen[b] = lead_estimate(
            points[b], radial_v[b], labels, k, lane_half_width, min_height, nothing, sx, sy, sz, sv, cnt
        )
    return d_rel, v_rel, seen


def observed(B: int, steps: int, clustering) -> tuple[float, np.ndarray]:
    """(env-steps/s, every observation) of the batched env with ``clustering`` in the radar."""
    original = radar.cluster_batch
    radar.cluster_batch = clustering
    try:
        env = VectorLongitudinalEnv(B, seed=0)
        env.reset(seed=0)
        rng = np.random.default_rng(0)
        env.step(rng.integers(0, 6, B))
        out = []
        t0 = time.perf_counter()
        for _ in range(steps):
            out.append(env.step(rng.integers(0, 6, B))[0].copy())
        return B * steps / (time.perf_counter() - t0), np.array(out)
    finally:
        radar.cluster_batch = original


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
    observed(64, 5, exhaustive_cluster_batch)  # compile
    prev, ships, same = [], [], True
    for _ in range(3):  # interleaved, so that a load change hits both alike
        r_prev, o_prev = observed(256, 200, exhaustive_cluster_batch)
        r_new, o_new = observed(256, 200, radar.cluster_batch)
        prev.append(r_prev)
        ships.append(r_new)
        same &= np.array_equal(o_prev, o_new)
    print(f"batched B=256, previous clustering {np.median(prev):12,.0f} env-steps/s")
    print(f"batched B=256, what ships          {np.median(ships):12,.0f} env-steps/s   "
          f"({np.median(ships) / np.median(prev):.2f}x; observations identical: {same})")


if __name__ == "__main__":
    main()
