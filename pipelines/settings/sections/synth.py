"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""

from __future__ import annotations

from dataclasses import dataclass

from ..section import Section


@dataclass(frozen=True)
class SynthDrowsySettings(Section):
    """``synth.drowsy`` (configs/default.yaml)."""

    episode_s: list
    ramp_s: list
    press_latency_s: list
    recovery_s: float
    hr_change_bpm: list
    log_hf_gain: list
    log_lf_gain: list
    resp_slowing: list


@dataclass(frozen=True)
class SynthNuisanceSettings(Section):
    """``synth.nuisance`` (configs/default.yaml)."""

    hr_bpm: float
    log_hf_sd: float
    log_lf_sd: float
    period_s: list


@dataclass(frozen=True)
class SynthTimeOnTaskSettings(Section):
    """``synth.time_on_task`` (configs/default.yaml)."""

    hr_bpm_per_hour: float
    log_hf_per_hour: float
    log_lf_per_hour: float


@dataclass(frozen=True)
class SynthNoiseSettings(Section):
    """``synth.noise`` (configs/default.yaml)."""

    baseline_mv: float
    mains_mv: float
    mains_hz: float
    muscle_mv: float
    artefacts_per_hour: float
    artefact_s: list
    artefact_mv: float


@dataclass(frozen=True)
class SynthSettings(Section):
    """``synth`` (configs/default.yaml)."""

    subjects: int
    trials: int
    minutes: float
    sampling_rate: int
    n_jobs: int
    hr_mean_bpm: float
    hr_sd_bpm: float
    lf_ms: float
    hf_ms: float
    hrv_between_subject_sd: float
    lf_hz: list
    resp_hz: list
    trend_ms: float
    jitter_ms: float
    ectopic_per_beat: float
    r_amp_mv: list
    events_per_hour: list
    events_quiet_start_s: float
    events_min_gap_s: float
    drowsy: SynthDrowsySettings
    nuisance: SynthNuisanceSettings
    time_on_task: SynthTimeOnTaskSettings
    noise: SynthNoiseSettings
