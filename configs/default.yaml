# drowsy default profile: the embedded default run (`make all`).
# This file is also the schema: other profiles list only what they change, and a
# key that is not here is rejected. A value of null means "optional / automatic".

seed: 0                      # one seed for every stage (each derives its own streams)
smoke: false                 # true: a smoke-test profile (quick): the report says its numbers are not results

paths:
  data_dir: null             # null: the downloaded DDDB if present, else the synthetic cohort
  dddb_dir: data/dddb        # where `drowsy download` puts the real database
  synth_dir: data/dddb-synth # where `drowsy synth` writes the synthetic cohort
  results_dir: results       # human-facing tables and figures (copies of artefact files)
  tensorboard_dir: null      # a directory: train-agent / sweep-configs / train-detector also write
                             # TensorBoard runs there (the tensorboard extra); --tensorboard DIR

download:
  # Public deposit of the Drivers Drowsiness Database (CC0): Zenodo record 8284057,
  # Dryad DOI 10.5061/dryad.5tb2rbp9c as fallback.
  zenodo_api: https://zenodo.org/api/records/8284057
  dryad_api: https://datadryad.org/api/v2/datasets/doi%3A10.5061%2Fdryad.5tb2rbp9c
  timeout_s: 15.0            # per connection attempt; no network fails within seconds
  retries: 3                 # reconnect attempts per file after a dropped connection
  chunk_bytes: 262144

data:
  sampling_rate: 128         # Hz; recordings at other rates are resampled to this
  ecg_channel: null          # null: the channel whose label contains ECG or EKG (any case), else
                             # the first standard lead name (I, II, III, aVR..aVF, V1-V6, MLII, "Lead II")
  event_annotation: null     # WFDB only: the annotation extension holding drowsiness events (null:
                             # none; a .atr file holds beat labels, not drowsiness)

synth:
  subjects: 10
  trials: 2
  minutes: 120.0
  sampling_rate: 128
  n_jobs: 0                  # 0: all cores
  # heartbeat model (per subject, drawn once from the seed)
  hr_mean_bpm: 68.0          # resting heart rate across subjects (mean, sd)
  hr_sd_bpm: 7.0
  lf_ms: 28.0                # LF (baroreflex) RR oscillation, std in ms
  hf_ms: 20.0                # HF (respiratory sinus arrhythmia) RR oscillation, std in ms
  hrv_between_subject_sd: 0.45   # log-normal spread of LF/HF amplitudes between subjects: ln HF power
                                 # varies with an SD of ~1 between healthy adults (Nunan et al. 2010)
  lf_hz: [0.08, 0.12]        # centre of the LF oscillation
  resp_hz: [0.2, 0.3]        # breathing rate (HF band 0.15-0.4 Hz)
  trend_ms: 25.0             # slow RR trend (std, ms; periods of 4-40 min)
  jitter_ms: 6.0             # white beat-to-beat jitter (std, ms)
  ectopic_per_beat: 0.003    # premature ventricular beats (followed by a compensatory pause)
  r_amp_mv: [0.7, 1.4]       # R-wave amplitude in lead DIII
  # drowsiness: button presses and the autonomic shift that precedes them. The shift is
  # calibrated to what HRV studies of drowsiness and sleep onset report: small on average, of
  # either sign in some drivers, and swamped by other influences on the heart (posture, stress,
  # boredom; Persson et al. 2021, IEEE T-ITS 22(6); Vicente et al. 2016, Med Biol Eng Comput
  # 54:927; Fujiwara et al. 2019, IEEE TBME 66(6)): subject-independent detectors reach
  # accuracies of ~0.6-0.75 where the same features reach 0.85-0.92 within subjects
  # (Persson 2021; Kundinger et al. 2020, Sensors 20:1029). See the README's cohort section.
  events_per_hour: [4.0, 9.0]    # rate per trial, drawn uniformly; density rises over the drive
  events_quiet_start_s: 600.0    # no presses in the first 10 minutes
  events_min_gap_s: 45.0
  drowsy:
    episode_s: [100.0, 240.0]    # length of the physiological drowsy episode
    ramp_s: [30.0, 150.0]        # gradual onset: time to the full shift, drawn per episode
    press_latency_s: [-30.0, 60.0]   # the press comes this long after the episode ends (drawn per
                                     # press; < 0: before its end): self-report is late and noisy
    recovery_s: 40.0             # back to alert after the episode
    # the full drowsy shift per subject: [mean, sd] across subjects, each drawn once per subject
    hr_change_bpm: [-2.0, 2.0]   # heart rate (negative: slower); about a sixth of the drivers speed up
    log_hf_gain: [0.45, 0.20]    # ln of the HF (vagal) amplitude multiplier at the episode's peak: HF
                                 # power x2.5 on average (of the order of the wake -> N1/N2 rise, Bonnet &
                                 # Arand 1997; Trinder et al. 2001), x1.5-x4 across drivers; a DEW holds
                                 # only part of an episode, so its window-level shift is much smaller
    log_lf_gain: [-0.20, 0.20]   # ln of the LF amplitude multiplier (LF/HF falls in most drivers)
    resp_slowing: [0.05, 0.04]   # relative drop in breathing rate
  nuisance:                      # slow autonomic changes unrelated to drowsiness, in every stretch
    hr_bpm: 2.5                  # std of the heart-rate fluctuation
    log_hf_sd: 0.20              # std of ln HF amplitude
    log_lf_sd: 0.20              # std of ln LF amplitude
    period_s: [120.0, 1200.0]    # their time scales
  time_on_task:                  # drift over the drive, present in alert and drowsy stretches alike
    hr_bpm_per_hour: -2.0        # (so "late in the drive" looks drowsy: see extract.nsrw_time_matched)
    log_hf_per_hour: 0.10
    log_lf_per_hour: 0.05
  noise:
    baseline_mv: 0.15            # baseline wander (0.05-0.5 Hz), std
    mains_mv: 0.03               # mains interference amplitude
    mains_hz: 50.0
    muscle_mv: 0.02              # EMG (20+ Hz), std
    artefacts_per_hour: 4.0      # motion artefact bursts
    artefact_s: [1.0, 4.0]
    artefact_mv: 0.8

