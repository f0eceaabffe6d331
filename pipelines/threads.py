"""Thread counts set for a block and restored after it (no process-wide side effects), and the
core count that ``n_jobs: 0`` ("all cores") means."""

from __future__ import annotations

import ctypes
import functools
import os
from collections.abc import Iterator
from contextlib import contextmanager


def cores() -> int:
    """The cores this process may use, what every ``n_jobs: 0`` means: joblib's count, which
    respects CPU affinity, a container's CPU quota and ``LOKY_MAX_CPU_COUNT`` (``os.cpu_count``
    sees the host's cores: 64 on a 64-core host whose container may use 2)."""
    from joblib import cpu_count

    return max(1, int(cpu_count()))


@contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Use ``n`` torch threads inside the block and restore the caller's count after it."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


@contextmanager
def denormals_flushed() -> Iterator[None]:
    """Flush subnormal floats to zero inside the block (CPU), as GPUs do by default.

    Adam's first moments of units that stopped receiving gradient decay geometrically into
    the subnormal range, where every CPU operation on them is ~100x slower: training slowed
    by a third once they appeared. The flush is deterministic, and the default is restored.
    """
    import torch

    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)


def watch_parent(poll_s: float = 0.5) -> None:
    """End this worker when the process that started it is gone, however it ended (SIGKILL
    included): loky's workers otherwise outlived a killed ``drowsy`` by minutes, holding cores
    and memory. A daemon thread polls the parent pid; a reparented worker exits at once."""
    import os
    import threading
    import time

    parent = os.getppid()

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="drowsy-parent-watch", daemon=True).start()


def preload(modules: tuple[str, ...]) -> None:
    """A worker pool's initializer: end with the parent (``watch_parent``), and import the workload's
    heavy modules before its first job.

    loky restarts a worker whose memory grows 300 MB past what it held after its first job
    (its leak heuristic) and warns "A worker stopped while some jobs were given to the
    executor". Importing torch later, or reusing the HRV sweep's workers for the CV, grew
    them past that. A pool per workload (``worker_pool``) with its imports done up front
    leaves nothing for the heuristic to mistake for a leak.
    """
    import importlib

    watch_parent()
    for name in modules:
        importlib.import_module(name)


@contextmanager
def worker_pool(n_jobs: int, modules: tuple[str, ...]) -> Iterator[None]:
    """joblib's loky backend with workers of their own for this workload (an initializer that
    differs from the last pool's makes loky start fresh workers instead of reusing them)."""
    from joblib import parallel_config

    with parallel_config(backend="loky", n_jobs=n_jobs, initializer=preload, initargs=(tuple(modules),)):
        yield


class released:  # noqa: N801  (used like a function: ``delayed(released(fit_fold))(...)``)
    """``fn`` that hands the heap it freed back to the operating system before returning.

    A worker job's freed memory stays in glibc's heap (fragmented arenas), so a worker's
    resident size ratchets up job after job; past 300 MB loky takes it for a leak, restarts
    the worker and warns. Measured on the default HRV sweep's first six configurations:
    +203 MiB resident without, +97 MiB with (mostly one-time caches). Picklable (for loky
    and Dask); elsewhere than glibc a no-op beyond ``gc.collect``.

    Only in another process than the one that wrapped ``fn``: a job run in place (one job, or
    ``n_jobs: 1``) is in the caller's own long-lived process, where loky restarts nothing and a
    full collection of its large heap costs a quarter of a second per job (measured: 64 jobs of
    a test's LOSO study, 16 of its 56 s).
    """

    def __init__(self, fn):
        self.fn = fn
        self.caller = os.getpid()
        functools.update_wrapper(self, fn)

    def __call__(self, *args, **kwargs):
        try:
            return self.fn(*args, **kwargs)
        finally:
            if os.getpid() != self.caller:
                release_memory()


def release_memory() -> None:
    import gc

    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc
        pass
