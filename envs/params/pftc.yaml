params:
  p: 11
  q: 9
  k1: 0.8173862794455345
  k2: 0.04209353914191015
  lam: 1.792119045826109
  xi1: 77.64312373039982
  xi2: 17.9033040329732
  xi3: 20.0
  xi: 0.4046971571409483
  delta: 1.0
  eps: 0.15245613784879383
  accel_filter_hz: 94.57162607825516
  sigma: 7.995171795831865
  integral_leak: 7.681594966720942
  accel_source: model
  variant: tuned
env:
  waist_profile:
  - 0.017870810325808804
  - -0.010733788062101172
  - 0.031249771844770527
  - 0.011307844032531201
  - 0.03617790868550892
tuning:
  study: pftc-tuned-harmony-s0
  storage: sqlite:///runs/tuning-fair/tuning.db
  sampler: harmony
  sampler_seed: 0
  trials: 100
  best_trial: 49
  objective: 36.85624039687018
  default_objective: 72.71924202680471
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
  date: '2026-12-22T14:17:30Z'
  code_version: 0.1.0+6c9241948fe4
  command: exo-gym tune-all --out runs/tuning-fair --trials 100 --seeds 0 --samplers
    harmony --controllers ctc smc 'pftc[paper]' 'pftc[tuned]' 'aftc[paper]' 'aftc[tuned]'
    --suite tune --episodes-per-trial 9 --duration 5.0 --floor-limit 0.05 --jobs 2
    --params-dir envs/params --report results/tuning.md
