"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""

from __future__ import annotations

from dataclasses import dataclass

from ..section import Section


@dataclass(frozen=True)
class ExtractRejectSettings(Section):
    """``extract.reject`` (configs/default.yaml)."""

    min_beats: int
    min_rr_s: float
    max_rr_s: float
    max_bad_rr_fraction: float
    flat_mv: float


@dataclass(frozen=True)
class ExtractSettings(Section):
    """``extract`` (configs/default.yaml)."""

    n_jobs: int
    window_s: float
    clean_method: str
    peak_method: str
    correct_peaks: bool
    dew_align: str
    dew_min_gap_s: float
    nsrw_guard_s: float
    nsrw_per_dew: int
    nsrw_time_matched: bool
    baseline_s: float
    reject: ExtractRejectSettings
    peak_tolerance_s: float
