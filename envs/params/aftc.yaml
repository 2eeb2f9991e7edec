params:
  fdi_threshold:
  - 0.9724
  - 3.6983
  - 7.7238
  - 10.4144
  - 3.5245
  - 12.2676
  - 38.6857
  fdi_threshold_noisy:
  - 19.5976
  - 48.0731
  - 47.6405
  - 44.5602
  - 33.747
  - 40.0121
  - 50.519
  p: 11
  q: 9
  k1: 8.356295286898852
  k2: 0.04179434256742305
  lam: 1.6117024376136908
  xi1: 73.28458200667794
  xi2: 2.356127772852756
  xi3: 39.555067914374874
  xi: 0.012476670574555093
  delta: 0.19273658704470945
  eps: 0.47004088385895404
  accel_filter_hz: 11.041660613143303
  observer_lipschitz: 142.07155302506808
  sigma: 3.0630315496805958
  integral_leak: 12.85493020423253
  accel_source: model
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
  warmup_s: 0.3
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
  warmup_s: 0.3
  duration_s: null
  aftc_params: {}
env:
  waist_profile:
  - 0.0798280397995361
  - 0.004455024213808004
  - -0.005914999457585586
  - 0.013288450876065117
  - 0.003472885145861592
tuning:
  study: aftc-tuned-harmony-s0
  storage: sqlite:///runs/tuning-fair/tuning.db
  sampler: harmony
  sampler_seed: 0
  trials: 100
  best_trial: 81
  objective: 38.4235089662861
  default_objective: 38.66075931130435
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
  date: '2026-12-22T14:17:34Z'
  code_version: 0.1.0+6c9241948fe4
  command: exo-gym tune-all --out runs/tuning-fair --trials 100 --seeds 0 --samplers
    harmony --controllers ctc smc 'pftc[paper]' 'pftc[tuned]' 'aftc[paper]' 'aftc[tuned]'
    --suite tune --episodes-per-trial 9 --duration 5.0 --floor-limit 0.05 --jobs 2
    --params-dir envs/params --report results/tuning.md
