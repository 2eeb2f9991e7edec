params:
  omega_n: 48.40576305478071
  zeta: 1.3607007084144054
env:
  waist_profile:
  - 0.039966524356556385
  - -0.0104266202502276
  - 0.015759097564379067
  - -0.037831971138713456
  - 0.03409849317006958
tuning:
  study: ctc-harmony-s0
  storage: sqlite:///runs/tuning/tuning.db
  sampler: harmony
  sampler_seed: 0
  trials: 30
  best_trial: 7
  objective: 22.41956820814266
  default_objective: 25.681428052859562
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
  grouping: shared
  untuned_from_file: []
  waist_bound_rad: 0.05
  date: '2026-12-12T13:26:36Z'
  code_version: 0.1.0+b6e17485e1d9
  command: exo-gym tune --policy ctc --suite tune --trials 30 --sampler harmony --seed
    0 --out runs/tuning --study-name ctc-harmony-s0 --duration 5.0 --episodes-per-trial
    9 --grouping shared --waist-bound 0.05 --workers 1 --executor local --write-params