monitor:
  # `drowsy monitor` and `drowsy detect` (one engine): R-peaks are detected segment by segment
  # on a sliding buffer, each segment with a pad of context on both sides
  segment_s: 15.0            # a beat is final segment_s + pad_s after it at the latest
  pad_s: 10.0
  flat_s: 2.0                # a run this long without flat_mv of deflection: flat line / leads off
  flat_mv: 0.02
  min_beats: 3               # a capsule with fewer beats: theta unknown
  rate_tolerance: 0.05       # live stdin: arrival rate this far from --rate is flagged
  stall_s: 2.0               # live stdin / LSL: no sample for this long is flagged as a stall
  # Lab Streaming Layer (`monitor --lsl QUERY`, `--publish NAME`; the optional lsl extra)
  publish: null              # an LSL stream name to publish theta, P and the quality flag to
  lsl_timeout_s: 5.0         # wait this long for the queried ECG stream to appear
  lsl_buffer_s: 3600         # the inlet keeps this much unread stream (s) while the monitor catches up
  lsl_gap_s: 0.05            # consecutive timestamps further apart than 1/rate + this: a gap (NaN samples)
  lsl_linger_s: 1.0          # at the end, keep the published stream this long for subscribers to drain

extract:
  n_jobs: 0                  # 0: all cores (one recording per worker)
  window_s: 120.0            # L = 15360 samples at 128 Hz
  clean_method: neurokit     # neurokit2.ecg_clean method
  peak_method: neurokit      # neurokit2.ecg_peaks method
  correct_peaks: true        # neurokit2 artefact correction (Lipponen & Tarvainen 2019)
  dew_align: end             # end: window ends at the press; start: starts at it; center
  dew_min_gap_s: 120.0       # keep an event only this long after the previous kept one
  nsrw_guard_s: 60.0         # NSRWs keep this gap from every event and from every DEW
  nsrw_per_dew: 1            # balance: NSRWs per DEW in each recording, where possible
  nsrw_time_matched: true    # each DEW's NSRW is the free slot nearest to it in time (same time on
                             # task); false: anywhere far from the presses, as the paper
  baseline_s: 300.0          # the calibration period [0, baseline_s) of every recording: no DEW or NSRW is
                             # placed in it; the driver's first reference (detect.baseline); 0: none (the paper)
  reject:
    min_beats: 60            # fewer beats in a window: "too_few_beats"
    min_rr_s: 0.3            # RR outside [min, max]: "impossible_rr"
    max_rr_s: 2.0
    max_bad_rr_fraction: 0.05
    flat_mv: 0.02            # ECG std below this (mV): "flat_line"
  peak_tolerance_s: 0.05     # R-peak scoring tolerance against ground truth (synthetic data)

cnm:
  capsule_s: [40, 120]       # capsule size C in whole seconds (40 s: shortest for frequency features)
  capsules: [2, 200]         # capsule count N
  decimals: 2                # M must have an exact value with this many decimals
  # the configurations a sweep runs: null = every candidate (66, paper.yaml); the default
  # profile runs the 13 the paper names (a reduced grid that keeps `make all` short)
  configs: [C5120_N6_M60, C5120_N9_M75, C5120_N11_M80, C6144_N6_M70, C6144_N7_M75, C6144_N151_M99,
            C6400_N5_M65, C6400_N6_M72, C7680_N6_M80, C9600_N13_M95, C9600_N61_M99, C10240_N2_M50,
            C12800_N21_M99]

