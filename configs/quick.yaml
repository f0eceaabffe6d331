# quick profile: a tiny cohort for tests and CI (`make quick`). Only changes are listed.
smoke: true
paths:
  synth_dir: data/dddb-synth-quick
synth:
  subjects: 4
  trials: 1
  minutes: 40.0
  events_per_hour: [6.0, 9.0]
cnm:
  configs: [C6400_N6_M72, C10240_N2_M50, C5120_N11_M80]
detect:
  folds: 3
  max_epochs: 8
  patience: 3
  loso:
    configs: [C6400_N6_M72, C10240_N2_M50]
    models: [rnn, gru]
    inner_folds: 2
    bootstrap: 200
  search:
    top_k: 1
    models: [rnn]
    budget: 2
    max_epochs: 8
features:
  rf_trees: 50
  permutation_repeats: 2
agent:
  episodes: 40
  num_envs: 8
  learning_starts: 1000
  guided_episodes: 10
  epsilon_decay_episodes: 20
  checkpoint_every: 20
  select_after: 20
  select_every: 10
  select_scenarios: 20
  seeds: [0]                 # one seed of DQN, Double and Dueling (the default trains 3)
  algo_seeds: {dd-dqn: [0, 1], dd-dqn-blind: [0]}
  demonstrations:
    episodes: 20             # the default's 500 expert episodes scaled down with the training
    pretrain_updates: 200

evaluate:
  scenarios: 60
  batch: 60
  robustness_scenarios: 20
  delays_s: [0.0, 0.5, 1.0]
  euroncap:
    repeats: 1               # each of the 30 test points once
