"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""

from __future__ import annotations

from dataclasses import dataclass

from ..section import Section


@dataclass(frozen=True)
class DataSettings(Section):
    """``data`` (configs/default.yaml)."""

    sampling_rate: int
    ecg_channel: str | None
    event_annotation: str | None