hrv:
  # NeuroKit2 names; computed per capsule. Time domain: MeanNN SDNN RMSSD SDSD CVNN CVSD
  # MedianNN MadNN MCVNN IQRNN SDRMSSD Prc20NN Prc80NN pNN50 pNN20 MinNN MaxNN HTI;
  # frequency: ULF VLF LF HF VHF TP LFHF LFn HFn LnHF; heart rate: HR_Mean (bpm).
  features: [HRV_MeanNN, HRV_SDNN, HRV_RMSSD, HRV_SDSD, HRV_CVNN, HRV_CVSD, HRV_MedianNN, HRV_MadNN,
             HRV_MCVNN, HRV_IQRNN, HRV_SDRMSSD, HRV_Prc20NN, HRV_Prc80NN, HRV_pNN50, HRV_pNN20,
             HRV_MinNN, HRV_MaxNN, HRV_HTI, HRV_LF, HRV_HF, HRV_VHF, HRV_TP, HRV_LFHF, HRV_LFn,
             HRV_HFn, HRV_LnHF, HR_Mean]
  baseline_step_s: 10.0      # spacing of the reference capsules over each recording (pipelines/baseline.py)
  # neurokit2.hrv_frequency defaults
  interpolation_rate: 100    # Hz, RR series resampled (quadratic spline) before the PSD
  psd_method: welch
  normalize: true            # PSD divided by its maximum (NeuroKit2's default)
  bands:
    ulf: [0.0, 0.0033]
    vlf: [0.0033, 0.04]
    lf: [0.04, 0.15]
    hf: [0.15, 0.4]
    vhf: [0.4, 0.5]

sweep:
  n_jobs: 0                  # 0: all cores
  backend: loky              # loky | threading | dask
  scheduler: null            # tcp://HOST:PORT of a Dask cluster (backend dask); null: a local cluster
  window_batch: 64           # windows per task (configuration x batch of windows)
  connect_timeout_s: 10.0    # how long to wait for a Dask scheduler

features:
  cnm: C6400_N6_M72          # the configuration `drowsy features` ranks by default (the paper's)
  folds: 5                   # subject-grouped folds
  rf_trees: 200
  permutation_repeats: 5
  rfe_step: 1
  top_k: null                # null: every feature; k: the CV, the search, the LOSO study and the final detector
                             # use the k best by mean rank, ranked inside each training fold (never on test windows)

detect:
  protocol: subject          # which protocol selects the final detector: subject | paper (both are always reported)
  folds: 5
  test_size: 0.2             # hold-out fraction (of windows, or of subjects under the subject protocol)
  val_fraction: 0.15         # inner validation split for early stopping
  nan_policy: impute         # impute (training median) | drop (windows with any NaN)
  baseline:                  # every window relative to the same driver's own level (pipelines/baseline.py)
    # chosen on a tuning cohort (seed 101) nothing is reported on: docs/baseline-choice.md
    method: center           # none (the paper's raw features) | center (x - median) | robust_z ((x - median) / MAD)
    reference: running       # initial: the calibration period [0, extract.baseline_s) only | running: every
                             # capsule of the drive before the window (causal, label-free)
    history_s: 3600.0        # running: how far back (null: the whole drive so far)
  features: null             # null: every HRV feature computed; or a list (e.g. from `drowsy features --top-k`)
  max_epochs: 100
  patience: 10               # early stopping: epochs without a better validation loss
  threshold: 0.5            # decision threshold of the cross-validation metrics
  tune_threshold: true       # final detector: the threshold with the best F1 on its validation split
  calibration: platt         # platt | isotonic | none: fitted on the detector's validation split (never test data)
  outer: loso                # subject protocol's headline: loso (nested leave-one-subject-out) | holdout (two-subject hold-out only)
  loso:                      # the nested leave-one-subject-out study (outer: loso)
    configs: [C6400_N6_M72, C10240_N2_M50, C5120_N11_M80, C9600_N13_M95]   # the candidate set, fixed in advance
    models: [rnn, lstm, gru, cnn_lstm, ae_lstm]
    inner_folds: 3           # subject-grouped folds over the outer training subjects (selection)
    bootstrap: 2000          # subject-level bootstrap resamples for the 95 % intervals
    compare_baseline: true   # also run the study on raw features (detect.baseline none), same windows
  personal:                  # the label-free personal detector (detect/personal.py, after Fujiwara et al. 2019):
    enabled: true            # PCA T2 + Q on each recording's own baseline capsules, in the LOSO tables
    cnm: C6400_N6_M72        # its capsules (one of detect.loso.configs)
    features: [HRV_MeanNN, HRV_SDNN, HRV_RMSSD, HRV_TP, HRV_LF, HRV_HF, HRV_LFHF, HRV_pNN50]   # Fujiwara's eight
    variance: 0.9            # share of the baseline's variance the principal components keep
    alpha: 0.05              # control limits: the 1 - alpha quantile of the baseline capsules' own T2 and Q
    limit_factor: 1.0        # alarm when the mean combined index exceeds 2 x this (false_alarms_per_hour: null)
    false_alarms_per_hour: 2.0   # or: each window's alarm line set for this rate on its own reference (windows
                             # placed every hrv.baseline_step_s there; the issue's goal, not tuned); null: limit_factor
  device: auto               # auto: CUDA when present, else CPU
  n_jobs: 0                  # 0: all cores (one torch thread per worker)
  backend: loky              # loky | dask: where the CV, the search and the LOSO fits run (same results)
  scheduler: null            # tcp://HOST:PORT of a Dask cluster (backend dask); null: a local cluster
  connect_timeout_s: 10.0    # how long to wait for a Dask scheduler
  phase1_batch_size: 0       # phase 1 batch size: 0 = full-batch epochs (fast on small data); null = each model's
  benchmark_models: [rnn, lstm, gru, cnn_lstm, ae_lstm]
  tie_break: [accuracy, longer_sequence]   # after mean F1: accuracy, roc_auc, brier, longer_sequence
  models:
    # the paper's final detector: 3 x 40 Elman units, dropout 0.25, L2 0.28 on the dense layer, Adam 0.002, batch 48
    rnn: {units: 40, layers: 3, dropout: 0.25, l2: 0.28, lr: 0.002, batch_size: 48}
    lstm: {units: 40, layers: 1, dropout: 0.25, l2: 0.28, lr: 0.001, batch_size: 64}
    gru: {units: 100, layers: 2, dropout: 0.2, l2: 0.28, lr: 0.002, batch_size: 64}
    cnn_lstm: {units: 40, layers: 1, dropout: 0.25, l2: 0.28, lr: 0.002, batch_size: 48, filters: 32, kernel: 3}
    ae_lstm: {units: 40, layers: 1, dropout: 0.25, l2: 0.28, lr: 0.002, batch_size: 48, ae_weight: 0.5}
  search:
    top_k: 2                 # configurations (by phase-1 best F1) searched; 0: none by rank
    configs: []              # configurations searched besides the top_k, by name (e.g. a paper's)
    models: [rnn, lstm, gru]
    strategy: random         # random (budget candidates) | grid | halving (scikit-learn's successive halving)
    budget: 2
    halving:                 # strategy halving: every candidate on min_epochs, the best 1/factor on
      min_epochs: 2          # factor x more, ... up to max_epochs; the winner is then cross-validated
      factor: 3              # at max_epochs like a grid candidate
    max_epochs: 40           # per search fit (phase 1 and the final detector use detect.max_epochs)
    space:
      units: [40, 50, 100, 150]
      layers: [1, 2, 3]
      dropout: [0.15, 0.2, 0.25]
      lr: [0.001, 0.002]
      batch_size: [48, 64, 80]

