"""Worker pools that stay quiet: each workload gets workers of its own with its imports done,
jobs hand freed memory back, and the HRV sweep's per-configuration caches do not pile up in a
worker (what made loky mistake growth for a leak, restart workers and warn)."""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import numpy as np
import pytest
from joblib import Parallel, delayed

from pipelines import hrv, spectra
from pipelines.config import load_config
from pipelines.features import _task
from pipelines.threads import released, worker_pool


def _square(x):
    return x * x


def _has(module):
    import sys

    return module in sys.modules


def test_released_returns_what_the_function_returns_and_pickles():
    job = pickle.loads(pickle.dumps(released(_square)))
    assert job(7) == 49 and job.__name__ == "_square"


def test_released_frees_memory_in_a_worker_not_in_the_process_that_wrapped_it(monkeypatch):
    import pipelines.threads as threads

    calls = []
    monkeypatch.setattr(threads, "release_memory", lambda: calls.append(1))
    job = released(_square)
    assert job(3) == 9 and calls == []  # in place: the caller's own heap is left alone
    moved = pickle.loads(pickle.dumps(job))
    moved.caller = -1  # as in a loky or Dask worker: another process than the wrapper's
    assert moved(4) == 16 and calls == [1]


def test_a_workload_pool_has_its_imports_before_the_first_job():
    with worker_pool(2, ("json", "pipelines.stats")):
        seen = Parallel()(delayed(_has)("pipelines.stats") for _ in range(2))
    assert seen == [True, True]


def test_an_hrv_task_leaves_no_cached_bases_behind():
    """Each configuration's segment lengths give DFT bases of up to tens of MB; a task drops
    them, so a worker's memory does not grow with every configuration of the sweep."""
    cfg = load_config(None)
    rng = np.random.default_rng(0)
    fs = float(cfg["data"]["sampling_rate"])
    peaks = [np.cumsum(rng.uniform(0.7, 1.1, 150) * fs).astype(np.int64) for _ in range(2)]
    length = int(120 * fs)
    starts = np.array([0, int(10 * fs)])
    args = (peaks, fs, starts, length, cfg["hrv"]["features"], hrv.options_from_config(cfg))
    direct = hrv.hrv_batch(*args)
    assert spectra._dft_basis.cache_info().currsize > 0  # the computation caches bases ...
    values = _task(*args)
    assert spectra._dft_basis.cache_info().currsize == 0  # ... which the sweep's task drops
    np.testing.assert_array_equal(values, direct)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (exited, not yet reaped) counts as gone
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize("how", ["SIGKILL", "SIGTERM"])
def test_workers_end_with_their_parent(tmp_path, how):
    """A killed ``drowsy`` (SIGTERM, or SIGKILL, which no handler sees) leaves no worker behind:
    each loky worker of ``threads.worker_pool`` watches its parent and exits once it is gone."""
    import signal
    import subprocess
    import sys
    import time

    script = (
        "import os, sys, time\n"
        "from joblib import Parallel, delayed\n"
        "from pipelines.threads import worker_pool\n"
        "with worker_pool(2, ('numpy',)):\n"
        "    pids = set(Parallel(n_jobs=2)(delayed(os.getpid)() for _ in range(8)))\n"
        "    print(' '.join(map(str, sorted(pids))), flush=True)\n"
        "    time.sleep(120)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True,
                            cwd=Path(__file__).resolve().parent.parent)
    workers = [int(p) for p in proc.stdout.readline().split()]
    assert workers and proc.pid not in workers and all(_alive(w) for w in workers)
    proc.send_signal(getattr(signal, how))
    proc.wait(timeout=30)
    deadline = time.monotonic() + 15
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = [w for w in workers if _alive(w)]
    for w in left:  # do not leave them to the next test either
        os.kill(w, signal.SIGKILL)
    assert not left, f"workers {left} outlived their parent ({how})"
