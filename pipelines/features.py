"""The HRV sweep: features of every capsule of every window, one artefact per CNM configuration.

Work is cut into tasks of (configuration, batch of windows) and run with joblib
(``loky`` processes, ``threading`` or a Dask cluster through joblib's Dask
backend); BLAS is pinned to one thread inside every task, so results are
bit-identical whatever the backend or worker count. Each configuration is
published as its own artefact (``artifacts/hrv/<key>/``) as soon as its last
batch is in, so an interrupted sweep resumes with the configurations it had not
finished.

Artefact files: ``X.npy`` (windows x N x F float32), ``features.json`` (feature
names and the configuration), ``windows.csv`` (window_id, subject, trial, label,
n_nan: NaN entries of that window, so the model stage can apply its NaN policy).
"""

from __future__ import annotations

import contextlib
import json
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd
from joblib import Parallel, delayed, parallel_config

from . import hrv
from .cache import Artifact, ArtifactStore
from .cnm import CNM, selected
from .config import require
from .errors import DataError, DrowsyError
from .extract import load_windows
from .progress import Progress, ensure
from .stages import cache_params, stage_function
from .threads import released, worker_pool

STAGE = "hrv"


def validate(cfg: dict) -> None:
    s = cfg["sweep"]
    require(
        s["backend"] in ("loky", "threading", "dask"), "sweep.backend", "one of loky, threading, dask", s["backend"]
    )
    require(s["window_batch"] >= 1, "sweep.window_batch", "at least 1", s["window_batch"])
    require(s["n_jobs"] >= 0, "sweep.n_jobs", "0 (all cores) or a positive count", s["n_jobs"])
    hrv.options_from_config(cfg)


def stage_params(cfg: dict, config: CNM) -> dict:
    return cache_params(cfg, STAGE, cnm=config.name, C=config.C, N=config.N, L=config.L)


def _task(
    window_peaks: list[np.ndarray],
    sampling_rate: float,
    starts: np.ndarray,
    length: int,
    features: list[str],
    options: dict,
) -> np.ndarray:
    """One (configuration, batch of windows) task; BLAS pinned to one thread for bit-identical sums.

    The DFT bases cached for this configuration's segment lengths (up to tens of MB each,
    more the longer the capsule) are dropped at the end: the next task is usually another
    configuration, and a worker that kept them all grew by gigabytes over the sweep.
    """
    from threadpoolctl import threadpool_limits

    try:
        with threadpool_limits(limits=1):
            return hrv.hrv_batch(window_peaks, sampling_rate, starts, length, features, options)
    finally:
        hrv.clear_caches()


# what each workload's workers import before their first job (threads.preload)
WORKER_MODULES = {
    "sweep": ("numpy", "scipy.signal", "neurokit2", "pipelines.hrv"),
    "detect": ("torch", "pipelines.detect.benchmark"),
}


@contextlib.contextmanager
def execution(cfg: dict, section: str = "sweep"):
    """joblib's backend as ``cfg[section]`` configures it (``sweep``: the HRV sweep; ``detect``:
    the CV, the search and the LOSO loop); for Dask, connect (or start a local cluster) first."""
    s = cfg[section]
    n_jobs = s["n_jobs"] or os.cpu_count() or 1
    if s["backend"] == "loky":
        with worker_pool(n_jobs, WORKER_MODULES[section]):
            yield n_jobs
        return
    if s["backend"] != "dask":
        with parallel_config(backend=s["backend"], n_jobs=n_jobs):
            yield n_jobs
        return
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise DrowsyError(
            f"{section}.backend dask needs the 'distributed' extra: pip install -e '.[distributed]'"
        ) from None
    cluster = None
    try:
        if s["scheduler"]:
            client = Client(s["scheduler"], timeout=f"{s['connect_timeout_s']}s")
        else:
            cluster = LocalCluster(
                n_workers=n_jobs, threads_per_worker=1, host="127.0.0.1", dashboard_address=None, processes=True
            )
            client = Client(cluster)
    except (OSError, TimeoutError) as exc:
        raise DrowsyError(
            f"--scheduler {s['scheduler']}: cannot reach the Dask scheduler within {s['connect_timeout_s']:g} s ({exc})"
        ) from None
    try:
        with parallel_config(backend="dask", n_jobs=-1):
            yield len(client.scheduler_info().get("workers", {})) or n_jobs
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


