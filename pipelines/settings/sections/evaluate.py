"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""

from __future__ import annotations

from dataclasses import dataclass

from ..section import Section


@dataclass(frozen=True)
class EvaluateFrictionsSettings(Section):
    """``evaluate.frictions`` (configs/default.yaml)."""

    dry: float
    wet: float
    snow: float


@dataclass(frozen=True)
class EvaluateEuroncapSettings(Section):
    """``evaluate.euroncap`` (configs/default.yaml)."""

    ccrs_speeds_kmh: list
    ccrm_speeds_kmh: list
    ccrm_target_kmh: int
    ccrb_speed_kmh: int
    ccrb_gaps_m: list
    ccrb_decels_mps2: list
    start_ttc_s: float
    ccrb_brake_after_s: float
    repeats: int


@dataclass(frozen=True)
class EvaluateAggregatesSettings(Section):
    """``evaluate.aggregates`` (configs/default.yaml)."""

    metrics: list
    reps: int
    confidence: float
    reference: str
    profile_tau_min: float
    profile_tau_max: float
    profile_points: int


@dataclass(frozen=True)
class EvaluateSettings(Section):
    """``evaluate`` (configs/default.yaml)."""

    scenarios: int
    policies: list
    suite: str
    drowsiness: str
    detector_overlap: float
    hard_fraction_min: float
    batch: int
    n_jobs: int
    rollout_slots: int
    phase_speed_tolerance_mps: float
    robustness: bool
    robustness_suites: list
    robustness_scenarios: int
    delays_s: list
    frictions: EvaluateFrictionsSettings
    heldout_families: list
    heldout_algo: str
    euroncap: EvaluateEuroncapSettings
    aggregates: EvaluateAggregatesSettings
