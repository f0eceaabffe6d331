"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""

from __future__ import annotations

from dataclasses import dataclass

from ..section import Section


@dataclass(frozen=True)
class DownloadSettings(Section):
    """``download`` (configs/default.yaml)."""

    zenodo_api: str
    dryad_api: str
    timeout_s: float
    retries: int
    chunk_bytes: int
