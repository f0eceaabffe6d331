"""The one parallel runner: ``run_episodes`` for every job, on ``evaluate.n_jobs`` processes."""

from __future__ import annotations

import contextlib

from ..rollout import run_episodes
from ..settings import Settings
from ..threads import released, worker_pool


def _rollout(cfg, provider, policy, seeds, condition, kinds, keep, sim_override=None):
    from ..agents.policy import torch_threads

    if sim_override:
        from ..config import merge

        cfg = merge(cfg, {"sim": sim_override}, "robustness")
    with torch_threads(1):  # one thread per rollout: the same floats in a worker and in the main process
        return run_episodes(cfg, policy, seeds, condition, provider, kinds, keep_traces=keep)


def rollouts(cfg: Settings, provider, jobs: list[tuple], advance=None):
    """``run_episodes`` for every job ``(policy, seeds, condition, kinds, keep_traces[, sim
    override])``, yielding ``(rows, traces)`` in the jobs' order, on ``evaluate.n_jobs`` processes
    (0: all cores); the results do not depend on the count (tested)."""
    import os

    from joblib import Parallel, delayed

    n_jobs = min(cfg.evaluate.n_jobs or os.cpu_count() or 1, max(len(jobs), 1))
    with contextlib.ExitStack() as pool:
        if n_jobs == 1:
            gen = (_rollout(cfg, provider, *job) for job in jobs)
        else:  # workers of their own, which end with this process (threads.watch_parent)
            pool.enter_context(worker_pool(n_jobs, ("numba", "torch", "pipelines.rollout")))
            rollout = delayed(released(_rollout))
            gen = Parallel(n_jobs=n_jobs, return_as="generator")(rollout(cfg, provider, *job) for job in jobs)
        for res in gen:
            if advance is not None:
                advance(1)
            yield res
