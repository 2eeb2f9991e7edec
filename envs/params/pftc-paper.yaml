params:
  p: 9
  q: 7
  k1: 3.2169558889554897
  k2: 0.35517500337412267
  lam: 2.288458721924016
  xi1: 44.84694903207688
  xi2: 57.362375500373496
  xi3: 79.09457179631009
  xi: 3.0987901022600424
  delta: 0.03112095660721523
  eps: 0.0008915960511538713
  accel_source: model
  accel_filter_hz: 8.117481514413818
  variant: paper
env:
  waist_profile:
  - 0.06057641669587543
  - -0.00796804081685712
  - 0.002953632499339158
  - 0.008671454670354815
  - 0.04091874870824753
tuning:
  study: pftc-paper-harmony-s0
  storage: sqlite:///runs/tuning-fair/tuning.db
  sampler: harmony
  sampler_seed: 0
  trials: 100
  best_trial: 96
  objective: 104.43884951719097
  default_objective: 134.9610167636336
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
  date: '2026-12-22T13:48:28Z'
  code_version: 0.1.0+a1e67738e43c
  command: exo-gym tune-all --out runs/tuning-fair --trials 100 --seeds 0 --samplers
    harmony --controllers ctc smc 'pftc[paper]' 'pftc[tuned]' 'aftc[paper]' 'aftc[tuned]'
    --suite tune --episodes-per-trial 9 --duration 5.0 --floor-limit 0.05 --jobs 2
    --params-dir envs/params --report results/tuning.md
