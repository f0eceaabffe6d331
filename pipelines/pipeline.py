"""Stage chaining: each function runs (or reuses from the cache) the stages upstream
of it, so ``drowsy <stage>`` always works on a fresh artefact root."""

from __future__ import annotations

import json
import os
from pathlib import Path

from . import timelines
from .cache import Artifact, ArtifactStore
from .config import merge
from .errors import ConfigError
from .progress import Progress, ensure
from .settings import Settings


def resolve(
    stage: str,
    cfg: Settings,
    store: ArtifactStore,
    data_dir=None,
    *,
    force: bool = False,
    progress: Progress | None = None,
):
    """Stage ``stage``'s artefact for ``cfg``: from the cache, or built with whatever upstream it
    needs, by the build function its declaration names (``pipelines/stages.py``)."""
    from .stages import builder

    return builder(stage)(cfg, store, data_dir, force=force, progress=progress)


def extract_stage(
    cfg: Settings,
    store: ArtifactStore,
    data_dir: str | Path | None = None,
    *,
    force: bool = False,
    progress: Progress | None = None,
) -> Artifact:
    from .extract import extract

    return extract(cfg, store, data_dir, force=force, progress=progress)


def hrv_stage(
    cfg: Settings, store: ArtifactStore, data_dir=None, *, force: bool = False, progress: Progress | None = None
) -> dict[str, Artifact]:
    from .features import sweep

    return sweep(cfg, store, extract_stage(cfg, store, data_dir, progress=progress), force=force, progress=progress)


def features_stage(
    cfg: Settings,
    store: ArtifactStore,
    cnm_name: str | None = None,
    data_dir=None,
    *,
    force: bool = False,
    progress: Progress | None = None,
) -> Artifact:
    from .cnm import by_name
    from .features import sweep
    from .ranking import rank

    name = cnm_name or cfg.features.cnm
    config = by_name([name], cfg)
    ext = extract_stage(cfg, store, data_dir, progress=progress)
    hrv_art = sweep(cfg, store, ext, config, progress=progress)[name]
    return rank(cfg, store, hrv_art, force=force, progress=progress)


def benchmark_stage(
    cfg: Settings, store: ArtifactStore, data_dir=None, *, force: bool = False, progress: Progress | None = None
):
    """HRV sweep -> phase 1 -> phase 2 -> selection; returns (hrv artefacts, benchmark artefact)."""
    from .detect.benchmark import benchmark

    check_cohort_for_outer(cfg, data_dir)

    hrv_arts = hrv_stage(cfg, store, data_dir, progress=progress)
    return hrv_arts, benchmark(cfg, store, hrv_arts, force=force, progress=progress)


def benchmark_artifact(
    cfg: Settings, store: ArtifactStore, data_dir=None, *, force: bool = False, progress: Progress | None = None
) -> Artifact:
    """The benchmark stage's own artefact (``benchmark_stage`` without the HRV artefacts)."""
    return benchmark_stage(cfg, store, data_dir, force=force, progress=progress)[1]


def detector_stage(
    cfg: Settings, store: ArtifactStore, data_dir=None, *, force: bool = False, progress: Progress | None = None
) -> Artifact:
    """The final detector of the selected (model, configuration), training upstream stages if needed."""
    from .detect.final import train_detector

    hrv_arts, bench = benchmark_stage(cfg, store, data_dir, progress=progress)
    selection = bench.summary["selection"]
    return train_detector(cfg, store, hrv_arts[selection["cnm"]], selection, force=force, progress=progress)


def detector_for(cfg: Settings, store: ArtifactStore, path: str | Path | None = None, *, progress=None):
    """The detector artefact at ``path``, else the current config's (never another profile's),
    trained with its upstream stages if missing."""
    from .detect.final import Detector
    from .report import for_config

    if path is not None:
        return Detector(store.load_path(path, "detector"))
    return Detector(for_config(store, "detector", cfg)[0] or detector_stage(cfg, store, progress=progress))