sim:
  dt: 0.05                   # s, simulation step (CARLA's usual fixed step)
  decision_every: 1          # simulation steps per agent decision (policy frequency = 1 / (dt * this))
  episode_s: 30.0            # truncation (the paper's 30-s brake test)
  # Ego: a mid-size passenger car (VW Golf VIII class: ~1,400 kg, Cd 0.28, A 2.2 m2, ~110 kW;
  # rolling resistance 0.012 and air density 1.225 kg/m3 as in Rajamani, Vehicle Dynamics and Control, 2012, ch. 4)
  vehicle:
    mass_kg: 1400.0
    drag_coefficient: 0.28
    frontal_area_m2: 2.2
    air_density: 1.225
    rolling_resistance: 0.012
    max_tractive_force_n: 4500.0   # full throttle at low speed (~3.2 m/s2)
    max_power_w: 110000.0          # tractive force is capped by power / speed
    max_brake_force_n: 14000.0     # full pressure (> mu m g on dry asphalt: the tyres limit it)
    throttle_lag_s: 0.3            # first-order actuator lags
    brake_lag_s: 0.15
    length_m: 4.3
  road:
    mu: 0.9                  # tyre-road friction: dry 0.9, wet 0.6, snow 0.3
    gravity: 9.81
  scenario:
    # The training mix: every kind with its weight (agents train on both suites; policy
    # selection uses validation seeds of the same mix). `drowsy evaluate --suite` picks a suite.
    kinds: [start_from_rest, cruise, gentle_decel, hard_decel, emergency_stop, stop_and_go,
            highway_stop, cut_in, low_friction_stop]
    weights: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0]
    suites:
      paper: [start_from_rest, cruise, gentle_decel, hard_decel, emergency_stop, stop_and_go]
      stress: [highway_stop, cut_in, low_friction_stop]
    # --- paper suite: the ego starts from rest behind a random gap
    initial_gap_m: [12.0, 40.0]
    lead_speed_mps: [8.0, 20.0]      # cruise speed of the lead
    lead_throttle: [0.3, 1.0]        # lead acceleration as a fraction of its 2.5 m/s2 maximum
    lead_max_accel: 2.5
    gentle_decel: [1.0, 2.5]         # m/s2
    hard_decel: [4.0, 6.0]
    emergency_decel: [7.0, 8.5]      # capped by mu g
    event_time_s: [8.0, 20.0]        # when the lead starts braking
    speed_limit_mps: 20.0            # IDM's desired speed in the paper suite
    # beyond the paper (0: off): the share of paper-suite scenarios in which the ego starts held
    # at rest by the brake (applied at 1.0, the previous command and every queued one brake 1.0),
    # the state a stop behind a stopped car leaves; drawn per scenario on a stream of its own, so
    # 0 leaves every scenario as it was. Meant for agent.training_scenario (README, "Making the
    # agent learn" 23.: the stand-still behind a car that drives away).
    braked_start_share: 0.0
    # --- stress suite: the ego follows at the lead's speed, gap = headway x speed; at the event a
    # new vehicle becomes the lead. The stops are a stopped vehicle revealed when the lead cuts out
    # (a lead braking at the ego's own mu g cannot make a 0.5 s delay decide against a 2 s headway).
    # Ranges tuned with benchmarks/stress_feasibility.py (scripted theta = truth) until
    # idm-aware survives >= 99.9 % drowsy and alert, and delay-unaware IDM survives >= 99.5 %
    # alert but <= 97 % drowsy (README, "Stress suite").
    highway_stop:
      speed_mps: [27.0, 32.0]
      headway_s: [1.6, 2.3]
      reveal_fraction: [1.0, 1.1]    # the stopped vehicle stands at this x the gap at the event
      event_time_s: [6.0, 14.0]
      speed_limit_margin_mps: 12.0   # speed limit = lead speed + this (IDM's desired speed)
    cut_in:
      speed_mps: [23.0, 30.0]
      headway_s: [1.6, 2.3]
      gap_fraction: [0.27, 0.4]      # the vehicle enters at this fraction of the current gap
      slower_mps: [9.0, 14.0]        # ... this much slower than the lead it hides
      event_time_s: [6.0, 14.0]
      speed_limit_margin_mps: 12.0
    low_friction_stop:
      mu: [0.6, 0.3]                 # wet, snow (the ego's braking limit is mu g)
      speed_mps: [[18.0, 22.0], [9.0, 11.0]]   # one range per surface
      headway_s: [1.6, 2.3]
      reveal_fraction: [1.0, 1.1]
      event_time_s: [6.0, 14.0]
      speed_limit_margin_mps: 12.0
  radar:
    mode: noisy              # noisy | ideal (ground truth, for ablations)
    # 200 m: a long-range automotive radar's reach (Continental ARS 408's far beam 250 m); CARLA's
    # default and the paper's profile, 100 m. Within 100 m the lead is read as before; beyond it the
    # out-of-range reading (d_rel = range, v_rel 0) hid a lead pulling away, where the slowest
    # cruises fell behind (README, "Making the agent learn" 23., *seeing past 100 m*)
    range_m: 200.0
    horizontal_fov_deg: 30.0
    vertical_fov_deg: 30.0
    pitch_deg: 2.0
    height_m: 0.5            # mounting height above the road
    points_per_second: 1000
    lead_hit_fraction: 0.5   # share of the points per step that land on the lead (when in view)
    depth_noise_m: 0.15
    azimuth_noise_deg: 0.3
    altitude_noise_deg: 0.3
    velocity_noise_mps: 0.15
    clutter_road: 6          # road returns per step (on the ground, static)
    clutter_roadside: 8      # guard-rail / roadside reflections per step (static, off-lane)
    clutter_spurious: 2      # uniformly spurious points per step
    lead_width_m: 1.8
    lead_height_m: 1.4
    lane_half_width_m: 1.75
    dbscan_eps: 1.0          # m
    dbscan_min_samples: 3
  observation:
    # 0: the paper's five columns. H > 0 appends the actuators' applied throttle and brake and the
    # command (throttle - brake) of the last H chosen actions: under the drowsy delay the actions
    # still to be executed, without which the state is not Markov (README, "Making the agent learn")
    history: 10
    # > 0 appends reaction_lag: 1 while, within the last this many seconds, the pedals the driver
    # applied differed from the action the agent chose (the drowsy delay seen in the vehicle); 0: off
    reaction_cue_s: 0.0
  drowsiness:
    delay_s: 0.5             # reaction delay while drowsy (paper: the shortest drowsy reaction time)
    impairment_from: "true"      # true: the delay follows the driver's real state (default) | detected: the detector (paper)
    source: scripted         # scripted | timeline
    scripted: markov         # off | on | markov
    p_on: 0.02               # per-second rate of falling drowsy (markov)
    p_off: 0.05              # per-second rate of recovering
    start_drowsy: 0.5        # probability of starting an episode drowsy (markov)
  reward:
    collision: 500.0         # alpha
    pressure_change: 1.0     # beta, per unit |delta brake pressure|
    unsafe_distance: 2.0     # kappa, per step with d < d_min
    safe_distance: 2.0       # delta, per step with d_min <= d <= d_max
    smooth_braking: 0.5      # epsilon, per step of braking with |delta p| <= smooth_threshold while closing
    smooth_threshold: 0.3
    d_min_floor_m: 5.0       # d_min = max(floor, headway * v)
    headway_s: 2.0
    buffer_m: 10.0           # d_max = d_min + buffer
    start_bonus: 0.5         # shaping: throttle from standstill while the gap is open and the lead moves
    idle_penalty: 0.5        # shaping: standing still while the gap is open and the lead moves
    completion_bonus: 100.0  # reaching the end of the episode without a collision
    lagging: 1.0             # beyond the paper: per step more than lagging_margin_m behind d_max of a moving lead
    lagging_margin_m: 10.0   # (0 gives the paper's reward; without it the agent learns to hang back)
    catch_up: 2.0            # beyond the paper: per metre of gap beyond d_max closed in a step (0: paper)
    catch_up_moving_only: true    # true: catch_up only while the lead moves (as lagging); false pays for creeping up to a stopped car
    # beyond the paper (0: from d_max): catch_up pays only for gap closed beyond d_max + this (e.g.
    # lagging_margin_m's 10, where lagging charges). Measured with catch_up 4.0 and not adopted:
    # it kept the far cruise up and cost the hard cut-ins more (README, "Making the agent learn" 23.)
    catch_up_margin_m: 0.0
    # beyond the paper (0: the paper's band): while the executed actions are delayed, the reward's
    # d_min / d_max grow by this x v (the two-second rule budgets a reaction time; a drowsy one is
    # 0.5 s longer). Without it the reward pays a drowsy agent for holding the alert gap, which the
    # stress suite shows is not survivable. Chosen on tuning scenarios (README, "Choosing the agent").
    drowsy_headway_s: 0.5
    # true: the drowsy band whatever the driver's state. The detector misses ~12 % of drowsy
    # episodes, and an agent paid for the alert gap while θ = 0 meets the delay there; taught to
    # budget for it always (with the idm-cautious expert and the comfort term below) it failed 7
    # drowsy episodes of 1800 against 16, smoother than idm-aware (README, "Making the agent learn" 15.)
    drowsy_band_always: true
    # beyond the paper (0: off): per step, the deceleration still needed to stop the closing in
    # the gap left (v_rel^2 / 2d, as a fraction of mu g) above required_decel_from, capped at 2.
    # The paper's terms pay nearly alike for braking at once and braking too late after a
    # cut-in (README, "Making the agent learn"); this term grows every step the closing goes on.
    required_decel: 1.0
    required_decel_from: 0.3
    smooth_only_when_safe: true    # the smooth-braking bonus only while required_decel is 0
    # beyond the paper (0: off): comfort, per step w x (jerk / jerk_scale_mps3)^2, the jerk of
    # the decision steps' accelerations as the evaluation's RMS jerk measures it (Zhu et al.
    # 2020, TR-C 117: 102662). The paper's pressure_change sees only the brake pedal.
    jerk: 0.25               # chosen on tuning scenarios with the detector's θ (README 14., 15. and 16.)
    jerk_scale_mps3: 10.0
    jerk_only_when_safe: true     # not while required_decel sees danger (emergency braking is not discomfort)
    jerk_gate_hold_s: 0.0    # the gate stays shut this long after the last danger step (0: it opens at once)
    throttle_change: 0.0     # beyond the paper (0: off): the paper's beta for the throttle, per unit |delta throttle|
    # beyond the paper (0: off): IDM's dynamic gap in the reward's band. While closing in, d_min
    # grows by v x v_rel / (2 approach_decel_mps2) (IDM's v dv / 2 sqrt(ab); 2.24 is the baselines'
    # sqrt(max_accel x comfortable_decel)), so unsafe_distance prices a fast approach before any
    # danger: the full-throttle catch-up behind 1.'s and 21.'s drowsy cut-in failures. Chosen by
    # 22.'s rule on tuning scenarios (README, "Making the agent learn" 22.)
    approach_decel_mps2: 2.24
  keep_up_fraction: 0.8      # our success also needs ego distance >= this x lead distance

