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


def benchmark_stage(cfg: dict, store: ArtifactStore, data_dir=None, *, force: bool = False,
                    progress: Progress | None = None):
    """HRV sweep -> phase 1 -> phase 2 -> selection; returns (hrv artefacts, benchmark artefact)."""
    from .detect.benchmark import benchmark

    hrv_arts = hrv_stage(cfg, store, data_dir, progress=progress)
    return hrv_arts, benchmark(cfg, store, hrv_arts, force=force, progress=progress)


def detector_stage(cfg: dict, store: ArtifactStore, data_dir=None, *, force: bool = False,
                   progress: Progress | None = None) -> Artifact:
    """The final detector of the selected (model, configuration), training upstream stages if needed."""
    from .detect.final import train_detector

    hrv_arts, bench = benchmark_stage(cfg, store, data_dir, progress=progress)
    selection = bench.summary["selection"]
    return train_detector(cfg, store, hrv_arts[selection["cnm"]], selection, force=force, progress=progress)


def export_results(cfg: dict, arts: list[Artifact], names: list[str]) -> Path:
    """Copy the human-facing files of stage artefacts into ``paths.results_dir``."""
    import shutil

    out = Path(cfg["paths"]["results_dir"])
    out.mkdir(parents=True, exist_ok=True)
    for art in arts:
        for name in names:
            if name in art.manifest["files"]:
                tmp = out / f".{name}.tmp"
                shutil.copyfile(art.path / name, tmp)
                tmp.replace(out / name)
    return out
