"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""

from __future__ import annotations

from dataclasses import dataclass

from ..section import Section


@dataclass(frozen=True)
class AlarmSettings(Section):
    """``alarm`` (configs/default.yaml)."""

    consecutive: int
    refractory_s: float
    grace_s: float
    alert_margin_s: float
    min_shift_s: float
    shuffles: int
    bootstrap: int
