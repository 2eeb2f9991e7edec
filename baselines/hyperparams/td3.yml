# TD3 hyperparameters for ExoFault-v0, read by baselines/train.py: one entry per env id or
# variant, plain values only (rl_zoo3 reads its own format: rl_zoo3/*.yml).
# Reserved keys (task and wrappers): n_timesteps (agent steps), policy, agent_hz, residual,
# normalize (VecNormalize), env_kwargs, suite, n_envs; all others are TD3 arguments
# (action_noise as {type: normal | ornstein_uhlenbeck, sigma}).
ExoFault-v0:
  n_timesteps: 50000
  policy: MlpPolicy
  agent_hz: 100
  residual: null
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs: {duration: 10.0}
  suite: tune
  n_envs: 1
  learning_rate: 1.0e-3
  buffer_size: 100000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  action_noise: {type: normal, sigma: 0.1}
  policy_kwargs:
    net_arch: [128, 128]
    activation_fn: relu

ExoFault-v0-residual:
  n_timesteps: 50000
  policy: MlpPolicy
  agent_hz: 100
  residual: {fraction: 0.1, controller: pftc}
  normalize: {norm_obs: true, norm_reward: false, clip_obs: 10.0}
  env_kwargs: {duration: 10.0}
  suite: tune
  n_envs: 1
  learning_rate: 1.0e-3
  buffer_size: 100000
  learning_starts: 2000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  action_noise: {type: normal, sigma: 0.05}
  policy_kwargs:
    net_arch: [128, 128]
    activation_fn: relu
