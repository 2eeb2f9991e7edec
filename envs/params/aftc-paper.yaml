params:
  p: 11
  q: 9
  k1: 0.014790205194368331
  k2: 0.007658498784468549
  lam: 1.3658617974893985
  xi1: 45.42909330601719
  xi2: 39.59809340047993
  xi3: 3.837950333698159
  xi: 0.4580617922972722
  delta: 62.417875141801964
  eps: 0.0003216549090184683
  accel_source: observer
  accel_filter_hz: 5.212168901258601
  observer_lipschitz: 948.1990431259591
  variant: paper
env:
  waist_profile:
  - 0.04648702830560237
  - -0.01055554951628617
  - -0.0043749070803561375
  - -0.00412615636931883
  - 0.015343962012091534
tuning:
  study: aftc-paper-harmony-s0
  storage: sqlite:///runs/tuning-fair/tuning.db
  sampler: harmony
  sampler_seed: 0
  trials: 100
  best_trial: 70
  objective: 108.77183292898215
  default_objective: 134.99440601503758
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
