params:
  omega_n: 48.60951832608253
  zeta: 1.308591839580438
env:
  waist_profile:
  - 0.03305326628531308
  - 0.035175422478600185
  - 0.016702817990371092
  - -0.018550796650217187
  - 0.033835309611624675
tuning:
  study: ctc-harmony-s0
  storage: sqlite:///runs/tuning-fair/tuning.db
  sampler: harmony
  sampler_seed: 0
  trials: 100
  best_trial: 91
  objective: 22.566898046971833
  default_objective: 56.1904179807261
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
  date: '2026-12-22T14:17:29Z'
  code_version: 0.1.0+6c9241948fe4
  command: exo-gym tune-all --out runs/tuning-fair --trials 100 --seeds 0 --samplers
    harmony --controllers ctc smc 'pftc[paper]' 'pftc[tuned]' 'aftc[paper]' 'aftc[tuned]'
    --suite tune --episodes-per-trial 9 --duration 5.0 --floor-limit 0.05 --jobs 2
    --params-dir envs/params --report results/tuning.md