@stage_function(STAGE)
def sweep(
    cfg: dict,
    store: ArtifactStore,
    extract_art: Artifact,
    configs: list[CNM] | None = None,
    *,
    force: bool = False,
    progress: Progress | None = None,
) -> dict[str, Artifact]:
    """HRV features for every configuration (cached per configuration, resumable)."""
    validate(cfg)
    progress = ensure(progress)
    configs = configs if configs is not None else selected(cfg)
    meta, _, peaks = load_windows(extract_art)
    fs = float(cfg["data"]["sampling_rate"])
    inputs = {"extract": extract_art.key}
    done: dict[str, Artifact] = {}
    pending = []
    fresh = 0
    for c in configs:
        hit, new = (
            (None, False) if force else store.lookup(STAGE, store.key(STAGE, stage_params(cfg, c), inputs), progress)
        )
        fresh += new
        if hit is not None:
            done[c.name] = hit
        else:
            pending.append(c)
    if fresh or (done and pending):  # one status line per command, not one per caller
        progress.message(f"hrv: {len(done)} configuration(s) cached, {len(pending)} to compute")
    store.plan_check(STAGE, [c.name for c in pending])
    if not pending:
        return {c.name: done[c.name] for c in configs}
    features = cfg["hrv"]["features"]
    options = hrv.options_from_config(cfg)
    batch = cfg["sweep"]["window_batch"]
    chunks = [
        (i, slice(a, min(a + batch, len(peaks)))) for i, c in enumerate(pending) for a in range(0, len(peaks), batch)
    ]
    per_config: dict[int, list] = {i: [] for i in range(len(pending))}
    started: dict[int, float | None] = {i: None for i in range(len(pending))}
    n_chunks = {i: sum(1 for j, _ in chunks if j == i) for i in range(len(pending))}
    total = int(sum(len(peaks) * c.N for c in pending))
    with execution(cfg), progress.task(f"hrv: {len(pending)} configurations", total=total) as advance:
        tasks = (
            delayed(released(_task))(peaks[sl], fs, pending[i].starts(), pending[i].C, features, options)
            for i, sl in chunks
        )
        results = Parallel(return_as="generator")(tasks)
        last = time.perf_counter()
        for (i, _sl), values in zip(chunks, results):
            if started[i] is None:
                started[i] = last
            per_config[i].append(values)
            advance(values.shape[0] * values.shape[1])
            if len(per_config[i]) == n_chunks[i]:
                c = pending[i]
                X = np.concatenate(per_config.pop(i), axis=0)
                done[c.name] = _publish(store, cfg, c, inputs, meta, X, features, force, progress, started[i])
                last = time.perf_counter()
    return {c.name: done[c.name] for c in configs}


def _publish(
    store, cfg, config: CNM, inputs, meta: pd.DataFrame, X: np.ndarray, features, force, progress, started=None
):
    def build(tmp: Path) -> dict:
        np.save(tmp / "X.npy", X.astype(np.float32))
        nan = np.isnan(X)
        rows = meta[["window_id", "subject", "trial", "label"]].copy()
        rows["n_nan"] = nan.reshape(len(X), -1).sum(axis=1)
        rows.to_csv(tmp / "windows.csv", index=False)
        (tmp / "features.json").write_text(
            json.dumps(
                {
                    "cnm": config.name,
                    "C": config.C,
                    "N": config.N,
                    "M": float(config.M),
                    "features": features,
                    "capsule_starts": config.starts().tolist(),
                },
                indent=2,
            )
            + "\n"
        )
        return {
            "cnm": config.name,
            "shape": list(X.shape),
            "nan_per_feature": {f: int(nan[..., j].sum()) for j, f in enumerate(features)},
            "windows_with_nan": int((rows.n_nan > 0).sum()),
        }

    return store.publish(STAGE, stage_params(cfg, config), inputs, build, force=force, progress=None, started=started)


def load_features(art: Artifact) -> tuple[np.ndarray, list[str], pd.DataFrame]:
    """(X windows x N x F, feature names, window table) of one configuration."""
    info = json.loads(art.file("features.json").read_text())
    X = art.array("X.npy")
    rows = pd.read_csv(art.file("windows.csv"))
    if X.ndim != 3 or X.shape[0] != len(rows) or X.shape[2] != len(info["features"]):
        raise DataError(f"{art.path}: HRV artefact is inconsistent (X.npy shape {X.shape})")
    return X, info["features"], rows


def sweep_table(cfg: dict) -> pd.DataFrame:
    """What ``drowsy sweep-configs --list`` prints."""
    fs = cfg["data"]["sampling_rate"]
    return pd.DataFrame([c.row(fs) for c in selected(cfg)])
