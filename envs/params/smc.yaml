params:
  lam: 36.126709522708026
  k: 13.714903868981951
env:
  waist_profile:
  - 0.05671264848978538
  - -0.008093955632773826
  - -0.007380926865414934
  - -0.025255757407229747
  - 0.03586846908779068
tuning:
  study: smc-cmaes-s0
  storage: sqlite:///runs/tuning/tuning.db
  sampler: cmaes
  sampler_seed: 0
  trials: 30
  best_trial: 19
  objective: 13.404944228038131
  default_objective: 14.125434277318302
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
  date: '2026-12-12T13:26:38Z'
  code_version: 0.1.0+fe1b0209ea67
  command: exo-gym tune --policy smc --suite tune --trials 30 --sampler cmaes --seed
    0 --out runs/tuning --study-name smc-cmaes-s0 --duration 5.0 --episodes-per-trial
    9 --grouping shared --waist-bound 0.05 --workers 1 --executor local --write-params
