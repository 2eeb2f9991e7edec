params:
  omega_n: 25.0
  zeta: 1.0
env:
  waist_profile:
  - 0.0485783342086121
  - -0.012050956963165722
  - -0.018455120605420167
  - -0.0007204738966935298
  - 0.023866027505043037
tuning:
  study: ctc-contact-cmaes-s0
  storage: sqlite:///runs/tuning-contact/tuning.db
  sampler: cmaes
  sampler_seed: 0
  trials: 40
  best_trial: 0
  objective: 16.999304245679635
  default_objective: 16.999304245679635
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
  env_kwargs:
    duration: 6.0
  env_id: ExoFaultContact-v0
  grouping: kind
  untuned_from_file: []
  waist_bound_rad: 0.05
  date: '2026-12-12T15:36:18Z'
  code_version: 0.1.0+d358a2539fc6
  command: exo-gym tune --policy ctc --suite tune --trials 40 --sampler cmaes --seed
    0 --out runs/tuning-contact --study-name ctc-contact-cmaes-s0 --duration 6.0 --episodes-per-trial
    4 --grouping kind --waist-bound 0.05 --workers 1 --executor local --write-params
    --params-dir envs/params/contact --env-id ExoFaultContact-v0
