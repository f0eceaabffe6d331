# paper profile: the full reproduction (`make paper`). Only changes are listed.
sim:
  drowsiness:
    impairment_from: detected  # the paper's setting: the delay follows the detector's theta
  reward:
    lagging: 0.0             # the paper's reward exactly (no keep-up terms, no drowsy band,
    catch_up: 0.0            # no danger term, the smooth-braking bonus wherever it applies)
    drowsy_headway_s: 0.0
    drowsy_band_always: false
    required_decel: 0.0
    smooth_only_when_safe: false
    jerk: 0.0                # no comfort term: the paper's beta on the brake pedal only
    approach_decel_mps2: 0.0 # the paper's static band: no IDM dynamic gap
  observation:
    history: 0               # the paper's five observation columns
  radar:
    range_m: 100.0           # CARLA's radar default (the paper states no range)
synth:
  subjects: 10
  trials: 2
  minutes: 120.0
extract:
  baseline_s: 0.0            # no personal baseline period: the paper's windows and raw features
cnm:
  configs: null              # all 66 candidate configurations
detect:
  baseline: {method: none}
  personal: {enabled: false}   # the label-free personal detector needs a baseline period
  phase1_batch_size: null    # every model trains with its own batch size
  models:
    # Table "best configurations" of the paper (C6400_N6_M72 rows; C10240_N2_M50 in comments)
    rnn: {units: 40, layers: 3, dropout: 0.25, l2: 0.28, lr: 0.002, batch_size: 48}    # C10240: 150, 2, 0.15, 0.002, 80
    lstm: {units: 40, layers: 1, dropout: 0.25, l2: 0.28, lr: 0.001, batch_size: 64}   # C10240: 100, 1, 0.20, 0.001, 80
    gru: {units: 100, layers: 2, dropout: 0.2, l2: 0.28, lr: 0.002, batch_size: 64}    # C10240: 50, 2, 0.25, 0.002, 64
  search:
    # the paper's full grid (216 settings per model and configuration), searched by successive
    # halving: 216 -> 72 -> 24 -> 8 candidates on 2, 6, 18, 54 epochs, the winner cross-validated
    # on 100 (0.085 of the grid's fit-epochs); on a 24-setting sub-grid halving found the grid's
    # own winner at 0.198 of its fit-epochs (benchmarks/bench_cv.py --search, README)
    strategy: halving
    max_epochs: 100
    # the two configurations the paper's search names (its Table "best configurations"),
    # searched besides this cohort's top two by phase 1
    configs: [C6400_N6_M72, C10240_N2_M50]
agent:
  episodes: 500              # the paper's training length
  loss: mse                  # the paper's loss
  gamma: 0.9                 # the paper's discount
  lr: 0.001                  # not stated by the paper; the reproduction's measured value
  select_every: 0            # the paper exports its last network
  n_step: 1                  # the paper's one-step TD target
  training_scenario: {}      # the paper's scenarios in training: no braked starts
  demonstrations:
    episodes: 0              # no demonstrations: the paper's guided exploration only
evaluate:
  robustness: true
