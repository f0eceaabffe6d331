"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""

from __future__ import annotations

from dataclasses import dataclass

from ..section import Section


@dataclass(frozen=True)
class HrvBandsSettings(Section):
    """``hrv.bands`` (configs/default.yaml)."""

    ulf: list
    vlf: list
    lf: list
    hf: list
    vhf: list


@dataclass(frozen=True)
class HrvSettings(Section):
    """``hrv`` (configs/default.yaml)."""

    features: list
    baseline_step_s: float
    interpolation_rate: int
    psd_method: str
    normalize: bool
    bands: HrvBandsSettings