agent:
  # what `train-agent --algo all` trains; dd-dqn-blind is the θ ablation (DD-DQN observing θ = 0)
  algos: [dqn, double, dueling, dd-dqn, dd-dqn-blind]
  episodes: 1000             # paper: 500 (enough for its scenarios, not for the stress suite; README)
  seeds: [0, 1, 2]           # training seeds of every algorithm without an entry in algo_seeds
  # per-algorithm seeds: evaluate reports each seed and their mean with a 95 % interval, the
  # comparison figure the mean with its band. Seeds of one network shape train together
  # (seed_batch below), so 19 runs cost `make all` about what 9 independent runs did.
  algo_seeds: {dd-dqn: [0, 1, 2, 3, 4], dd-dqn-blind: [0, 1, 2, 3, 4]}
  num_envs: 16               # scenarios stepped at once (the batched simulator)
  n_jobs: 0                  # training runs at once, one core each (0: all cores); results do not depend on it
  # seeds trained as one batched computation (stacked networks, one optimiser step for all;
  # each seed's result is exactly what it is trained alone). Runs that share every setting but
  # seed, double and blind batch together; 0: ceil(runs / workers), so every core gets a batch.
  # On a GPU, set n_jobs: 1 and leave this 0 (one batch per network shape).
  seed_batch: 0
  # paper: 0.9. At 20 decisions/s that looks ~10 decisions (0.5 s) ahead, no further than the
  # drowsy delay itself: a brake chosen now acts after the horizon has mostly decayed. 0.99
  # (~5 s) against 0.97 (~1.7 s) by the rule of README "Making the agent learn" 23. on tuning
  # scenarios, 5 seeds: at 0.97 a coast behind a lead pulling away never saw the catch-up's
  # value, and one start from rest in 4000 fell short of keep-up. paper.yaml restores 0.9.
  gamma: 0.99
  # 5e-4 against 1e-3 on tuning scenarios with the detector's θ, 5 training seeds: drowsy stress
  # collisions 20 against 62 of 3000, better on every seed (README, "Making the agent learn", 6.)
  lr: 0.0005
  batch_size: 128
  buffer_size: 1000000       # paper: 10^6 transitions, FIFO
  # The paper starts learning "once the buffer holds 10^6 transitions" but its curves improve
  # within 500 episodes (~300k steps): learning must start far earlier. See README.
  learning_starts: 5000
  train_every: 1             # vector steps between gradient updates
  gradient_steps: 1          # updates per train_every
  target_sync: 500           # gradient updates between hard target-network copies
  loss: huber                # huber (default: robust to the -500 collision targets) | mse (paper)
  # beyond the paper (1: the paper's one-step target): n-step returns, up to n rewards of a
  # slot's own steps, then γ^n max Q. 10 decisions span the drowsy delay; chosen on tuning
  # scenarios (README, "Making the agent learn" 18., 21.)
  n_step: 10
  # beyond the paper (0: off): advantage learning's α (Bellemare et al. 2016), the TD target less
  # α (max_b Q_target(s, b) - Q_target(s, a)): a wider gap between the best action and the rest
  # (README, "Making the agent learn" 17.: after a cut-in the six Q-values lay within 0.9)
  advantage_learning: 0.0
  epsilon_start: 1.0
  epsilon_end: 0.02
  epsilon_decay_episodes: 200   # linear decay over these episodes (after the guided phase)
  guided_episodes: 50        # paper: guided exploration for the first 50 episodes
  guided_prob: 0.8           # ... choosing full acceleration (action 5) with probability 0.8
  shared_layers: [128, 256, 128]
  stream_layers: [128, 64]
  grad_clip: 10.0
  # Demonstrations (DQfD, Hester et al. 2018; beyond the paper; episodes 0: off): the expert
  # drives `episodes` episodes of the training mix on a scenario stream of its own (never
  # validated or evaluated on); the learner pre-trains on them, then keeps batch_fraction of
  # every batch expert transitions, with a large-margin loss that keeps the expert's action
  # ahead by `margin` where the expert went. The expert guides training only: no rule acts
  # when the agent drives (README, "Making the agent learn").
  demonstrations:
    expert: idm-cautious     # idm | idm-aware | rule | idm-cautious (idm-aware seeing θ = 1 throughout) | idm-reactive
    episodes: 500
    pretrain_updates: 2000
    batch_fraction: 0.5
    margin: 0.8
    weight: 1.0
    # the expert's standstill gap (null: baselines.min_gap_m). The baselines' IDM stops 4.8 m
    # behind a stopped car, inside the reward's 5 m d_min floor: the reward then charges every
    # remaining step, while a slow collision would end the episode (README, "Making the agent learn")
    min_gap_m: 7.0
  checkpoint_every: 100      # episodes
  # Policy selection (beyond the paper; select_every 0 exports the last network): from episode
  # select_after on, every select_every episodes the greedy policy plays select_scenarios
  # validation scenarios (drowsy and alert each; seeds the evaluation never uses) and the best
  # snapshot by success, then mean return, is the exported policy. DQN's greedy policy swings
  # from one snapshot to the next; this picks a good one without touching the test scenarios.
  select_every: 25
  select_after: 250
  select_scenarios: 200
  # what selection maximises: success (over the whole mix, then return) | worst_family (the
  # success of the worst family and condition first: one failing family decides)
  select_by: worst_family
  # beyond the paper (0: off): keep the select_final best snapshots of that screening and, when
  # the run has finished, score each again on select_final_scenarios fresh validation scenarios
  # (drowsy and alert); the best of this final round is exported. The screening's winner is the
  # luckiest of many noisy estimates (~35 scenarios per family and condition); the final round
  # judges the few that remain on more (README, "Making the agent learn").
  select_final: 0
  select_final_scenarios: 500
  drowsiness: detector       # detector (timelines of the final detector, the default) | scripted (sim.drowsiness)
  # beyond the paper (0: off): the share of training episodes in which the agent observes θ = 0
  # whatever the detector said (drawn per scenario; selection and evaluation see θ as it is).
  # The detector misses ~12 % of drowsy episodes; an agent that trusts θ = 0 then drives as if
  # alert under the drowsy delay (README, "Making the agent learn", the θ coverage table).
  theta_dropout: 0.0
  # beyond the paper (0: off): the share of training episodes in which the agent observes θ = 1
  # throughout whatever the detector said (drawn per scenario, never the dropout's episodes), as
  # in a false alarm on an alert driver: the driver's state, the delay and the reward are the
  # episode's own.
  theta_false_alarm: 0.0
  # beyond the paper ({}: off): overrides of sim.scenario's ranges for the agents' own scenario
  # streams only (training, demonstrations, policy selection), e.g. {low_friction_stop: {mu:
  # [0.6, 0.22]}}. The evaluation keeps sim.scenario as it is: an agent trained on harder
  # physics than it is scored on. Harder stops in training helped with theta = truth and hurt
  # with the detector's theta (5 seeds: drowsy collisions 60 vs 20 of 3000), so it is off
  # (README, "Making the agent learn", 9.). A profile's mapping replaces this one whole.
  # The default: one paper-suite training scenario in ten starts held at rest by the brake
  # (sim.scenario.braked_start_share; exploring starts against the stand-still behind a car that
  # drives away, README "Making the agent learn" 23.). The evaluation never sees it.
  training_scenario: {braked_start_share: 0.1}
  smoothing: 10              # moving window of the reward curves (paper: current + 9 preceding)

