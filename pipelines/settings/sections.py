"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""

from __future__ import annotations

from dataclasses import dataclass

from .section import Section


@dataclass(frozen=True)
class PathsSettings(Section):
    """``paths`` (configs/default.yaml)."""

    data_dir: str | None
    dddb_dir: str
    synth_dir: str
    results_dir: str
    tensorboard_dir: str | None


@dataclass(frozen=True)
class DownloadSettings(Section):
    """``download`` (configs/default.yaml)."""

    zenodo_api: str
    dryad_api: str
    timeout_s: float
    retries: int
    chunk_bytes: int


@dataclass(frozen=True)
class DataSettings(Section):
    """``data`` (configs/default.yaml)."""

    sampling_rate: int
    ecg_channel: str | None
    event_annotation: str | None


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


@dataclass(frozen=True)
class CnmSettings(Section):
    """``cnm`` (configs/default.yaml)."""

    capsule_s: list
    capsules: list
    decimals: int
    configs: list | None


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


@dataclass(frozen=True)
class SweepSettings(Section):
    """``sweep`` (configs/default.yaml)."""

    n_jobs: int
    backend: str
    scheduler: str | None
    window_batch: int
    connect_timeout_s: float


@dataclass(frozen=True)
class FeaturesSettings(Section):
    """``features`` (configs/default.yaml)."""

    cnm: str
    folds: int
    rf_trees: int
    permutation_repeats: int
    rfe_step: int
    top_k: int | None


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


@dataclass(frozen=True)
class SimVehicleSettings(Section):
    """``sim.vehicle`` (configs/default.yaml)."""

    mass_kg: float
    drag_coefficient: float
    frontal_area_m2: float
    air_density: float
    rolling_resistance: float
    max_tractive_force_n: float
    max_power_w: float
    max_brake_force_n: float
    throttle_lag_s: float
    brake_lag_s: float
    length_m: float


@dataclass(frozen=True)
class SimRoadSettings(Section):
    """``sim.road`` (configs/default.yaml)."""

    mu: float
    gravity: float


@dataclass(frozen=True)
class SimScenarioSuitesSettings(Section):
    """``sim.scenario.suites`` (configs/default.yaml)."""

    paper: list
    stress: list


@dataclass(frozen=True)
class SimScenarioHighwayStopSettings(Section):
    """``sim.scenario.highway_stop`` (configs/default.yaml)."""

    speed_mps: list
    headway_s: list
    reveal_fraction: list
    event_time_s: list
    speed_limit_margin_mps: float


@dataclass(frozen=True)
class SimScenarioCutInSettings(Section):
    """``sim.scenario.cut_in`` (configs/default.yaml)."""

    speed_mps: list
    headway_s: list
    gap_fraction: list
    slower_mps: list
    event_time_s: list
    speed_limit_margin_mps: float


@dataclass(frozen=True)
class SimScenarioLowFrictionStopSettings(Section):
    """``sim.scenario.low_friction_stop`` (configs/default.yaml)."""

    mu: list
    speed_mps: list
    headway_s: list
    reveal_fraction: list
    event_time_s: list
    speed_limit_margin_mps: float


@dataclass(frozen=True)
class SimScenarioSettings(Section):
    """``sim.scenario`` (configs/default.yaml)."""

    kinds: list
    weights: list
    suites: SimScenarioSuitesSettings
    initial_gap_m: list
    lead_speed_mps: list
    lead_throttle: list
    lead_max_accel: float
    gentle_decel: list
    hard_decel: list
    emergency_decel: list
    event_time_s: list
    speed_limit_mps: float
    highway_stop: SimScenarioHighwayStopSettings
    cut_in: SimScenarioCutInSettings
    low_friction_stop: SimScenarioLowFrictionStopSettings


@dataclass(frozen=True)
class SimRadarSettings(Section):
    """``sim.radar`` (configs/default.yaml)."""

    mode: str
    range_m: float
    horizontal_fov_deg: float
    vertical_fov_deg: float
    pitch_deg: float
    height_m: float
    points_per_second: int
    lead_hit_fraction: float
    depth_noise_m: float
    azimuth_noise_deg: float
    altitude_noise_deg: float
    velocity_noise_mps: float
    clutter_road: int
    clutter_roadside: int
    clutter_spurious: int
    lead_width_m: float
    lead_height_m: float
    lane_half_width_m: float
    dbscan_eps: float
    dbscan_min_samples: int


@dataclass(frozen=True)
class SimObservationSettings(Section):
    """``sim.observation`` (configs/default.yaml)."""

    history: int


@dataclass(frozen=True)
class SimDrowsinessSettings(Section):
    """``sim.drowsiness`` (configs/default.yaml)."""

    delay_s: float
    impairment_from: str
    source: str
    scripted: str
    p_on: float
    p_off: float
    start_drowsy: float


@dataclass(frozen=True)
class SimRewardSettings(Section):
    """``sim.reward`` (configs/default.yaml)."""

    collision: float
    pressure_change: float
    unsafe_distance: float
    safe_distance: float
    smooth_braking: float
    smooth_threshold: float
    d_min_floor_m: float
    headway_s: float
    buffer_m: float
    start_bonus: float
    idle_penalty: float
    completion_bonus: float
    lagging: float
    lagging_margin_m: float
    catch_up: float
    catch_up_moving_only: bool
    drowsy_headway_s: float
    required_decel: float
    required_decel_from: float
    smooth_only_when_safe: bool


@dataclass(frozen=True)
class SimSettings(Section):
    """``sim`` (configs/default.yaml)."""

    dt: float
    decision_every: int
    episode_s: float
    vehicle: SimVehicleSettings
    road: SimRoadSettings
    scenario: SimScenarioSettings
    radar: SimRadarSettings
    observation: SimObservationSettings
    drowsiness: SimDrowsinessSettings
    reward: SimRewardSettings
    keep_up_fraction: float


@dataclass(frozen=True)
class AgentDemonstrationsSettings(Section):
    """``agent.demonstrations`` (configs/default.yaml)."""

    expert: str
    episodes: int
    pretrain_updates: int
    batch_fraction: float
    margin: float
    weight: float
    min_gap_m: float | None


@dataclass(frozen=True)
class AgentSettings(Section):
    """``agent`` (configs/default.yaml)."""

    algos: list
    episodes: int
    seeds: list
    algo_seeds: dict
    num_envs: int
    n_jobs: int
    seed_batch: int
    gamma: float
    lr: float
    batch_size: int
    buffer_size: int
    learning_starts: int
    train_every: int
    gradient_steps: int
    target_sync: int
    loss: str
    epsilon_start: float
    epsilon_end: float
    epsilon_decay_episodes: int
    guided_episodes: int
    guided_prob: float
    shared_layers: list
    stream_layers: list
    grad_clip: float
    demonstrations: AgentDemonstrationsSettings
    checkpoint_every: int
    select_every: int
    select_after: int
    select_scenarios: int
    select_by: str
    drowsiness: str
    smoothing: int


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


@dataclass(frozen=True)
class EvaluateFrictionsSettings(Section):
    """``evaluate.frictions`` (configs/default.yaml)."""

    dry: float
    wet: float
    snow: float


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
    phase_speed_tolerance_mps: float
    robustness: bool
    robustness_suites: list
    robustness_scenarios: int
    delays_s: list
    frictions: EvaluateFrictionsSettings
    heldout_families: list
    heldout_algo: str


@dataclass(frozen=True)
class Settings(Section):
    """the whole config (configs/default.yaml)."""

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
