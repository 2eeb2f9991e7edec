params:
  omega_n: 45.169158761605104
  zeta: 1.2535987800904047
env:
  waist_profile:
  - 0.03595017706189624
  - -0.008468150229291475
  - -0.05174827271826421
  - -0.037831971138713456
  - 0.033953691385000956
tuning:
  study: ctc-harmony-s0
  storage: sqlite:///runs/tuning/tuning.db
  sampler: harmony
  sampler_seed: 0
  trials: 30
  best_trial: 27
  objective: 8.007263736653856
  default_objective: 13.981843583482359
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
  date: '2026-12-12T12:52:23Z'
  code_version: 0.1.0+7b9a9da8296f
  command: exo-gym tune --policy ctc --suite tune --trials 30 --sampler harmony --seed
    0 --out runs/tuning --study-name ctc-harmony-s0 --duration 5.0 --episodes-per-trial
    9 --grouping shared --waist-bound 0.05 --workers 1 --executor local --write-params
