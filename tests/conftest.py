"""Shared fixtures: small synthetic cohorts generated once per test session."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pipelines.config import load_config  # noqa: E402
from pipelines.synth import synthesize  # noqa: E402

# keep BLAS from oversubscribing the 2 CI cores when joblib workers start
os.environ.setdefault("OMP_NUM_THREADS", "1")


def tiny_config(**synth) -> dict:
    """The quick profile with a smaller cohort (fast to generate and extract)."""
    base = {"subjects": 3, "trials": 1, "minutes": 30.0, "events_per_hour": [8.0, 10.0]}
    base.update(synth)
    return load_config(ROOT / "configs" / "quick.yaml", {"synth": base, "extract": {"n_jobs": 2}})


@pytest.fixture(scope="session")
def tiny_cohort(tmp_path_factory) -> tuple[Path, dict]:
    cfg = tiny_config()
    dest = tmp_path_factory.mktemp("cohort") / "dddb-synth"
    synthesize(dest, cfg)
    return dest, cfg


@pytest.fixture()
def cohort_copy(tiny_cohort, tmp_path) -> tuple[Path, dict]:
    """A private copy of the tiny cohort that a test may damage."""
    import shutil

    src, cfg = tiny_cohort
    dest = tmp_path / "data"
    shutil.copytree(src, dest)
    return dest, cfg
