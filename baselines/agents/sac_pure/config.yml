ExoFault-v0:
  n_timesteps: 30000
  policy: MlpPolicy
  agent_hz: 100.0
  residual: null
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs: {duration: 10.0}
  suite: tune
  n_envs: 1
  learning_rate: 0.0003
  buffer_size: 100000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs:
    net_arch: [128, 128]
    activation_fn: relu
