"""DBSCAN for the radar's small point sets, compiled with numba, exactly like sklearn.

sklearn's algorithm (``sklearn.cluster._dbscan_inner``): points within ``eps``
(inclusive, Euclidean; the point itself counts) are neighbours; a point with at
least ``min_samples`` neighbours is a core point; scanning points in index order,
each unlabelled core point seeds a new cluster that grows breadth-first through
core points' neighbourhoods, labelling every reached point (border points go to
the first cluster that reaches them). This is that algorithm, compiled, so the
labels are sklearn's exactly (``tests/test_sim.py`` compares them on many random
sets). ``cluster_batch`` runs it over a batch of point sets (numba: a 50-point set
costs microseconds, where ``sklearn.cluster.DBSCAN`` costs ~1.5 ms per call).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def dbscan_labels(points: np.ndarray, valid: np.ndarray, eps: float, min_samples: int) -> np.ndarray:
    """Labels (0, 1, ... in sklearn's order; -1 noise or invalid) of one point set (P x D)."""
    n = points.shape[0]
    labels = np.empty(n, dtype=np.int64)
    _dbscan_into(
        points,
        valid,
        eps,
        min_samples,
        np.empty((n, n), dtype=np.int64),
        np.empty(n, dtype=np.int64),
        labels,
        np.empty(n, dtype=np.int64),
        np.empty(n, dtype=np.int64),
    )
    return labels


@njit(cache=True)
def _dbscan_into(points, valid, eps, min_samples, nb, count, labels, stack, order) -> int:
    """sklearn's DBSCAN into preallocated buffers; returns the number of clusters.

    ``nb[i, :count[i]]`` lists i's neighbours in index order, the order in which sklearn's growth
    visits them. Each pair is measured once (the squared distance of (j, i) is that of (i, j) bit
    for bit: the differences only change sign), and a pair whose depth difference alone exceeds
    eps is dropped before the other coordinates are read (a rounded sum of non-negative terms
    never falls below one of them), so the neighbourhoods, and the labels, are those of the
    exhaustive loop over all pairs exactly (``tests/test_sim.py``; ``benchmarks/bench_sim.py``
    times both)."""
    n, dim = points.shape
    eps2 = eps * eps
    count[:] = 0
    m = 0
    for i in range(n):  # the valid points, in index order
        if valid[i]:
            order[m] = i
            m += 1
    # row i receives its neighbours below i while the rows above are scanned (in ascending order),
    # then itself and those above it: every list comes out ascending
    for a in range(m):
        i = order[a]
        for b in range(a, m):
            j = order[b]
            diff = points[i, 0] - points[j, 0]
            d2 = diff * diff
            if d2 > eps2:
                continue
            for k in range(1, dim):
                diff = points[i, k] - points[j, k]
                d2 += diff * diff
            if d2 <= eps2:
                nb[i, count[i]] = j
                count[i] += 1
                if j != i:
                    nb[j, count[j]] = i
                    count[j] += 1
    labels[:] = -1
    label = 0
    for a in range(m):
        i = order[a]
        if labels[i] != -1 or count[i] < min_samples:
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
            for t in range(count[p]):
                q = nb[p, t]
                if labels[q] == -1:
                    labels[q] = label
                    stack[top] = q
                    top += 1
        label += 1
    return label


@njit(cache=True)
def lead_estimate(points, radial_v, labels, k, lane_half_width, min_height, nothing, sx, sy, sz, sv, cnt):
    """(d_rel, v_rel, seen) of one labelled point set: the mean of the centroids of the clusters
    inside the lane and above the road (``sx`` ... ``cnt``: buffers of at least ``k``)."""
    sx[:k] = 0.0
    sy[:k] = 0.0
    sz[:k] = 0.0
    sv[:k] = 0.0
    cnt[:k] = 0.0
    for i in range(points.shape[0]):
        c = labels[i]
        if c >= 0:
            sx[c] += points[i, 0]
            sy[c] += points[i, 1]
            sz[c] += points[i, 2]
            sv[c] += radial_v[i]
            cnt[c] += 1
    acc_x, acc_v, n_lead = 0.0, 0.0, 0
    for c in range(k):
        if abs(sy[c] / cnt[c]) <= lane_half_width and sz[c] / cnt[c] >= min_height:
            acc_x += sx[c] / cnt[c]
            acc_v += sv[c] / cnt[c]
            n_lead += 1
    if n_lead > 0:
        return acc_x / n_lead, acc_v / n_lead, True
    return nothing, 0.0, False


@njit(cache=True)
def cluster_batch(
    points: np.ndarray,
    radial_v: np.ndarray,
    valid: np.ndarray,
    eps: float,
    min_samples: int,
    lane_half_width: float,
    min_height: float,
    nothing: float,
):
    """Lead estimate per point set: (d_rel, v_rel, seen) from the lead clusters' centroids.

    A cluster is the lead's when its centroid is inside the lane and above the road;
    the estimate is the mean of those centroids (forward distance, radial velocity).
    A set with a single valid detection uses it directly (no clustering).
    """
    B, P, _ = points.shape
    d_rel = np.full(B, nothing)
    v_rel = np.zeros(B)
    seen = np.zeros(B, dtype=np.bool_)
    nb = np.empty((P, P), dtype=np.int64)
    count = np.empty(P, dtype=np.int64)
    labels = np.empty(P, dtype=np.int64)
    stack = np.empty(P, dtype=np.int64)
    order = np.empty(P, dtype=np.int64)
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
        k = _dbscan_into(points[b], valid[b], eps, min_samples, nb, count, labels, stack, order)
        if k <= 0:
            continue
        d_rel[b], v_rel[b], seen[b] = lead_estimate(
            points[b], radial_v[b], labels, k, lane_half_width, min_height, nothing, sx, sy, sz, sv, cnt
        )
    return d_rel, v_rel, seen


def canonical(labels: np.ndarray) -> tuple:
    """A partition independent of label names: clusters as sorted tuples of point indices, and the noise."""
    groups: dict[int, list[int]] = {}
    for i, lab in enumerate(labels):
        if lab >= 0:
            groups.setdefault(int(lab), []).append(i)
    return tuple(sorted(tuple(g) for g in groups.values())), tuple(i for i, lab in enumerate(labels) if lab < 0)
