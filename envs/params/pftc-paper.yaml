params:
  p: 9
  q: 7
  k1: 0.016044544995529493
  k2: 0.421663804021642
  lam: 2.242930711256594
  xi1: 75.33236398926364
  xi2: 50.09270057158178
  xi3: 5.7575470558824975
  xi: 0.4506247589974236
  delta: 0.8476333502759542
  eps: 0.0008750933023943898
  accel_source: model
  accel_filter_hz: 18.589490866802965
  variant: paper
env:
  waist_profile:
  - 0.00825764607285892
  - -0.008133774871771441
  - 0.0013354431848179409
  - -0.0018716527911034006
  - 0.05338598246594656
tuning:
  study: pftc-paper-harmony-s0
  storage: sqlite:///runs/tuning-fair/tuning.db
  sampler: harmony
  sampler_seed: 0
  trials: 100
  best_trial: 97
  objective: 85.92246399533036
  default_objective: 134.9604495289707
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
