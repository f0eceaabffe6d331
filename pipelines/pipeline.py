"""Stage chaining: each function runs (or reuses from the cache) the stages upstream
of it, so ``drowsy <stage>`` always works on a fresh artefact root."""

from __future__ import annotations

from pathlib import Path

from .cache import Artifact, ArtifactStore
from .progress import Progress


def extract_stage(cfg: dict, store: ArtifactStore, data_dir: str | Path | None = None, *, force: bool = False,
                  progress: Progress | None = None) -> Artifact:
    from .extract import extract

    return extract(cfg, store, data_dir, force=force, progress=progress)


def hrv_stage(cfg: dict, store: ArtifactStore, data_dir=None, *, force: bool = False,
              progress: Progress | None = None) -> dict[str, Artifact]:
    from .features import sweep

    return sweep(cfg, store, extract_stage(cfg, store, data_dir, progress=progress), force=force, progress=progress)


def features_stage(cfg: dict, store: ArtifactStore, cnm_name: str | None = None, data_dir=None, *,
                   force: bool = False, progress: Progress | None = None) -> Artifact:
    from .cnm import by_name
    from .features import sweep
    from .ranking import rank

    name = cnm_name or cfg["features"]["cnm"]
    config = by_name([name], cfg)
    ext = extract_stage(cfg, store, data_dir, progress=progress)
    hrv_art = sweep(cfg, store, ext, config, progress=progress)[name]
    return rank(cfg, store, hrv_art, force=force, progress=progress)
