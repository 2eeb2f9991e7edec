params:
  p: 7
  q: 5
  k1: 0.07697988921813656
  k2: 0.024004839886220833
  lam: 2.015123012952344
  xi1: 30.474482972611334
  xi2: 5.457334715903072
  xi3: 36.87950218404436
  xi: 0.511749703982712
  delta: 9.936513453968463
  eps: 0.4845854867242226
  integral_leak: 5.135042856935916
  accel_filter_hz: 63.01620724678516
  accel_source: model
  sigma: 5.772953280271063
env:
  waist_profile:
  - 0.029917856939191446
  - -0.012589047640966564
  - -0.041616344283678525
  - -0.0077943155100416005
  - 0.02664766978298431
tuning:
  study: pftc-contact-shared-sigma-cmaes-s0
  storage: sqlite:///runs/tuning-contact-4/tuning.db
  sampler: cmaes
  sampler_seed: 0
  trials: 60
  best_trial: 56
  objective: 7.126920707628069
  default_objective: 107.4879907366118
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
  date: '2026-12-12T17:28:32Z'
  code_version: 0.1.0+c2a6e75323e9
  command: exo-gym tune --policy pftc --suite tune_contact --trials 60 --sampler cmaes
    --seed 0 --out runs/tuning-contact-4 --study-name pftc-contact-shared-sigma-cmaes-s0
    --duration 6.0 --episodes-per-trial 4 --grouping shared --waist-bound 0.05 --workers
    2 --executor local --write-params --params-dir envs/params/contact --env-id ExoFaultContact-v0
    --start-from envs/params/pftc.yaml
