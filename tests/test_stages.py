"""Cache keys cannot miss a setting: every config key a stage reads is covered by its declaration,
and its code is part of its key."""

from __future__ import annotations

from collections import Counter

import pytest

import pipelines.cache as cache
from conftest import tiny_config
from pipelines.cache import ArtifactStore
from pipelines.reads import TrackedConfig, stage_function
from pipelines.stages import STAGES, cache_params, covered, fingerprint


@pytest.fixture(scope="module")
def reads(tmp_path_factory):
    """Run every stage once (quick settings) on a config that records each key read."""
    from pipelines.config import merge
    from pipelines.pipeline import resolve
    from pipelines.synth import synthesize

    base = tiny_config(subjects=5, minutes=30.0, events_per_hour=[8.0, 10.0])
    cohort = tmp_path_factory.mktemp("cohort") / "dddb-synth"
    synthesize(cohort, base)
    over = {"detect": {"max_epochs": 3, "folds": 2, "search": {"top_k": 1, "budget": 1, "max_epochs": 2},
                       "loso": {"configs": ["C6400_N6_M72"], "models": ["rnn"], "inner_folds": 2}},
            "cnm": {"configs": ["C6400_N6_M72"]},
            "agent": {"episodes": 3, "learning_starts": 200, "num_envs": 4, "guided_episodes": 1,
                      "epsilon_decay_episodes": 2, "checkpoint_every": 2, "select_after": 2, "select_every": 1,
                      "select_scenarios": 2, "algos": ["dd-dqn", "dqn"], "seeds": [0], "algo_seeds": {"dd-dqn": [0]},
                      "n_jobs": 1, "demonstrations": {"episodes": 4, "pretrain_updates": 20}},
            # a rollout costs its steps, almost whatever its batch: short episodes, one batch for
            # the 30 Euro NCAP points
            "sim": {"episode_s": 15.0},
            "evaluate": {"scenarios": 4, "batch": 30, "robustness_scenarios": 2, "delays_s": [0.0, 0.5],
                         "hard_fraction_min": 0.0, "robustness_suites": ["stress"], "detector_overlap": 0.5},
            # the ranking's forest and permutations, small: the same keys are read
            "features": {"rf_trees": 10, "permutation_repeats": 1},
            "paths": {"results_dir": str(tmp_path_factory.mktemp("results"))}}
    log: set = set()
    cfg = TrackedConfig(merge(base, over, "test"), log)
    store = ArtifactStore(tmp_path_factory.mktemp("art"))
    hashed: Counter = Counter()
    real = cache.file_sha256

    def counting(path, *a, **k):
        hashed[str(path)] += 1
        return real(path, *a, **k)

    cache._CONTENT_HASHES.clear()
    cache.file_sha256 = counting
    try:
        # four entry points, each resolving the whole chain above it, as the CLI's commands do
        resolve("features", cfg, store, cohort, cnm="C6400_N6_M72")
        resolve("detector", cfg, store, cohort)
        resolve("agent-comparison", cfg, store, cohort, algos=("dd-dqn", "dqn"))
        resolve("evaluate", cfg, store, cohort, policies=("dd-dqn", "idm"), n_scenarios=4)
    finally:
        cache.file_sha256 = real
    READS["hashed"] = hashed
    return log


READS: dict = {}


@pytest.mark.slow
def test_one_resolver_per_process_hashes_every_file_once(reads):
    """Every stage re-resolves its upstream chain; the store's resolver answers repeats without
    re-hashing recordings or re-verifying artefacts."""
    hashed = READS["hashed"]
    recordings = [p for p in hashed if p.endswith(".edf")]
    assert len(recordings) >= 10  # 5 subjects x 2 trials, plus annotation files
    repeated = {p: n for p, n in hashed.items() if n > 1}
    assert not repeated, f"hashed more than once in one process: {repeated}"


def test_a_changed_file_is_hashed_again(tmp_path):
    f = tmp_path / "rec.edf"
    f.write_bytes(b"a" * 100)
    first = cache.content_sha256(f)
    assert cache.content_sha256(f) == first
    f.write_bytes(b"b" * 100)  # same size, new content and mtime
    assert cache.content_sha256(f) != first


