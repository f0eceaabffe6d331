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
n_nan: NaN entries of that window, so the model stage can apply its NaN policy; start_s), ``G.npy``
(recordings x K x F float32: every recording's reference capsules on the grid
``features.json["grid_starts"]``, ``pipelines.baseline``) and ``recordings.csv`` (recording,
subject, trial, duration_s; G.npy's rows).
"""

from __future__ import annotations

import contextlib
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd
from joblib import Parallel, delayed, parallel_config

from . import hrv, spectra
from .cache import Artifact, ArtifactStore
from .cnm import CNM, selected
from .config import require, validates
from .errors import DataError, DrowsyError
from .extract import load_recording_peaks, load_windows
from .progress import Progress, ensure
from .reads import stage_function
from .settings import Settings
from .stages import cache_params
from .threads import cores, released, worker_pool

STAGE = "hrv"


@validates
def validate(cfg: Settings) -> None:
    s = cfg.sweep
    require(s.backend in ("loky", "threading", "dask"), "sweep.backend", "one of loky, threading, dask", s.backend)
    require(s.window_batch >= 1, "sweep.window_batch", "at least 1", s.window_batch)
    require(s.n_jobs >= 0, "sweep.n_jobs", "0 (all cores) or a positive count", s.n_jobs)
    step = cfg.hrv.baseline_step_s
    require(
        isinstance(step, (int, float)) and 0 < step < float("inf"), "hrv.baseline_step_s", "a positive number", step
    )
    hrv.options_from_config(cfg)


def stage_params(cfg: Settings, config: CNM) -> dict:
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
        spectra.clear_caches()


# what each workload's workers import before their first job (threads.preload)
WORKER_MODULES = {
    "sweep": ("numpy", "scipy.signal", "neurokit2", "pipelines.hrv"),
    "detect": ("torch", "pipelines.detect.benchmark"),
}


@contextlib.contextmanager
def execution(cfg: Settings, section: str = "sweep"):
    """joblib's backend as ``cfg.<section>`` configures it (``sweep``: the HRV sweep; ``detect``:
    the CV, the search and the LOSO loop); for Dask, connect (or start a local cluster) first."""
    s = getattr(cfg, section)  # the sweep or the detect section: both have n_jobs, backend, scheduler
    n_jobs = s.n_jobs or cores()
    if s.backend == "loky":
        with worker_pool(n_jobs, WORKER_MODULES[section]):
            yield n_jobs
        return
    if s.backend != "dask":
        with parallel_config(backend=s.backend, n_jobs=n_jobs):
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
        if s.scheduler:
            client = Client(s.scheduler, timeout=f"{s.connect_timeout_s}s")
        else:
            cluster = LocalCluster(
                n_workers=n_jobs, threads_per_worker=1, host="127.0.0.1", dashboard_address=None, processes=True
            )
            client = Client(cluster)
    except (OSError, TimeoutError) as exc:
        raise DrowsyError(
            f"--scheduler {s.scheduler}: cannot reach the Dask scheduler within {s.connect_timeout_s:g} s ({exc})"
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
    cfg: Settings,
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
    recordings, rec_peaks = load_recording_peaks(extract_art)
    fs = float(cfg.data.sampling_rate)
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
    features = cfg.hrv.features
    options = hrv.options_from_config(cfg)
    batch = cfg.sweep.window_batch
    # tasks: (configuration, "windows" | "grid", slice): the windows' capsules and, per
    # recording, the reference capsules on the grid over the whole recording (pipelines.baseline)
    grid_batch = max(1, batch // 16)
    chunks = [
        (i, "windows", slice(a, min(a + batch, len(peaks))))
        for i in range(len(pending))
        for a in range(0, len(peaks), batch)
    ] + [
        (i, "grid", slice(a, min(a + grid_batch, len(rec_peaks))))
        for i in range(len(pending))
        for a in range(0, len(rec_peaks), grid_batch)
    ]
    chunks.sort(key=lambda t: t[0])  # configuration by configuration, so each is published early
    grids = {i: reference_grid(recordings, cfg, c) for i, c in enumerate(pending)}
    per_config: dict[int, dict[str, list]] = {i: {"windows": [], "grid": []} for i in range(len(pending))}
    started: dict[int, float | None] = {i: None for i in range(len(pending))}
    n_chunks = {i: sum(1 for j, *_ in chunks if j == i) for i in range(len(pending))}
    total = int(sum(len(peaks) * c.N + len(rec_peaks) * grids[i].size for i, c in enumerate(pending)))
    with execution(cfg), progress.task(f"hrv: {len(pending)} configurations", total=total) as advance:
        tasks = (
            delayed(released(_task))(
                (peaks if kind == "windows" else rec_peaks)[sl],
                fs,
                pending[i].starts() if kind == "windows" else grids[i],
                pending[i].C,
                features,
                options,
            )
            for i, kind, sl in chunks
        )
        results = Parallel(return_as="generator")(tasks)
        last = time.perf_counter()
        for (i, kind, _sl), values in zip(chunks, results):
            if started[i] is None:
                started[i] = last
            per_config[i][kind].append(values)
            advance(values.shape[0] * values.shape[1])
            if sum(len(v) for v in per_config[i].values()) == n_chunks[i]:
                c = pending[i]
                parts = per_config.pop(i)
                X = np.concatenate(parts["windows"], axis=0)
                G = _inside(np.concatenate(parts["grid"], axis=0), grids[i], recordings, c, fs)
                done[c.name] = _publish(
                    store, cfg, c, inputs, meta, X, (recordings, grids[i], G), features, force, progress, started[i]
                )
                last = time.perf_counter()
    return {c.name: done[c.name] for c in configs}


def reference_grid(recordings: pd.DataFrame, cfg: Settings, config: CNM) -> np.ndarray:
    """The reference capsules' start samples for ``config``: one grid for every recording, as
    long as the longest (``pipelines.baseline.grid``; capsules past a recording's end are NaN)."""
    from .baseline import grid

    fs = float(cfg.data.sampling_rate)
    longest = float(recordings.duration_s.max()) if len(recordings) else 0.0
    return grid(longest, config.C, cfg.hrv.baseline_step_s, fs)


def _inside(G: np.ndarray, starts: np.ndarray, recordings: pd.DataFrame, config: CNM, fs: float) -> np.ndarray:
    """NaN for every grid capsule that does not end inside its recording."""
    G = G.astype(np.float32)
    for r, dur in enumerate(recordings.duration_s.to_numpy(dtype=float)):
        G[r, starts + config.C > int(round(dur * fs))] = np.nan
    return G


def _publish(
    store,
    cfg,
    config: CNM,
    inputs,
    meta: pd.DataFrame,
    X: np.ndarray,
    reference: tuple[pd.DataFrame, np.ndarray, np.ndarray],
    features,
    force,
    progress,
    started=None,
):
    recordings, grid_starts, G = reference

    def build(tmp: Path) -> dict:
        np.save(tmp / "X.npy", X.astype(np.float32))
        np.save(tmp / "G.npy", G.astype(np.float32))
        recordings[["recording", "subject", "trial", "duration_s"]].to_csv(tmp / "recordings.csv", index=False)
        nan = np.isnan(X)
        rows = meta[["window_id", "subject", "trial", "label", "start_s"]].copy()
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
                    "grid_starts": grid_starts.tolist(),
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


def load_reference(art: Artifact) -> dict[tuple[str, int], tuple[np.ndarray, np.ndarray]]:
    """Each recording's reference capsules, ``(subject, trial) -> (start samples, K x F)``."""
    G = art.array("G.npy")
    recs = pd.read_csv(art.file("recordings.csv"))
    starts = np.asarray(json.loads(art.file("features.json").read_text())["grid_starts"], dtype=np.int64)
    if G.ndim != 3 or G.shape[0] != len(recs) or G.shape[1] != starts.size:
        raise DataError(f"{art.path}: reference capsules are inconsistent with recordings.csv (G.npy shape {G.shape})")
    keys = zip(recs.subject.astype(str), recs.trial.to_numpy(dtype=int))
    return {(subject, int(trial)): (starts, G[i]) for i, (subject, trial) in enumerate(keys)}


def sweep_table(cfg: Settings) -> pd.DataFrame:
    """What ``drowsy sweep-configs --list`` prints."""
    fs = cfg.data.sampling_rate
    return pd.DataFrame([c.row(fs) for c in selected(cfg)])
