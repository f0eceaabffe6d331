"""The agent and evaluation stages' build functions (declared in ``stages.py``, called by
``pipeline.Resolver``): training runs in seed batches over the cores, the held-out-family
agents, the training comparison and the paired evaluation."""

from __future__ import annotations

import os
from pathlib import Path

from . import timelines
from .cache import Artifact, ArtifactStore
from .config import merge
from .errors import ConfigError
from .progress import Progress, ensure
from .settings import Settings
from .threads import cores


def _train_quietly(members, store, resume, force, provider, key) -> list[str]:
    from .agents.stage import train_batch

    arts = train_batch(members, store, resume=resume, force=force, theta_provider=provider, theta_key=key)
    return [a.key for a in arts]


def _train_quietly_here(members, store, resume, force, provider, key, progress) -> None:
    from .agents.stage import train_batch

    train_batch(members, store, resume=resume, force=force, theta_provider=provider, theta_key=key, progress=progress)


def seed_batches(
    runs: list[tuple[Settings, str, int]], workers: int, cap: int = 0
) -> list[list[tuple[Settings, str, int]]]:
    """Split training runs ``(cfg, algo, seed)`` into batches that train as one computation:
    runs of one ``batch_signature`` (same network and hyperparameters) together, at most
    ``cap`` per batch (0: as many as keep ``workers`` cores busy, ceil(runs / workers))."""
    from .agents.dqn import DQNConfig, batch_signature

    groups: dict[str, list] = {}
    for c, algo, seed in runs:
        groups.setdefault(batch_signature(DQNConfig.from_config(c, algo, seed)), []).append((c, algo, seed))
    size = cap or -(-len(runs) // max(1, workers))
    batches = [g[i : i + size] for g in groups.values() for i in range(0, len(g), size)]
    return sorted(batches, key=len, reverse=True)  # largest first: the pool finishes together


def check_replay_memory(cfg: Settings, batches: list[list], workers: int) -> None:
    """Refuse, before any training, runs whose replay memories cannot fit at once."""
    from .agents.dqn import DQNConfig, replay_bytes
    from .sim.core import decisions_per_episode

    max_steps = decisions_per_episode(cfg)
    at_once = sorted(
        (sum(replay_bytes(DQNConfig.from_config(c, a, sd), max_steps=max_steps) for c, a, sd in b) for b in batches),
        reverse=True,
    )[:workers]
    need = sum(at_once)
    have = available_memory()
    if have is not None and need > 0.8 * have:  # headroom for the networks, simulators and the OS
        runs = sum(len(b) for b in sorted(batches, key=len, reverse=True)[:workers])
        raise ConfigError(
            f"--seeds / agent.seeds: {runs} runs training at once need {need / 2**30:.1f} GiB of replay memory "
            f"(agent.buffer_size {cfg.agent.buffer_size}, up to {need // max(1, runs) / 2**20:.0f} MiB a run); "
            f"this machine has {have / 2**30:.1f} GiB available: train fewer seeds at once "
            "(agent.seed_batch, agent.n_jobs) or lower agent.buffer_size"
        )


def available_memory() -> int | None:
    """Bytes of memory available to new allocations (Linux MemAvailable), or None if unknown."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def heldout_runs(cfg: Settings, algos: list[str]) -> dict:
    """The held-out-family agents the evaluation's robustness study needs, as ``agents_stage``'s
    ``extra`` (``{"heldout:<family>": (cfg, algo, seed)}``); ``train-agent --algo all`` trains them
    too, in the same batches as the runs of their network shape."""
    from .agents.stage import algo_seeds

    e = cfg.evaluate
    study = e.heldout_algo
    if not (e.robustness and e.heldout_families and study in algos):
        return {}
    first = algo_seeds(cfg, study)[0]
    return {f"heldout:{f}": (heldout_config(cfg, f), study, first) for f in e.heldout_families}


def heldout_config(cfg: Settings, family: str) -> Settings:
    """The config of an agent that never meets ``family``: the family leaves the training mix
    (``sim.scenario.kinds`` / ``weights``), so neither training nor policy selection draws it;
    its parameters stay, so it can still be evaluated."""
    s = cfg.sim.scenario
    keep = [i for i, k in enumerate(s.kinds) if k != family]
    return merge(
        cfg,
        {"sim": {"scenario": {"kinds": [s.kinds[i] for i in keep], "weights": [s.weights[i] for i in keep]}}},
        f"held-out {family}",
    )


def agents_needs(cfg: Settings, request: dict) -> tuple[str, ...]:
    """The timelines, when the agents train on the detector's θ (their keys include the timelines').
    A request naming no runs at all (``{}``: the graph's view, for announcements and the picture)
    is any request, so it needs what runs would."""
    unknown = "algos" not in request and "extra" not in request
    runs = unknown or request.get("algos") or request.get("extra")
    return ("timelines",) if runs and cfg.agent.drowsiness == "detector" else ()


def agents_check(cfg: Settings, data_dir=None, *, algos=(), extra=None, **request) -> None:
    """The algorithms and their settings, and whether every run would fit in memory if none were
    cached: before any work (the timelines upstream may take minutes)."""
    from .agents.stage import algo_seeds, validate

    validate(cfg, list(algos))
    jobs = [(cfg, a, sd) for a in algos for sd in algo_seeds(cfg, a)] + list((extra or {}).values())
    if jobs:
        workers = min(cfg.agent.n_jobs or cores(), len(jobs))
        check_replay_memory(cfg, seed_batches(jobs, workers, cfg.agent.seed_batch), workers)


def agents_stage(
    cfg: Settings,
    store: ArtifactStore,
    inputs: dict,
    *,
    data_dir=None,
    force: bool = False,
    progress: Progress | None = None,
    algos=(),
    extra: dict | None = None,
    resume: bool = False,
) -> dict:
    """Train every (algo, seed) of ``algos``: ``{(algo, seed): artefact}``. ``extra``:
    ``{tag: (cfg, algo, seed)}`` runs of other configs (the held-out-family agents), trained in
    the same worker pool; their artefacts come back under their tag."""
    from .agents.stage import STAGE as STAGE_AGENT
    from .agents.stage import algo_seeds, train_one, train_params

    progress = ensure(progress)
    extra = extra or {}
    jobs = [(cfg, algo, seed, (algo, seed)) for algo in algos for seed in algo_seeds(cfg, algo)]
    jobs += [(c, algo, seed, tag) for tag, (c, algo, seed) in extra.items()]
    provider, key = timelines.theta_source(cfg, inputs.get("timelines"), "train")
    missing = [j for j in jobs if force or not store.has(STAGE_AGENT, train_params(j[0], j[1], j[2], key))]
    store.plan_check(STAGE_AGENT, missing)
    pooled: set = set()  # tags of the runs trained in batches here (announced as built, not as hits)
    if missing:
        workers = min(cfg.agent.n_jobs or cores(), len(missing))
        batches = seed_batches([(c, a, s) for c, a, s, _ in missing], workers, cfg.agent.seed_batch)
        members = [[(c, a, s) for c, a, s in b] for b in batches]
        sizes = ", ".join(str(len(b)) for b in batches)
        what = f"train-agent: {len(missing)} run(s) in {len(batches)} batch(es) of seeds trained together ({sizes})"
        if workers > 1 and len(batches) > 1:
            # independent batches (one torch thread each) on separate cores: the same artefacts as
            # one after the other, since every run seeds its own streams
            from joblib import Parallel, delayed

            from .threads import released, worker_pool

            n = min(workers, len(batches))
            with (
                worker_pool(n, ("torch", "numba", "pipelines.agents.stage")),
                progress.task(f"{what} on {workers} cores", total=len(missing)) as adv,
            ):
                for done in Parallel(n_jobs=n, return_as="generator_unordered")(
                    delayed(released(_train_quietly))(m, store, resume, force, provider, key) for m in members
                ):
                    adv(len(done))
            pooled = {tag for *_, tag in missing}
        else:  # here, with progress: the loop below finds them resolved and says nothing more
            progress.message(what)
            for m in members:
                _train_quietly_here(m, store, resume, force, provider, key, progress)
        force = False  # built now: the loop below loads them

    def run(c: Settings, algo: str, seed: int, tag):
        """One run, loaded (a cache hit, or built above: said as built, not as a hit)."""
        art = train_one(
            c,
            store,
            algo,
            seed,
            resume=resume,
            force=force,
            theta_provider=provider,
            theta_key=key,
            progress=None if tag in pooled else progress,
        )
        if tag in pooled:
            progress.message(f"agent: built {art.path}")
        return art

    runs = {tag: run(c, algo, seed, tag) for c, algo, seed, tag in jobs[len(jobs) - len(extra) :]}
    for c, algo, seed, tag in jobs[: len(jobs) - len(extra)]:
        runs[tag] = run(c, algo, seed, tag)
    return runs


def comparison_asks(up: str, cfg: Settings, request: dict, got: dict) -> dict:
    return request  # the runs it compares are the runs asked for


def comparison_stage(
    cfg: Settings, store: ArtifactStore, inputs: dict, *, data_dir=None, force=False, progress=None, **request
) -> Artifact:
    """The training comparison figure over the main runs (not the held-out-family agents)."""
    from .agents.comparison import comparison

    runs = {tag: art for tag, art in inputs["agent"].items() if not isinstance(tag, str)}
    return comparison(cfg, store, runs, progress=progress)


def evaluate_needs(cfg: Settings, request: dict) -> tuple[str, ...]:
    """The agents its policies name, and the timelines when θ comes from the detector. A request
    without policies (``{}``: the graph's view) is any request, so it needs the agents too: an
    announcement that left them out let ``evaluate --no-upstream`` train every agent unasked."""
    from .agents.settings import ALGOS

    named = "policies" not in request or any(p in ALGOS for p in request["policies"])
    agents = ("agent",) if named else ()
    return agents + (("timelines",) if cfg.evaluate.drowsiness == "detector" else ())


def evaluate_asks(up: str, cfg: Settings, request: dict, got: dict) -> dict:
    from .agents.settings import ALGOS

    algos = tuple(p for p in request["policies"] if p in ALGOS)
    return {"algos": algos, "extra": heldout_runs(cfg, list(algos))} if up == "agent" else {}


def evaluate_check(cfg: Settings, data_dir=None, *, policies=(), n_scenarios=0, suite=None) -> None:
    """The suite, the scenario count and the policies, before the agents train."""
    from .evaluate import check_policies, validate

    validate(cfg, suite or cfg.evaluate.suite, n_scenarios)
    check_policies(cfg, list(policies))


def evaluate_stage(
    cfg: Settings,
    store: ArtifactStore,
    inputs: dict,
    *,
    data_dir=None,
    force: bool = False,
    progress: Progress | None = None,
    policies=(),
    n_scenarios: int = 0,
    suite: str | None = None,
) -> Artifact:
    """The paired evaluation of ``policies`` on ``n_scenarios`` per suite."""
    from .evaluate import evaluate

    agent_runs: dict = {}
    heldout = {}
    for tag, art in inputs.get("agent", {}).items():
        if isinstance(tag, str):
            heldout[tag.split(":", 1)[1]] = art
        else:
            agent_runs.setdefault(tag[0], {})[tag[1]] = art
    provider, key = timelines.theta_source(cfg, inputs.get("timelines"), "evaluate")
    return evaluate(
        cfg,
        store,
        list(policies),
        agent_runs,
        n_scenarios,
        provider,
        key,
        suite=suite or cfg.evaluate.suite,
        force=force,
        progress=progress,
        heldout_runs=heldout,
    )
