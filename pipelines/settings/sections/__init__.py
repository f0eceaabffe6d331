"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""

from __future__ import annotations

from dataclasses import dataclass

from ..section import Section
from .agent import AgentDemonstrationsSettings, AgentSettings
from .alarm import AlarmSettings
from .baselines import BaselinesSettings
from .cnm import CnmSettings
from .data import DataSettings
from .detect import (
    DetectBaselineSettings,
    DetectLosoSettings,
    DetectModelsAeLstmSettings,
    DetectModelsCnnLstmSettings,
    DetectModelsGruSettings,
    DetectModelsLstmSettings,
    DetectModelsRnnSettings,
    DetectModelsSettings,
    DetectPersonalSettings,
    DetectSearchHalvingSettings,
    DetectSearchSettings,
    DetectSearchSpaceSettings,
    DetectSettings,
)
from .download import DownloadSettings
from .evaluate import EvaluateAggregatesSettings, EvaluateEuroncapSettings, EvaluateFrictionsSettings, EvaluateSettings
from .extract import ExtractRejectSettings, ExtractSettings
from .features import FeaturesSettings
from .hrv import HrvBandsSettings, HrvSettings
from .monitor import MonitorSettings
from .paths import PathsSettings
from .sim import (
    SimDrowsinessSettings,
    SimObservationSettings,
    SimRadarSettings,
    SimRewardSettings,
    SimRoadSettings,
    SimScenarioCutInSettings,
    SimScenarioHighwayStopSettings,
    SimScenarioLowFrictionStopSettings,
    SimScenarioSettings,
    SimScenarioSuitesSettings,
    SimSettings,
    SimVehicleSettings,
)
from .sweep import SweepSettings
from .synth import (
    SynthDrowsySettings,
    SynthNoiseSettings,
    SynthNuisanceSettings,
    SynthSettings,
    SynthTimeOnTaskSettings,
)

__all__ = [
    "AgentDemonstrationsSettings",
    "AgentSettings",
    "AlarmSettings",
    "BaselinesSettings",
    "CnmSettings",
    "DataSettings",
    "DetectBaselineSettings",
    "DetectLosoSettings",
    "DetectModelsAeLstmSettings",
    "DetectModelsCnnLstmSettings",
    "DetectModelsGruSettings",
    "DetectModelsLstmSettings",
    "DetectModelsRnnSettings",
    "DetectModelsSettings",
    "DetectPersonalSettings",
    "DetectSearchHalvingSettings",
    "DetectSearchSettings",
    "DetectSearchSpaceSettings",
    "DetectSettings",
    "DownloadSettings",
    "EvaluateAggregatesSettings",
    "EvaluateEuroncapSettings",
    "EvaluateFrictionsSettings",
    "EvaluateSettings",
    "ExtractRejectSettings",
    "ExtractSettings",
    "FeaturesSettings",
    "HrvBandsSettings",
    "HrvSettings",
    "MonitorSettings",
    "PathsSettings",
    "Settings",
    "SimDrowsinessSettings",
    "SimObservationSettings",
    "SimRadarSettings",
    "SimRewardSettings",
    "SimRoadSettings",
    "SimScenarioCutInSettings",
    "SimScenarioHighwayStopSettings",
    "SimScenarioLowFrictionStopSettings",
    "SimScenarioSettings",
    "SimScenarioSuitesSettings",
    "SimSettings",
    "SimVehicleSettings",
    "SweepSettings",
    "SynthDrowsySettings",
    "SynthNoiseSettings",
    "SynthNuisanceSettings",
    "SynthSettings",
    "SynthTimeOnTaskSettings",
]


@dataclass(frozen=True)
class Settings(Section):
    """The whole config (configs/default.yaml)."""

    seed: int
    smoke: bool
    paths: PathsSettings
    download: DownloadSettings
    data: DataSettings
    synth: SynthSettings
    monitor: MonitorSettings
    extract: ExtractSettings
    cnm: CnmSettings
    hrv: HrvSettings
    sweep: SweepSettings
    features: FeaturesSettings
    detect: DetectSettings
    sim: SimSettings
    agent: AgentSettings
    baselines: BaselinesSettings
    alarm: AlarmSettings
    evaluate: EvaluateSettings
