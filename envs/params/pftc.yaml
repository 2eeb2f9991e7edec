params:
  p: 7
  q: 5
  k1: 0.04251583707060925
  k2: 0.28002930448519414
  lam: 1.7225250593596309
  xi1: 35.744368244304994
  xi2: 48.819441006518865
  xi3: 28.802881358220606
  xi: 1.3403821655248511
  delta: 0.09425903768827791
  eps: 0.09800588650394053
  accel_filter_hz: 30.649705627007826
  sigma: 5.312421217216889
  integral_leak: 15.179999802607062
  accel_source: model
  variant: tuned
env:
  waist_profile:
  - 0.01876263705997248
  - -0.010285097594015708
  - 0.015141484352294086
  - 0.013552408520274003
  - 0.03423481095901561
tuning:
  study: pftc-tuned-harmony-s0
  storage: sqlite:///runs/tuning-fair/tuning.db
  sampler: harmony
  sampler_seed: 0
  trials: 100
  best_trial: 85
  objective: 33.967494945632865
  default_objective: 64.6358526950282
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
