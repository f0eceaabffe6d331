"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""

from __future__ import annotations

from dataclasses import dataclass

from ..section import Section


@dataclass(frozen=True)
class PathsSettings(Section):
    """``paths`` (configs/default.yaml)."""

    data_dir: str | None
    dddb_dir: str
    synth_dir: str
    results_dir: str
    tensorboard_dir: str | None
