params:
  lam: 13.79424789191463
  k: 24.275562232136824
env:
  waist_profile:
  - 0.04648702830560237
  - 0.004807103797002454
  - -0.006463390404702464
  - -0.020689711883021072
  - 0.045917238132321105
tuning:
  study: smc-harmony-s0
  storage: sqlite:///runs/tuning-fair/tuning.db
  sampler: harmony
  sampler_seed: 0
  trials: 100
  best_trial: 70
  objective: 13.852510223205664
  default_objective: 19.755511322940094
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
