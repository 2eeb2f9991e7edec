params:
  p: 9
  q: 7
  k1: 1.6985499913415267
  k2: 0.43440733267077286
  lam: 1.8294007247275403
  xi1: 51.7349289657513
  xi2: 36.64851548428877
  xi3: 1.8944121676813812
  xi: 28.31215021635994
  delta: 0.31108225595041294
  eps: 0.00027694974574364085
  accel_source: model
  accel_filter_hz: 60.97843496387989
  observer_lipschitz: 736.8139072080004
  variant: paper
env:
  waist_profile:
  - 0.0481692486821282
  - 0.01276331694614798
  - 0.0029446406004594444
  - -0.040361094012791296
  - 0.01385581678945719
tuning:
  study: aftc-paper-harmony-s0
  storage: sqlite:///runs/tuning-fair/tuning.db
  sampler: harmony
  sampler_seed: 0
  trials: 100
  best_trial: 12
  objective: 111.793950562498
  default_objective: 134.9252569293055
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
  date: '2026-12-22T13:48:29Z'
  code_version: 0.1.0+a1e67738e43c
  command: exo-gym tune-all --out runs/tuning-fair --trials 100 --seeds 0 --samplers
    harmony --controllers ctc smc 'pftc[paper]' 'pftc[tuned]' 'aftc[paper]' 'aftc[tuned]'
    --suite tune --episodes-per-trial 9 --duration 5.0 --floor-limit 0.05 --jobs 2
    --params-dir envs/params --report results/tuning.md
