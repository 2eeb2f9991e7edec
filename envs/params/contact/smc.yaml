params:
  lam: 46.66673192993086
  k: 13.165948905122697
env:
  waist_profile:
  - 0.0660271005527824
  - -0.03065940317385093
  - -6.30552206732117e-05
  - -0.005527543672290745
  - 0.04269994557496497
tuning:
  study: smc-contact-shared-cmaes-s0
  storage: sqlite:///runs/tuning-contact-3/tuning.db
  sampler: cmaes
  sampler_seed: 0
  trials: 60
  best_trial: 27
  objective: 1.4383044565182523
  default_objective: 3.6138985024768218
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
  date: '2026-12-12T17:16:56Z'
  code_version: 0.1.0+786e74e4eb86
  command: exo-gym tune --policy smc --suite tune_contact --trials 60 --sampler cmaes
    --seed 0 --out runs/tuning-contact-3 --study-name smc-contact-shared-cmaes-s0
    --duration 6.0 --episodes-per-trial 4 --grouping shared --waist-bound 0.05 --workers
    2 --executor local --write-params --params-dir envs/params/contact --env-id ExoFaultContact-v0
    --start-from envs/params/smc.yaml
