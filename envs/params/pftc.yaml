params:
  p: 7
  q: 5
  k1: 0.028334607109403824
  k2: 0.014203758513769541
  lam: 2.0918023297724098
  xi1: 61.74452568562293
  xi2: 40.313247675551416
  xi3: 39.555067914374874
  xi: 0.017775682390374553
  delta: 1.8610115599661767
  eps: 0.7455829050685218
  accel_filter_hz: 39.363672433318925
env:
  waist_profile:
  - 0.052214740606430846
  - -0.05234820367234794
  - 0.012459004153554946
  - -0.03131567220147505
  - 0.04871161083058591
tuning:
  study: pftc-harmony-s0
  storage: sqlite:///runs/tuning/tuning.db
  sampler: harmony
  sampler_seed: 0
  trials: 30
  best_trial: 21
  objective: 10.737698146858495
  default_objective: 12.89583455021973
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
    w_fall_time: 10.0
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
  date: '2026-12-12T12:52:28Z'
  code_version: 0.1.0+138260675a3a
  command: exo-gym tune --policy pftc --suite tune --trials 30 --sampler harmony --seed
    0 --out runs/tuning --study-name pftc-harmony-s0 --duration 5.0 --episodes-per-trial
    9 --grouping shared --waist-bound 0.05 --workers 1 --executor local --write-params
