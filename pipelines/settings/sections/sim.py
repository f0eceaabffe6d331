"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""

from __future__ import annotations

from dataclasses import dataclass

from ..section import Section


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
    braked_start_share: float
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
    reaction_cue_s: float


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
    catch_up_margin_m: float
    drowsy_headway_s: float
    drowsy_band_always: bool
    required_decel: float
    required_decel_from: float
    smooth_only_when_safe: bool
    jerk: float
    jerk_scale_mps3: float
    jerk_only_when_safe: bool
    jerk_gate_hold_s: float
    throttle_change: float
    approach_decel_mps2: float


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