def check_cohort_for_outer(cfg: Settings, data_dir=None) -> None:
    """``detect.outer: loso`` needs at least 3 subjects: checked from the recordings' names (or,
    for the synthetic cohort not yet generated, ``synth.subjects``) before any work."""
    from .data import list_recordings
    from .errors import ConfigError

    if cfg.detect.outer != "loso":
        return
    explicit = data_dir or cfg.paths.data_dir
    dddb = Path(cfg.paths.dddb_dir)
    if explicit or (dddb.is_dir() and any(dddb.glob("*.edf"))):
        source = Path(explicit) if explicit else dddb
        n = len({p.stem.split("_")[0] for p in list_recordings(source)})
    else:
        source, n = Path(cfg.paths.synth_dir), cfg.synth.subjects
    if n < 3:
        raise ConfigError(
            f"detect.outer loso needs at least 3 subjects; {source} has {n} (set detect.outer: holdout, "
            "or use more subjects)"
        )


def loso_stage(
    cfg: Settings, store: ArtifactStore, data_dir=None, *, force: bool = False, progress: Progress | None = None
) -> Artifact:
    """The nested leave-one-subject-out study over ``detect.loso``'s candidate configurations."""
    from .cnm import by_name
    from .detect.loso import nested_loso
    from .features import sweep

    check_cohort_for_outer(cfg, data_dir)
    ext = extract_stage(cfg, store, data_dir, progress=progress)
    arts = sweep(cfg, store, ext, by_name(cfg.detect.loso.configs, cfg), progress=progress)
    return nested_loso(cfg, store, arts, force=force, progress=progress)


def plan(store: ArtifactStore, call):
    """Run ``call()`` with ``store`` resolving cached artefacts only: returns ``(result, None)``
    when everything it needs is cached, else ``(None, MissingStage)`` for the first artefact it
    would build. The cached artefacts it resolved are remembered by the store, so the real run
    after it neither re-hashes nor re-announces them."""
    from .cache import MissingStage

    store.plan_only = True
    try:
        return call(), None
    except MissingStage as missing:
        return None, missing
    finally:
        store.plan_only = False


def build_order(first: str, targets: set[str], cfg: Settings | None = None) -> list[str]:
    """The declared stages from ``first`` down to ``targets``: each is downstream of ``first``
    (or is it) and upstream of a target (or is one) under these settings, in declared order."""
    from .stages import STAGES

    up: dict[str, set[str]] = {}

    def upstream_closure(name: str) -> set[str]:
        if name not in up:
            parents = STAGES[name].upstream_for(cfg) if name in STAGES else ()
            up[name] = {name}.union(*(upstream_closure(u) for u in parents))
        return up[name]

    if first == "synth":
        return ["synth"] + [s for s in STAGES if any(s in upstream_closure(t) for t in targets)]
    needed = set().union(*(upstream_closure(t) for t in targets)) if targets else set()
    return [s for s in STAGES if s in needed and first in upstream_closure(s)]


def estimate_s(store: ArtifactStore, stages: list[str], count: int = 1) -> tuple[float, list[str]]:
    """Seconds the listed stages took when last built in this artefact root (their manifests;
    the first stage ``count`` times), and the stages never built here (no estimate for them)."""
    total, unknown = 0.0, []
    for i, stage in enumerate(stages):
        rows = [r for r in store.list(stage) if r["valid"]]
        if not rows:
            unknown.append(stage)
            continue
        seconds = json.loads((max(rows, key=lambda r: r["created"])["path"] / "manifest.json").read_text())["seconds"]
        total += float(seconds) * (count if i == 0 else 1)
    return total, unknown


def export_results(cfg: Settings, arts: list[Artifact], names: list[str]) -> Path:
    """Copy the human-facing files of stage artefacts into ``paths.results_dir``."""
    import shutil

    out = Path(cfg.paths.results_dir)
    out.mkdir(parents=True, exist_ok=True)
    for art in arts:
        for name in names:
            if name in art.manifest["files"]:
                tmp = out / f".{name}.tmp"
                shutil.copyfile(art.path / name, tmp)
                tmp.replace(out / name)
    return out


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


