params:
  fdi_threshold:
  - 0.8364
  - 2.3568
  - 0.9142
  - 0.9085
  - 2.3269
  - 1.049
  - 1.0236
  fdi_threshold_noisy:
  - 30.276
  - 45.1824
  - 44.0786
  - 51.9758
  - 37.0997
  - 46.7795
  - 63.896
  p: 7
  q: 5
  k1: 0.33231018640488913
  k2: 0.0052741660516391195
  lam: 1.7345371943520986
  xi1: 18.81423416555875
  xi2: 2.582988222219156
  xi3: 27.318271340098878
  xi: 0.16295043921307528
  delta: 5.3872555857028415
  eps: 0.8523246110722583
  accel_filter_hz: 37.58867764080653
  observer_lipschitz: 224.25277096128377
fdi_threshold_provenance:
  procedure: 'calibrate_thresholds: margin x max fault-free |residual| after warm-up'
  scenario: nominal
  seeds:
  - 10
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  margin: 2.0
  warmup_s: 0.5
  duration_s: null
  aftc_params: {}
fdi_threshold_noisy_provenance:
  procedure: 'calibrate_thresholds: margin x max fault-free |residual| after warm-up'
  scenario: noise_only
  seeds:
  - 10
  - 11
  - 12
  - 13
  - 14
  - 15
  - 16
  - 17
  margin: 2.0
  warmup_s: 0.5
  duration_s: null
  aftc_params: {}
env:
  waist_profile:
  - 0.06162449938416514
  - -0.00060797038855704
  - -0.054798871820186515
  - -0.002941991068884166
  - 0.026990656118260032
tuning:
  study: aftc-cmaes-s0
  storage: sqlite:///runs/tuning/tuning.db
  sampler: cmaes
  sampler_seed: 0
  trials: 30
  best_trial: 10
  objective: 12.467226416125568
  default_objective: 28.52162696737571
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
  untuned_from_file:
  - fdi_threshold
  - fdi_threshold_noisy
  waist_bound_rad: 0.05
  date: '2026-12-12T13:26:42Z'
  code_version: 0.1.0+a2d6a094337f
  command: exo-gym tune --policy aftc --suite tune --trials 30 --sampler cmaes --seed
    0 --out runs/tuning --study-name aftc-cmaes-s0 --duration 5.0 --episodes-per-trial
    9 --grouping shared --waist-bound 0.05 --workers 1 --executor local --write-params
