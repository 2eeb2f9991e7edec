params:
  p: 9
  q: 7
  k1: 0.030877773751545975
  k2: 0.04107575552731913
  lam: 1.866482671859248
  xi1: 25.15111680851998
  xi2: 7.688835662650642
  xi3: 11.49993729852597
  xi: 0.1865576692688376
  delta: 31.988939999700918
  eps: 0.23699691539791282
  integral_leak: 13.949611504005027
  accel_filter_hz: 49.252444170428575
  observer_lipschitz: 43.85442066711229
  accel_source: observer
  sigma: 3.6471891473602316
  fdi_threshold:
  - 8.4172
  - 9.2399
  - 12.6324
  - 10.0295
  - 7.8441
  - 11.6392
  - 14.8809
env:
  waist_profile:
  - 0.09341472331628539
  - -0.01585885319376703
  - -0.05310626516500454
  - -0.01608075337863093
  - 0.0467858896096328
tuning:
  study: aftc-contact-shared-sigma-cmaes-s0
  storage: sqlite:///runs/tuning-contact-4/tuning.db
  sampler: cmaes
  sampler_seed: 0
  trials: 60
  best_trial: 49
  objective: 40.34333687737549
  default_objective: 114.419128687245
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
  suite: tune_contact
  episodes:
  - - tune_uncertainty
    - 100000
  - - tune_noise_only
    - 100000
  - - tune_loe
    - 100000
  - - tune_bias
    - 100000
  env_kwargs:
    duration: 6.0
  env_id: ExoFaultContact-v0
  grouping: shared
  untuned_from_file: []
  waist_bound_rad: 0.05
  date: '2026-12-12T17:31:47Z'
  code_version: 0.1.0+34634fe55e38
  command: exo-gym tune --policy aftc --suite tune_contact --trials 60 --sampler cmaes
    --seed 0 --out runs/tuning-contact-4 --study-name aftc-contact-shared-sigma-cmaes-s0
    --duration 6.0 --episodes-per-trial 4 --grouping shared --waist-bound 0.05 --workers
    2 --executor local --write-params --params-dir envs/params/contact --env-id ExoFaultContact-v0
    --start-from envs/params/aftc.yaml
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
  env_id: ExoFaultContact-v0