def agents_stage(
    cfg: Settings,
    store: ArtifactStore,
    algos: list[str],
    *,
    resume: bool = False,
    force: bool = False,
    data_dir=None,
    progress: Progress | None = None,
    extra: dict | None = None,
):
    """Train every (algo, seed); with several algorithms, also the comparison figure. ``extra``:
    ``{tag: (cfg, algo, seed)}`` runs of other configs (the held-out-family agents), trained in
    the same worker pool; their artefacts come back in ``runs[tag]``."""
    from .agents.comparison import comparison
    from .agents.stage import STAGE as STAGE_AGENT
    from .agents.stage import algo_seeds, train_one, train_params, validate

    validate(cfg, algos)
    progress = ensure(progress)
    jobs = [(cfg, algo, seed, (algo, seed)) for algo in algos for seed in algo_seeds(cfg, algo)]
    jobs += [(c, algo, seed, tag) for tag, (c, algo, seed) in (extra or {}).items()]
    workers = min(cfg.agent.n_jobs or os.cpu_count() or 1, len(jobs))
    # before any work (the timelines below may take minutes): would every run fit if none were cached?
    check_replay_memory(cfg, seed_batches([j[:3] for j in jobs], workers, cfg.agent.seed_batch), workers)
    provider, key = timelines.drowsiness_source(cfg, store, cfg.agent.drowsiness, "train", data_dir, progress)
    missing = [j for j in jobs if force or not store.has(STAGE_AGENT, train_params(j[0], j[1], j[2], key))]
    if missing and store.plan_only:
        from .cache import MissingStage

        raise MissingStage(STAGE_AGENT, "", count=len(missing))
    pooled: set = set()  # tags of the runs trained in batches here (announced as built, not as hits)
    if missing:
        workers = min(cfg.agent.n_jobs or os.cpu_count() or 1, len(missing))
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

    runs = {tag: run(c, algo, seed, tag) for c, algo, seed, tag in jobs[len(jobs) - len(extra or {}) :]}
    todo = [(algo, seed) for algo in algos for seed in algo_seeds(cfg, algo)]
    for algo, seed in todo:
        runs[(algo, seed)] = run(cfg, algo, seed, (algo, seed))
    main_runs = {k: v for k, v in runs.items() if k in set(todo)}
    comp = comparison(cfg, store, main_runs, progress=progress) if len(algos) > 1 else None
    return runs, comp


def evaluate_stage(
    cfg: Settings,
    store: ArtifactStore,
    policies: list[str],
    n_scenarios: int,
    *,
    data_dir=None,
    suite: str | None = None,
    force: bool = False,
    progress: Progress | None = None,
) -> Artifact:
    """Check everything, train (or reuse) the agents the policies need, then the paired evaluation."""
    from .agents.settings import ALGOS
    from .agents.settings import validate as validate_agents
    from .evaluate import check_policies, evaluate, validate

    suite = suite or cfg.evaluate.suite
    validate(cfg, suite, n_scenarios)
    check_policies(cfg, policies)
    algos = [p for p in policies if p in ALGOS]
    validate_agents(cfg, algos)
    extra = heldout_runs(cfg, algos)
    runs, _ = (
        agents_stage(cfg, store, algos, data_dir=data_dir, progress=progress, extra=extra) if algos else ({}, None)
    )
    agent_runs: dict = {}
    heldout = {}
    for tag, art in runs.items():
        if isinstance(tag, str):
            heldout[tag.split(":", 1)[1]] = art
        else:
            agent_runs.setdefault(tag[0], {})[tag[1]] = art
    provider, key = timelines.drowsiness_source(cfg, store, cfg.evaluate.drowsiness, "evaluate", data_dir, progress)
    return evaluate(
        cfg,
        store,
        policies,
        agent_runs,
        n_scenarios,
        provider,
        key,
        suite=suite,
        force=force,
        progress=progress,
        heldout_runs=heldout,
    )
