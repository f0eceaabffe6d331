"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""

from __future__ import annotations

from dataclasses import dataclass

from ..section import Section


@dataclass(frozen=True)
class DetectBaselineSettings(Section):
    """``detect.baseline`` (configs/default.yaml)."""

    method: str
    reference: str
    history_s: float | None


@dataclass(frozen=True)
class DetectLosoSettings(Section):
    """``detect.loso`` (configs/default.yaml)."""

    configs: list
    models: list
    inner_folds: int
    bootstrap: int
    compare_baseline: bool


@dataclass(frozen=True)
class DetectPersonalSettings(Section):
    """``detect.personal`` (configs/default.yaml)."""

    enabled: bool
    cnm: str
    features: list
    variance: float
    alpha: float
    limit_factor: float
    false_alarms_per_hour: float


@dataclass(frozen=True)
class DetectModelsRnnSettings(Section):
    """``detect.models.rnn`` (configs/default.yaml)."""

    units: int
    layers: int
    dropout: float
    l2: float
    lr: float
    batch_size: int


@dataclass(frozen=True)
class DetectModelsLstmSettings(Section):
    """``detect.models.lstm`` (configs/default.yaml)."""

    units: int
    layers: int
    dropout: float
    l2: float
    lr: float
    batch_size: int


@dataclass(frozen=True)
class DetectModelsGruSettings(Section):
    """``detect.models.gru`` (configs/default.yaml)."""

    units: int
    layers: int
    dropout: float
    l2: float
    lr: float
    batch_size: int


@dataclass(frozen=True)
class DetectModelsCnnLstmSettings(Section):
    """``detect.models.cnn_lstm`` (configs/default.yaml)."""

    units: int
    layers: int
    dropout: float
    l2: float
    lr: float
    batch_size: int
    filters: int
    kernel: int


@dataclass(frozen=True)
class DetectModelsAeLstmSettings(Section):
    """``detect.models.ae_lstm`` (configs/default.yaml)."""

    units: int
    layers: int
    dropout: float
    l2: float
    lr: float
    batch_size: int
    ae_weight: float


@dataclass(frozen=True)
class DetectModelsSettings(Section):
    """``detect.models`` (configs/default.yaml)."""

    rnn: DetectModelsRnnSettings
    lstm: DetectModelsLstmSettings
    gru: DetectModelsGruSettings
    cnn_lstm: DetectModelsCnnLstmSettings
    ae_lstm: DetectModelsAeLstmSettings


@dataclass(frozen=True)
class DetectSearchHalvingSettings(Section):
    """``detect.search.halving`` (configs/default.yaml)."""

    min_epochs: int
    factor: int


@dataclass(frozen=True)
class DetectSearchSpaceSettings(Section):
    """``detect.search.space`` (configs/default.yaml)."""

    units: list
    layers: list
    dropout: list
    lr: list
    batch_size: list


@dataclass(frozen=True)
class DetectSearchSettings(Section):
    """``detect.search`` (configs/default.yaml)."""

    top_k: int
    configs: list
    models: list
    strategy: str
    budget: int
    halving: DetectSearchHalvingSettings
    max_epochs: int
    space: DetectSearchSpaceSettings


@dataclass(frozen=True)
class DetectSettings(Section):
    """``detect`` (configs/default.yaml)."""

    protocol: str
    folds: int
    test_size: float
    val_fraction: float
    nan_policy: str
    baseline: DetectBaselineSettings
    features: list | None
    max_epochs: int
    patience: int
    threshold: float
    tune_threshold: bool
    calibration: str
    outer: str
    loso: DetectLosoSettings
    personal: DetectPersonalSettings
    device: str
    n_jobs: int
    backend: str
    scheduler: str | None
    connect_timeout_s: float
    phase1_batch_size: int | None
    benchmark_models: list
    tie_break: list
    models: DetectModelsSettings
    search: DetectSearchSettings
