"""Shared fixtures: small synthetic cohorts generated once per test session."""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pipelines.config import load_config, merge  # noqa: E402
from pipelines.synth import synthesize  # noqa: E402

# keep BLAS from oversubscribing the 2 CI cores when joblib workers start
os.environ.setdefault("OMP_NUM_THREADS", "1")
# ... and every ``n_jobs: 0`` ("all cores", ``threads.cores``) means one process here: `make test`
# already runs a test worker per core, and beside the other one, starting loky's workers (each
# importing NeuroKit2 or torch again) cost more than it bought (the trained detector fixture:
# 58 s of wall and 64 s of CPU on two workers, 28 s and 24 s in one process, same artefacts).
# A test of a parallel path names its worker count (the sweep's, phase 1's, extract's,
# training's and the evaluation's invariance tests, the end-to-end chain's training).
os.environ.setdefault("LOKY_MAX_CPU_COUNT", "1")


def tiny_config(**synth) -> dict:
    """The quick profile with a smaller cohort (fast to generate and extract), in one process:
    beside the other test worker, starting loky's workers (each importing NeuroKit2 and torch
    again) cost more than they bought. The parallel paths are checked where a test rebuilds an
    artefact anyway (extract's forced rebuild, phase 1 beside Dask, the sweep's worker counts)."""
    base = {"subjects": 3, "trials": 1, "minutes": 30.0, "events_per_hour": [8.0, 10.0]}
    base.update(synth)
    return load_config(ROOT / "configs" / "quick.yaml", {"synth": base, "extract": {"n_jobs": 1}})


@pytest.fixture(scope="session")
def tiny_cohort(tmp_path_factory) -> tuple[Path, dict]:
    cfg = tiny_config()
    dest = tmp_path_factory.mktemp("cohort") / "dddb-synth"
    synthesize(dest, cfg)
    return dest, cfg


@pytest.fixture(scope="session")
def tiny_extracted(tiny_cohort, tmp_path_factory):
    """The tiny cohort extracted once per session: (artefact, its store, cfg, cohort dir). Shared
    by the extract, HRV and sweep tests instead of each re-extracting the same recordings."""
    from pipelines.cache import ArtifactStore
    from pipelines.extract import extract

    dest, cfg = tiny_cohort
    store = ArtifactStore(tmp_path_factory.mktemp("extracted"))
    return extract(cfg, store, dest), store, cfg, dest


@pytest.fixture()
def cohort_copy(tiny_cohort, tmp_path) -> tuple[Path, dict]:
    """A private copy of the tiny cohort that a test may damage."""
    import shutil

    src, cfg = tiny_cohort
    dest = tmp_path / "data"
    shutil.copytree(src, dest)
    return dest, cfg


# A trained detector on a 6-subject cohort, shared by the detection, monitor and export tests.
def detect_cfg(**detect):
    cfg = tiny_config(subjects=6, minutes=40.0, events_per_hour=[8.0, 10.0])
    d = {"folds": 3, "max_epochs": 3, "patience": 2, "n_jobs": 1, "search": {"top_k": 0}}
    d.update(detect)
    return merge(cfg, {"detect": d}, "test")  # settings are immutable: a change is a new config


def shared_dir(tmp_path_factory, name: str) -> Path:
    """A directory every xdist worker of this run sees (the run's base temp, above the workers'
    own), so that a session fixture is built once, not once per worker."""
    base = tmp_path_factory.getbasetemp()
    return (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / name


@contextmanager
def built_once(root: Path):
    """Hold ``root``'s build lock; yields whether ``root`` still has to be built (the first
    worker builds it, the others wait for it and reuse what it left)."""
    from pipelines.locks import build_lock

    root.mkdir(parents=True, exist_ok=True)
    with build_lock(root / ".lock", f"fixture/{root.name}"):
        done = root / ".complete"
        yield not done.exists()
        done.touch()


@pytest.fixture(scope="session")
def world(tmp_path_factory):
    """A 6-subject cohort, extracted and swept over two configurations, in one artefact store
    that every worker shares (built once per run; tests that damage an artefact copy it first)."""
    from pipelines.cache import ArtifactStore
    from pipelines.cnm import by_name
    from pipelines.extract import extract
    from pipelines.features import sweep

    root = shared_dir(tmp_path_factory, "detect")
    cfg = detect_cfg()
    with built_once(root) as first:
        if first:
            synthesize(root / "cohort", cfg)
        store = ArtifactStore(root / "art")  # the second worker's builds are cache hits
        ext = extract(cfg, store, root / "cohort")
        hrv_arts = sweep(cfg, store, ext, by_name(["C6400_N6_M72", "C10240_N2_M50"], cfg))
    return cfg, store, hrv_arts, root


@pytest.fixture(scope="session")
def trained(world, tmp_path_factory):
    from pipelines import pipeline
    from pipelines.detect.final import train_detector

    cfg, store, hrv_arts, _ = world
    with built_once(shared_dir(tmp_path_factory, "trained")):
        # the benchmark's build functions over these two configurations (phase 1, the search, the selection)
        inputs = {"hrv": hrv_arts}
        inputs["cv"] = pipeline.cv_stage(cfg, store, inputs)
        inputs["search"] = pipeline.search_stage(cfg, store, inputs)
        bench = pipeline.benchmark_stage(cfg, store, inputs)
        sel = bench.summary["selection"]
        cfg_final = merge(cfg, {"detect": {"max_epochs": 40, "patience": 8}}, "test")
        det = train_detector(cfg_final, store, hrv_arts[sel["cnm"]], sel)
    return cfg_final, store, bench, det


# The longest test files first (seconds on a 2-core machine, `pytest --durations`): `make test`
# hands whole files to the cores (xdist's loadfile), so starting the longest ones first keeps
# both cores busy to the end instead of leaving the end-to-end chain running alone.
LONGEST_FIRST = ["test_end_to_end.py", "test_monitor.py", "test_evaluation.py", "test_detect.py",
                 "test_stages.py", "test_loso.py", "test_agents.py", "test_seed_batch.py", "test_lsl.py"]


def pytest_collection_modifyitems(items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: the rest keep their order
