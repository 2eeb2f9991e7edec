params:
  fdi_threshold:
  - 1.5449
  - 16.6936
  - 26.0681
  - 31.1677
  - 15.6546
  - 26.5851
  - 28.3373
  fdi_threshold_noisy:
  - 30.276
  - 45.1824
  - 44.0786
  - 51.9758
  - 37.0997
  - 46.7795
  - 63.896
  p: 5
  q: 3
  k1: 1.0
  k2: 0.02
  lam: 2.0
  xi1: 20.0
  xi2: 20.0
  xi3: 20.0
  xi: 1.0
  delta: 1.0
  eps: 0.5
  accel_filter_hz: 40.0
  observer_lipschitz: 200.0
  sigma: 0.0
  integral_leak: 0.0
  accel_source: observer
  variant: tuned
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
  - 0.0485783342086121
  - -0.012050956963165726
  - -0.018455120605420178
  - -0.0007204738966935268
  - 0.023866027505043037
tuning:
  study: aftc-tuned-harmony-s0
  storage: sqlite:///runs/tuning-fair/tuning.db
  sampler: harmony
  sampler_seed: 0
  trials: 100
  best_trial: 0
  objective: 36.44111811056148
  default_objective: 36.44111811056148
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
  env_id: ExoFault-v0
  grouping: shared
  untuned_from_file: []
  waist_bound_rad: 0.05
  date: '2026-12-22T13:48:33Z'
  code_version: 0.1.0+a1e67738e43c
  command: exo-gym tune-all --out runs/tuning-fair --trials 100 --seeds 0 --samplers
    harmony --controllers ctc smc 'pftc[paper]' 'pftc[tuned]' 'aftc[paper]' 'aftc[tuned]'
    --suite tune --episodes-per-trial 9 --duration 5.0 --floor-limit 0.05 --jobs 2
    --params-dir envs/params --report results/tuning.md
