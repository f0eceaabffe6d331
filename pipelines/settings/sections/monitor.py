"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""

from __future__ import annotations

from dataclasses import dataclass

from ..section import Section


@dataclass(frozen=True)
class MonitorSettings(Section):
    """``monitor`` (configs/default.yaml)."""

    segment_s: float
    pad_s: float
    flat_s: float
    flat_mv: float
    min_beats: int
    rate_tolerance: float
    stall_s: float
    publish: str | None
    lsl_timeout_s: float
    lsl_buffer_s: int
    lsl_gap_s: float
    lsl_linger_s: float
