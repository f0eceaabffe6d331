"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""

from __future__ import annotations

from dataclasses import dataclass

from ..section import Section


@dataclass(frozen=True)
class BaselinesSettings(Section):
    """``baselines`` (configs/default.yaml)."""

    headway_s: float
    min_gap_m: float
    max_accel: float
    comfortable_decel: float
    aware_margin_s: float
    aware_min_gap_m: float
    rule_speed_factor: float