baselines:
  # Rule-based references (Treiber, Hennecke & Helbing 2000 IDM on the radar estimate; desired
  # speed = the scenario's speed limit). idm ignores theta; idm-aware lengthens its time headway
  # by the drowsy delay plus aware_margin_s, and its minimum gap by aware_min_gap_m, while
  # theta = 1; rule is idm-aware that also slows to rule_speed_factor of the limit.
  headway_s: 2.0
  min_gap_m: 5.0
  max_accel: 2.0
  comfortable_decel: 2.5
  aware_margin_s: 0.5
  aware_min_gap_m: 2.0
  rule_speed_factor: 0.6

alarm:                       # the detector as an alarm (pipelines/alarm.py), on the agents' out-of-sample timelines
  consecutive: 2             # theta = 1 on this many consecutive updates raises the alarm
  refractory_s: 120.0        # no new alarm sooner than this after the last
  grace_s: 120.0             # an episode is detected by an alarm between its onset and this long after its end
  alert_margin_s: 300.0      # alert driving: at least this far from every episode (false alarms counted there)
  min_shift_s: 600.0         # chance: theta circularly shifted in time by at least this
  shuffles: 500              # chance: shifts per recording
  bootstrap: 1000            # subject-bootstrap resamples for the intervals

evaluate:
  scenarios: 1000
  # idm-cautious: idm-aware seeing θ = 1 throughout (never trusts the detector's θ = 0; what
  # budgeting for the delay always costs an alert driver; README, "Making the agent learn" 12.)
  policies: [dd-dqn, dd-dqn-blind, dqn, double, dueling, idm, idm-aware, rule, idm-cautious]
  suite: all                 # paper | stress | all (both, reported side by side)
  drowsiness: detector       # detector (DEW / NSRW timelines of the final detector) | scripted (θ = truth)
  detector_overlap: 0.9      # M' of the sliding inference that produces the timelines
  hard_fraction_min: 0.3     # the scenario mix must hold at least this share of hard decelerations + emergency stops
  batch: 500                 # scenarios simulated at once
  n_jobs: 0                  # rollout processes (0: all cores); results do not depend on it
  rollout_slots: 4000        # most scenarios one simulator plays at once (policies, seeds and conditions together); results do not depend on it
  phase_speed_tolerance_mps: 0.5   # |v_ego - v_lead| below this counts as 'following' (paper's v_rel ~ 0)
  robustness: true           # delay sweep, impairment source and road friction (drowsy condition)
  robustness_suites: [stress, paper]
  robustness_scenarios: 100  # evaluation scenarios per setting, suite and policy (first training seed)
  delays_s: [0.0, 0.25, 0.5, 0.75, 1.0, 1.5]
  frictions: {dry: 0.9, wet: 0.6, snow: 0.3}
  # the held-out-family study (with robustness): heldout_algo is trained once more (its first
  # seed) on the training mix without each family, so neither training nor policy selection
  # ever meets it, then compared on that family with the same seed trained on the whole mix
  heldout_families: [low_friction_stop]
  heldout_algo: dd-dqn
  # The Euro NCAP AEB Car-to-Car Rear suite (`--suite euroncap`, part of `all`): the test points
  # of the protocol (v4.3, 2023) on our longitudinal track, full overlap only. A test suite: no
  # agent is trained or selected on it. Each point runs `repeats` times drowsy and alert (the
  # repetitions differ in their drowsiness timeline)
  euroncap:
    ccrs_speeds_kmh: [10, 15, 20, 25, 30, 35, 40, 45, 50, 55, 60, 65, 70, 75, 80]   # stationary target
    ccrm_speeds_kmh: [30, 35, 40, 45, 50, 55, 60, 65, 70, 75, 80]                   # slower moving target
    ccrm_target_kmh: 20
    ccrb_speed_kmh: 50       # both vehicles; the target brakes to a standstill
    ccrb_gaps_m: [12, 40]
    ccrb_decels_mps2: [2, 6]
    start_ttc_s: 4.0         # CCRs / CCRm start this long before impact at the test speeds
    ccrb_brake_after_s: 2.0  # CCRb: the target starts braking this long into the test
    repeats: 10
  # policies across training seeds as Agarwal et al. (NeurIPS 2021) ask (pipelines/rlstats.py):
  # tasks = a suite's (family, condition) cells, runs = training seeds; IQM, mean, median and
  # optimality gap with stratified-bootstrap intervals, P(reference > every other policy), and
  # performance profiles over success thresholds from profile_tau_min to profile_tau_max
  aggregates:
    metrics: [success_paper, success_ours]
    reps: 2000               # bootstrap resamples
    confidence: 0.95
    reference: dd-dqn
    profile_tau_min: 0.9
    profile_tau_max: 0.995   # a score must exceed τ (rliable's definition): none exceeds 1
    profile_points: 20
