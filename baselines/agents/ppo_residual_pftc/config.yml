ExoFault-v0-residual:
  n_timesteps: 100000
  policy: MlpPolicy
  agent_hz: 100.0
  residual:
    fraction: 0.1
    controller: pftc
    params:
      k1: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
      k2: [0.02, 0.02, 0.02, 0.02, 0.02, 0.02, 0.02]
      lam: 2.0
      p: 5
      q: 3
      xi1: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0]
      xi2: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0]
      xi3: [20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0]
      xi: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
      delta: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
      a_hat0: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      eps: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]
      dead_zone: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      sigma: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      anti_windup: true
      accel_source: difference
      accel_filter_hz: 40.0
      switch_freeze_s: 0.05
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_kwargs: {duration: 10.0}
  suite: tune
  n_envs: 1
  n_steps: 2048
  batch_size: 64
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch:
      pi: [64, 64]
      vf: [64, 64]
    activation_fn: tanh
    log_std_init: -1.0
    ortho_init: true
