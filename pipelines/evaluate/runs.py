"""The one parallel runner: rollout groups packed into simulator calls, on ``evaluate.n_jobs``
processes."""

from __future__ import annotations

import contextlib
from collections.abc import Sequence

from ..rollout import Group, run_groups
from ..settings import Settings
from ..threads import cores, released, worker_pool


def _rollout(cfg, provider, groups, sim_override=None):
    from ..agents.policy import torch_threads

    if sim_override:
        from ..config import merge

        cfg = merge(cfg, {"sim": sim_override}, "robustness")
    with torch_threads(1):  # one thread per rollout: the same floats in a worker and in the main process
        return run_groups(cfg, groups, provider)


def pack(groups: Sequence[tuple[Group, dict | None]], slots: int, workers: int) -> list[list[int]]:
    """Consecutive groups of one simulator setting, together up to ``slots`` scenarios (a group
    alone may hold more), and at least ``workers`` packs where there are as many groups."""
    total = sum(len(g.seeds) for g, _ in groups)
    slots = max(1, min(slots, -(-total // max(workers, 1))))
    packs: list[list[int]] = []
    held = 0
    for i, (g, override) in enumerate(groups):
        if not packs or override != groups[packs[-1][0]][1] or held + len(g.seeds) > slots:
            packs.append([])
            held = 0
        packs[-1].append(i)
        held += len(g.seeds)
    return packs


def rollouts(cfg: Settings, provider, groups: Sequence[tuple[Group, dict | None]], advance=None):
    """``run_episodes`` of every group (with its ``sim`` override, or None), yielding ``(rows,
    traces)`` in the groups' order. Groups are packed into simulator calls of at most
    ``evaluate.rollout_slots`` scenarios (``pack``), run on ``evaluate.n_jobs`` processes (0: all
    cores); the results depend on neither (tested)."""
    from joblib import Parallel, delayed

    workers = cfg.evaluate.n_jobs or cores()
    packs = pack(groups, cfg.evaluate.rollout_slots, workers)
    jobs = [([groups[i][0] for i in p], groups[p[0]][1]) for p in packs]
    n_jobs = min(workers, max(len(jobs), 1))
    with contextlib.ExitStack() as pool:
        if n_jobs == 1:
            gen = (_rollout(cfg, provider, *job) for job in jobs)
        else:  # workers of their own, which end with this process (threads.watch_parent)
            pool.enter_context(worker_pool(n_jobs, ("numba", "torch", "pipelines.rollout")))
            rollout = delayed(released(_rollout))
            gen = Parallel(n_jobs=n_jobs, return_as="generator")(rollout(cfg, provider, *job) for job in jobs)
        for p, results in zip(packs, gen):
            if advance is not None:
                advance(len(p))
            yield from results
