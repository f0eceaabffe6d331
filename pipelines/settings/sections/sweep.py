"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""

from __future__ import annotations

from dataclasses import dataclass

from ..section import Section


@dataclass(frozen=True)
class SweepSettings(Section):
    """``sweep`` (configs/default.yaml)."""

    n_jobs: int
    backend: str
    scheduler: str | None
    window_batch: int
    connect_timeout_s: float
