params:
  p: 11
  q: 9
  k1: 0.044462829863203567
  k2: 0.010183118085422537
  lam: 1.5377551049952944
  xi1: 15.668951696904356
  xi2: 37.02943128901655
  xi3: 51.04831742880197
  xi: 0.12200198541143469
  delta: 5.3271891643856
  eps: 0.9033269316651024
  accel_filter_hz: 61.21463666432562
env:
  waist_profile:
  - 0.043592646083634
  - -0.0033620776459819188
  - -0.034554609698659075
  - -0.0006235849137997323
  - 0.011040130577424378
tuning:
  study: pftc-cmaes-s0
  storage: sqlite:///runs/tuning/tuning.db
  sampler: cmaes
  sampler_seed: 0
  trials: 30
  best_trial: 27
  objective: 21.41069595024466
  default_objective: 35.5652778431872
  objective_definition: exo_gym.tuning.objective (mean episode J_e)
  weights:
    w_zmp: 2.0
    zmp_target_mm: 150.0
    w_outside: 20.0
    w_effort: 0.5
    effort_scale_nm: 50.0
    w_interaction: 0.5
    interaction_scale_n: 50.0
    w_fall: 10.0
    cap_deg: 45.0
    cap_ratio: 10.0
  suite: tune
  episodes:
  - - tune_noise_only
    - 100000
  - - tune_paper
    - 100000
  - - tune_loe
    - 100000
  - - tune_bias
    - 100000
  - - tune_stuck
    - 100000
  - - tune_incipient
    - 100000
  - - tune_outage
    - 100000
  - - tune_encoder_bias
    - 100000
  - - tune_multi
    - 100000
  env_kwargs:
    duration: 5.0
  grouping: shared
  untuned_from_file: []
  waist_bound_rad: 0.05
  date: '2026-12-12T13:26:40Z'
  code_version: 0.1.0+3e5fb6ec9074
  command: exo-gym tune --policy pftc --suite tune --trials 30 --sampler cmaes --seed
    0 --out runs/tuning --study-name pftc-cmaes-s0 --duration 5.0 --episodes-per-trial
    9 --grouping shared --waist-bound 0.05 --workers 1 --executor local --write-params