def test_every_key_a_stage_reads_is_in_its_cache_key(reads):
    stages = {s for s, _ in reads}
    assert stages >= {"extract", "hrv", "features", "cv", "search", "benchmark", "detector", "loso", "timelines",
                      "agent", "evaluate"}
    missing = sorted(f"{s}: {p}" for s, p in reads if not covered(s, p))
    assert not missing, "read but not declared in pipelines/stages.py: " + ", ".join(missing)


def test_the_coverage_check_catches_an_under_declared_stage(reads, monkeypatch):
    import dataclasses

    import pipelines.stages as st

    evaluate_reads = {p for s, p in reads if s == "evaluate"}
    assert any(p.startswith("evaluate.robustness") for p in evaluate_reads)
    shrunk = dataclasses.replace(STAGES["evaluate"], reads=("seed", "sim", "baselines"))
    monkeypatch.setitem(st.STAGES, "evaluate", shrunk)
    assert [p for p in evaluate_reads if not covered("evaluate", p)]  # the test above would now fail


def test_declared_values_change_the_key_and_ignored_ones_do_not():
    from pipelines.config import load_config

    a = load_config(None)
    store = ArtifactStore("/nonexistent-root")
    key = lambda c: store.key("evaluate", cache_params(c, "evaluate"), {})
    b = load_config(None, {"evaluate": {"delays_s": [0.0, 2.0]}})
    c = load_config(None, {"evaluate": {"frictions": {"wet": 0.5}}})
    d = load_config(None, {"evaluate": {"batch": 100}})
    e = load_config(None, {"evaluate": {"suite": "stress"}})  # an argument of the call, not of the artefact
    assert len({key(a), key(b), key(c), key(d)}) == 4 and key(e) == key(a)


def test_code_changes_change_the_key(monkeypatch, tmp_path):
    import pipelines.stages as st

    before = fingerprint("evaluate")
    fake = tmp_path / "pkg"
    for rel in STAGES["evaluate"].modules + ("stages.py", "cache.py", "config.py"):
        (fake / rel).parent.mkdir(parents=True, exist_ok=True)
        (fake / rel).write_bytes((st.PACKAGE / rel).read_bytes())
    monkeypatch.setattr(st, "PACKAGE", fake)
    fingerprint.cache_clear()
    assert fingerprint("evaluate") == before  # same source, same fingerprint
    (fake / "sim" / "core.py").write_text((fake / "sim" / "core.py").read_text() + "\n# changed\n")
    fingerprint.cache_clear()
    assert fingerprint("evaluate") != before
    fingerprint.cache_clear()


def test_reads_outside_stage_functions_are_not_attributed():
    log: set = set()
    cfg = TrackedConfig({"a": {"b": 1}}, log)
    _ = cfg["a"]["b"]

    @stage_function("extract")
    def body(c):
        return c["a"]["b"]

    assert body(cfg) == 1 and log == {("extract", "a"), ("extract", "a.b")}


def test_every_module_that_computes_is_some_stage_s_code():
    """A module missing from every declaration would change results without changing any key
    (``agents/settings.py`` holds the DQN variants' switches, for one). Only infrastructure
    that cannot change an artefact (or is in every key: stages, cache, config) is left out."""
    from pipelines.stages import PACKAGE

    declared = {m for s in STAGES.values() for m in s.modules}
    every = {p.relative_to(PACKAGE).as_posix() for p in PACKAGE.rglob("*.py")}
    infrastructure = {
        "__init__.py", "agents/__init__.py", "detect/__init__.py", "sim/__init__.py",
        "stages.py", "cache.py", "config.py",  # in every stage's fingerprint
        "checks.py", "errors.py", "progress.py", "plotting.py",  # checks, messages, the backend
        "download.py", "report.py", "simulate.py", "export.py",  # commands that publish no cached artefact
        "tensorboard.py",  # writes views of artefacts, publishes none
        "pipeline.py", "reads.py",  # which stages are built and which keys they read, not what they compute
        "agent_runs.py",  # which runs are trained in which batch (the same artefacts either way: tested)
        "inputs.py", "stream.py", "lsl.py",  # arguments; the live monitor's session and LSL (no cached artefact)
        "locks.py",  # the store's build locks and leftovers (how it publishes, not what)
        "settings/__init__.py", "settings/section.py", "settings/generate.py",  # the settings' machinery
        *(f"settings/sections/{p.name}" for p in (PACKAGE / "settings" / "sections").glob("*.py")),  # generated
    }
    assert every - declared == infrastructure
